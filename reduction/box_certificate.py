r"""Closed-loop stability proven for every angle of a box, not only at grid points (issue 17, item 3).

A grid certificate says the loop is stable at the grid's configurations. Between them, this
module proves it with two rigorous ingredients:

1. **Interval enclosures of the affine form.** The coefficient functions of
   :class:`flexred.codegen.affine.TrigBasis` (products of cosines and sines over trigonometric
   denominators) are evaluated in interval arithmetic over a cell
   :math:`[\theta_a, \theta_b]` of the swept angle: for every :math:`\theta` in the cell,
   :math:`|f_k(\theta) - f_k(\theta_c)| \le \phi_k` with :math:`\theta_c` the cell's centre. So
   :math:`\|M(\theta) - M(\theta_c)\|_2 \le \sum_k \phi_k \|M_k\|_2`, and the same for ``K``, ``D``, ``C``
   (computed in the centre's modal coordinates, where the bounds are tightest).
2. **The small-gain theorem.** In the centre's modal coordinates the change of the plant over
   the cell enters in two channels only, the acceleration rows and the measurement
   (:func:`_uncertainty_channels`), as two norm-bounded blocks with bounds
   :math:`\varepsilon_1, \varepsilon_2` from the enclosures (perturbation bounds of the inverse mass
   matrix and of the products, :func:`_perturbation_bounds`). The loop at the centre is stable
   and :math:`\|\mathrm{diag}(\varepsilon_1, \varepsilon_2)\, G_{vw}\|_\infty < 1` (:math:`G_{vw}`: the
   closed loop from the perturbations' outputs to their inputs) prove it stable for every frozen
   :math:`\theta` of the cell (small-gain theorem; Zhou, Doyle and Glover 1996, ch. 9).

A cell that fails is bisected (the halves keep the controller of their cell) up to ``max_depth``
times; the certified fraction is the measure of the proven part of the box. The statement is for
every *frozen* θ in the box, not for a time-varying θ(t) (the nonlinear slews check motion).

The plant is ``M(θ) q'' + (D(θ) + D_s) q' + (K(θ) + K_s) q = B u``, ``y = C(θ) q`` with the affine
``M, K, D, C`` of an :class:`~flexred.codegen.affine.AffineModel` and optional constant ``D_s``,
``K_s`` (a joint servo's, or Rayleigh damping's constant part); the controller is fixed
per cell, positive feedback ``u = K y`` as in :mod:`flexred.reduction.algorithms.gap`. Damping that is not
affine in θ (modal ratios) is covered for one ratio ζ of every flexible mode (``modal_damping=ζ``):
it is 2ζ times the matrix geometric mean ``M # K``, and its change over a cell is bounded by the
monotonicity of that mean (:func:`modal_damping_bound`).

The H∞ norm is SLICOT ``AB13DD`` at relative tolerance 1e-10; the gain used is raised by 1e-6
relative to cover it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from flexred.models.errors import DimensionError, FlexredValueError

__all__ = [
    "interval_basis",
    "CellCertificate",
    "BoxCertificate",
    "CellPlant",
    "cell_plant",
    "certify_box",
    "modal_damping_bound",
]

#: relative safety factor on the H∞ norm (AB13DD's tolerance is 1e-10)
RADIUS_SAFETY = 1e-6


# ------------------------------------------------------------------------------ interval arithmetic


def _interval_cos(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact range of cos over [lo, hi] (elementwise; hi - lo < 2π)."""
    c_lo, c_hi = np.minimum(np.cos(lo), np.cos(hi)), np.maximum(np.cos(lo), np.cos(hi))
    # a maximum at 2πk inside, a minimum at π + 2πk inside
    has_max = np.floor(hi / (2 * np.pi)) >= np.ceil(lo / (2 * np.pi))
    has_min = np.floor((hi - np.pi) / (2 * np.pi)) >= np.ceil((lo - np.pi) / (2 * np.pi))
    return np.where(has_min, -1.0, c_lo), np.where(has_max, 1.0, c_hi)


def _interval_sin(lo, hi):
    return _interval_cos(lo - np.pi / 2, hi - np.pi / 2)


def _imul(a, b):
    """Interval product (a = (lo, hi), b = (lo, hi), arrays broadcast)."""
    p = np.stack([a[0] * b[0], a[0] * b[1], a[1] * b[0], a[1] * b[1]])
    return p.min(axis=0), p.max(axis=0)


def _ipow(a, k: np.ndarray):
    """Interval a**k for integer arrays k >= 0 (elementwise, by repeated multiplication)."""
    lo, hi = np.ones_like(a[0] * k, dtype=float), np.ones_like(a[0] * k, dtype=float)
    out = (lo, hi)
    for j in range(int(np.max(k)) if np.size(k) else 0):
        step = _imul(out, a)
        use = k > j
        out = (np.where(use, step[0], out[0]), np.where(use, step[1], out[1]))
    return out


def interval_basis(basis, lower: Sequence[float], upper: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    r"""Enclosure of every :math:`f_k(\theta)` for :math:`\theta` in the box ``[lower, upper]`` [rad].

    Parameters
    ----------
    basis : flexred.codegen.affine.TrigBasis
    lower, upper : sequence of float, shape (n_a,)
        The box (one interval per angle of the basis; a point where lower = upper).

    Returns
    -------
    (lo, hi) : ndarray, shape (n_f,) each
        ``lo[k] <= f_k(θ) <= hi[k]`` for every θ in the box (rounding aside: the enclosure is
        widened by 8 ulp of its magnitude).

    Raises
    ------
    FlexredValueError
        A denominator's enclosure contains 0 (the box is too wide for a bound: split it).
    """
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    na = len(basis.angle_names)
    if lower.shape != (na,) or upper.shape != (na,):
        raise DimensionError(
            f"lower and upper must have shape ({na},) (angles {list(basis.angle_names)}), "
            f"got {lower.shape} and {upper.shape}"
        )
    if (
        not (np.isfinite(lower).all() and np.isfinite(upper).all())
        or (upper < lower).any()
        or (upper - lower >= 2 * np.pi).any()
    ):
        raise FlexredValueError(f"the box [{lower}, {upper}] rad must be finite, lower <= upper, narrower than 2π")
    cos_i, sin_i = _interval_cos(lower, upper), _interval_sin(lower, upper)

    def monomials(cos_powers, sin_powers):
        out = (np.ones(cos_powers.shape[:-1]), np.ones(cos_powers.shape[:-1]))
        for a in range(na):
            out = _imul(out, _ipow((cos_i[0][a], cos_i[1][a]), cos_powers[..., a]))
            out = _imul(out, _ipow((sin_i[0][a], sin_i[1][a]), sin_powers[..., a]))
        return out

    num = monomials(basis.cos_powers, basis.sin_powers)
    if basis.den_coef.shape[0]:
        terms = monomials(basis.den_cos_powers, basis.den_sin_powers)  # (nd, nt)
        scaled = _imul(terms, (basis.den_coef, basis.den_coef))
        den = (scaled[0].sum(axis=1), scaled[1].sum(axis=1))
        if ((den[0] <= 0) & (den[1] >= 0)).any():
            raise FlexredValueError(
                "a denominator of the affine form is not bounded away from 0 on the box "
                f"[{lower}, {upper}] rad; split the box"
            )
        inv = (1.0 / den[1], 1.0 / den[0])
        inv = (np.concatenate([inv[0], [1.0]]), np.concatenate([inv[1], [1.0]]))
        num = _imul(num, (inv[0][basis.denominator], inv[1][basis.denominator]))
    pad = 8 * np.finfo(float).eps * np.maximum(np.abs(num[0]), np.abs(num[1])) + np.finfo(float).tiny
    return num[0] - pad, num[1] + pad


# ------------------------------------------------------------------------------ the closed loop


def _controller_arrays(controller: Any):
    """(A, B, C, D) of a controller; a real matrix is a static gain."""
    from flexred.reduction._validation import system_arrays

    if isinstance(controller, np.ndarray) or (
        isinstance(controller, (list, tuple))
        and controller
        and not isinstance(controller[0], np.ndarray)
        and np.ndim(controller) == 2
    ):
        D = np.asarray(controller, dtype=float)
        if D.ndim != 2 or not np.isfinite(D).all():
            raise FlexredValueError(f"a static controller gain must be a finite 2-D array, got shape {D.shape}")
        return np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D
    return system_arrays(controller, "controller")


@dataclass(frozen=True)
class _Plant:
    """The plant at a cell's centre, in the centre's modal coordinates, and its coefficient norms."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    norm_M: np.ndarray  # ‖Φᵀ M_k Φ‖ per term
    norm_KS: np.ndarray  # ‖Φᵀ K_k Φ S⁻¹‖
    norm_D: np.ndarray
    norm_CS: np.ndarray  # ‖C_k Φ S⁻¹‖
    norm_B: float  # ‖Φᵀ B‖
    norm_Omega: float  # ‖(K_c) S⁻¹‖ in modal coordinates
    norm_Dc: float
    norm_K: np.ndarray | None = None  # ‖Φᵀ K_k Φ‖ per term (modal damping's bound)
    omega_max: float = 0.0  # largest natural frequency at the centre
    omega_flexible_min: float | None = None  # smallest flexible one, when the rigid modes are exact over the box
    modal_zeta: float | None = None  # uniform modal damping ratio (None: none)
    modes: np.ndarray | None = None  # Φ (n, n): q = Φ η
    scale: np.ndarray | None = None  # s (n,): x = [S η; η']


def _plant_at(
    model,
    theta: np.ndarray,
    K_extra: np.ndarray,
    D_extra: np.ndarray,
    modal_zeta: float | None = None,
    slow_scale: float | None = None,
) -> _Plant:
    """State space x = [S η; η'] with q = Φ η (Φ: mass-normalized modes at θ, S = diag(max(ω, ω_ref)),
    ``ω_ref = slow_scale`` or by default 1e-3 ω_max); with ``modal_zeta`` the modal damping ``2 ζ diag(ω)`` is
    added in these coordinates."""
    from scipy.linalg import eigh

    M, K, D = (x[0] for x in model.evaluate(theta[None, :]))
    K = K + K_extra
    D = D + D_extra
    C = model.C_at(theta[None, :])[0]
    w2, Phi = eigh(K, M)
    omega = np.sqrt(np.clip(w2, 0.0, None))
    ref = max(float(omega.max()) * 1e-3, 1e-12) if omega.max() > 0 else 1.0
    ref = ref if slow_scale is None else float(slow_scale)
    s = np.maximum(omega, ref)
    S_inv = np.diag(1.0 / s)
    n = M.shape[0]
    Kt = Phi.T @ K @ Phi
    Dt = Phi.T @ D @ Phi
    if modal_zeta is not None:  # D_modal = M Φ diag(2 ζ ω) Φᵀ M: diag(2 ζ ω) in the modal coordinates
        Dt = Dt + np.diag(2.0 * modal_zeta * omega)
    Bt = Phi.T @ model.B
    Ct = C @ Phi
    A = np.block([[np.zeros((n, n)), np.diag(s)], [-Kt @ S_inv, -Dt]])
    Bp = np.vstack([np.zeros_like(Bt), Bt])
    Cp = np.hstack([Ct @ S_inv, np.zeros_like(Ct)])
    two = lambda X: float(np.linalg.norm(X, 2)) if X.size else 0.0  # noqa: E731
    return _Plant(
        A=A, B=Bp, C=Cp,
        norm_M=np.array([two(Phi.T @ Mk @ Phi) for Mk in model.M]),
        norm_KS=np.array([two(Phi.T @ Kk @ Phi @ S_inv) for Kk in model.K]),
        norm_D=np.array([two(Phi.T @ Dk @ Phi) for Dk in model.D]),
        norm_CS=np.array([two(Ck @ Phi @ S_inv) for Ck in model.C]),
        norm_B=two(Bt), norm_Omega=two(Kt @ S_inv), norm_Dc=two(Dt),
        norm_K=np.array([two(Phi.T @ Kk @ Phi) for Kk in model.K]), omega_max=float(omega.max()), modal_zeta=modal_zeta,
        omega_flexible_min=_exact_rigid_gap(model, Phi, omega, K_extra), modes=Phi, scale=s,
    )  # fmt: skip


#: a term K_k "annihilates" the rigid modes when ‖K_k Φ_r‖ <= RIGID_TERM_RTOL ‖K_k‖ (round-off of the terms)
RIGID_TERM_RTOL = 1e-10


def _exact_rigid_gap(model, Phi: np.ndarray, omega: np.ndarray, K_extra: np.ndarray) -> float | None:
    """The smallest flexible ω at the centre when every stiffness term annihilates the centre's rigid modes
    (so K(θ) keeps that null space for every θ); None otherwise (then only the square-root bound is used)."""
    from flexred.models.second_order import RIGID_RTOL

    rigid = omega**2 <= RIGID_RTOL * float(omega.max()) ** 2
    if rigid.all() or np.any(K_extra != 0):
        return None
    Phi_r = Phi[:, rigid]
    for Kk in model.K:
        scale = float(np.linalg.norm(Kk, 2))
        if scale > 0 and float(np.linalg.norm(Kk @ Phi_r, 2)) > RIGID_TERM_RTOL * scale * float(
            np.linalg.norm(Phi_r, 2)
        ):
            return None
    return float(omega[~rigid].min())


def _closed_loop(plant: _Plant, ctrl) -> np.ndarray:
    Ak, Bk, Ck, Dk = ctrl
    return np.block([[plant.A + plant.B @ Dk @ plant.C, plant.B @ Ck], [Bk @ plant.C, Ak]])


def _uncertainty_channels(plant: _Plant, ctrl):
    r"""The closed loop at the centre seen from the perturbations (state space ``(A, B_w, C_v, D_vw)``).

    In the centre's modal coordinates (``z1 = S η``, ``z2 = η'``) the change over the cell enters in
    two places only: the acceleration rows, ``z2' += w1`` with ``w1 = Δ1 [z1; z2; u]``,
    :math:`\Delta_1 = [-\Delta(\tilde M^{-1}\tilde K S^{-1}),\ -\Delta(\tilde M^{-1}\tilde D),\ \Delta(\tilde M^{-1})\tilde B]`,
    and the measurement, ``y += w2`` with ``w2 = Δ2 z1``, :math:`\Delta_2 = \Delta\tilde C S^{-1}`.
    """
    Ak, Bk, Ck, Dk = ctrl
    n = plant.A.shape[0] // 2
    nk = Ak.shape[0]
    m, p = plant.B.shape[1], plant.C.shape[0]
    A = _closed_loop(plant, ctrl)
    Bw1 = np.vstack([np.zeros((n, n)), np.eye(n), np.zeros((nk, n))])
    Bw2 = np.vstack([plant.B @ Dk, Bk])
    Cu = np.hstack([Dk @ plant.C, Ck])  # u = Ck xk + Dk (y + w2)
    Cv1 = np.vstack([np.hstack([np.eye(2 * n), np.zeros((2 * n, nk))]), Cu])
    Cv2 = np.hstack([np.eye(n), np.zeros((n, n + nk))])
    Dv = np.zeros((2 * n + m + n, n + p))
    Dv[2 * n : 2 * n + m, n:] = Dk
    return A, np.hstack([Bw1, Bw2]), np.vstack([Cv1, Cv2]), Dv, (2 * n + m, n)


def _perturbation_bounds(plant: _Plant, phi: np.ndarray) -> tuple[float, float, float, float]:
    r"""Upper bounds :math:`(\varepsilon_1, \varepsilon_2)` of :math:`\|\Delta_1\|_2`, :math:`\|\Delta_2\|_2` over the cell,
    then the two parts of :math:`\varepsilon_1`: the bound of the state columns (the first two blocks, a bound of
    :math:`\|\Delta A\|`) and of the input column (:math:`\|\Delta B\| \le e\|\tilde B\|`).

    With :math:`\tilde M(\theta) = I + \Delta_M` (modal coordinates of the centre, :math:`\|\Delta_M\| \le \mu < 1`),
    :math:`\|\tilde M^{-1} - I\| \le \mu / (1 - \mu) = e`;
    :math:`\|\Delta(\tilde M^{-1}\tilde K S^{-1})\| \le e(\|\Omega\| + \kappa) + \kappa`,
    :math:`\|\Delta(\tilde M^{-1}\tilde D)\| \le e(\|D_c\| + \delta) + \delta`,
    :math:`\|\Delta(\tilde M^{-1})\tilde B\| \le e\|\tilde B\|`, :math:`\|\Delta_2\| \le \gamma`, with
    :math:`\mu, \kappa, \delta, \gamma` the sums :math:`\sum_k \phi_k \|X_k\|` of the M, K, D and C terms
    (``phi``: the enclosures' half-widths about the centre). A block row's norm is bounded by the sum
    of its blocks' norms.
    """
    mu = float(phi @ plant.norm_M)
    if mu >= 1.0:
        return (float("inf"),) * 4
    e = mu / (1.0 - mu)
    kappa = float(phi @ plant.norm_KS)
    delta = float(phi @ plant.norm_D)
    if plant.modal_zeta is not None:
        delta += modal_damping_bound(
            plant.modal_zeta, mu, float(phi @ plant.norm_K), plant.omega_max, plant.omega_flexible_min
        )
    gamma = float(phi @ plant.norm_CS)
    d_state = e * (plant.norm_Omega + kappa) + kappa + e * (plant.norm_Dc + delta) + delta
    return d_state + e * plant.norm_B, gamma, d_state, e * plant.norm_B


def modal_damping_bound(
    zeta: float, mu: float, kappa: float, omega_max: float, omega_flexible_min: float | None = None
) -> float:
    r"""A rigorous bound of :math:`\|\tilde D(\theta) - \tilde D(\theta_c)\|_2` for uniform modal damping.

    With one ratio :math:`\zeta` for every flexible mode and undamped rigid modes (:math:`\omega = 0`),
    modal damping is :math:`2\zeta` times the matrix geometric mean of ``M`` and ``K``,
    :math:`D = 2\zeta\, M \# K = 2\zeta\, M^{1/2} (M^{-1/2} K M^{-1/2})^{1/2} M^{1/2}` (the unique
    :math:`D \succeq 0` with :math:`D M^{-1} D = 4\zeta^2 K`; with the modes :math:`\Psi^T M \Psi = I`,
    :math:`\Psi^T K \Psi = \Omega^2` it is :math:`M \Psi\, 2\zeta\Omega\, \Psi^T M`), in any coordinates. In the
    centre's modal coordinates :math:`\tilde M = I + \Delta_M` (:math:`\|\Delta_M\| \le \mu < 1`),
    :math:`\tilde K = \Omega_c^2 + \Delta_K` (:math:`\|\Delta_K\| \le \kappa`), :math:`\tilde D_c = 2\zeta\Omega_c`.

    * **Exact rigid modes** (``omega_flexible_min`` given: every stiffness term annihilates the centre's
      rigid modes, so :math:`\tilde K` has their null space for every θ) and :math:`\kappa < \omega_1^2`:
      :math:`(1 - \mu) I \preceq \tilde M \preceq (1 + \mu) I` and, on the flexible block,
      :math:`\Omega_f^2 - \kappa I \succeq (1 - c)\Omega_f^2` with :math:`c = \kappa / \omega_1^2`, so
      :math:`(1 - c)\Omega_c^2 \preceq \tilde K \preceq (1 + c)\Omega_c^2`. The geometric mean is jointly
      monotone and :math:`(aA)\#(bB) = \sqrt{ab}\, A \# B` (Kubo and Ando 1980; Bhatia, *Positive Definite
      Matrices*, 2007, ch. 4), and :math:`I \# \Omega_c^2 = \Omega_c`, so
      :math:`\sqrt{(1-\mu)(1-c)}\,\Omega_c \preceq \tilde M \# \tilde K \preceq \sqrt{(1+\mu)(1+c)}\,\Omega_c` and

      .. math:: \|\tilde D - \tilde D_c\| \le 2\zeta\,\omega_{\max}\max\big(1 - \sqrt{(1-\mu)(1-c)},\ \sqrt{(1+\mu)(1+c)} - 1\big).

    * **Otherwise** (only ``K(θ) ⪰ 0``): :math:`\|\tilde M^{\pm 1/2} - I\|` are at most
      :math:`e = 1 - \sqrt{1 - \mu}`, :math:`s = 1/\sqrt{1 - \mu} - 1`; :math:`H = \tilde M^{-1/2} \tilde K \tilde M^{-1/2}`
      has :math:`\|H - \Omega_c^2\| \le h = (2s + s^2)(\omega_{\max}^2 + \kappa) + \kappa`; the square root is
      operator monotone, so :math:`\|H^{1/2} - \Omega_c\| \le \sqrt{h}` (Bhatia, *Matrix Analysis*, 1997,
      Theorem X.1.1), and :math:`\|\tilde D - \tilde D_c\| \le 2\zeta[\sqrt h + (2e + e^2)(\omega_{\max} + \sqrt h)]`.

    Returns
    -------
    float
        The bound (``inf`` if :math:`\mu \ge 1`).
    """
    if mu >= 1.0:
        return float("inf")
    if omega_flexible_min is not None and omega_flexible_min > 0 and kappa < omega_flexible_min**2:
        c = kappa / omega_flexible_min**2
        factor = max(1.0 - np.sqrt((1.0 - mu) * (1.0 - c)), np.sqrt((1.0 + mu) * (1.0 + c)) - 1.0)
        return float(2.0 * zeta * omega_max * factor)
    e = 1.0 - np.sqrt(1.0 - mu)
    s = 1.0 / np.sqrt(1.0 - mu) - 1.0
    h = (2.0 * s + s * s) * (omega_max**2 + kappa) + kappa
    f = float(np.sqrt(h))
    return float(2.0 * zeta * (f + (2.0 * e + e * e) * (omega_max + f)))


def _small_gain(plant: _Plant, ctrl, eps1: float, eps2: float) -> float:
    r""":math:`\|\mathrm{diag}(\varepsilon_1 I, \varepsilon_2 I)\, G_{vw}\|_\infty` (< 1 proves stability for
    every :math:`\|\Delta_1\| \le \varepsilon_1`, :math:`\|\Delta_2\| \le \varepsilon_2`; ``inf`` when the loop
    at the centre is unstable)."""
    import control

    A, Bw, Cv, Dv, (r1, r2) = _uncertainty_channels(plant, ctrl)
    if np.linalg.eigvals(A).real.max() >= 0:
        return float("inf")
    if not (np.isfinite(eps1) and np.isfinite(eps2)):
        return float("inf")
    scale = np.concatenate([np.full(r1, eps1), np.full(r2, eps2)])
    if not scale.any():
        return 0.0
    gain, _ = control.linfnorm(control.ss(A, Bw, scale[:, None] * Cv, scale[:, None] * Dv), tol=1e-10)
    return float(gain) * (1.0 + RADIUS_SAFETY)


@dataclass(frozen=True, eq=False)
class CellPlant:
    r"""The full plant over one cell of angles: its matrices at the cell's centre and bounds of their change.

    State ``x = [S η; η']`` in the centre's modal coordinates (``q = Φ_c η``, :func:`_plant_at`), so that
    ``x' = A(θ) x + B(θ) u``, ``y = C(θ) x`` for every θ of the cell with

    .. math:: \|A(\theta) - A\|_2 \le d_A, \quad \|B(\theta) - B\|_2 \le d_B, \quad \|C(\theta) - C\|_2 \le d_C

    (:func:`_perturbation_bounds`: the change is in the acceleration rows and the measurement only).

    Attributes
    ----------
    A : ndarray (2n, 2n)
    B : ndarray (2n, m)
    C : ndarray (p, 2n)
        At the centre.
    d_A, d_B, d_C : float
        The bounds (``inf`` where the mass matrix's change is not bounded below 1 in these coordinates).
    transform : ndarray (2n, 2n)
        ``T`` with ``[q; q'] = T x`` (``T = diag(Φ_c S⁻¹, Φ_c)``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    d_A: float
    d_B: float
    d_C: float
    transform: np.ndarray


def cell_plant(
    model,
    lower: Sequence[float],
    upper: Sequence[float],
    *,
    stiffness: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    modal_damping: float | None = None,
    slow_scale: float | None = None,
) -> CellPlant:
    """The plant at the centre of the box ``[lower, upper]`` [rad] and rigorous bounds of its change over it.

    Parameters
    ----------
    model : flexred.codegen.affine.AffineModel
    lower, upper : sequence of float, shape (n_a,)
        The cell (one interval per angle of ``model.basis``) [rad].
    stiffness, damping : ndarray (n, n), optional
        Constant terms added to ``K(θ)``, ``D(θ)`` (as :func:`certify_box`).
    modal_damping : float, optional
        One modal damping ratio for every flexible mode (as :func:`certify_box`).
    slow_scale : float, optional
        The smallest entry of ``S`` (default ``1e-3 ω_max``): modes slower than it (the rigid ones) get it.
        A sampled-data certificate takes about ``1/dt``, so that a state increment in one sample weighs the
        rigid positions and rates alike [1/time unit].

    Returns
    -------
    CellPlant
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    n = model.n
    K_extra = np.zeros((n, n)) if stiffness is None else np.asarray(stiffness, dtype=float)
    D_extra = np.zeros((n, n)) if damping is None else np.asarray(damping, dtype=float)
    lo, hi = interval_basis(model.basis, lower, upper)
    theta_c = 0.5 * (lower + upper)
    f_c = model.basis(theta_c[None, :])[0]
    phi = np.maximum(np.abs(lo - f_c), np.abs(hi - f_c))
    plant = _plant_at(model, theta_c, K_extra, D_extra, modal_damping, slow_scale)
    _, d_C, d_A, d_B = _perturbation_bounds(plant, phi)
    T = np.block([[plant.modes / plant.scale, np.zeros((n, n))], [np.zeros((n, n)), plant.modes]])
    return CellPlant(plant.A, plant.B, plant.C, d_A, d_B, d_C, T)


# ------------------------------------------------------------------------------ results


@dataclass(frozen=True)
class CellCertificate:
    """One proven (or not proven) interval of the swept angle.

    Attributes
    ----------
    lower, upper : float
        The interval [rad].
    centre : float
        Where the closed loop was evaluated [rad].
    stable_at_centre : bool
        The closed loop at the centre is stable.
    perturbation : (float, float)
        Bounds of the change over the interval in the acceleration rows and in the measurement.
    small_gain : float
        The small-gain product (``inf`` where the loop is unstable at the centre).
    certified : bool
        ``small_gain < 1``.
    """

    lower: float
    upper: float
    centre: float
    stable_at_centre: bool
    perturbation: tuple[float, float]
    small_gain: float
    certified: bool


@dataclass(frozen=True)
class BoxCertificate:
    """The certificate of a box, cell by cell.

    Attributes
    ----------
    angle : str
        The swept angle.
    cells : tuple of CellCertificate
        The final (after bisection) intervals, in order, covering the box.
    certified_fraction : float
        Measure of the certified intervals / measure of the box, in [0, 1].
    statement : str
        What is proven, and how.
    """

    angle: str
    cells: tuple[CellCertificate, ...]
    certified_fraction: float
    statement: str


def _checked_extra_terms(n: int, stiffness, damping, modal_damping):
    """The added stiffness and damping matrices (zeros where ``None``), checked to be ``(n, n)``, and the modal
    damping ratio (``None`` without it), checked to be finite, >= 0 and not combined with a stiffness."""
    K_extra = np.zeros((n, n)) if stiffness is None else np.asarray(stiffness, dtype=float)
    D_extra = np.zeros((n, n)) if damping is None else np.asarray(damping, dtype=float)
    for label, X in (("stiffness", K_extra), ("damping", D_extra)):
        if X.shape != (n, n):
            raise DimensionError(f"{label} must have shape ({n}, {n}), got {X.shape}")
    zeta = None
    if modal_damping is not None:
        zeta = float(modal_damping)
        if not np.isfinite(zeta) or zeta < 0:
            raise FlexredValueError(f"modal_damping must be a finite ratio >= 0, got modal_damping={modal_damping!r}")
        if np.any(K_extra != 0):
            raise FlexredValueError(
                "modal_damping with stiffness: the modal damping of the arm is not the one of the "
                "servoed modes this certificate works in; give the damping as a matrix (damping=)"
            )
    return K_extra, D_extra, zeta


@dataclass(frozen=True, eq=False)
class BoxCells:
    """The checked grid of a box certificate and the cells it is cut into.

    Attributes
    ----------
    names : tuple of str
        The model's angles.
    grid : ndarray, shape (g,)
        The grid [deg], increasing.
    pick : callable
        Angle [deg] -> the controller of the grid point nearest to it (or the one given for the box).
    edges : ndarray, shape (g + 1,)
        Cell edges [deg]: the box's ends and the midpoints between grid points.
    index : int
        Position of the swept angle in ``names``.
    base : ndarray, shape (len(names),)
        The other angles' fixed values [rad] (the swept one's entry is overwritten per cell).
    """

    names: tuple
    grid: np.ndarray
    pick: Callable[[float], Any]
    edges: np.ndarray
    index: int
    base: np.ndarray


def box_cells(
    model, controllers, *, angle: str, grid_deg, fixed_deg=None, box_deg=None, max_depth: int = 6
) -> BoxCells:
    """Check the arguments :func:`certify_box` and the sampled-data certificate share, and cut the box into cells.

    Raises
    ------
    FlexredValueError
        An angle not of the model, a grid that is not finite and increasing, a negative ``max_depth``, fixed angles
        that are not the other angles, a box that does not contain the grid.
    DimensionError
        Not one controller per grid point.
    """
    names = tuple(model.basis.angle_names)
    if angle not in names:
        raise FlexredValueError(f"angle must be one of the model's angles {list(names)}, got angle={angle!r}")
    grid = np.asarray(grid_deg, dtype=float)
    if grid.ndim != 1 or grid.size < 1 or not np.isfinite(grid).all() or (np.diff(grid) <= 0).any():
        raise FlexredValueError(f"grid_deg must be finite, increasing angles [deg], got {grid_deg!r}")
    if not isinstance(max_depth, (int, np.integer)) or max_depth < 0:
        raise FlexredValueError(f"max_depth must be an integer >= 0, got max_depth={max_depth!r}")
    fixed = dict(fixed_deg or {})
    unknown = [k for k in fixed if k not in names or k == angle]
    if unknown:
        raise FlexredValueError(
            f"fixed_deg names {unknown}; allowed: the other angles {[a for a in names if a != angle]}"
        )
    if callable(controllers):
        pick = controllers
    else:
        if len(controllers) != grid.size:
            raise DimensionError(f"controllers: one per grid point ({grid.size}), got {len(controllers)}")
        table = list(controllers)
        pick = lambda deg: table[int(np.argmin(np.abs(grid - deg)))]  # noqa: E731
    lo_box, hi_box = (float(grid[0]), float(grid[-1])) if box_deg is None else (float(box_deg[0]), float(box_deg[1]))
    if not (lo_box <= grid[0] and grid[-1] <= hi_box):
        raise FlexredValueError(f"box_deg {box_deg!r} must contain the grid [{grid[0]:g}, {grid[-1]:g}] deg")
    edges = np.concatenate([[lo_box], (grid[1:] + grid[:-1]) / 2, [hi_box]])
    index = names.index(angle)
    base = np.radians([fixed.get(a, 0.0) for a in names])
    return BoxCells(names=names, grid=grid, pick=pick, edges=edges, index=index, base=base)


def certify_box(
    model,
    controllers: Sequence[Any] | Callable[[float], Any],
    *,
    angle: str,
    grid_deg: Sequence[float],
    fixed_deg: dict | None = None,
    stiffness: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    box_deg: tuple[float, float] | None = None,
    max_depth: int = 6,
    modal_damping: float | None = None,
) -> BoxCertificate:
    r"""Prove closed-loop stability for every frozen angle of a 1-D box.

    Parameters
    ----------
    model : flexred.codegen.affine.AffineModel
        Affine form of the full model in the swept angle (its basis may have more angles: the
        others are fixed at ``fixed_deg``).
    controllers : sequence or callable
        One controller per grid point (control.StateSpace, (A, B, C, D) or a static gain;
        positive feedback ``u = K y``, inputs the model's outputs), or a function of the angle
        [deg] returning one (one controller for the box: ``lambda a: K``).
    angle : str
        The swept angle (one of ``model.basis.angle_names``).
    grid_deg : sequence of float
        The grid [deg], increasing; each grid point's cell reaches to the midpoints of its
        neighbours (the box ends at ``box_deg`` or at the first and last grid points).
    fixed_deg : mapping, optional
        Values [deg] of the basis's other angles (default 0).
    stiffness, damping : ndarray (n, n), optional
        Constant terms added to ``K(θ)`` and ``D(θ)`` (a joint servo; Rayleigh damping's
        constant part).
    box_deg : (float, float), optional
        The box [deg] (default: the grid's range).
    max_depth : int
        Bisections of a cell that is not proven at once (each halves it).
    modal_damping : float, optional
        One modal damping ratio ``ζ >= 0`` for every flexible mode, added to ``D(θ)``:
        ``D_modal(θ) = M Φ_f diag(2 ζ ω_i) Φ_fᵀ M`` from the modes at each θ (not affine in θ). Its
        change over a cell is bounded rigorously by :func:`modal_damping_bound` (assumes
        ``K(θ) ⪰ 0`` and exactly rigid rigid modes, ``K φ_r = 0``, as :func:`modal_damping` does).
        Not with ``stiffness`` (the modes would be the servoed arm's, not the arm's).

    Returns
    -------
    BoxCertificate
    """
    cells = box_cells(model, controllers, angle=angle, grid_deg=grid_deg, fixed_deg=fixed_deg, box_deg=box_deg,
                      max_depth=max_depth)  # fmt: skip
    K_extra, D_extra, zeta = _checked_extra_terms(model.n, stiffness, damping, modal_damping)
    names, grid, pick, edges, index, base = cells.names, cells.grid, cells.pick, cells.edges, cells.index, cells.base
    fixed, lo_box, hi_box = dict(fixed_deg or {}), float(edges[0]), float(edges[-1])

    def prove(a_deg: float, b_deg: float, ctrl, depth: int) -> list[CellCertificate]:
        c_deg = 0.5 * (a_deg + b_deg)
        theta_c = base.copy()
        theta_c[index] = np.radians(c_deg)
        lower, upper = base.copy(), base.copy()
        lower[index], upper[index] = np.radians(a_deg), np.radians(b_deg)
        f_c = model.basis(theta_c[None, :])[0]
        lo, hi = interval_basis(model.basis, lower, upper)
        phi = np.maximum(np.abs(lo - f_c), np.abs(hi - f_c))
        plant = _plant_at(model, theta_c, K_extra, D_extra, zeta)
        if ctrl[3].shape != (plant.B.shape[1], plant.C.shape[0]):
            raise DimensionError(
                f"the controller must have {plant.B.shape[1]} outputs and {plant.C.shape[0]} inputs, "
                f"got {ctrl[3].shape[0]} and {ctrl[3].shape[1]}"
            )
        stable = bool(np.linalg.eigvals(_closed_loop(plant, ctrl)).real.max() < 0)
        eps = _perturbation_bounds(plant, phi)[:2]
        gain = _small_gain(plant, ctrl, *eps) if stable else float("inf")
        cell = CellCertificate(np.radians(a_deg), np.radians(b_deg), np.radians(c_deg), stable, eps, gain, gain < 1.0)
        if cell.certified or depth >= max_depth or not stable:
            return [cell]
        return prove(a_deg, c_deg, ctrl, depth + 1) + prove(c_deg, b_deg, ctrl, depth + 1)

    cells: list[CellCertificate] = []
    for g, a, b in zip(grid, edges[:-1], edges[1:]):
        ctrl = tuple(np.asarray(x, dtype=float) for x in _controller_arrays(pick(float(g))))
        if b > a:
            cells += prove(float(a), float(b), ctrl, 0)
    total = sum(c.upper - c.lower for c in cells)
    proven = sum(c.upper - c.lower for c in cells if c.certified)
    fraction = float(proven / total) if total > 0 else float(all(c.certified for c in cells))
    others = [a for a in names if a != angle]
    held = f" (other angles held at {', '.join(f'{a} = {fixed.get(a, 0.0):g}' for a in others)} deg)" if others else ""
    statement = (
        f"closed-loop stability proven for every frozen {angle} in {fraction:.1%} of "
        f"[{lo_box:g}, {hi_box:g}] deg{held}: per interval, a bound of the closed-loop "
        "plant's change from interval enclosures of the affine form passes the small-gain test with the closed "
        "loop at the interval's centre (stable there); not a statement about a time-varying angle"
    )
    return BoxCertificate(angle, tuple(cells), fraction, statement)
