"""Layout of a sweep dataset: its variables, coordinates and attributes, assembled from chunk arrays.

The variables are listed in ``docs/sweep.md``.
"""

from __future__ import annotations

import json

import numpy as np

from flexred.models.errors import FlexredError
from flexred.reduction.sweep.chunk import RHP_RTOL
from flexred.reduction.sweep.spec import SweepSpec

__all__ = ["TIME_UNIT", "STATUS_MEANINGS", "assemble", "merge_chunks", "coordinates", "attributes", "variable_layout"]

#: the values of the variable ``status``
STATUS_MEANINGS = {
    0: "reduced",
    1: "the method failed or the truncation is undefined at this order",
    2: "results not finite",
}

#: the time unit of the models' equations: the manipulator models of eqs. (11)-(12) are normalized
#: to τ = ω t, ω = sqrt(Kb3 / m3), so frequencies are in rad per unit of τ
TIME_UNIT = "normalized time τ = ω t, ω = sqrt(Kb3/m3) (eqs. 11-12), unless the model says otherwise"


DATASET_VARIABLES = {
    # name: (dims after (theta2, theta3), units, long name)
    "M": (("coordinate", "coordinate_col"), "model units", "mass matrix M(θ)"),
    "K": (("coordinate", "coordinate_col"), "model units", "stiffness matrix K(θ)"),
    "frequencies": (("mode",), "rad/time", "natural frequencies of the full model, ascending (0 for rigid-body modes)"),
    "n_rigid": ((), "1", "number of rigid-body modes of the full model"),
    "poles_full": (("pole",), "rad/time", "poles of the full model (±jω per mode)"),
    "hsv": (("hsv_index",), "output unit / input unit", "Hankel singular values of the shifted full model, descending"),
    "order": ((), "1", "order of the reduced model"),
    "A_r": (("state_r", "state_r_col"), "1/time", "reduced A (shifted back), NaN beyond order"),
    "B_r": (("state_r", "input"), "model units", "reduced B, NaN beyond order"),
    "C_r": (("output", "state_r"), "model units", "reduced C, NaN beyond order"),
    "D_r": (("output", "input"), "output unit / input unit", "reduced D"),
    "poles_reduced": (
        ("pole_r",),
        "1/time",
        "poles of the reduced model (sorted by real, then imaginary part), NaN beyond order",
    ),
    "bound": (
        (),
        "output unit / input unit",
        "a-priori H-infinity error bound on Re s = shift (NaN if the method has none)",
    ),
    "certificate": (
        (),
        "output unit",
        "certified bound of step_error on [0, horizon] (NaN unless asked for or given by the method)",
    ),
    "step_error": (
        (),
        "output unit",
        "max over time, outputs, inputs of |y_full - y_reduced| for unit steps on [0, horizon]",
    ),
    "step_error_rel": (
        (),
        "1",
        "max over input-output channels of step_error_rel_channel (each channel relative to its own peak)",
    ),
    "step_error_rel_channel": (
        ("output", "input"),
        "1",
        "max over time of |y_full - y_reduced| of output i for a unit step on "
        "input j on [0, horizon], divided by that channel's step_peak_channel (NaN where the "
        "channel does not respond)",
    ),
    "step_peak_channel": (
        ("output", "input"),
        "output unit / input unit",
        "max over time of |y_full| of output i for a unit step on input j on [0, horizon]",
    ),
    "n_rhp_poles": ((), "1", "number of reduced poles with Re > rhp_tolerance (-1 where the reduction failed)"),
    "max_real_pole_reduced": ((), "1/time", "largest real part of the reduced poles"),
    "status": (
        (),
        "1",
        "0 reduced; 1 the reduction at this order is undefined or the method failed (NaN results); "
        "2 the results are not finite (NaN or infinite numbers)",
    ),
}


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("flexred")
    except PackageNotFoundError:  # pragma: no cover
        return "unknown"


def coordinates(spec: SweepSpec) -> dict[str, tuple]:
    """``name -> (dims, values, attrs)`` of the dataset's coordinates."""
    n = len(spec.coordinates)
    states = [f"{c}" for c in spec.coordinates] + [f"d({c})/dt" for c in spec.coordinates]
    return {
        "theta2": (("theta2",), np.array(spec.theta2.degrees), {"units": "degree", "long_name": "joint angle θ2"}),
        "theta3": (("theta3",), np.array(spec.theta3.degrees), {"units": "degree", "long_name": "joint angle θ3"}),
        "theta1": ((), np.float64(spec.theta1), {"units": "degree", "long_name": "joint angle θ1 (fixed)"}),
        "coordinate": (("coordinate",), np.array(list(spec.coordinates)), {}),
        "coordinate_col": (("coordinate_col",), np.array(list(spec.coordinates)), {}),
        "state": (("state",), np.array(states), {"long_name": "state of the full first-order model x = [q; dq/dt]"}),
        "input": (("input",), np.array(list(spec.inputs)), {}),
        "output": (("output",), np.array(list(spec.outputs)), {}),
        "mode": (("mode",), np.arange(n), {}),
        "pole": (("pole",), np.arange(2 * n), {}),
        "hsv_index": (("hsv_index",), np.arange(1, 2 * n + 1), {}),
        "state_r": (("state_r",), np.arange(1, spec.r_max + 1), {}),
        "state_r_col": (("state_r_col",), np.arange(1, spec.r_max + 1), {}),
        "pole_r": (("pole_r",), np.arange(spec.r_max), {}),
    }


def attributes(spec: SweepSpec, elapsed: float | None = None, model=None, first_failure: str = "") -> dict:
    """The dataset's global attributes (``docs/sweep.md``)."""
    attrs = {
        "title": f"flexred configuration sweep of the {spec.model} model",
        "model": spec.model,
        "model_source_hash": spec.model_source_hash,
        "method": spec.method,
        "shift": spec.shift,
        "shift_units": "1/time",
        "time_unit": str(getattr(model, "time_unit", TIME_UNIT)),
        "order_requested": -1 if spec.order is None else spec.order,
        "tol": np.nan if spec.tol is None else spec.tol,
        "n_states_full": spec.n_states,
        "horizon": np.nan if spec.horizon is None else spec.horizon,
        "horizon_units": "time",
        "n_time": spec.n_time,
        "certificate_computed": int(spec.certificate),
        "dc_correction": int(spec.dc_correction),
        "rhp_tolerance": f"Re(pole) > {RHP_RTOL:g} * max(1, max|poles_full|)",
        "status_meanings": "; ".join(f"{k} {v}" for k, v in STATUS_MEANINGS.items()),
        "first_failure": first_failure,
        "parameter_names": list(spec.parameter_names),
        "parameter_values": np.array(spec.parameter_values, dtype=float),
        "parameters_json": json.dumps(dict(zip(spec.parameter_names, spec.parameter_values))),
        "flexred_version": package_version(),
        "fingerprint": spec.fingerprint,
        "spec_json": json.dumps(spec.as_json(), sort_keys=True),
        "Conventions": "CF-1.8",
    }
    if elapsed is not None:
        attrs["elapsed_seconds"] = float(elapsed)
    return attrs


def variable_layout(template: dict[str, np.ndarray]) -> dict[str, tuple]:
    """``name -> (dims, trailing shape, dtype, attrs)`` of the grid variables, from one chunk's arrays."""
    layout = {}
    for name, (dims, units, long_name) in DATASET_VARIABLES.items():
        values = template[name]
        layout[name] = (
            ("theta2", "theta3") + dims,
            values.shape[1:],
            values.dtype,
            {"units": units, "long_name": long_name},
        )
    return layout


def _assemble(spec: SweepSpec, merged: dict[str, np.ndarray], elapsed: float | None = None, model=None,
              first_failure: str = ""):  # fmt: skip
    import xarray as xr

    n2, n3 = spec.theta2.degrees.size, spec.theta3.degrees.size
    data_vars = {}
    for name, (dims, _, _, attrs) in variable_layout(merged).items():
        values = merged[name]
        data_vars[name] = xr.Variable(dims, values.reshape((n2, n3) + values.shape[1:]), attrs)
    coords = {name: (dims, values, attrs) for name, (dims, values, attrs) in coordinates(spec).items()}
    return xr.Dataset(data_vars, coords=coords, attrs=attributes(spec, elapsed, model, first_failure))


def _merge_chunks(spec: SweepSpec, chunks: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    indices = np.concatenate([c["index"] for c in chunks]) if chunks else np.zeros(0, dtype=np.int64)
    counts = np.bincount(indices, minlength=spec.n_configs)
    if indices.size != spec.n_configs or counts.max(initial=0) != 1 or counts.size != spec.n_configs:
        missing = int(np.count_nonzero(counts == 0))
        repeated = int(np.count_nonzero(counts > 1))
        raise FlexredError(
            f"internal error: merged chunks cover {indices.size} configurations of {spec.n_configs} "
            f"({missing} missing, {repeated} repeated)"
        )
    order = np.argsort(indices, kind="stable")
    return {
        name: np.concatenate([c[name] for c in chunks])[order] for name in chunks[0] if name not in ("index", "failure")
    }


assemble = _assemble
merge_chunks = _merge_chunks
