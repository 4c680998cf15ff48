r"""Error estimate of the large route of lpv: what a local basis's modal pre-truncation dropped.

Above :data:`flexred.reduction.parametric.local.LARGE_N` coordinates a local basis is built from
the lowest ``k`` modes only (:func:`flexred.reduction.parametric.local.local_basis_large`). The
modes not computed are estimated as in :mod:`flexred.reduction.reductors.large`
(:func:`~flexred.reduction.reductors.large.dropped_modes_bound`): for damping the modes
diagonalize (none or Rayleigh) and position/velocity outputs, a *bound* of
:math:`\sup\|G(s) - G_k(s)\|_2` on ``Re s = a``, ``|Im s| <= band``; the position-balanced
truncation of the ``k``-mode model adds ``2 Σ_{i>r} σ_i`` of its position Hankel singular values,
an *estimate* (the structure-preserving truncation has no proven bound). Each estimate is checked
against a measurement of :math:`\|G - G_k\|_2` on the same band (sparse solves of the full model):
a measurement above a proven bound is a defect and raises :class:`~flexred.errors.BoundViolationError`.

Relative values divide by :math:`\|G(a)\|_2` (``s = a``, a lower value of the sup over the line
that the relative validation errors divide by), so a relative bound stays a bound.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.errors import BoundViolationError
from flexred.reduction.reductors.large import ErrorEstimate

__all__ = ["PreTruncationEstimate", "pre_truncation_estimate", "estimate_report", "NOT_APPLICABLE"]

#: points of the band ``0 <= ω <= band`` where the measured dropped-mode error is checked
CHECK_POINTS = 9

#: the report's entry for a model that does not take the large route
NOT_APPLICABLE = {
    "applies": False,
    "reason": "dense route: every mode of the full model enters the local bases (nothing dropped)",
}


@dataclass(frozen=True)
class PreTruncationEstimate:
    """Error estimate of one local basis of the large route.

    Attributes
    ----------
    estimate : ErrorEstimate
        ``dropped`` (the modes not computed, for ``|Im s| <= band`` rad/s), ``truncation``
        (``2 Σ`` of the dropped position Hankel singular values of the ``k``-mode model), absolute.
        ``is_bound`` refers to ``dropped`` only (``truncation`` is an estimate, see module docstring).
    n_modes : int
        Modes computed ``k`` (rigid included).
    reference_norm : float
        :math:`\\|G(a)\\|_2` of the full model at this configuration.
    measured_dropped : float
        :math:`\\max \\|G - G_k\\|_2` measured at :data:`CHECK_POINTS` points of the band (absolute).
    """

    estimate: ErrorEstimate
    n_modes: int
    reference_norm: float
    measured_dropped: float

    @property
    def relative_dropped(self) -> float:
        return float(self.estimate.dropped / self.reference_norm)

    @property
    def relative_total(self) -> float:
        return float(self.estimate.total / self.reference_norm)


def _sparse_model(model, theta):
    import scipy.sparse as sps

    from flexred.models.sparse_second_order import SparseSecondOrderModel

    t = np.asarray(theta, dtype=float)[None]
    M, K, D = (x[0] for x in model.evaluate(t))
    velocity = model.C_velocity_at(t)[0] if model.C_velocity.shape[1] else None
    return SparseSecondOrderModel(
        M=sps.csc_matrix(M),
        K=sps.csc_matrix(K),
        B=np.asarray(model.B, dtype=float),
        C=model.C_at(t)[0],
        damping=sps.csc_matrix(D) if np.any(D) else None,
        C_velocity=velocity,
    )


def _modal_truncation(sparse, w2, Phi, n_rigid, certificate):
    import scipy.sparse.linalg as spla

    from flexred.reduction.reductors.large import RIGID_RTOL, ModalTruncation

    D = Phi.T @ (sparse.damping @ Phi) if sparse.is_damped else np.zeros((Phi.shape[1],) * 2)
    return ModalTruncation(
        omega_squared=w2,
        damping=(D + D.T) / 2,
        input_matrix=Phi.T @ sparse.B,
        position_output=sparse.C @ Phi,
        velocity_output=sparse.C_velocity @ Phi,
        acceleration_output=sparse.C_acceleration @ Phi,
        basis=Phi,
        n_rigid=n_rigid,
        inputs=sparse.inputs,
        outputs=sparse.outputs,
        certificate=certificate,
        rigid_threshold=RIGID_RTOL * float(spla.norm(sparse.K, 1) / spla.norm(sparse.M, 1)),
    )


def _pair_residuals(sparse, modes) -> np.ndarray:
    """Relative residuals ``||K φ - ω² M φ|| / (||K φ|| + ω² ||M φ||)`` of the pairs (rigid: over ``||K||_1 ||φ||``).

    The measure of :mod:`flexred.reduction.reductors.large_modes` (without its rounding floor), for
    modes from the dense ``eigh`` that carry no certificate.
    """
    import scipy.sparse.linalg as spla

    X, w2 = np.asarray(modes.basis), modes.omega_squared
    KX, MX = sparse.K @ X, sparse.M @ X
    rigid = np.arange(w2.size) < modes.n_rigid
    nk, nm = np.linalg.norm(KX, axis=0), np.linalg.norm(MX, axis=0)
    scale = np.where(rigid, float(spla.norm(sparse.K, 1)) * np.linalg.norm(X, axis=0), nk + np.abs(w2) * nm)
    return np.linalg.norm(KX - MX * w2, axis=0) / np.maximum(scale, np.finfo(float).tiny)


def _modal_response(modes, s) -> np.ndarray:
    """``G_k(s)`` of the modal model, outputs stacked position, velocity (shape (n_s, p, m))."""
    Omega2, Delta = np.diag(modes.omega_squared), modes.damping
    out = []
    for z in s:
        X = np.linalg.solve(z * z * np.eye(modes.n_modes) + z * Delta + Omega2, modes.input_matrix)
        out.append(np.vstack([modes.position_output @ X, z * (modes.velocity_output @ X)]))
    return np.array(out)


def pre_truncation_estimate(model, theta, w2, Phi, n_rigid, shift, tail_sigma, certificate=None):
    """:class:`PreTruncationEstimate` of a local basis built on the modes ``(w2, Phi)`` at ``theta``.

    Parameters
    ----------
    model : AffineModel
    theta : ndarray (n_a,)
        Configuration [rad].
    w2 : ndarray (k,), Phi : ndarray (n, k)
        The computed lowest modes (ω² in 1/s², rigid exactly 0; M-orthonormal).
    n_rigid : int
    shift : float
        ``a > 0`` (1/s).
    tail_sigma : ndarray
        Position Hankel singular values of the ``k``-mode model that the basis drops.
    certificate : ModeCertificate, optional
        Of the Krylov path (``None``: dense ``eigh``; the pair residuals are then measured here).

    Raises
    ------
    BoundViolationError
        The measured :math:`\\|G - G_k\\|` exceeds the proven bound of the dropped modes.
    """
    from flexred.reduction.reductors.large import dropped_modes_bound, sparse_frequency_response
    from flexred.reduction.reductors.large_modes import RESIDUAL_RTOL

    sparse = _sparse_model(model, theta)
    modes = _modal_truncation(sparse, np.asarray(w2, dtype=float), np.asarray(Phi), n_rigid, certificate)
    dropped = dropped_modes_bound(sparse, modes, shift)
    # as large.py: the bound assumes exact modes; every pair must meet the nominal residual
    residuals = _pair_residuals(sparse, modes) if certificate is None else np.asarray(certificate.residuals)
    exact = bool(np.all(residuals <= RESIDUAL_RTOL))
    is_bound = bool(dropped.is_bound and exact)
    note = dropped.note + "; truncation: 2 Σ dropped position Hankel singular values (an estimate)"
    if dropped.is_bound and not exact:
        note += f"; not a bound: mode residuals up to {residuals.max():.2g} exceed {RESIDUAL_RTOL:g}"
    estimate = ErrorEstimate(
        shift=float(shift),
        band=dropped.band,
        dropped=dropped.dropped,
        dropped_whole_line=dropped.dropped_whole_line,
        truncation=float(2.0 * np.sum(tail_sigma)),
        is_bound=is_bound,
        note=note,
    )
    s = shift + 1j * np.linspace(0.0, dropped.band if np.isfinite(dropped.band) else 0.0, CHECK_POINTS)
    G = sparse_frequency_response(sparse, s)
    diff = G - _modal_response(modes, s)
    measured = float(np.linalg.norm(diff, ord=2, axis=(1, 2)).max())
    reference = float(np.linalg.norm(G[0], 2))
    # rounding of G (solves with s²M + K, condition up to ||K|| / (a² ||M||)) is relative to ||G||
    slack = 1e3 * np.finfo(float).eps * np.linalg.norm(G, ord=2, axis=(1, 2)).max()
    if is_bound and measured > dropped.dropped + slack:
        raise BoundViolationError(
            f"theta={np.round(np.asarray(theta, dtype=float), 6).tolist()}: measured error of the modal "
            f"pre-truncation {measured:.6g} exceeds its proven bound {dropped.dropped:.6g} (|Im s| <= "
            f"{dropped.band:.4g} rad/s on Re s = {shift}): a defect, please report it"
        )
    return PreTruncationEstimate(
        estimate=estimate, n_modes=int(modes.n_modes), reference_norm=reference, measured_dropped=measured
    )


def estimate_report(estimates, local_errors, parametric_errors) -> dict:
    """The report's ``error_estimate`` entry over the validation configurations.

    ``estimates`` (one :class:`PreTruncationEstimate` per configuration, or ``None`` on the
    dense route), ``local_errors`` / ``parametric_errors`` the measured relative validation errors
    there.
    """
    if not estimates or any(e is None for e in estimates):
        return dict(NOT_APPLICABLE)
    local = np.asarray(local_errors, dtype=float)
    total = np.array([e.relative_total for e in estimates])
    dropped = np.array([e.relative_dropped for e in estimates])
    measured = np.array([e.measured_dropped / e.reference_norm for e in estimates])
    worst = int(np.argmax(total))
    return {
        "applies": True,
        "route": "large: local bases from the lowest modes only (modal pre-truncation)",
        "n_modes": int(max(e.n_modes for e in estimates)),
        "max_relative_dropped": float(dropped.max()),
        "dropped_is_bound": bool(all(e.estimate.is_bound for e in estimates)),
        "band_rad_s": float(min(e.estimate.band for e in estimates)),
        "max_measured_relative_dropped": float(measured.max()),
        "max_relative_truncation": float(max(e.estimate.truncation / e.reference_norm for e in estimates)),
        "max_relative_total": float(total.max()),
        "is_bound": False,
        "ratio_local_error_to_total": float(local[worst] / max(total[worst], 1e-300)),
        "max_validation_error": float(np.max(parametric_errors)),
        "note": (
            "relative to ||G(a)||; 'dropped' (the modes not computed) is a proven bound for |Im s| <= "
            "band_rad_s when dropped_is_bound, checked against its measurement at every configuration "
            "(a violation raises); the truncation part and so the total are estimates of the local error; "
            "the parametric model's error (max_validation_error) adds the global basis's and is not bounded"
            + "; "
            + estimates[worst].estimate.note
        ),
    }
