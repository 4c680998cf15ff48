r"""The sweep of a user-defined arm over a grid of any of its angles (``grid={"name": "START:STOP:COUNT"}``).

The same work as the built-in sweep (:mod:`flexred.reduction.sweep.plan`, ``sweep.chunk``,
``sweep.run``, ``sweep.store``), on an :class:`~flexred.models.arm.ArmModel`: the grid is the
Cartesian product of the named axes [deg] (the dataset's dimensions, in the order given), the
other angles are fixed (``fixed=``, default 0 deg), ``C`` may change with the configuration, and
the dataset says the arm's units (time, inputs, outputs) and names.

Examples
--------
>>> from flexred.reduction.sweep.api import sweep                                         # doctest: +SKIP
>>> ds = sweep(arm, grid={"q2": "0:180:19"}, order=4, shift=5.0)                  # doctest: +SKIP
>>> ds.step_error.plot()                                                          # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexred.models.errors import FlexredTypeError, FlexredValueError
from flexred.reduction.sweep.spec import AngleAxis, GridSpecBase, parse_axis, spec_fields

__all__ = ["ArmSweepSpec", "sweep_arm", "is_arm", "parse_grid"]


def is_arm(model) -> bool:
    """Whether ``model`` is an ArmModel or a GeneratedArm (without importing them: no sympy)."""
    import sys

    classes = [getattr(sys.modules.get(m), c, None) for m, c in
               (("flexred.models.arm.model", "ArmModel"), ("flexred.codegen.arm", "GeneratedArm"))]  # fmt: skip
    # (the module itself, not the package flexred.models.arm: its lazy attribute would import sympy)
    return any(c is not None and isinstance(model, c) for c in classes)


def parse_grid(grid, angle_names) -> tuple[AngleAxis, ...]:
    """The axes of ``grid`` (mapping angle name -> ``"START:STOP:COUNT"``, an angle or angles [deg]).

    Raises
    ------
    FlexredValueError
        Not a mapping, empty, or a name that is not an angle of the model.
    """
    if not hasattr(grid, "items") or not grid:
        raise FlexredTypeError(f"grid = {grid!r} must be a non-empty mapping angle name -> 'START:STOP:COUNT' [deg]")
    unknown = [k for k in grid if k not in angle_names]
    if unknown:
        raise FlexredValueError(
            f"grid names {unknown}, which are not angles of the model; allowed: {list(angle_names)}"
        )
    return tuple(parse_axis(v, str(k)) for k, v in grid.items())


@dataclass(frozen=True)
class ArmSweepSpec(GridSpecBase):
    """Everything that determines an arm sweep's numbers (its fingerprint covers all of it).

    The fields of :class:`~flexred.reduction.sweep.spec.GridSpecBase` (keyword-only) and the grid:

    Attributes
    ----------
    angle_names : tuple of str
        Every angle of the arm.
    axes : tuple of AngleAxis
        The swept angles [deg] (the dataset's dimensions, in this order).
    fixed : tuple of (str, float)
        The other angles' values [deg] (absent ones: 0).
    """

    angle_names: tuple[str, ...]
    axes: tuple[AngleAxis, ...]
    fixed: tuple[tuple[str, float], ...]

    @property
    def n_configs(self) -> int:
        return int(np.prod([a.degrees.size for a in self.axes]))

    def as_json(self) -> dict:
        return {
            "kind": "arm",
            **self.settings_json(),
            "angles": list(self.angle_names),
            "grid": {a.name: [float(x).hex() for x in a.degrees] for a in self.axes},
            "fixed": {n: float(v).hex() for n, v in self.fixed},
        }

    def describe(self) -> str:
        axes = ", ".join(f"{a.name} {a.degrees[0]:g}..{a.degrees[-1]:g} deg ({a.degrees.size})" for a in self.axes)
        return f"arm {self.model}, {axes}, {self.settings_text()}"

    def angles_deg(self) -> np.ndarray:
        """The configurations (n_configs, n_angles) [deg], row-major over the axes."""
        grids = np.meshgrid(*[a.degrees for a in self.axes], indexing="ij")
        out = np.zeros((self.n_configs, len(self.angle_names)))
        fixed = dict(self.fixed)
        for j, name in enumerate(self.angle_names):
            out[:, j] = fixed.get(name, 0.0)
        for axis, g in zip(self.axes, grids):
            out[:, self.angle_names.index(axis.name)] = g.ravel()
        return out


def _generated(model):
    from flexred.codegen.arm import GeneratedArm, load_arm

    return model if isinstance(model, GeneratedArm) else load_arm(model)


def sweep_arm(model, grid, *, fixed=None, params=None, settings: dict[str, Any], out=None, progress: bool = True):
    """The sweep of an arm (called by :func:`flexred.reduction.sweep.sweep` with ``grid=``).

    Raises
    ------
    FlexredValueError
        Bad grid or ``fixed``.

    Notes
    -----
    A damped arm (``damping=`` or a damping matrix ``D(θ)``) or one with velocity or acceleration
    outputs is reduced on the general per-configuration path (:mod:`flexred.reduction.sweep.general`),
    an undamped arm with position outputs on the batched modal kernel.
    """
    from flexred.reduction.sweep import plan
    from flexred.reduction.sweep.dataset import merge_chunks
    from flexred.reduction.sweep.output import OutputLock, check_output_path, finished_output, open_store
    from flexred.reduction.sweep.run import run_tasks
    from flexred.reduction.sweep.store import open_sweep

    gen = _generated(model)
    arm = gen.arm
    axes = parse_grid(grid, arm.angle_names)
    fixed = dict(fixed or {})
    bad = [k for k in fixed if k not in arm.angle_names or k in grid]
    if bad:
        raise FlexredValueError(
            f"fixed names {bad}; allowed: angles of the model not in grid ({list(arm.angle_names)})"
        )
    for k, v in fixed.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
            raise FlexredValueError(f"fixed[{k!r}] = {v!r} must be one finite angle [deg]")
    order = plan._checked_order(settings["order"], settings["tol"], settings["method"], gen)
    p = arm.parameter_vector(params)
    spec = ArmSweepSpec(
        angle_names=arm.angle_names, axes=axes, fixed=tuple((k, float(v)) for k, v in fixed.items()),
        **spec_fields(arm, p, settings, order),
    )  # fmt: skip
    run = dict(executor=settings["executor"], scheduler=settings["scheduler"], max_workers=settings["max_workers"],
               progress=progress)  # fmt: skip

    def compute(to_file):
        angles_deg = spec.angles_deg()
        mats = gen.evaluate_batch(np.deg2rad(angles_deg), p)
        M, K, C = (np.ascontiguousarray(mats[k], dtype=float) for k in ("M", "K", "C"))
        text = f"arm {arm.name} (angles {list(arm.angle_names)}), params " + ", ".join(
            f"{n}={v:g}" for n, v in zip(spec.parameter_names, spec.parameter_values))  # fmt: skip
        gravity, indefinite = None, False
        if getattr(arm, "equilibrium", None) is not None:  # equilibrium, stability, which methods apply
            from flexred.reduction.gravity_sweep import check_method_under_gravity, gravity_sweep_data

            gravity = gravity_sweep_data(arm, np.deg2rad(angles_deg), p, M, K, mats.get("D"))
            indefinite = check_method_under_gravity(spec.method, spec.shift, gravity, arm.angle_names, angles_deg,
                                                    arm.units.time or "time")  # fmt: skip
        plan.check_mass_stiffness(M, K, text, angles_deg, allow_indefinite_stiffness=indefinite)
        B = np.array(arm.B, dtype=float)
        if np.array_equal(C, np.broadcast_to(C[:1], C.shape)):
            C = np.ascontiguousarray(C[0])
        general = _general_matrices(arm, mats, M, K)
        if spec.tol is not None and spec.method != plan.FAST_METHOD:
            plan._check_method_gives_a_bound(spec.method, M[0], K[0], B, C if C.ndim == 2 else C[0], gen, spec.shift,
                                             spec.n_states, spec.dc_correction)  # fmt: skip
        chunk_size, store, done = settings["chunk_size"], None, set()
        if to_file is not None:
            store, chunk_size, done = open_store(to_file, spec.fingerprint, spec.describe(), chunk_size, spec.n_configs)
        tasks = _tasks(spec, M, K, B, C, chunk_size, done, general, indefinite)
        started = time.perf_counter()
        results = run_tasks(tasks, spec, store, count_distinct=lambda: plan.count_distinct_configurations(M, K), **run)
        elapsed = time.perf_counter() - started
        n_chunks = math.ceil(spec.n_configs / chunk_size)
        chunks = [store.read_chunk(c) if store is not None else results[c] for c in range(n_chunks)]
        failure = next((str(c["failure"][0]) for c in chunks if "failure" in c and str(c["failure"][0])), "")
        return assemble_arm(spec, merge_chunks(spec, chunks), arm, C, elapsed, failure, general, gravity), store

    if out is None:
        return compute(None)[0]
    out_path = check_output_path(out)
    with OutputLock(out_path):
        if finished_output(out_path, spec.fingerprint, spec.describe()):
            return open_sweep(out_path)
        ds, store = compute(out_path)
        write_arm_dataset(ds, out_path)
        store.remove()
    return open_sweep(out_path)


def write_arm_dataset(ds, path) -> None:
    """Write an arm sweep's dataset to NetCDF-4 atomically, with its ``content_sha256`` (as the
    built-in sweeps' files, so that :func:`~flexred.reduction.sweep.output.finished_output` checks it)."""
    from flexred.output import write_netcdf_atomically
    from flexred.reduction.sweep.netcdf import DIGEST_ATTR, content_digest, encode_complex, netcdf_engine

    write_netcdf_atomically(
        path,
        encode_complex(ds),
        engine=netcdf_engine(),
        extra_attributes=lambda tmp: {DIGEST_ATTR: content_digest(tmp)[1]},
    )


def _general_matrices(arm, mats, M, K) -> dict:
    """``{"D", "C_velocity", "C_acceleration"}`` of the general path (present ones only; empty for an
    undamped arm with position outputs): the total damping (N, n, n) of every configuration
    (``D(θ)`` plus the Rayleigh or modal part) and the velocity / acceleration output matrices
    ((p, n), or (N, p, n) when they depend on the configuration)."""
    out = {}
    if arm.damping is not None or "D" in mats:
        D0 = mats.get("D")
        out["D"] = np.ascontiguousarray(np.stack([
            arm.damping_matrix(M[k], K[k], None if D0 is None else np.asarray(D0[k], dtype=float)) for k in range(M.shape[0])
        ]))  # fmt: skip
    for label in ("C_velocity", "C_acceleration"):
        if label in mats:
            X = np.ascontiguousarray(mats[label], dtype=float)
            out[label] = np.ascontiguousarray(X[0]) if np.array_equal(X, np.broadcast_to(X[:1], X.shape)) else X
    return out


def _tasks(spec, M, K, B, C, chunk_size, done, general=None, indefinite_stiffness: bool = False):
    from flexred.reduction.sweep.chunk import ChunkTask

    general = general or {}

    tasks = []
    for c in range(math.ceil(spec.n_configs / chunk_size)):
        if c in done:
            continue
        idx = np.arange(c * chunk_size, min((c + 1) * chunk_size, spec.n_configs))
        tasks.append(ChunkTask(
            chunk_id=c, indices=idx, M=np.ascontiguousarray(M[idx]), K=np.ascontiguousarray(K[idx]), B=B,
            C=np.ascontiguousarray(C[idx]) if C.ndim == 3 else C, coordinates=spec.coordinates, inputs=spec.inputs,
            outputs=spec.outputs, order=spec.order, tol=spec.tol, shift=spec.shift, method=spec.method,
            horizon=spec.horizon, n_time=spec.n_time, r_max=spec.r_max, certificate=spec.certificate,
            dc_correction=spec.dc_correction, indefinite_stiffness=indefinite_stiffness,
            **{k: (np.ascontiguousarray(X[idx]) if X.ndim == 3 else X) for k, X in general.items()},
        ))  # fmt: skip
    return tasks


def _output_matrix_variables(C, general: dict, out_dim: str, dims0: tuple, shape: tuple, time_u: str) -> dict:
    """The dataset variables of the output matrices: ``C`` (per configuration when ``C`` is 3-D, along ``out_dim``)
    and, where ``general`` has them, ``C_velocity`` and ``C_acceleration``."""
    import xarray as xr

    variables = {}
    if C.ndim == 3:
        variables["C"] = xr.Variable(dims0 + (out_dim, "coordinate"), C.reshape(shape + C.shape[1:]),
                                     {"units": "output unit / coordinate unit", "long_name": "output matrix C(θ)"})  # fmt: skip
    else:
        variables["C"] = xr.Variable(
            (out_dim, "coordinate"), C, {"units": "output unit / coordinate unit", "long_name": "output matrix C"}
        )
    for label, what in (("C_velocity", "velocity"), ("C_acceleration", "acceleration")):
        X = general.get(label)
        if X is None:
            continue
        dim = f"output_{what}"
        long_name = f"{what} output matrix C_{what[0]}" + ("(θ)" if X.ndim == 3 else "")
        attrs_x = {"units": f"output unit / (coordinate unit/{time_u}{'^2' if what == 'acceleration' else ''})",
                   "long_name": long_name}  # fmt: skip
        variables[label] = xr.Variable((dims0 if X.ndim == 3 else ()) + (dim, "coordinate"),
                                       X.reshape(shape + X.shape[1:]) if X.ndim == 3 else X, attrs_x)  # fmt: skip
    return variables


def assemble_arm(spec: ArmSweepSpec, merged: dict, arm, C: np.ndarray, elapsed: float | None = None,
                 first_failure: str = "", general: dict | None = None, gravity: dict | None = None):  # fmt: skip
    """The dataset of an arm sweep: dimensions = the grid's axes, the arm's names and units."""
    import xarray as xr

    from flexred.reduction.sweep.dataset import DATASET_VARIABLES, STATUS_MEANINGS

    shape = tuple(a.degrees.size for a in spec.axes)
    dims0 = tuple(a.name for a in spec.axes)
    n = len(spec.coordinates)
    units = arm.units
    time_u = units.time or "time"
    out_units = ", ".join(f"{o}: {u}" for o, u in zip(arm.outputs, units.outputs) if u) or "model units"
    in_units = ", ".join(f"{i}: {u}" for i, u in zip(arm.inputs, units.inputs) if u) or "model units"
    data_vars = {}
    for name, (dims, unit, long_name) in DATASET_VARIABLES.items():
        values = merged[name].reshape(shape + merged[name].shape[1:])
        unit = unit.replace("rad/time", f"rad/{time_u}").replace("1/time", f"1/{time_u}")
        data_vars[name] = xr.Variable(dims0 + dims, values, {"units": unit, "long_name": long_name})
    general = general or {}
    out_dim = "output_position" if ("C_velocity" in general or "C_acceleration" in general) else "output"
    data_vars.update(_output_matrix_variables(C, general, out_dim, dims0, shape, time_u))
    kinds = _output_kinds(C, general)
    if general:
        data_vars["poles_full"].attrs["long_name"] = (
            "poles of the full model (eigenvalues of its first-order realization A)"
        )
        data_vars["frequencies"].attrs["long_name"] = (
            "undamped natural frequencies of (M, K), ascending (0 for rigid-body modes)"
        )
    coords = {
        a.name: (a.name, np.array(a.degrees), {"units": "degree", "long_name": f"angle {a.name}"}) for a in spec.axes
    }
    for k, v in spec.fixed:
        coords[k] = ((), float(v), {"units": "degree", "long_name": f"angle {k} (fixed)"})
    states = list(spec.coordinates) + [f"d({c})/dt" for c in spec.coordinates]
    for what in ("position", "velocity", "acceleration"):
        if out_dim != "output" and (what == "position" or f"C_{what}" in general):
            coords[f"output_{what}"] = (f"output_{what}", [o for o, k in zip(spec.outputs, kinds) if k == what])
    coords.update({
        "coordinate": ("coordinate", list(spec.coordinates), {"units": list(units.coordinates)}),
        "coordinate_col": ("coordinate_col", list(spec.coordinates)),
        "state": ("state", states), "input": ("input", list(spec.inputs), {"units": list(units.inputs)}),
        "output": ("output", list(spec.outputs), {"units": list(units.outputs)}),
        "output_kind": ("output", kinds),
        "mode": ("mode", np.arange(n)), "pole": ("pole", np.arange(2 * n)),
        "hsv_index": ("hsv_index", np.arange(1, 2 * n + 1)), "state_r": ("state_r", np.arange(1, spec.r_max + 1)),
        "state_r_col": ("state_r_col", np.arange(1, spec.r_max + 1)), "pole_r": ("pole_r", np.arange(spec.r_max)),
    })  # fmt: skip
    for cname in ("coordinate", "input", "output"):  # NetCDF attributes: strings, not lists
        name, values, attrs = coords[cname]
        coords[cname] = (
            name,
            values,
            {"units": "; ".join(f"{v}: {u}" for v, u in zip(values, attrs["units"]) if u) or ""},
        )
    attrs = _arm_attributes(spec, dims0, time_u, in_units, out_units)
    attrs.update(_damping_attributes(arm, general))
    if gravity is not None:  # a gravity-loaded arm: equilibrium and open-loop stability per configuration
        from flexred.reduction.gravity_sweep import gravity_dataset_variables

        g_vars, g_coords, g_attrs = gravity_dataset_variables(arm, gravity, dims0, shape, time_u)
        data_vars.update(g_vars)
        coords.update(g_coords)
        attrs.update(g_attrs)
        if (gravity["stiffness_negative_count"] > 0).any():
            attrs["reduction_path"] = (
                "general per-configuration path (K indefinite at some configurations: the open "
                "loop held by constant torques is unstable there; first-order poles)"
            )
    attrs["output_kinds"] = ", ".join(f"{o}: {k}" for o, k in zip(spec.outputs, kinds))
    attrs["status_meanings"] = "; ".join(f"{k}: {v}" for k, v in STATUS_MEANINGS.items())
    attrs["first_failure"] = first_failure
    if elapsed is not None:
        attrs["elapsed_seconds"] = float(elapsed)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)


def _arm_attributes(spec: ArmSweepSpec, dims0: tuple, time_u: str, in_units: str, out_units: str) -> dict:
    """The global attributes of an arm sweep's dataset that come from its spec."""
    from flexred.reduction.sweep.chunk import RHP_RTOL
    from flexred.reduction.sweep.dataset import package_version

    return {
        "title": f"flexred configuration sweep of the arm {spec.model}", "model": spec.model, "model_kind": "arm",
        "model_source_hash": spec.model_source_hash, "grid_axes": list(dims0), "method": spec.method,
        "shift": spec.shift, "shift_units": f"1/{time_u}", "time_unit": time_u,
        "input_units": in_units, "output_units": out_units,
        "order_requested": -1 if spec.order is None else spec.order, "tol": np.nan if spec.tol is None else spec.tol,
        "n_states_full": spec.n_states, "horizon": np.nan if spec.horizon is None else spec.horizon,
        "horizon_units": time_u, "n_time": spec.n_time, "certificate_computed": int(spec.certificate),
        "dc_correction": int(spec.dc_correction),
        "rhp_tolerance": f"Re(pole) > {RHP_RTOL:g} * max(1, max|poles_full|)",
        "parameter_names": list(spec.parameter_names), "parameter_values": np.array(spec.parameter_values, dtype=float),
        "parameters_json": json.dumps(dict(zip(spec.parameter_names, spec.parameter_values))),
        "flexred_version": package_version(), "fingerprint": spec.fingerprint,
        "spec_json": json.dumps(spec.as_json(), sort_keys=True), "Conventions": "CF-1.8",
    }  # fmt: skip


def _output_kinds(C: np.ndarray, general: dict) -> list[str]:
    """``"position"``, ``"velocity"`` or ``"acceleration"`` per output (in the order of the outputs)."""
    kinds = ["position"] * C.shape[-2]
    for label, what in (("C_velocity", "velocity"), ("C_acceleration", "acceleration")):
        if label in general:
            kinds += [what] * general[label].shape[-2]
    return kinds


def _damping_attributes(arm, general: dict) -> dict:
    """The dataset attributes that say the damping and the reduction path."""
    d = arm.damping
    kind = "none" if d is None else d.kind
    if arm.D is not None:
        kind = "matrix D(θ)" if d is None else f"matrix D(θ) + {kind}"
    return {
        "damping_kind": kind,
        "damping_rayleigh_alpha": float(d.alpha) if d is not None and d.kind == "rayleigh" else np.nan,
        "damping_rayleigh_beta": float(d.beta) if d is not None and d.kind == "rayleigh" else np.nan,
        "damping_modal_ratios": np.array(d.ratios if d is not None and d.kind == "modal" else [], dtype=float),
        "damping_json": json.dumps(None if d is None else {"kind": d.kind, "alpha": d.alpha, "beta": d.beta,
                                                           "ratios": list(d.ratios)}),  # fmt: skip
        "reduction_path": ("general per-configuration path (damped model or velocity/acceleration outputs: "
                           "first-order poles, per-configuration method, zero-order-hold step responses)"
                           if general else "batched undamped modal kernel"),
    }  # fmt: skip
