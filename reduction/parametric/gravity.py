r"""Parametric models of gravity-loaded arms: deviations from the static equilibrium (issues 18 and 19).

An arm with ``gravity=`` (``ArmModel.from_energies`` or ``ArmModel.from_urdf``) is linearized about
its static equilibrium ``q*(θ) = (θ, e*(θ))`` held by the torques ``τ*(θ)``; its ``M(θ)``, ``K(θ)``
are those of the deviations ``δq = q − q*(θ)`` with the input ``δu = u − τ*(θ)``. The parametric
model is the model of those deviations, and it carries ``e*(θ)``, ``τ*(θ)`` as closed-form functions
(:class:`~flexred.reduction.parametric.equilibrium.EquilibriumMap`) into its files and its casadi
export.

**How M, K and the equilibrium become closed-form functions of θ** (:func:`gravity_model_for_box`):

* ``e*(θ)`` a trigonometric polynomial (``arm.equilibrium.polynomial``: no geometric stiffness from
  gravity, the equilibrium equations' matrix constant): ``M``, ``K``, ``C`` are trigonometric
  polynomials too and take the exact affine form of every arm (:func:`flexred.codegen.affine_arm.affine_from_arm`).
* otherwise (foreshortening: the gravity preload stiffens the link, ``e*`` is rational in sin/cos θ):
  ``M``, ``K``, ``C`` (and a given ``D``) are fitted by linear least squares on the tensor
  trigonometric basis of harmonic degree ``d`` in every box angle (``cos^p θ_a``, ``p <= d``, and
  ``sin θ_a cos^p θ_a``, ``p < d``: ``2d + 1`` functions per angle) over the box's grid and random
  configurations, and measured at other random configurations (:data:`CHECK_RANDOM`). The degree is
  the smallest from 1 to :data:`MAX_DEGREE` whose largest measured relative error is at most
  ``fit_tol`` (:data:`GRAVITY_FIT_RTOL`); none: :class:`~flexred.errors.GravityFitError`. (The exact
  rational form exists but its sympy expansion takes minutes from two modes on.)
* ``e*(θ)``, ``τ*(θ)`` are fitted the same way in both cases (exact to rounding once the degree
  reaches that of the polynomial).

Relative errors: ``max_θ ‖X_fit(θ) − X(θ)‖₂ / ‖X(θ)‖₂`` of a matrix, and
``max_θ ‖v_fit(θ) − v(θ)‖ / max_θ ‖v(θ)‖`` of ``e*`` and ``τ*`` (a vector that vanishes somewhere in the
box, e.g. a link hanging straight down, is measured against its size over the box).

**Which builds apply** (:func:`check_gravity_build`, before any reduction; the rules of
:mod:`flexred.reduction.gravity_sweep` for the lpv's structure-preserving shifted local bases):

* a link beyond its buckling load somewhere in the box (locked-joint stiffness indefinite: the
  equilibrium exists but is unstable whatever the joints do): refused, on the exact arm before any fit
  (near the buckling load ``e*(θ)`` has a pole, which no trigonometric polynomial fits);
* modal damping where ``K`` is indefinite (the ratios are defined by the modes of a definite ``K``): refused;
* the open loop held by constant torques unstable somewhere (``K`` indefinite: a joint above
  horizontal): ``method="global"`` with ``shift`` beyond the largest unstable real pole of the box,
  or the servoed arm (``servoed_arm(arm, kp, kd)``); ``method="aligned"`` (it interpolates ``K_r`` on
  the manifold of positive definite matrices) and a smaller shift are refused;
* ``K`` definite everywhere (hanging, servoed): every method.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from flexred.codegen.affine import AffineModel, TrigBasis
from flexred.errors import FlexredValueError, GravityFitError, StabilityError
from flexred.reduction.parametric.box import AngleBox
from flexred.reduction.parametric.equilibrium import EquilibriumMap

__all__ = [
    "GRAVITY_FIT_RTOL",
    "MAX_DEGREE",
    "MAX_TERMS",
    "CHECK_RANDOM",
    "harmonic_basis",
    "gravity_model_for_box",
    "check_gravity_build",
    "GravityFitError",
]

#: Default largest accepted relative error of the fits of ``M``, ``K``, ``C``, ``e*``, ``τ*`` (module docstring).
GRAVITY_FIT_RTOL = 1e-6
#: Highest harmonic degree tried per angle.
MAX_DEGREE = 8
#: Largest number of coefficient functions of a fit (``(2d + 1)^n_a``).
MAX_TERMS = 300
#: Random configurations of the box where the fits are measured (disjoint from the fit's).
CHECK_RANDOM = 64
#: Seeds of the fit and check configurations.
FIT_SEED, CHECK_SEED, STABILITY_SEED = 201, 202, 203


def harmonic_basis(angle_names, degree: int) -> TrigBasis:
    """The tensor trigonometric basis of harmonic degree ``degree`` in every angle (``(2d + 1)^n_a`` functions).

    Per angle ``cos^p θ`` (``p = 0..d``) and ``sin θ cos^p θ`` (``p = 0..d-1``): the span of
    ``1, cos kθ, sin kθ`` for ``k <= d``.
    """
    na = len(angle_names)
    per = [(p, 0) for p in range(degree + 1)] + [(p, 1) for p in range(degree)]
    combos = list(itertools.product(per, repeat=na))
    cos_p = np.array([[c[a][0] for a in range(na)] for c in combos], dtype=np.int64).reshape(-1, na)
    sin_p = np.array([[c[a][1] for a in range(na)] for c in combos], dtype=np.int64).reshape(-1, na)
    return TrigBasis(angle_names=tuple(angle_names), cos_powers=cos_p, sin_powers=sin_p,
                     denominator=np.full(len(combos), -1, dtype=np.int64), den_coef=np.zeros((0, 0)),
                     den_cos_powers=np.zeros((0, 0, na), dtype=np.int64),
                     den_sin_powers=np.zeros((0, 0, na), dtype=np.int64))  # fmt: skip


def _full_theta(arm, names, fixed, theta) -> np.ndarray:
    out = np.zeros((theta.shape[0], len(arm.angle_names)))
    for j, name in enumerate(arm.angle_names):
        out[:, j] = theta[:, list(names).index(name)] if name in names else fixed.get(name, 0.0)
    return out


def _matrix_error(fit: np.ndarray, exact: np.ndarray) -> tuple[float, int]:
    tiny = np.finfo(float).tiny
    if fit.ndim == 2:  # vectors (N, k): against the largest size over the box
        scale = max(float(np.linalg.norm(exact, axis=1).max(initial=0.0)), tiny)
        rel = np.linalg.norm(fit - exact, axis=1) / scale
    else:
        rel = np.array([np.linalg.norm(a - b, 2) / max(np.linalg.norm(b, 2), tiny) for a, b in zip(fit, exact)])
    k = int(np.argmax(rel)) if rel.size else 0
    return (float(rel[k]) if rel.size else 0.0), k


def _adaptive_fit(names, sample, box: AngleBox, fit_tol, what: str):
    """Least squares of ``sample(theta) -> {label: (N, ...)}`` on :func:`harmonic_basis` of rising degree.

    Returns ``(basis, {label: coefficients (n_f, ...)}, account)``.
    """
    check = box.random(CHECK_RANDOM, CHECK_SEED)
    exact_check = sample(check)
    best = None
    for degree in range(1, MAX_DEGREE + 1):
        basis = harmonic_basis(names, degree)
        if basis.size > MAX_TERMS:
            break
        fit = np.vstack([box.grid(), box.random(max(3 * basis.size, 64), FIT_SEED + degree)])
        values = sample(fit)
        F = basis(fit)
        coefs, errors, worst = {}, {}, {}
        G = basis(check)
        for label, X in values.items():
            c, *_ = np.linalg.lstsq(F, X.reshape(X.shape[0], -1), rcond=None)
            coefs[label] = c.reshape((basis.size,) + X.shape[1:])
            errors[label], k = _matrix_error(np.einsum("sk,k...->s...", G, coefs[label]), exact_check[label])
            worst[label] = np.degrees(check[k]).round(4).tolist()
        top = max(errors, key=errors.get) if errors else None
        account = {"kind": "fit", "method": "least squares on the trigonometric basis of harmonic degree d",
                   "degree": degree, "n_terms": basis.size, "n_fit": int(fit.shape[0]), "n_check": int(check.shape[0]),
                   "relative_error": {k: float(v) for k, v in errors.items()},
                   "max_relative_error": float(errors[top]) if top else 0.0, "worst": top,
                   "worst_theta_deg": worst.get(top, []), "threshold": fit_tol}  # fmt: skip
        if best is None or account["max_relative_error"] < best[2]["max_relative_error"]:
            best = (basis, coefs, account)
        accepted = degree >= 4 if fit_tol is None else account["max_relative_error"] <= fit_tol
        if accepted:
            return basis, coefs, account
    _, _, account = best
    where = ", ".join(f"{a} = {v:g} deg" for a, v in zip(names, account["worst_theta_deg"]))
    raise GravityFitError(
        f"{what}: the affine fit of the gravity-loaded arm over the box has relative error "
        f"{account['max_relative_error']:.3g} (in {account['worst']}, at {where}; best of the harmonic degrees up to "
        f"{account['degree']}, {account['n_terms']} functions) > gravity_fit_tol = {fit_tol:g}; allowed: a larger "
        "gravity_fit_tol (CLI --gravity-fit-tol) to accept it, a narrower box, or fewer box angles"
    )


def _equilibrium_map(arm, box: AngleBox, params, fixed, fit_tol, account_extra: dict) -> EquilibriumMap:
    from flexred.models.gravity_views import equilibria

    eq = arm.equilibrium
    names = tuple(box.names)

    def sample(theta):
        e, tau = equilibria(arm, _full_theta(arm, names, fixed, theta), params)
        return {"static_deflection": e, "holding_torque": tau}

    basis, coefs, account = _adaptive_fit(names, sample, box, fit_tol, f"arm {arm.name!r} (equilibrium)")
    coords = list(arm.coordinates)
    n = len(coords)
    S = np.zeros((n, len(names)))
    for a, name in enumerate(names):
        S[coords.index(name), a] = 1.0
    q0 = np.zeros(n)
    for name, value in fixed.items():
        q0[coords.index(name)] = value
    P = np.zeros((n, len(eq.deflections)))
    for j, name in enumerate(eq.deflections):
        P[coords.index(name), j] = 1.0
    units = dict(zip(arm.coordinates, arm.units.coordinates))
    return EquilibriumMap(
        basis=basis, deflection=coefs["static_deflection"], holding_torque=coefs["holding_torque"], selection=S,
        offset=q0, placement=P, deflections=eq.deflections, inputs=arm.inputs, gravity=eq.gravity.vector,
        units={"deflections": [units.get(d, "") for d in eq.deflections], "inputs": list(arm.units.inputs),
               "coordinates": list(arm.units.coordinates)},
        account={"equilibrium": account, "matrices": account_extra},
    )  # fmt: skip


def _fitted_matrices(arm, box: AngleBox, params, fixed, fit_tol, damping_fit_tol) -> AffineModel:
    """The least-squares affine model of an arm whose equilibrium is rational in sin/cos θ (module docstring)."""
    from flexred.codegen.affine_arm import DampingAccount, fit_modal_damping

    names = tuple(box.names)
    labels = [k for k in ("M", "K", "D", "C", "C_velocity") if k != "D" or arm.D is not None]
    if arm.C_velocity is None:
        labels.remove("C_velocity")

    def sample(theta):
        mats = arm.evaluate(_full_theta(arm, names, fixed, theta), params)
        return {k: mats[k] for k in labels}

    basis, coefs, account = _adaptive_fit(names, sample, box, fit_tol, f"arm {arm.name!r}")
    for k in ("M", "K", "D"):
        if k in coefs:
            coefs[k] = (coefs[k] + coefs[k].transpose(0, 2, 1)) / 2
    n, nf = len(arm.coordinates), basis.size
    D = coefs.get("D", np.zeros((nf, n, n)))
    units = arm.units
    model = AffineModel(basis=basis, M=coefs["M"], K=coefs["K"], D=D, B=arm.B, C=coefs["C"],
                        C_velocity=coefs.get("C_velocity"), coordinates=arm.coordinates, inputs=arm.inputs,
                        outputs=arm.outputs, name=arm.name,
                        description=(f"angles {list(names)}, fixed {{{', '.join(f'{k}={v:g}' for k, v in fixed.items())}}}"
                                     f" rad, gravity {arm.equilibrium.gravity.vector} m/s^2, M, K, C fitted (degree "
                                     f"{account['degree']}, relative error {account['max_relative_error']:.2g})"),
                        units={"time": units.time, "coordinates": list(units.coordinates), "inputs": list(units.inputs),
                               "outputs": list(units.outputs)})  # fmt: skip
    damping = arm.damping
    if damping is None:
        acc = DampingAccount(kind="matrix" if arm.D is not None else "none", exact=arm.D is None,
                             method="fitted with M, K" if arm.D is not None else "undamped")  # fmt: skip
    elif damping.kind == "rayleigh":
        D = D + damping.alpha * model.M + damping.beta * model.K
        acc = DampingAccount(kind="rayleigh", exact=True, method="D_k = alpha M_k + beta K_k of the fitted M_k, K_k",
                             parameters={"alpha": damping.alpha, "beta": damping.beta})  # fmt: skip
    else:
        pvec = arm.parameter_vector(params)
        fit = np.vstack([box.grid(), box.random(max(3 * nf, 32), 101)])
        Dm, acc = fit_modal_damping(arm, model, list(names), fixed, pvec, fit, box.random(64, 102), damping_fit_tol)
        D = D + Dm
    return dataclasses.replace(model, D=D, damping=acc.as_dict()), account


def gravity_model_for_box(arm, box: AngleBox, params=None, fixed=None, *, damping_fit_tol=None,
                          fit_tol: float | None = GRAVITY_FIT_RTOL) -> AffineModel:  # fmt: skip
    """The affine model of the deviations from the static equilibrium over ``box``, with its :class:`EquilibriumMap`.

    Parameters
    ----------
    arm : ArmModel
        With gravity (``arm.equilibrium`` set).
    box : AngleBox
        In the arm's angle names [rad].
    params : mapping, optional
        Parameter values (default the arm's defaults).
    fixed : mapping str -> float, optional
        The arm's other angles [rad] (default 0).
    damping_fit_tol : float or None
        As :func:`flexred.reduction.parametric.build.model_for_box` (modal damping).
    fit_tol : float or None
        Largest accepted relative error of the fits (module docstring; None: degree 4, any error, reported).

    Returns
    -------
    AffineModel
        ``M``, ``K``, ``C`` of the deviations; ``equilibrium`` the :class:`EquilibriumMap` whose ``account``
        reports how every part was made and its measured error.

    Raises
    ------
    GravityFitError
        No harmonic degree up to :data:`MAX_DEGREE` (and :data:`MAX_TERMS` functions) fits within ``fit_tol``.
    """
    from flexred.codegen.affine_arm import affine_from_arm

    if fit_tol is not None and not (isinstance(fit_tol, (int, float)) and np.isfinite(fit_tol) and fit_tol > 0):
        raise FlexredValueError(
            f"gravity_fit_tol = {fit_tol!r}; a positive finite relative error (or None) is required"
        )
    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    bad = sorted(k for k in fixed if k not in arm.angle_names or k in box.names)
    if bad:
        raise FlexredValueError(
            f"fixed = {fixed}: {bad} are not angles of the arm {arm.name!r} other than the box's {list(box.names)}; "
            f"allowed: {[a for a in arm.angle_names if a not in box.names]}"
        )
    theta = np.vstack([box.grid(), box.random(CHECK_RANDOM, STABILITY_SEED)])  # the exact arm, before any fit
    exact = arm.evaluate(_full_theta(arm, box.names, fixed, theta), params)
    _refuse_buckled(arm.name, box, theta, exact["K"], arm.B)
    if arm.damping is not None and arm.damping.kind == "modal":  # ratios need the modes of a definite K
        from flexred.models.gravity_views import modal_safe_damping

        for i in range(theta.shape[0]):
            where = dict(zip(box.names, np.round(theta[i], 6).tolist()))
            modal_safe_damping(arm, exact["M"][i], exact["K"][i], None, where)
    if arm.equilibrium.polynomial:
        grid_fit = np.vstack([box.grid(), box.random(32, 101)])
        model = affine_from_arm(arm, box.names, params=params, fixed=fixed, fit_theta=grid_fit,
                                check_theta=box.random(64, 102), damping_fit_tol=damping_fit_tol)  # fmt: skip
        account = {"kind": "exact", "method": "exact affine form (e*(theta) a trigonometric polynomial)"}
    else:
        model, account = _fitted_matrices(arm, box, params, fixed, fit_tol, damping_fit_tol)
    eq = _equilibrium_map(arm, box, params, fixed, fit_tol, account)
    return dataclasses.replace(model, equilibrium=eq)


def _refuse_buckled(name: str, box: AngleBox, theta: np.ndarray, K: np.ndarray, B: np.ndarray) -> None:
    """:class:`StabilityError` at the first configuration whose locked-joint (flexible) stiffness is indefinite."""
    from flexred.models.gravity_views import locked_joint_stiffness
    from flexred.models.second_order import RIGID_RTOL

    for i in range(theta.shape[0]):
        Ks = 0.5 * (K[i] + K[i].T)
        lam = locked_joint_stiffness(Ks, B)
        scale = max(float(np.abs(np.linalg.eigvalsh(Ks)).max(initial=0.0)), np.finfo(float).tiny)
        if lam.size and lam[0] < -RIGID_RTOL * scale:
            where = ", ".join(f"{a}={v:g} deg" for a, v in zip(box.names, np.degrees(theta[i]).round(4)))
            raise StabilityError(
                f"model {name!r}: the static equilibrium at {where} is unstable whatever the joints do: a link is beyond "
                f"its buckling load (the locked-joint stiffness has the eigenvalue {lam[0]:.4g}); no parametric model "
                "of it is built: narrow the box to configurations where the links stand below their buckling load "
                "(flexred.reduction.gravity_sweep.equilibrium_dataset flags them)"
            )


def check_gravity_build(model: AffineModel, box: AngleBox, method: str, shift: float, time_unit: str = "") -> dict:
    """Refuse a parametric build that does not apply to the gravity-loaded model over the box (module docstring).

    The open-loop stability is computed from the model's own ``M``, ``K``, ``D`` (the one that is reduced)
    at the box's grid and :data:`CHECK_RANDOM` random configurations.

    Returns
    -------
    dict
        ``open_loop_unstable`` (bool), ``max_real_pole`` [1/time unit] and where (deg),
        ``min_flexible_stiffness``, ``n_configurations``: JSON-ready, for the report.

    Raises
    ------
    StabilityError
        A link beyond its buckling load in the box.
    FlexredValueError
        ``method="aligned"`` or ``shift`` not beyond the largest unstable pole where the open loop is unstable.
    """
    from flexred.models.gravity_views import open_loop_stability

    theta = np.vstack([box.grid(), box.random(CHECK_RANDOM, STABILITY_SEED)])
    M, K, D = model.evaluate(theta)
    stab = [open_loop_stability(M[i], K[i], model.B, D[i] if D.any() else None) for i in range(theta.shape[0])]
    where = lambda i: ", ".join(f"{a}={v:g} deg" for a, v in zip(box.names, np.degrees(theta[i]).round(4)))  # noqa: E731
    unit = f" 1/{time_unit}" if time_unit else ""
    _refuse_buckled(model.name, box, theta, K, model.B)
    real = np.array([s.largest_real_part for s in stab])
    unstable = np.array([s.unstable or s.n_negative_stiffness > 0 for s in stab])
    k = int(np.argmax(real))
    summary = {"open_loop_unstable": bool(unstable.any()), "max_real_pole": float(real[k]),
               "max_real_pole_at_deg": np.degrees(theta[k]).round(6).tolist(),
               "min_flexible_stiffness": float(min(s.flexible_stiffness_min for s in stab)),
               "n_configurations": int(theta.shape[0])}  # fmt: skip
    if unstable.any():
        i = int(np.flatnonzero(unstable)[0])
        if method != "global":
            raise FlexredValueError(
                f"method = {method!r} cannot reduce the open loop of the gravity-loaded model {model.name!r}: at {where(i)} "
                f"K is indefinite (a joint held above horizontal; open-loop pole +{real[i]:.6g}{unit}) and the aligned "
                "interpolation needs a positive definite K; allowed: method='global' with a shift beyond the largest "
                "unstable real pole, or the servoed arm (flexred.models.gravity_views.servoed_arm(arm, kp, kd))"
            )
        if not shift > real[k]:
            raise FlexredValueError(
                f"shift = {shift:g}: the open loop of the gravity-loaded model {model.name!r} held by constant torques has "
                f"the unstable real pole +{real[k]:.6g}{unit} at {where(k)}; the shifted balanced bases and the error "
                f"measure need shift > {real[k]:.6g} (the largest over the box), or use the servoed arm "
                "(flexred.models.gravity_views.servoed_arm(arm, kp, kd))"
            )
    return summary
