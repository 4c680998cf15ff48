r"""Sampled-data loops proven stable for every angle of a box (issue 17: ``dlqg``, ``mpc``).

The loop: a discrete controller ``K_d`` at sample time ``dt`` reads the sampled measurements
``y[k] = C(θ) x(k dt)`` and drives the torques through a zero-order hold (``u(t) = u[k]`` on
``[k dt, (k+1) dt)``) of the continuous full plant ``x' = A(θ) x + B(θ) u``. At a frozen θ this loop
*is* the discrete LTI loop of the exact ZOH discretization

.. math:: \Phi(\theta) = e^{A(\theta)\, dt}, \qquad \Gamma(\theta) = \int_0^{dt} e^{A(\theta) s}\, ds\; B(\theta),

closed with ``K_d`` (the same convention as :func:`flexred.reduction.control.closedloop.close_loop`:
``u[k] = C_k ξ[k] + D_k y[k]``, ``ξ[k+1] = A_k ξ[k] + B_k y[k]``). Its states at the samples decay
geometrically iff its spectral radius is < 1, and between samples ``x(t)`` is bounded by
``e^{‖A‖ dt}`` times the sample's state and input, so stability of the discrete loop is the
stability of the sampled-data loop: no intersample issue for a frozen θ.

Per cell ``[θ_a, θ_b]`` of the swept angle, with centre ``θ_c``, every step is an upper bound:

1. :func:`flexred.reduction.box_certificate.cell_plant` gives the centre's ``A_c, B_c, C_c`` (its modal
   coordinates) and :math:`\|A(\theta) - A_c\| \le d_A`, :math:`\|B(\theta) - B_c\| \le d_B`,
   :math:`\|C(\theta) - C_c\| \le d_C` for every θ of the cell (interval enclosures of the affine form).
2. :func:`zoh_change_bound`: with the logarithmic norm :math:`\mu = \lambda_{\max}((A_c + A_c^T)/2)`,
   :math:`\|e^{A_c s}\| \le e^{\mu s}` and :math:`\|e^{(A_c + E)s}\| \le e^{(\mu + d_A)s}` (Dahlquist 1958;
   Söderlind 2006, *BIT* 46), and the variation-of-constants formula
   :math:`e^{(A_c+E)t} - e^{A_c t} = \int_0^t e^{A_c(t-s)} E\, e^{(A_c+E)s} ds` gives
   :math:`\|\Phi(\theta) - \Phi_c\| \le e^{\mu\, dt}(e^{d_A dt} - 1) = \varepsilon_\Phi`; integrating it,
   :math:`\|\Gamma(\theta) - \Gamma_c\| \le \|B_c\| \int_0^{dt} e^{\mu s}(e^{d_A s} - 1) ds + d_B \int_0^{dt}
   e^{(\mu + d_A) s} ds = \varepsilon_\Gamma`. (The cruder :math:`\|A_c\|` in place of μ would be useless
   here: the arm's modes make :math:`\|A_c\| dt` large, while in these coordinates μ is about 0.)
3. The **discrete small-gain theorem**: the perturbed loop is the centre's loop with
   ``x[k+1] += w1``, ``w1 = [ΔΦ ΔΓ] [x; u]`` (:math:`\|[\Delta\Phi\ \Delta\Gamma]\| \le
   \sqrt{\varepsilon_\Phi^2 + \varepsilon_\Gamma^2}`, Cauchy–Schwarz) and ``y += w2``, ``w2 = ΔC x``. If the
   centre's loop has spectral radius < 1 and :math:`\|\mathrm{diag}(\varepsilon_1 I, \varepsilon_2 I) G_{vw}\|_\infty
   < 1` on the unit circle, then for :math:`|z| \ge 1` the transfer function is analytic and bounded by its
   norm on the circle (maximum modulus), so :math:`I - \Delta G_{vw}(z)` is invertible and no closed-loop
   pole has :math:`|z| \ge 1` (Zhou, Doyle and Glover 1996, ch. 9, in discrete time). The H∞ norm is
   SLICOT ``AB13DD`` (discrete) at relative tolerance 1e-10, the gain used raised by
   :data:`~flexred.reduction.box_certificate.RADIUS_SAFETY`.

A cell that fails is bisected (the halves keep the controller of their cell). The statement is for every
*frozen* θ, not for a time-varying θ(t), and for the linear law ``K_d``: for the MPC, its unconstrained
law, i.e. the constrained MPC only while no bound is active. Round-off of the centre's matrices aside
(as in :func:`~flexred.reduction.box_certificate.certify_box`), the scalar bounds are raised by
:data:`BOUND_PAD` relative to cover their own rounding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from flexred.models.errors import DimensionError, FlexredValueError
from flexred.reduction.box_certificate import RADIUS_SAFETY, BoxCertificate, CellCertificate, box_cells, cell_plant

__all__ = ["ZohChange", "zoh_change_bound", "certify_sampled_box", "BOUND_PAD", "SLOW_SCALES"]

#: the coordinates tried per cell: the scale of the rigid (and slower) modes' positions in units of 1/dt
#: (``slow_scale`` of :func:`~flexred.reduction.box_certificate.cell_plant`; None: its default, 1e-3 ω_max).
#: Measured: 0.3/dt makes a free chain's rigid mode certifiable (small-gain product / ε 50 against 16000 with the
#: default); the default is best on the servoed radial arm (no rigid mode; 0.3/dt is 9 times worse there).
SLOW_SCALES = (None, 0.3, 0.1)

#: relative pad on the scalar bounds (their own floating-point rounding is ~1e-15 relative)
BOUND_PAD = 1e-9


def _phi1(x: float) -> float:
    """(e^x - 1)/x (1 at 0)."""
    return 1.0 if x == 0.0 else math.expm1(x) / x


def _phi2(x: float) -> float:
    """(e^x - 1 - x)/x for x >= 0 (0 at 0), by its series where the difference would cancel."""
    if x < 0.1:
        term, total = 1.0, 0.0
        for k in range(2, 16):  # x^(k-1)/k!; the remainder after k = 15 is < 1e-30 of the sum for x < 0.1
            term *= x / k
            total += term
        return total
    return (math.expm1(x) - x) / x


@dataclass(frozen=True, eq=False)
class ZohChange:
    r"""The ZOH discretization at a cell's centre and bounds of its change over the cell.

    Attributes
    ----------
    Phi, Gamma : ndarray (n, n), (n, m)
        :math:`e^{A_c dt}` and :math:`\int_0^{dt} e^{A_c s} ds\, B_c`.
    d_Phi, d_Gamma : float
        :math:`\sup \|\Phi(\theta) - \Phi_c\|_2` and :math:`\sup \|\Gamma(\theta) - \Gamma_c\|_2` bounds.
    log_norm : float
        The logarithmic 2-norm μ of ``A_c`` used (rounding pad included) [1/time unit].
    """

    Phi: np.ndarray
    Gamma: np.ndarray
    d_Phi: float
    d_Gamma: float
    log_norm: float


def zoh_change_bound(A: np.ndarray, B: np.ndarray, d_A: float, d_B: float, dt: float) -> ZohChange:
    r"""Bounds of the change of the ZOH discretization when ``A``, ``B`` change by at most ``d_A``, ``d_B``.

    For every :math:`\|E\|_2 \le d_A`, :math:`\|F\|_2 \le d_B` (module docstring, step 2):

    .. math::

        \|e^{(A+E)dt} - e^{A dt}\| \le e^{\mu dt}(e^{d_A dt} - 1), \qquad
        \Big\|\int_0^{dt} e^{(A+E)s} ds (B + F) - \int_0^{dt} e^{As} ds B\Big\|
        \le \|B\| e^{\mu^+ dt} \int_0^{dt} (e^{d_A s} - 1) ds + d_B \int_0^{dt} e^{(\mu + d_A)s} ds,

    :math:`\mu = \lambda_{\max}((A + A^T)/2)`, :math:`\mu^+ = \max(\mu, 0)`.

    Parameters
    ----------
    A : ndarray (n, n)
    B : ndarray (n, m)
    d_A, d_B : float
        Bounds >= 0 of the changes (``inf`` allowed: the bounds are then ``inf``).
    dt : float
        Sample time > 0 [time unit of A].

    Returns
    -------
    ZohChange
    """
    from flexred.reduction.control.design import discretize

    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or B.ndim != 2 or B.shape[0] != A.shape[0]:
        raise DimensionError(f"A must be square and B have its rows, got A {A.shape} and B {B.shape}")
    if not (math.isfinite(dt) and dt > 0):
        raise FlexredValueError(f"dt must be a finite sample time > 0, got dt={dt!r}")
    if not (d_A >= 0 and d_B >= 0):
        raise FlexredValueError(f"d_A and d_B must be bounds >= 0, got d_A={d_A!r}, d_B={d_B!r}")
    Phi, Gamma = discretize(A, B, dt)
    eigs = np.linalg.eigvalsh(0.5 * (A + A.T)) if A.size else np.zeros(1)
    mu = float(eigs.max()) + 64 * np.finfo(float).eps * float(np.linalg.norm(A, 2) if A.size else 0.0)
    if not (math.isfinite(d_A) and math.isfinite(d_B)):
        return ZohChange(Phi, Gamma, math.inf, math.inf, mu)
    norm_B = float(np.linalg.norm(B, 2)) if B.size else 0.0
    d_Phi = math.exp(mu * dt) * math.expm1(d_A * dt)
    # ∫_0^dt (e^{d_A s} - 1) ds = dt φ2(d_A dt); ∫_0^dt e^{a s} ds = dt φ1(a dt)
    d_Gamma = norm_B * math.exp(max(mu, 0.0) * dt) * dt * _phi2(d_A * dt) + d_B * dt * _phi1((mu + d_A) * dt)
    return ZohChange(Phi, Gamma, d_Phi * (1 + BOUND_PAD), d_Gamma * (1 + BOUND_PAD), mu)


def _sampled_loop(Phi, Gamma, C, ctrl) -> np.ndarray:
    Ak, Bk, Ck, Dk = ctrl
    return np.block([[Phi + Gamma @ Dk @ C, Gamma @ Ck], [Bk @ C, Ak]])


def _discrete_small_gain(zoh: ZohChange, C: np.ndarray, ctrl, eps1: float, eps2: float, dt: float) -> float:
    r""":math:`\|\mathrm{diag}(\varepsilon_1 I, \varepsilon_2 I) G_{vw}\|_\infty` on the unit circle (raised by
    RADIUS_SAFETY): ``v1 = [x; u]`` feeds ``w1`` into the state update, ``v2 = x`` feeds ``w2`` into the
    measurement. ``inf`` if a bound is infinite."""
    import control

    Ak, Bk, Ck, Dk = ctrl
    n, nk = zoh.Phi.shape[0], Ak.shape[0]
    m, p = zoh.Gamma.shape[1], C.shape[0]
    if not (math.isfinite(eps1) and math.isfinite(eps2)):
        return math.inf
    A = _sampled_loop(zoh.Phi, zoh.Gamma, C, ctrl)
    Bw = np.block([[np.eye(n), zoh.Gamma @ Dk], [np.zeros((nk, n)), Bk]])
    Cv = np.block([[np.eye(n), np.zeros((n, nk))], [Dk @ C, Ck], [np.eye(n), np.zeros((n, nk))]])
    Dv = np.zeros((2 * n + m, n + p))
    Dv[n : n + m, n:] = Dk
    scale = np.concatenate([np.full(n + m, eps1), np.full(n, eps2)])
    if not scale.any():
        return 0.0
    gain, _ = control.linfnorm(control.ss(A, Bw, scale[:, None] * Cv, scale[:, None] * Dv, dt), tol=1e-10)
    return float(gain) * (1.0 + RADIUS_SAFETY)


def _controller_arrays(controller: Any, dt: float):
    """(A, B, C, D) of a discrete controller; a 2-D array is a static gain."""
    import control

    if isinstance(controller, control.StateSpace):
        if controller.isctime(strict=True) or (controller.dt not in (True, None) and controller.dt != dt):
            raise FlexredValueError(f"the controller must be discrete at dt = {dt:g}, got dt={controller.dt!r}")
        parts = (controller.A, controller.B, controller.C, controller.D)
    elif isinstance(controller, (tuple, list)) and len(controller) == 4:
        parts = controller
    else:
        D = np.asarray(controller, dtype=float)
        if D.ndim != 2:
            raise FlexredValueError(f"a controller is (A, B, C, D), a StateSpace or a 2-D static gain; got {D.shape}")
        parts = (np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0)), D)
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(x, dtype=float)) for x in parts)
    if Ak.size == 0:
        Ak, Bk, Ck = np.zeros((0, 0)), np.zeros((0, Dk.shape[1])), np.zeros((Dk.shape[0], 0))
    if not all(np.isfinite(x).all() for x in (Ak, Bk, Ck, Dk)):
        raise FlexredValueError("the controller's matrices must be finite")
    return Ak, Bk, Ck, Dk


def _prove_cell(model, lower, upper, index: int, ctrl, dt, extra) -> CellCertificate:
    """The certificate of one cell (module docstring, steps 1-3), in the first coordinates of :data:`SLOW_SCALES`
    that pass the small-gain test (each is a valid certificate; the smallest product is kept)."""
    best = None
    for scale in SLOW_SCALES:
        plant = cell_plant(model, lower, upper, slow_scale=None if scale is None else scale / dt, **extra)
        if ctrl[3].shape != (plant.B.shape[1], plant.C.shape[0]):
            raise DimensionError(
                f"the controller must have {plant.B.shape[1]} outputs and {plant.C.shape[0]} inputs, "
                f"got {ctrl[3].shape[0]} and {ctrl[3].shape[1]}"
            )
        zoh = zoh_change_bound(plant.A, plant.B, plant.d_A, plant.d_B, dt)
        if best is None:  # the spectral radius does not depend on the coordinates
            radius = float(np.abs(np.linalg.eigvals(_sampled_loop(zoh.Phi, zoh.Gamma, plant.C, ctrl))).max())
            if not radius < 1.0:
                eps = (math.hypot(zoh.d_Phi, zoh.d_Gamma), plant.d_C)
                return CellCertificate(
                    float(lower[index]),
                    float(upper[index]),
                    float(0.5 * (lower + upper)[index]),
                    False,
                    eps,
                    math.inf,
                    False,
                )
        eps = (math.hypot(zoh.d_Phi, zoh.d_Gamma), plant.d_C)
        gain = _discrete_small_gain(zoh, plant.C, ctrl, *eps, dt)
        if best is None or gain < best[1]:
            best = (eps, gain)
        if gain < 1.0:
            break
    eps, gain = best
    return CellCertificate(
        float(lower[index]), float(upper[index]), float(0.5 * (lower + upper)[index]), True, eps, gain, gain < 1.0
    )


def certify_sampled_box(
    model,
    controllers: Sequence[Any] | Callable[[float], Any],
    *,
    angle: str,
    grid_deg: Sequence[float],
    dt: float,
    fixed_deg: dict | None = None,
    stiffness: np.ndarray | None = None,
    damping: np.ndarray | None = None,
    box_deg: tuple[float, float] | None = None,
    max_depth: int = 6,
    modal_damping: float | None = None,
) -> BoxCertificate:
    r"""Prove the sampled-data loop stable for every frozen angle of a 1-D box (module docstring).

    Parameters
    ----------
    model : flexred.codegen.affine.AffineModel
        Affine form of the full continuous model in the swept angle.
    controllers : sequence or callable
        One discrete controller per grid point, at sample time ``dt`` ((A, B, C, D), a discrete
        ``control.StateSpace`` or a static gain; ``u[k] = C ξ[k] + D y[k]`` drives the model's inputs
        through a zero-order hold, its inputs are the model's outputs sampled), or a function of the
        angle [deg] returning one.
    angle, grid_deg, fixed_deg, stiffness, damping, box_deg, max_depth, modal_damping
        As :func:`flexred.reduction.box_certificate.certify_box` (``stiffness``, ``damping``: a continuous
        joint servo inside the plant).
    dt : float
        Sample time > 0 [time unit of the model].

    Returns
    -------
    BoxCertificate
        ``perturbation`` of a cell: the bounds of ``‖[ΔΦ ΔΓ]‖`` and ``‖ΔC‖``; ``small_gain`` on the unit circle.
    """
    if (
        isinstance(dt, bool)
        or not isinstance(dt, (int, float, np.floating, np.integer))
        or not (math.isfinite(dt) and dt > 0)
    ):
        raise FlexredValueError(f"dt must be a finite sample time > 0, got dt={dt!r}")
    cells = box_cells(model, controllers, angle=angle, grid_deg=grid_deg, fixed_deg=fixed_deg, box_deg=box_deg,
                      max_depth=max_depth)  # fmt: skip
    extra = _plant_terms(model, stiffness, damping, modal_damping)
    names, grid, pick, edges, index, base = cells.names, cells.grid, cells.pick, cells.edges, cells.index, cells.base
    fixed, lo_box, hi_box = dict(fixed_deg or {}), float(edges[0]), float(edges[-1])

    def prove(a_deg: float, b_deg: float, ctrl, depth: int) -> list[CellCertificate]:
        lower, upper = base.copy(), base.copy()
        lower[index], upper[index] = np.radians(a_deg), np.radians(b_deg)
        cell = _prove_cell(model, lower, upper, index, ctrl, float(dt), extra)
        if cell.certified or depth >= max_depth or not cell.stable_at_centre:
            return [cell]
        c_deg = 0.5 * (a_deg + b_deg)
        return prove(a_deg, c_deg, ctrl, depth + 1) + prove(c_deg, b_deg, ctrl, depth + 1)

    cells: list[CellCertificate] = []
    for g, a, b in zip(grid, edges[:-1], edges[1:]):
        if b > a:
            cells += prove(float(a), float(b), _controller_arrays(pick(float(g)), float(dt)), 0)
    total = sum(c.upper - c.lower for c in cells)
    proven = sum(c.upper - c.lower for c in cells if c.certified)
    fraction = float(proven / total) if total > 0 else float(all(c.certified for c in cells))
    return BoxCertificate(angle, tuple(cells), fraction, _statement(angle, names, fixed, fraction, lo_box, hi_box, dt))


def _plant_terms(model, stiffness, damping, modal_damping) -> dict:
    """The constant terms and the modal damping ratio, checked (as certify_box)."""
    n = model.n
    out = {}
    for label, X in (("stiffness", stiffness), ("damping", damping)):
        if X is not None:
            X = np.asarray(X, dtype=float)
            if X.shape != (n, n):
                raise DimensionError(f"{label} must have shape ({n}, {n}), got {X.shape}")
            out[label] = X
    if modal_damping is not None:
        zeta = float(modal_damping)
        if not math.isfinite(zeta) or zeta < 0:
            raise FlexredValueError(f"modal_damping must be a finite ratio >= 0, got modal_damping={modal_damping!r}")
        if "stiffness" in out and np.any(out["stiffness"] != 0):
            raise FlexredValueError(
                "modal_damping with stiffness: the modal damping of the arm is not the one of the servoed modes "
                "this certificate works in; give the damping as a matrix (damping=)"
            )
        out["modal_damping"] = zeta
    return out


def _statement(angle, names, fixed, fraction, lo_box, hi_box, dt) -> str:
    others = [a for a in names if a != angle]
    held = f" (other angles held at {', '.join(f'{a} = {fixed.get(a, 0.0):g}' for a in others)} deg)" if others else ""
    return (
        f"sampled-data closed-loop stability (discrete controller at dt = {dt:g}, zero-order hold on the torques, "
        f"sampled measurements, continuous full plant) proven for every frozen {angle} in {fraction:.1%} of "
        f"[{lo_box:g}, {hi_box:g}] deg{held}: per interval, bounds of the change of the exact ZOH discretization "
        "(exp(A dt) and its input matrix, through the logarithmic norm, from interval enclosures of the affine form) "
        "pass the discrete small-gain test (H-infinity norm on the unit circle) with the loop at the interval's centre "
        "(spectral radius < 1 there); for the linear law (an MPC: its unconstrained law, i.e. while no bound is "
        "active); not a statement about a time-varying angle"
    )
