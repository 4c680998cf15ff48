r"""Vinnicombe's ν-gap metric and the generalized stability margin (continuous time).

**Feedback convention** (McFarlane and Glover 1990; Vinnicombe 2001): *positive* feedback,
``y = P u``, ``u = K y``, as the controllers of :mod:`flexred.reduction.control`
(:class:`~flexred.reduction.control.design.Controller`: ``u = C x_k + D y_m``, the minus sign inside
``K``). For a negative-feedback controller ``K_neg`` pass ``-K_neg``.

**Stability margin.**

.. math::

    b(P, K) = \left\| \begin{bmatrix} I \\ K \end{bmatrix} (I - P K)^{-1} \begin{bmatrix} I & P \end{bmatrix}
    \right\|_\infty^{-1} \in [0, 1]

if the loop is internally stable, and :math:`b(P, K) = 0` otherwise.

**ν-gap.** With the normalized right graph symbols :math:`G_i = [N_i; M_i]` and left graph symbols
:math:`\tilde G_i = [\tilde M_i\ \ -\tilde N_i]` (:mod:`flexred.reduction.reductors.ncf`), the chordal distance
at a frequency is

.. math::

    \kappa(P_1(j\omega), P_2(j\omega)) = \bar\sigma\bigl((I + P_2 P_2^*)^{-1/2} (P_1 - P_2)
    (I + P_1^* P_1)^{-1/2}\bigr) = \bar\sigma\bigl(\tilde G_2(j\omega) G_1(j\omega)\bigr),

finite and continuous also at poles on the axis (where :math:`P_i` itself is infinite), and
(Vinnicombe 1993; 2001, ch. 3)

.. math::

    \delta_\nu(P_1, P_2) = \begin{cases} \sup_\omega \kappa(P_1(j\omega), P_2(j\omega)) &
    \text{if } \det(I + P_2^* P_1)(j\omega) \ne 0\ \forall \omega \text{ and }
    \operatorname{wno} \det(I + P_2^\sim P_1) + \eta(P_1) - \bar\eta(P_2) = 0, \\
    1 & \text{otherwise,} \end{cases}

with :math:`\eta` the number of open right-half-plane poles, :math:`\bar\eta` the number of closed
right-half-plane poles (imaginary axis included), and wno the winding number (zeros minus poles
enclosed) of :math:`\det(I + P_2^\sim P_1)` on the Nyquist contour indented into the right half
plane around the poles on the axis. Because :math:`I + P_2^\sim P_1` factors as :math:`M_2^{\sim -1} (G_2^\sim G_1) M_1^{-1}`, the condition is equivalent to
:math:`\det G_2^\sim G_1 \ne 0` on the axis (including :math:`\omega = \infty`) and
:math:`\operatorname{wno} \det G_2^\sim G_1 = 0` (Vinnicombe 2001, ch. 3). This module counts that
winding number exactly, from a realization of :math:`G_2^\sim G_1` (stable part from
:math:`G_1`, :math:`n_2` poles in the right half plane from :math:`G_2^\sim`): wno = (zeros of
:math:`\det G_2^\sim G_1` in the open right half plane) :math:`- n_2`. No indentation is needed
there, because the graph symbols have no poles on the axis. A zero of the determinant within
``axis_rtol`` of the axis is a frequency where :math:`\kappa` reaches 1 (to that tolerance); the
winding number cannot be decided there and the result says so (``winding_decided = False``,
value 1: an upper bound, and within the tolerance of the true value).

**Frequency search.** :math:`\kappa` is evaluated on a logarithmic grid together with dense
clusters around every pole and transmission-zero frequency of both plants (relative width set by
the damping ratio, down to ``1e-9`` for undamped modes), at :math:`\omega = 0` and
:math:`\omega = \infty`, and every local maximum of the grid is refined by a bounded scalar
search (:func:`scipy.optimize.minimize_scalar`, method ``"bounded"``) between its neighbours.

References: G. Vinnicombe, "Frequency domain uncertainty and the graph topology", IEEE TAC 38(9),
1993; G. Vinnicombe, *Uncertainty and Feedback: H∞ loop-shaping and the ν-gap metric*, Imperial
College Press 2001; D. C. McFarlane, K. Glover, LNCIS 138, Springer 1990.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.reduction._validation import system_arrays
from flexred.reduction.reductors.ncf import NormalizedCoprimeFactors, normalized_coprime_factors

__all__ = ["NuGapResult", "StabilityMargin", "chordal_distance", "nu_gap", "stability_margin"]

#: default: a zero of det(G2~ G1) with |Re z| <= AXIS_RTOL * max(1, |z|) counts as on the axis (undecided),
#: and so does a pole in the counts η, η̄. Rounding moves a double eigenvalue (a rigid-body Jordan block,
#: a double zero where κ touches 1) by about sqrt(eps) |z| = 1.5e-8 |z|: a smaller tolerance would count
#: such a pole in the open right half plane, or decide a winding number from rounding errors.
AXIS_RTOL = 1e-6
#: a closed loop counts as internally stable when max Re λ < -STABLE_RTOL * max(1, ||A_cl||)
STABLE_RTOL = 1e-8


def _plant_arrays(sys: Any, name: str, static: bool = False):
    from flexred.reduction.control.design import Controller

    if isinstance(sys, Controller):
        if sys.dt is not None:
            raise FlexredValueError(
                f"{name} must be continuous time, got a controller with sample time dt={sys.dt!r} "
                "(map a discrete design to continuous time by the bilinear transform first)"
            )
        sys = sys.to_statespace()
    if static:  # a static gain: a real matrix, or a system without states
        import control

        if isinstance(sys, np.ndarray) or (isinstance(sys, numbers.Real) and not isinstance(sys, bool)):
            from flexred.reduction._validation import as_real_matrix

            gain = as_real_matrix(sys, name)
            return np.zeros((0, 0)), np.zeros((0, gain.shape[1])), np.zeros((gain.shape[0], 0)), gain
        if isinstance(sys, control.TransferFunction) and all(
            np.asarray(den).size == 1 for row in sys.den for den in row
        ):
            sys = control.ss(sys)
        if isinstance(sys, control.StateSpace) and sys.nstates == 0:
            if sys.dt not in (0, None):
                raise FlexredValueError(f"{name} must be continuous time, got dt={sys.dt!r}")
            gain = np.array(sys.D, dtype=float)
            return np.zeros((0, 0)), np.zeros((0, gain.shape[1])), np.zeros((gain.shape[0], 0)), gain
    return tuple(np.array(x, dtype=float) for x in system_arrays(sys, name))


def _freqresp(A, B, C, D, omegas: np.ndarray) -> np.ndarray:
    """``C (jωI - A)^{-1} B + D`` for each ω (shape (N, p, m)); ω = inf gives D."""
    n = A.shape[0]
    out = np.empty((omegas.size, C.shape[0], B.shape[1]), dtype=complex)
    finite = np.isfinite(omegas)
    if finite.any():
        s = 1j * omegas[finite]
        lhs = s[:, None, None] * np.eye(n)[None] - A[None]
        out[finite] = C[None] @ np.linalg.solve(lhs, np.broadcast_to(B, (s.size, *B.shape))) + D[None]
    out[~finite] = D
    return out


@dataclass(frozen=True)
class _Pair:
    """The graph symbols of (P1, P2) used by the chordal distance."""

    right1: tuple
    left2: tuple

    def kappa(self, omegas) -> np.ndarray:
        omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
        g1 = _freqresp(*self.right1, omegas)
        g2 = _freqresp(*self.left2, omegas)
        return np.linalg.svd(g2 @ g1, compute_uv=False)[:, 0]


def _left_graph_signed(ncf: NormalizedCoprimeFactors):
    """Realization of ``[M̃  -Ñ]`` acting on ``[y; u]``."""
    A, B, C, D = ncf.left_graph_symbol()  # [Ñ  M̃] acting on [u; y]
    m = ncf.B.shape[1]
    return A, np.hstack([B[:, m:], -B[:, :m]]), C, np.hstack([D[:, m:], -D[:, :m]])


def chordal_distance(P1: Any, P2: Any, omegas) -> np.ndarray:
    r"""Pointwise chordal distance :math:`\kappa(P_1(j\omega), P_2(j\omega))`, shape (N,), in [0, 1].

    Parameters
    ----------
    P1, P2 : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Continuous-time plants of the same size (p outputs, m inputs), stabilizable and detectable.
    omegas : array_like, shape (N,)
        Frequencies [rad/s] (``inf`` allowed); finite also at poles on the axis.
    """
    pair, _, _ = _pair(P1, P2)
    return pair.kappa(omegas)


def _pair(P1, P2):
    a1 = _plant_arrays(P1, "P1")
    a2 = _plant_arrays(P2, "P2")
    if a1[3].shape != a2[3].shape:
        raise DimensionError(
            f"P1 and P2 must have the same numbers of outputs and inputs, got P1 "
            f"{a1[3].shape[0]}x{a1[3].shape[1]} and P2 {a2[3].shape[0]}x{a2[3].shape[1]} (outputs x inputs)"
        )
    ncf1 = normalized_coprime_factors(a1, "P1")
    ncf2 = normalized_coprime_factors(a2, "P2")
    return _Pair(right1=ncf1.right_graph_symbol(), left2=_left_graph_signed(ncf2)), ncf1, ncf2


@dataclass(frozen=True)
class NuGapResult:
    """The ν-gap between two plants and where it is attained.

    Attributes
    ----------
    value : float
        :math:`\\delta_\\nu(P_1, P_2)` in [0, 1]: ``max_chordal_distance`` when the winding condition
        holds, else 1.
    frequency : float
        Frequency [rad/s] of the largest chordal distance (``inf`` possible).
    max_chordal_distance : float
        :math:`\\sup_\\omega \\kappa(P_1(j\\omega), P_2(j\\omega))` (found by the seeded search).
    winding_condition : bool or None
        The winding condition holds (True), fails (False), or cannot be decided at ``axis_rtol``
        (None: the determinant has a zero on the axis to that tolerance, κ reaches 1 there).
    winding_number : int or None
        wno det(I + P2~ P1) on the indented contour (None when not decided).
    eta_1 : int
        Poles of P1 in the open right half plane (of its realization's ``A``).
    eta_bar_2 : int
        Poles of P2 in the closed right half plane (the imaginary axis counted, at ``axis_rtol``).
    reason : str
        One sentence: what decided the value.
    """

    value: float
    frequency: float
    max_chordal_distance: float
    winding_condition: bool | None
    winding_number: int | None
    eta_1: int
    eta_bar_2: int
    reason: str

    @property
    def winding_decided(self) -> bool:
        return self.winding_condition is not None


def _count(values: np.ndarray, closed: bool, rtol: float) -> int:
    tol = rtol * np.maximum(1.0, np.abs(values))
    return int(np.count_nonzero(values.real >= -tol)) if closed else int(np.count_nonzero(values.real > tol))


def _graph_winding(ncf1: NormalizedCoprimeFactors, ncf2: NormalizedCoprimeFactors, axis_rtol: float):
    r"""wno det(G2~ G1) exactly: (open-RHP zeros) - n2, or None with the zero on the axis."""
    A1, B1, C1, D1 = ncf1.right_graph_symbol()
    A2, B2, C2, D2 = ncf2.right_graph_symbol()
    n1, n2 = A1.shape[0], A2.shape[0]
    # G2~(s) = G2(-s)^T = (-A2^T, C2^T, -B2^T, D2^T); H = G2~ G1 in series
    AH = np.block([[A1, np.zeros((n1, n2))], [C2.T @ C1, -A2.T]])
    BH = np.vstack([B1, C2.T @ D1])
    CH = np.hstack([D2.T @ C1, -B2.T])
    DH = D2.T @ D1
    if np.linalg.svd(DH, compute_uv=False)[-1] <= axis_rtol:
        return None, None
    zeros = np.linalg.eigvals(AH - BH @ np.linalg.solve(DH, CH))
    on_axis = np.abs(zeros.real) <= axis_rtol * np.maximum(1.0, np.abs(zeros))
    if on_axis.any():
        return None, zeros[on_axis]
    return int(np.count_nonzero(zeros.real > 0)) - n2, None


def _seed_frequencies(*systems) -> np.ndarray:
    """Log grid plus dense clusters around every pole/zero frequency of the given realizations."""
    points = []
    roots = []
    for A, B, C, D in systems:
        roots.append(np.linalg.eigvals(A))
        try:  # transmission zeros (SLICOT AB08ND) only seed the grid: a failure costs no correctness
            import control

            roots.append(np.asarray(control.ss(A, B, C, D).zeros()))
        except (ValueError, np.linalg.LinAlgError, ArithmeticError):
            pass
    roots = np.concatenate(roots) if roots else np.zeros(0)
    roots = roots[np.isfinite(roots)]
    magnitudes = np.abs(roots)
    positive = magnitudes[magnitudes > 0]
    low = max(positive.min() / 100.0, 1e-8) if positive.size else 1e-3
    high = min(positive.max() * 100.0, 1e12) if positive.size else 1e3
    points.append(np.geomspace(low, high, 400))
    offsets = np.concatenate([-np.geomspace(1e-3, 30.0, 24)[::-1], [0.0], np.geomspace(1e-3, 30.0, 24)])
    for root, magnitude in zip(roots, magnitudes):
        if magnitude == 0:
            continue
        centre = abs(root.imag) if abs(root.imag) > 0 else magnitude
        zeta = max(abs(root.real) / magnitude, 1e-9)
        points.append(centre * (1.0 + zeta * offsets))
        points.append(magnitude * (1.0 + zeta * offsets))
    grid = np.concatenate(points)
    grid = np.unique(grid[grid > 0])
    return np.concatenate([[0.0], grid])


def _supremum(pair: _Pair, grid: np.ndarray) -> tuple[float, float]:
    """sup κ over [0, inf]: the grid, ω = inf, and each local grid maximum refined."""
    values = pair.kappa(grid)
    best_value, best_omega = float(pair.kappa([np.inf])[0]), float("inf")
    candidates = [
        i
        for i in range(grid.size)
        if (i == 0 or values[i] >= values[i - 1]) and (i == grid.size - 1 or values[i] >= values[i + 1])
    ]
    candidates = sorted(candidates, key=lambda i: -values[i])[:100]  # the 100 highest local maxima
    for i in candidates:
        omega, value = float(grid[i]), float(values[i])
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
        if hi > lo:
            # in t = (ω - lo) / (hi - lo): the bounded search's relative tolerance sqrt(eps) |x| then
            # applies to t in [0, 1], i.e. sqrt(eps) (hi - lo) in ω, not sqrt(eps) ω (too coarse for a
            # peak of relative width 1e-6)
            res = minimize_scalar(
                lambda t: -float(pair.kappa([lo + t * (hi - lo)])[0]),
                bounds=(0.0, 1.0),
                method="bounded",
                options={"xatol": 1e-12},
            )
            if -res.fun > value:
                omega, value = float(lo + res.x * (hi - lo)), float(-res.fun)
        if value > best_value:
            best_value, best_omega = value, omega
    return min(best_value, 1.0), best_omega


def nu_gap(P1: Any, P2: Any, *, axis_rtol: float = AXIS_RTOL) -> NuGapResult:
    r"""Vinnicombe's ν-gap :math:`\delta_\nu(P_1, P_2)` between two continuous-time plants.

    Parameters
    ----------
    P1, P2 : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Plants with the same numbers of outputs and inputs; any pole location (rigid-body and
        undamped poles on the axis included), each stabilizable and detectable.
    axis_rtol : float, optional
        A zero :math:`z` of :math:`\det G_2^\sim G_1` with :math:`|\mathrm{Re}\, z| \le`
        ``axis_rtol * max(1, |z|)`` counts as on the axis: the winding number is then not decided
        (``winding_condition = None``, value 1). Also the tolerance of the pole counts η, η̄.

    Returns
    -------
    NuGapResult

    Raises
    ------
    DimensionError
        Plants of different sizes.
    StabilityError
        A plant that is not stabilizable or not detectable (no normalized coprime factorization).
    FlexredTypeError, FlexredValueError
        Bad arguments (as :func:`flexred.reduction._validation.system_arrays`), ``axis_rtol`` not in [0, 1).

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.algorithms.gap import nu_gap
    >>> result = nu_gap(control.tf([1.0], [1.0, 0.0]), control.tf([1.0], [1.0, 0.1]))   # 1/s, 1/(s + 0.1)
    >>> round(result.value, 6), result.frequency, result.winding_condition    # 0.1 / sqrt(1.01) at ω = 0
    (0.099504, 0.0, True)
    """
    if isinstance(axis_rtol, bool) or not isinstance(axis_rtol, numbers.Real) or not 0 <= axis_rtol < 1:
        raise FlexredValueError(f"axis_rtol must be a number in [0, 1), got axis_rtol={axis_rtol!r}")
    pair, ncf1, ncf2 = _pair(P1, P2)
    grid = _seed_frequencies((ncf1.A, ncf1.B, ncf1.C, ncf1.D), (ncf2.A, ncf2.B, ncf2.C, ncf2.D))
    sup, omega = _supremum(pair, grid)
    eta_1 = _count(np.linalg.eigvals(ncf1.A), closed=False, rtol=axis_rtol)
    eta_bar_2 = _count(np.linalg.eigvals(ncf2.A), closed=True, rtol=axis_rtol)
    wno_graph, axis_zeros = _graph_winding(ncf1, ncf2, axis_rtol)
    if wno_graph is None:
        where = (
            "at ω = inf (det(I + D2ᵀ D1) = 0)"
            if axis_zeros is None
            else f"at ω = {', '.join(f'{abs(z.imag):.6g}' for z in axis_zeros[:4])} rad/s"
        )
        return NuGapResult(
            1.0,
            omega,
            sup,
            None,
            None,
            eta_1,
            eta_bar_2,
            f"det(I + P2* P1) vanishes on the imaginary axis to the tolerance axis_rtol={axis_rtol:g} "
            f"{where}: the chordal distance reaches 1 there and the winding number cannot be decided; "
            "delta_nu = 1 is reported (an upper bound)",
        )
    winding_number = wno_graph + eta_bar_2 - eta_1
    if wno_graph != 0:
        return NuGapResult(
            1.0,
            omega,
            sup,
            False,
            winding_number,
            eta_1,
            eta_bar_2,
            f"winding condition fails: wno det(I + P2~ P1) + eta(P1) - eta_bar(P2) = {winding_number} "
            f"+ {eta_1} - {eta_bar_2} = {wno_graph} != 0, so delta_nu = 1 (sup chordal distance "
            f"{sup:.6g} at ω = {omega:.6g} rad/s)",
        )
    return NuGapResult(
        sup,
        omega,
        sup,
        True,
        winding_number,
        eta_1,
        eta_bar_2,
        f"winding condition holds (wno {winding_number} + eta(P1) {eta_1} - eta_bar(P2) {eta_bar_2} = 0): "
        f"delta_nu = sup chordal distance = {sup:.6g} at ω = {omega:.6g} rad/s",
    )


@dataclass(frozen=True)
class StabilityMargin:
    r"""The generalized stability margin :math:`b(P, K)` of a positive-feedback loop.

    Attributes
    ----------
    value : float
        :math:`b(P, K)` in [0, 1]; 0 when the loop is not internally stable.
    frequency : float
        Frequency [rad/s] where :math:`\|[I; K](I - PK)^{-1}[I\ P]\|` peaks (NaN when unstable).
    internally_stable : bool
    max_real_pole : float
        Largest real part [1/s] of the closed-loop poles.
    reason : str
    """

    value: float
    frequency: float
    internally_stable: bool
    max_real_pole: float
    reason: str


def _four_block(P, K):
    """Closed loop (A, B, C, D) from (w1, w2) to (e, v): e = w1 + P(w2 + v), v = K e."""
    Ap, Bp, Cp, Dp = P
    Ak, Bk, Ck, Dk = K
    n_p, m = Bp.shape
    p = Cp.shape[0]
    n_k = Ak.shape[0]
    well_posed = np.eye(p) - Dp @ Dk
    if np.linalg.svd(well_posed, compute_uv=False)[-1] < 1e-12:
        raise FlexredValueError("the loop is not well posed: I - D_P D_K is singular (allowed: invertible)")
    E = np.linalg.inv(well_posed)
    # stacked signal s = [xp; xk; w1; w2]
    N = n_p + n_k + p + m
    sel_xp = np.eye(N)[:n_p]
    sel_xk = np.eye(N)[n_p : n_p + n_k]
    sel_w1 = np.eye(N)[n_p + n_k : n_p + n_k + p]
    sel_w2 = np.eye(N)[n_p + n_k + p :]
    e = E @ (Cp @ sel_xp + Dp @ Ck @ sel_xk + sel_w1 + Dp @ sel_w2)
    v = Ck @ sel_xk + Dk @ e
    u = sel_w2 + v
    dx = np.vstack([Ap @ sel_xp + Bp @ u, Ak @ sel_xk + Bk @ e])
    out = np.vstack([e, v])
    n = n_p + n_k
    return dx[:, :n], dx[:, n:], out[:, :n], out[:, n:]


def stability_margin(P: Any, K: Any) -> StabilityMargin:
    r"""The generalized stability margin :math:`b(P, K) = \|[I; K](I - PK)^{-1}[I\ P]\|_\infty^{-1}`.

    Positive feedback ``u = K y`` (module docstring); 0 when the loop is not internally stable.
    The H∞ norm is SLICOT ``AB13DD`` (``control.linfnorm``).

    Parameters
    ----------
    P : control.StateSpace, control.TransferFunction, SecondOrderModel or tuple (A, B, C, D)
        Plant, p outputs, m inputs.
    K : control.StateSpace, control.TransferFunction, Controller, tuple (A, B, C, D) or ndarray
        Continuous-time controller (a real matrix or a system without states: a static gain), m outputs, p inputs (for a :class:`Controller`, its signals must
        be the plant's in order; its ``dt`` must be None).

    Returns
    -------
    StabilityMargin

    Raises
    ------
    DimensionError
        ``K`` not of size m x p.
    FlexredValueError
        Ill-posed loop (``I - D_P D_K`` singular), discrete-time controller.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.algorithms.gap import stability_margin
    >>> b = stability_margin(control.tf([1.0], [1.0, 0.0]), control.tf([-1.0], [1.0]))   # 1/s, u = -y
    >>> round(b.value, 9), b.internally_stable      # 1/sqrt(2) = b_opt(1/s)
    (0.707106781, True)
    """
    import control

    plant = _plant_arrays(P, "P")
    controller = _plant_arrays(K, "K", static=True)
    p, m = plant[3].shape
    if controller[3].shape != (m, p):
        raise DimensionError(
            f"K must have {m} outputs (the plant's inputs) and {p} inputs (the plant's outputs), "
            f"got {controller[3].shape[0]} outputs and {controller[3].shape[1]} inputs"
        )
    A, B, C, D = _four_block(plant, controller)
    poles = np.linalg.eigvals(A) if A.size else np.zeros(0)
    max_real = float(poles.real.max()) if poles.size else -np.inf
    if poles.size and max_real >= -STABLE_RTOL * max(1.0, np.linalg.norm(A, 1)):
        return StabilityMargin(
            0.0,
            float("nan"),
            False,
            max_real,
            f"the loop is not internally stable (closed-loop pole with Re = {max_real:.6g} >= 0): b = 0",
        )
    if A.size:
        gain, fpeak = control.linfnorm(control.ss(A, B, C, D), tol=1e-10)
        gain, fpeak = float(gain), float(fpeak)
    else:
        gain, fpeak = float(np.linalg.svd(D, compute_uv=False)[0]), 0.0
    value = 1.0 / gain
    return StabilityMargin(
        value,
        fpeak,
        True,
        max_real,
        f"internally stable; b(P, K) = 1/{gain:.6g} = {value:.6g}, worst at ω = {fpeak:.6g} rad/s",
    )
