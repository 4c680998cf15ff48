r"""An :class:`~flexred.models.arm.ArmModel` in the exact affine form of :mod:`flexred.codegen.affine`, damping included.

:func:`affine_from_arm` substitutes the parameter values (exact rationals of the floats) and the
fixed angles into the arm's ``M``, ``K``, ``D``, ``C`` and ``C_velocity`` (their symbolic parts
entry by entry, their ``(f_k, X_k)`` terms as they are) and expands every scalar into the
monomials of one :class:`~flexred.codegen.affine.TrigBasis` in the kept angles
(:func:`~flexred.codegen.affine.affine_from_terms`); the result is checked against the arm's own
numeric matrices (:meth:`ArmModel.evaluate <flexred.models.arm.ArmModel.evaluate>`).

Damping (the arm's :class:`~flexred.models.arm.spec.Damping`, on top of a ``D`` given as a matrix):

Rayleigh, ``D(θ) = α M(θ) + β K(θ)``
    affine wherever ``M`` and ``K`` are: ``D_k = α M_k + β K_k``, exact.
modal, ``D(θ) = M Φ_f diag(2 ζ_i ω_i) Φ_fᵀ M`` at each configuration
    not an affine function of θ (the modes are not). It is fitted in the arm's own coefficient
    functions, ``D(θ) ≈ Σ_k f_k(θ) D_k``, by linear least squares of every entry over the fit
    configurations (``D_k = F⁺ [D(θ_s)]``, ``F_sk = f_k(θ_s)``; the fit is linear, so ``D_k R = 0``
    for the rigid directions ``R`` with ``D(θ) R = 0``: the rigid modes stay undamped), and its
    error is measured at *other* configurations (check set):
    ``max_θ ‖D_fit(θ) − D(θ)‖₂ / ‖D(θ)‖₂`` (the relative error) and the largest change of a
    modal damping ratio, ``|φ_iᵀ D_fit φ_i / (2 ω_i) − ζ_i|`` over the flexible modes. Refused
    (:class:`DampingFitError`) when the relative error exceeds ``damping_fit_tol`` (default
    :data:`DAMPING_FIT_RTOL`) or the fitted ``D`` has a negative eigenvalue beyond rounding at a
    check configuration.

The account (:class:`DampingAccount`, JSON-ready as :meth:`DampingAccount.as_dict`) travels with
the model (``AffineModel.damping``) into the parametric model's ``info``, the lpv report and
the export's manifest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.codegen.affine import RECONSTRUCTION_RTOL, AffineModel, affine_from_terms
from flexred.errors import DampingFitError, FlexredTypeError, FlexredValueError

__all__ = ["affine_from_arm", "DampingAccount", "DampingFitError", "DAMPING_FIT_RTOL", "fit_modal_damping"]

#: Default largest accepted relative error ``max ‖D_fit − D‖₂ / ‖D‖₂`` of the modal-damping fit.
DAMPING_FIT_RTOL = 0.05
#: A fitted damping matrix with an eigenvalue below ``-NEGATIVE_RTOL ‖D‖₂`` is refused (not dissipative).
NEGATIVE_RTOL = 1e-9


@dataclass(frozen=True)
class DampingAccount:
    """How the damping of an affine model was made.

    Attributes
    ----------
    kind : {"none", "matrix", "rayleigh", "modal"}
        ``"matrix"``: only a ``D`` given as a matrix (exact).
    exact : bool
        Whether ``D(θ) = Σ f_k(θ) D_k`` holds exactly (rounding aside).
    method : str
        How the affine form was obtained.
    relative_error : float
        ``max_θ ‖D_fit(θ) − D(θ)‖₂ / ‖D(θ)‖₂`` at the check configurations (0 when exact).
    ratio_error : float
        Largest ``|ζ_fit − ζ|`` of a flexible mode at the check configurations (0 when exact).
    threshold : float or None
        The accepted relative error of a fit (None: exact, nothing fitted).
    n_fit, n_check : int
        Configurations used for the fit and for measuring it.
    worst_theta_deg : tuple of float
        Where the relative error is largest [deg] (empty when exact).
    min_eigenvalue : float
        Smallest eigenvalue of the fitted ``D(θ)`` over the check set relative to ``‖D(θ)‖₂``.
    parameters : dict
        Rayleigh ``alpha``, ``beta`` or the modal ``ratios``.
    """

    kind: str
    exact: bool
    method: str
    relative_error: float = 0.0
    ratio_error: float = 0.0
    threshold: float | None = None
    n_fit: int = 0
    n_check: int = 0
    worst_theta_deg: tuple[float, ...] = ()
    min_eigenvalue: float = 0.0
    parameters: dict | None = None

    def as_dict(self) -> dict:
        return {
            "kind": self.kind,
            "exact": self.exact,
            "method": self.method,
            "relative_error": float(self.relative_error),
            "ratio_error": float(self.ratio_error),
            "threshold": self.threshold,
            "n_fit": self.n_fit,
            "n_check": self.n_check,
            "worst_theta_deg": [float(x) for x in self.worst_theta_deg],
            "min_eigenvalue_relative": float(self.min_eigenvalue),
            "parameters": self.parameters or {},
        }


def _terms(X, subs, label: str):
    """``[(f, X_k)]`` of an :class:`~flexred.models.arm.terms.AffineMatrix` with the parameters substituted."""
    import sympy as sp

    rows, cols = X.shape
    out = []
    if X.symbolic is not None:
        for i in range(rows):
            for j in range(cols):
                expr = sp.sympify(X.symbolic[i, j]).subs(subs)
                if expr != 0:
                    E = np.zeros((rows, cols))
                    E[i, j] = 1.0
                    out.append((expr, E))
    for f, Xk in X.terms:
        expr = sp.sympify(f).subs(subs)
        if expr != 0 and np.any(Xk):
            out.append((expr, np.asarray(Xk, dtype=float)))
    return out or [(sp.Integer(1), np.zeros((rows, cols)))]


def _full_theta(arm, angles, fixed, theta_kept) -> np.ndarray:
    """Configurations of all the arm's angles from those of the kept ones (the rest fixed)."""
    theta_kept = np.atleast_2d(theta_kept)
    out = np.zeros((theta_kept.shape[0], len(arm.angle_names)))
    for j, name in enumerate(arm.angle_names):
        out[:, j] = theta_kept[:, angles.index(name)] if name in angles else fixed.get(name, 0.0)
    return out


def _check_arguments(arm, angles, fixed):
    angles = [str(a) for a in angles]
    allowed = list(arm.angle_names)
    unknown = [a for a in angles if a not in allowed]
    if not angles or unknown or len(set(angles)) != len(angles):
        raise FlexredValueError(
            f"angles = {angles}: expected distinct angles of the arm {arm.name!r}; allowed: {allowed}"
        )
    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    bad = [a for a in fixed if a not in allowed or a in angles]
    if bad:
        raise FlexredValueError(
            f"fixed = {fixed}: {bad} are not angles of the arm {arm.name!r} other than {angles}; "
            f"allowed: {[a for a in allowed if a not in angles]}"
        )
    if arm.C_acceleration is not None:
        raise FlexredValueError(
            f"arm {arm.name!r} has acceleration outputs {list(arm.outputs[-arm.C_acceleration.shape[0] :])}: a parametric "
            "model takes position and velocity outputs only (an acceleration output has the feedthrough C_a M⁻¹ B, "
            "not an affine function of the angles)"
        )
    return angles, fixed


def affine_from_arm(
    arm,
    angles,
    *,
    params=None,
    fixed=None,
    fit_theta=None,
    check_theta=None,
    damping_fit_tol: float | None = DAMPING_FIT_RTOL,
    check: int = 8,
    seed: int = 0,
) -> AffineModel:
    """The arm's exact affine form in the kept ``angles`` (the others fixed), its damping included.

    Parameters
    ----------
    arm : ArmModel
    angles : sequence of str
        The arm's angles kept as variables (the columns of every ``theta``), e.g. ``["q2"]``.
    params : mapping, optional
        Parameter values (default: the arm's defaults).
    fixed : mapping str -> float, optional
        Values [rad] of the arm's other angles (default 0).
    fit_theta, check_theta : ndarray (N, n_kept), optional
        Configurations [rad] of the kept angles where modal damping is fitted and where the fit
        is measured (default: 64 and 64 uniform random in ``[-π, π]``, disjoint seeds).
    damping_fit_tol : float or None
        Largest accepted relative error of the modal-damping fit (None: accept any, still measured
        and reported).
    check : int
        Random configurations at which ``M``, ``K``, ``C`` are checked against :meth:`ArmModel.evaluate`.

    Returns
    -------
    AffineModel
        With the arm's coordinate, input and output names, its units (``AffineModel.units``) and
        the :class:`DampingAccount` as ``AffineModel.damping``.

    Raises
    ------
    FlexredTypeError
        ``arm`` is not an ArmModel.
    FlexredValueError
        Angles that are not the arm's, an angle both kept and fixed, acceleration outputs, an
        entry that is not a rational function of cos/sin of the angles, a failed reconstruction.
    DampingFitError
        Modal damping whose fit error exceeds ``damping_fit_tol``, or whose fit is not dissipative.
    """
    from flexred.codegen.affine import exact_rational
    from flexred.models.arm.terms import AffineMatrix

    if not isinstance(getattr(arm, "M", None), AffineMatrix) or not hasattr(arm, "parameter_vector"):
        # (an ArmModel; flexred.models.arm builds on this module, so it is not imported here)
        raise FlexredTypeError(f"arm is a {type(arm).__name__}; an ArmModel is required")
    angles, fixed = _check_arguments(arm, angles, fixed)
    pvec = arm.parameter_vector(params)
    subs = {s: exact_rational(v) for s, v in zip(arm.parameters, pvec)}
    pv = 0 if arm.C_velocity is None else arm.C_velocity.shape[0]
    model = affine_from_terms(
        angles, all_angles=arm.angles, M_terms=_terms(arm.M, subs, "M"), K_terms=_terms(arm.K, subs, "K"),
        D_terms=_terms(arm.D, subs, "D") if arm.D is not None else (), B=arm.B, C_terms=_terms(arm.C, subs, "C"),
        C_velocity_terms=_terms(arm.C_velocity, subs, "C_velocity") if pv else (), fixed=fixed,
        coordinates=arm.coordinates, inputs=arm.inputs, outputs=arm.outputs, name=arm.name,
        description=(f"angles {angles}, fixed {{{', '.join(f'{k}={v:g}' for k, v in fixed.items())}}} rad, "
                     f"parameters {dict(zip(arm.parameter_names, [float(x) for x in pvec]))}"),
    )  # fmt: skip
    rng = np.random.default_rng(seed)
    _check_reconstruction(arm, model, angles, fixed, pvec, rng.uniform(-np.pi, np.pi, (check, len(angles))))
    if fit_theta is None:
        fit_theta = np.random.default_rng(seed + 11).uniform(-np.pi, np.pi, (64, len(angles)))
    if check_theta is None:
        check_theta = np.random.default_rng(seed + 12).uniform(-np.pi, np.pi, (64, len(angles)))
    D, account = _damping(
        arm, model, angles, fixed, pvec, np.atleast_2d(fit_theta), np.atleast_2d(check_theta), damping_fit_tol
    )
    units = arm.units
    return AffineModel(basis=model.basis, M=model.M, K=model.K, D=D, B=model.B, C=model.C, C_velocity=model.C_velocity,
                       coordinates=model.coordinates, inputs=model.inputs, outputs=model.outputs, name=model.name,
                       description=model.description, damping=account.as_dict(),
                       units={"time": units.time, "coordinates": list(units.coordinates), "inputs": list(units.inputs),
                              "outputs": list(units.outputs)})  # fmt: skip


def _check_reconstruction(arm, model, angles, fixed, pvec, theta) -> None:
    ref = arm.evaluate(_full_theta(arm, angles, fixed, theta), pvec)
    M, K, D = model.evaluate(theta)
    got = {"M": M, "K": K, "C": model.C_at(theta)}
    if arm.D is not None:
        got["D"] = D
    if arm.C_velocity is not None:
        got["C_velocity"] = model.C_velocity_at(theta)
    for label, X in got.items():
        err = np.abs(X - ref[label]).max() / max(np.abs(ref[label]).max(), np.finfo(float).tiny)
        if err > RECONSTRUCTION_RTOL:
            raise FlexredValueError(
                f"the affine form of arm {arm.name!r}.{label} reconstructs with relative error "
                f"{err:.3g} > {RECONSTRUCTION_RTOL:g}"
            )


def _damping(arm, model, angles, fixed, pvec, fit_theta, check_theta, tol):
    """``(D stack (n_f, n, n), DampingAccount)`` of the arm's total damping."""
    damping = arm.damping
    if damping is None:
        kind = "matrix" if arm.D is not None else "none"
        return model.D, DampingAccount(kind=kind, exact=True, method="as given" if arm.D is not None else "undamped")
    if damping.kind == "rayleigh":
        D = model.D + damping.alpha * model.M + damping.beta * model.K
        return D, DampingAccount(
            kind="rayleigh",
            exact=True,
            method="D_k = alpha M_k + beta K_k (exact)",
            parameters={"alpha": damping.alpha, "beta": damping.beta},
        )
    fitted, account = fit_modal_damping(arm, model, angles, fixed, pvec, fit_theta, check_theta, tol)
    return model.D + fitted, account


def _modal_parts(arm, model, angles, fixed, pvec, theta):
    """Numeric ``M``, ``K`` (N, n, n) of the arm and its modal damping matrices there."""
    mats = arm.evaluate(_full_theta(arm, angles, fixed, theta), pvec)
    D = np.array([arm.damping.matrix(M, K) for M, K in zip(mats["M"], mats["K"])])
    return mats["M"], mats["K"], D


def fit_modal_damping(arm, model, angles, fixed, pvec, fit_theta, check_theta, tol):
    """Least-squares affine fit of modal damping (module docstring); ``(D stack, DampingAccount)``."""
    import scipy.linalg as sla

    n, nf = model.n, model.basis.size
    _, _, D_fit_samples = _modal_parts(arm, model, angles, fixed, pvec, fit_theta)
    F = model.basis(fit_theta)
    if np.linalg.matrix_rank(F) < nf:
        raise FlexredValueError(
            f"modal damping of arm {arm.name!r}: {fit_theta.shape[0]} fit configurations do not "
            f"determine the {nf} coefficient functions; use more grid points per angle"
        )
    coef, *_ = np.linalg.lstsq(F, D_fit_samples.reshape(len(F), -1), rcond=None)
    Dk = coef.reshape(nf, n, n)
    Dk = (Dk + Dk.transpose(0, 2, 1)) / 2
    Mc, Kc, Dc = _modal_parts(arm, model, angles, fixed, pvec, check_theta)
    Dfit = np.einsum("sk,kij->sij", model.basis(check_theta), Dk)
    scale = np.array([max(np.linalg.norm(X, 2), np.finfo(float).tiny) for X in Dc])
    rel = np.array([np.linalg.norm(A - B, 2) for A, B in zip(Dfit, Dc)]) / scale
    ratio_err, min_eig = 0.0, np.inf
    ratios = np.array(arm.damping.ratios)
    for M, K, Df, Dm, s in zip(Mc, Kc, Dfit, Dc, scale):
        w2, Phi = sla.eigh((K + K.T) / 2, (M + M.T) / 2)
        flex = np.flatnonzero(w2 > 1e-9 * max(w2.max(), np.finfo(float).tiny))
        w = np.sqrt(w2[flex])
        zeta_fit = np.einsum("ij,ik,kj->j", Phi[:, flex], Df, Phi[:, flex]) / (2 * w)
        zeta = np.einsum("ij,ik,kj->j", Phi[:, flex], Dm, Phi[:, flex]) / (2 * w)
        ratio_err = max(ratio_err, float(np.abs(zeta_fit - zeta).max(initial=0.0)))
        min_eig = min(min_eig, float(np.linalg.eigvalsh(Df).min() / s))
    worst = int(np.argmax(rel))
    account = DampingAccount(
        kind="modal", exact=False, method="least squares of D(theta) on the model's coefficient functions f_k",
        relative_error=float(rel.max()), ratio_error=ratio_err, threshold=None if tol is None else float(tol),
        n_fit=int(fit_theta.shape[0]), n_check=int(check_theta.shape[0]),
        worst_theta_deg=tuple(np.degrees(check_theta[worst]).round(6).tolist()), min_eigenvalue=min_eig,
        parameters={"ratios": [float(z) for z in ratios]},
    )  # fmt: skip
    where = ", ".join(f"{a} = {d:.4g} deg" for a, d in zip(angles, account.worst_theta_deg))
    if tol is not None and account.relative_error > tol:
        raise DampingFitError(
            f"damping: the affine fit of arm {arm.name!r}'s modal damping has relative error "
            f"{account.relative_error:.3g} (max ||D_fit - D||/||D|| over {account.n_check} check angles, at {where}; "
            f"damping ratios off by up to {ratio_err:.3g}) > damping_fit_tol = {tol:g}; allowed: a larger "
            "damping_fit_tol (CLI --damping-fit-tol) to accept it, a narrower box, or Rayleigh damping (exact)"
        )
    if min_eig < -NEGATIVE_RTOL:
        raise DampingFitError(
            f"damping: the affine fit of arm {arm.name!r}'s modal damping is not dissipative (eigenvalue "
            f"{min_eig:.3g} ||D|| at a check angle); use a narrower box or Rayleigh damping (exact)"
        )
    return Dk, account
