r"""The sweep of a gravity-loaded arm: the equilibrium and open-loop stability per configuration, and which
reduction methods apply (issue 18, items 1 and 2).

Per configuration the dataset gets the holding torques ``τ*``, the static deflections ``e*``, the
largest real part of the open-loop poles (held by ``τ*`` only), whether that is unstable, the number
of negative eigenvalues of ``K`` and the smallest locked-joint (flexible) stiffness, whose sign flags
a link standing beyond its buckling load (:mod:`flexred.models.gravity_views`).

Which methods apply (:func:`check_method_under_gravity`, before any work; every other combination is
refused with the reason, never silently reduced):

========================  ===================================================================
``K`` at every point      methods
========================  ===================================================================
indefinite somewhere      ``shifted_bt`` with ``shift`` beyond the largest unstable real pole
(standing, buckled)       (on the sweep's general path, models with ``allow_indefinite_stiffness``)
positive semidefinite     ``shifted_bt``, ``structure_bt``, ``structure_bt_free``, ``ncf_bt``;
with a null space         ``rigid_modal``, ``rigid_shifted_bt`` (rigid modes kept exact)
positive definite         ``shifted_bt``, ``structure_bt``, ``structure_bt_free``, ``ncf_bt``;
(hanging, servoed)        not the rigid-mode-exact ``rigid_modal``, ``rigid_shifted_bt``
========================  ===================================================================
"""

from __future__ import annotations

import json

import numpy as np

from flexred.errors import FlexredValueError

__all__ = ["GRAVITY_VARIABLES", "RIGID_EXACT_METHODS", "gravity_sweep_data", "check_method_under_gravity",
           "gravity_dataset_variables", "equilibrium_dataset"]  # fmt: skip

#: Methods that keep the rigid-body modes exactly: they need a null space of ``K``.
RIGID_EXACT_METHODS = frozenset({"rigid_modal", "rigid_shifted_bt"})

#: name -> (unit, long name) of the per-configuration variables (besides holding_torque, static_deflection)
GRAVITY_VARIABLES = {
    "open_loop_max_real_pole": ("1/time", "largest real part of the open-loop poles (held by the holding torques only)"),
    "open_loop_unstable": ("1", "1: the open loop held by constant torques is unstable (a real pole > 0)"),
    "stiffness_negative_count": ("1", "number of negative eigenvalues of K at the static equilibrium"),
    "stiffness_zero_count": ("1", "number of zero eigenvalues of K (its null space: rigid-body modes)"),
    "flexible_stiffness_min": ("coordinate units", "smallest eigenvalue of K on the motions with the joints locked (B^T dq = 0)"),
    "buckled": ("1", "1: the locked-joint (flexible) stiffness is indefinite: a link beyond its buckling load"),
}  # fmt: skip


def gravity_sweep_data(
    arm, theta_rad: np.ndarray, params, M: np.ndarray, K: np.ndarray, D: np.ndarray | None = None
) -> dict:
    """The equilibrium and open-loop stability at every configuration (arrays over the flat grid, N first).

    Parameters
    ----------
    arm : ArmModel
        With gravity.
    theta_rad : ndarray (N, n_angles)
    params : parameter values (as ``arm.parameter_vector``)
    M, K : ndarray (N, n, n)
        The arm's matrices at those configurations.
    D : ndarray (N, n, n), optional
        The arm's damping matrix ``D(θ)`` there (``arm.evaluate(...)["D"]``; the Rayleigh or modal part is added).

    Returns
    -------
    dict
        ``holding_torque`` (N, m), ``static_deflection`` (N, n_e) and the :data:`GRAVITY_VARIABLES`.
    """
    from flexred.models.gravity_views import equilibria, modal_safe_damping, open_loop_stability

    e_star, tau_star = equilibria(arm, theta_rad, params)
    N = M.shape[0]
    out = {"holding_torque": tau_star, "static_deflection": e_star,
           **{k: np.zeros(N, dtype=float if k in ("open_loop_max_real_pole", "flexible_stiffness_min") else np.int8)
              for k in GRAVITY_VARIABLES}}  # fmt: skip
    for k in range(N):
        Dk = modal_safe_damping(
            arm, M[k], K[k], None if D is None else D[k], dict(zip(arm.angle_names, theta_rad[k].tolist()))
        )
        s = open_loop_stability(M[k], K[k], arm.B, Dk)
        out["open_loop_max_real_pole"][k] = s.largest_real_part
        out["open_loop_unstable"][k] = s.unstable
        out["stiffness_negative_count"][k] = s.n_negative_stiffness
        out["stiffness_zero_count"][k] = s.n_zero_stiffness
        out["flexible_stiffness_min"][k] = s.flexible_stiffness_min
        out["buckled"][k] = s.flexible_indefinite
    return out


def _where(angle_names, angles_deg_row) -> str:
    return ", ".join(f"{n}={v:g} deg" for n, v in zip(angle_names, angles_deg_row))


def check_method_under_gravity(method: str, shift: float, data: dict, angle_names, angles_deg: np.ndarray,
                               time_unit: str = "s") -> bool:  # fmt: skip
    """Refuse a method that does not apply to the gravity-loaded arm at every configuration (module table).

    Returns
    -------
    bool
        ``K`` is indefinite somewhere (the method is ``shifted_bt`` with a shift beyond every unstable pole):
        the sweep reduces those configurations on its general path with ``allow_indefinite_stiffness``.

    Raises
    ------
    FlexredValueError
        The reason, the first configuration where it fails and what applies instead.
    """
    negative = np.flatnonzero((data["stiffness_negative_count"] > 0) | (data["buckled"] > 0))
    if negative.size:
        k = int(negative[0])
        sigma = float(np.max(data["open_loop_max_real_pole"]))
        kmax = int(np.argmax(data["open_loop_max_real_pole"]))
        what = (
            "a link beyond its buckling load (the locked-joint stiffness is indefinite)"
            if data["buckled"][k]
            else "a joint above horizontal held open loop"
        )
        if method != "shifted_bt":
            raise FlexredValueError(
                f"method {method!r} needs K positive semidefinite, but at {_where(angle_names, angles_deg[k])} K has "
                f"{int(data['stiffness_negative_count'][k])} negative eigenvalue(s) ({what}; open-loop pole "
                f"+{data['open_loop_max_real_pole'][k]:.6g} 1/{time_unit}): under gravity only shifted_bt with a shift beyond "
                f"the largest unstable real pole applies to the open loop; or sweep the servoed arm "
                "(flexred.models.gravity_views.servoed_arm(arm, kp, kd)), whose K is definite"
            )  # fmt: skip
        if not shift > sigma:
            raise FlexredValueError(
                f"shifted_bt needs shift > {sigma:.6g} 1/{time_unit}, the largest unstable real pole of the open loop "
                f"(at {_where(angle_names, angles_deg[kmax])}); got shift={shift:g}"
            )
        return True  # shifted_bt beyond every unstable pole: reduced on the general path with K indefinite
    if method in RIGID_EXACT_METHODS:
        full = np.flatnonzero(data["stiffness_zero_count"] == 0)
        if full.size:
            k = int(full[0])
            raise FlexredValueError(
                f"method {method!r} keeps the rigid-body modes exact, but at {_where(angle_names, angles_deg[k])} K has no "
                "null space (gravity or the servo gives every joint a stiffness: there is no rigid mode); use "
                "structure_bt, structure_bt_free or shifted_bt"
            )
    return False


def gravity_dataset_variables(arm, data: dict, dims0: tuple, shape: tuple, time_unit: str) -> tuple[dict, dict, dict]:
    """``(data_vars, coords, attrs)`` of the gravity part of an arm sweep's dataset."""
    import xarray as xr

    eq = arm.equilibrium
    units = dict(zip(arm.coordinates, arm.units.coordinates))
    data_vars = {
        "holding_torque": xr.Variable(dims0 + ("input",), data["holding_torque"].reshape(shape + (-1,)),
                                      {"units": "input units (see input)", "long_name": "holding torques tau*(θ) (input offset)"}),
        "static_deflection": xr.Variable(dims0 + ("deflection",), data["static_deflection"].reshape(shape + (-1,)),
                                         {"units": "; ".join(f"{d}: {units.get(d, '')}" for d in eq.deflections),
                                          "long_name": "static deflections e*(θ) at the equilibrium"}),
    }  # fmt: skip
    for name, (unit, long_name) in GRAVITY_VARIABLES.items():
        data_vars[name] = xr.Variable(dims0, data[name].reshape(shape), {"units": unit.replace("1/time", f"1/{time_unit}"),
                                                                         "long_name": long_name})  # fmt: skip
    coords = {"deflection": ("deflection", list(eq.deflections))}
    attrs = {
        "gravity_vector": np.array(eq.gravity.vector, dtype=float),
        "gravity_units": "m/s^2",
        "linearized_about": "static equilibrium: states are deviations dq = q - q*(θ), inputs du = u - tau*(θ)",
        "gravity_json": json.dumps(eq.as_json()),
    }
    return data_vars, coords, attrs


def equilibrium_dataset(arm, grid, *, fixed=None, params=None):
    """The equilibria and their open-loop stability over a grid, without any reduction (every configuration,
    the unstable and buckled ones included, which a reduction sweep refuses).

    Parameters
    ----------
    arm : ArmModel
        With gravity.
    grid : mapping angle name -> ``"START:STOP:COUNT"`` [deg] (as :func:`flexred.reduction.sweep.sweep`)
    fixed : mapping angle name -> deg, optional
    params : optional

    Returns
    -------
    xarray.Dataset
        ``holding_torque``, ``static_deflection`` and the :data:`GRAVITY_VARIABLES`, dims the grid's axes.
    """
    import xarray as xr

    from flexred.reduction.sweep.spec import parse_axis

    if getattr(arm, "equilibrium", None) is None:
        raise FlexredValueError(
            f"arm {getattr(arm, 'name', arm)!r} has no gravity; equilibrium_dataset needs ArmModel.from_energies(..., gravity=...)"
        )
    if not hasattr(grid, "items") or not grid or any(k not in arm.angle_names for k in grid):
        raise FlexredValueError(
            f"grid = {grid!r} must be a non-empty mapping of angles {list(arm.angle_names)} -> 'START:STOP:COUNT' [deg]"
        )
    axes = tuple(parse_axis(v, str(k)) for k, v in grid.items())
    fixed = dict(fixed or {})
    bad = [k for k in fixed if k not in arm.angle_names or k in grid]
    if bad:
        raise FlexredValueError(f"fixed names {bad}; allowed: angles of the arm not in grid ({list(arm.angle_names)})")
    meshes = np.meshgrid(*[a.degrees for a in axes], indexing="ij")
    shape = meshes[0].shape
    deg = np.zeros((meshes[0].size, len(arm.angle_names)))
    for j, name in enumerate(arm.angle_names):
        deg[:, j] = float(fixed.get(name, 0.0))
    for axis, g in zip(axes, meshes):
        deg[:, arm.angle_names.index(axis.name)] = g.ravel()
    mats = arm.evaluate(np.deg2rad(deg), params)
    data = gravity_sweep_data(arm, np.deg2rad(deg), params, mats["M"], mats["K"], mats.get("D"))
    dims0 = tuple(a.name for a in axes)
    time_u = arm.units.time or "time"
    data_vars, coords, attrs = gravity_dataset_variables(arm, data, dims0, shape, time_u)
    coords.update({a.name: (a.name, np.array(a.degrees), {"units": "degree"}) for a in axes})
    coords["input"] = ("input", list(arm.inputs))
    attrs.update(title=f"static equilibria of the arm {arm.name}", model=arm.name, model_source_hash=arm.source_hash)
    return xr.Dataset(data_vars, coords=coords, attrs=attrs)
