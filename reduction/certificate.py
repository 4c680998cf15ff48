r"""Rigorous bounds on the step and impulse response error of a reduced model over ``[0, T]``.

The shifted-BT bound :math:`2\sum_{k>r}\sigma_k` holds for :math:`\sup_\omega\|E(a+j\omega)\|`,
i.e. on the line ``Re s = a``, and says nothing direct about the time responses of the
marginally stable (or, for the report's models, unstable) systems on a finite horizon. This
module bounds the time responses themselves.

Derivation
----------
Let :math:`E(s) = G(s) - G_r(s)` with realization

.. math::

    A_e = \begin{bmatrix} A & 0 \\ 0 & A_r \end{bmatrix},\quad
    B_e = \begin{bmatrix} B \\ B_r \end{bmatrix},\quad
    C_e = [\,C \;\; -C_r\,],\quad D_e = D - D_r,

and, per output ``i`` and input ``j``, :math:`b = B_e e_j`, :math:`c = e_i^T C_e`. The impulse
response error is :math:`e(t) = c\,e^{A_e t} b` (plus :math:`D_{e,ij}\,\delta(t)`), the step
response error :math:`s(t) = D_{e,ij} + \int_0^t e(\tau)\,d\tau`. Choose a weight
:math:`a > \max(0, \max \operatorname{Re}\lambda(A_e))`, so :math:`\hat A = A_e - aI` is
asymptotically stable (this covers rigid-body Jordan blocks at 0 as well as right-half-plane
poles of a reduced model), and write :math:`\hat f(t) = f(t) e^{-at}`.

**Lyapunov norms.** With :math:`\hat A P + P \hat A^T + b b^T = 0`,

.. math::

    \|\hat e\|_{L_2(0,\infty)}^2 = c P c^T, \qquad
    \|\hat e'\|_{L_2}^2 = c \hat A P \hat A^T c^T, \qquad
    \|(e')\hat{}\,\|_{L_2}^2 = c A_e P A_e^T c^T,

because :math:`\hat e(t) = c e^{\hat A t} b`, :math:`\hat e'(t) = c\hat A e^{\hat A t} b` and
:math:`e'(t)e^{-at} = c A_e e^{\hat A t} b`.

**(S1) step error, Cauchy–Schwarz.** For :math:`0 \le t \le T`,

.. math::

    |s(t) - D_{e,ij}| = \Big|\int_0^t e^{a\tau}\,\hat e(\tau)\,d\tau\Big|
    \le \Big(\int_0^t e^{2a\tau} d\tau\Big)^{1/2} \|\hat e\|_{L_2(0,t)}
    \le \sqrt{\tfrac{e^{2aT}-1}{2a}}\; \sqrt{c P c^T}.

**(S2) step error, pointwise.** The step error is the free response of the augmented system
:math:`F = \begin{bmatrix} A_e & b \\ 0 & 0\end{bmatrix}`, :math:`x_0 = e_{N+1}`,
:math:`h = [\,c \;\; D_{e,ij}\,]`: :math:`s(t) = h e^{F t} x_0`. With :math:`\hat F = F - aI`
(stable for the same ``a``) and :math:`\hat F X + X \hat F^T + x_0 x_0^T = 0`, the function
:math:`\hat s = s e^{-at}` tends to 0, so for every ``t``

.. math::

    \hat s(t)^2 = -2\int_t^\infty \hat s\,\hat s'\,d\tau \le 2\,\|\hat s\|_{L_2}\,\|\hat s'\|_{L_2}
    \;\Rightarrow\;
    |s(t)| \le e^{aT}\sqrt{2\sqrt{h X h^T}\,\sqrt{h \hat F X \hat F^T h^T}},\quad t \le T.

**(I1), (I2) impulse error** (its regular part, :math:`t > 0`): the same two arguments applied
to :math:`e(t) = e(0) + \int_0^t e'`, and to :math:`\hat e`:

.. math::

    |e(t)| \le |c b| + \sqrt{\tfrac{e^{2aT}-1}{2a}}\sqrt{c A_e P A_e^T c^T}, \qquad
    |e(t)| \le e^{aT}\sqrt{2\sqrt{c P c^T}\sqrt{c \hat A P \hat A^T c^T}} .

Every line holds for every admissible ``a``; the certificate is the minimum over the two
routes and over a grid of weights ``a`` (a minimum of valid bounds is valid), separately per
channel. The floating-point evaluation is protected by adding
:math:`64 N \varepsilon \|c\|^2 \|P\|_2` to each computed quadratic form (``N`` states).
The bounds grow with ``T`` like :math:`e^{aT}/\sqrt a` (optimum near :math:`a \approx 1/(2T)`
for marginally stable error systems, later for unstable ones), so double poles at 0 that
do not cancel, or right-half-plane poles of a reduced model, are reflected by the bound
instead of invalidating it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from models.errors import FlexredValueError
from reduction._validation import check_positive_real, system_arrays
from reduction.result import read_only

__all__ = [
    "HorizonCertificate",
    "horizon_certificate",
    "error_system",
    "certified_shift",
    "certified_order",
    "CertifiedChoice",
]

_EPS = np.finfo(float).eps


@dataclass(frozen=True, eq=False)
class HorizonCertificate:
    """Certified bounds on the response errors of a reduced model on ``[0, horizon]``.

    Attributes
    ----------
    horizon : float
        ``T`` (s, or the model's time unit).
    step_bound : ndarray, shape (p, m)
        Upper bound of :math:`\\sup_{0\\le t\\le T} |s_{ij}(t)|`, step response error of channel
        (output i, input j), in output units per input unit.
    impulse_bound : ndarray, shape (p, m)
        Upper bound of :math:`\\sup_{0<t\\le T} |e_{ij}(t)|` (regular part of the impulse
        response error; a feedthrough difference adds :math:`D_{e,ij}\\delta(t)` on top).
    step_weight, impulse_weight : ndarray, shape (p, m)
        The weight ``a`` (1/time) at which each bound was attained.
    feedthrough_difference : ndarray, shape (p, m)
        :math:`D - D_r`.
    """

    horizon: float
    step_bound: np.ndarray
    impulse_bound: np.ndarray
    step_weight: np.ndarray
    impulse_weight: np.ndarray
    feedthrough_difference: np.ndarray

    def __post_init__(self) -> None:
        for name in ("step_bound", "impulse_bound", "step_weight", "impulse_weight", "feedthrough_difference"):
            object.__setattr__(self, name, read_only(getattr(self, name)))

    @property
    def step(self) -> float:
        """Bound on the largest step response error over all channels and ``[0, T]``."""
        return float(self.step_bound.max())

    @property
    def impulse(self) -> float:
        """Bound on the largest impulse response error (regular part) over all channels and ``(0, T]``."""
        return float(self.impulse_bound.max())


def error_system(full, reduced) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Realization ``(A_e, B_e, C_e, D_e)`` of ``G - G_r`` (block diagonal ``A_e``).

    Raises
    ------
    DimensionError
        If the input or output counts differ.
    """
    from models.errors import DimensionError

    A, B, C, D = system_arrays(full, "full")
    Ar, Br, Cr, Dr = system_arrays(reduced, "reduced")
    if B.shape[1] != Br.shape[1] or C.shape[0] != Cr.shape[0]:
        raise DimensionError(
            f"reduced: has {Cr.shape[0]} outputs and {Br.shape[1]} inputs, full has {C.shape[0]} and {B.shape[1]}"
        )
    return sla.block_diag(A, Ar), np.vstack([B, Br]), np.hstack([C, -Cr]), D - Dr


def _quad(c: np.ndarray, P: np.ndarray) -> float:
    """``c P cᵀ`` plus a round-off allowance (never negative)."""
    value = float(c @ P @ c)
    allowance = 64.0 * P.shape[0] * _EPS * float(c @ c) * float(np.linalg.norm(P, 2))
    return max(value, 0.0) + allowance


def _default_weights(abscissa: float, horizon: float, rho: float) -> np.ndarray:
    base = max(abscissa, 0.0)
    offsets = np.logspace(-3.0, 2.0, 41) / horizon
    offsets = np.maximum(offsets, 1e-9 * max(rho, 1.0) + 1e-12)
    return base + offsets


def horizon_certificate(full, reduced, horizon: float, *, weights=None) -> HorizonCertificate:
    """Certified step and impulse response error bounds of ``reduced`` against ``full`` on ``[0, T]``.

    See the module docstring for the derivation (routes S1, S2, I1, I2).

    Parameters
    ----------
    full, reduced : control.StateSpace, SecondOrderModel, ReductionResult or (A, B, C, D)
        Continuous-time models with the same inputs and outputs; any pole locations.
    horizon : float
        ``T > 0``.
    weights : array_like, optional
        Candidate weights ``a``; those not exceeding the spectral abscissa of the error system
        (plus a margin) are dropped. Default: ``max(0, abscissa) + logspace(-3, 2, 41) / T``.

    Returns
    -------
    HorizonCertificate

    Raises
    ------
    FlexredValueError
        ``horizon <= 0``, or no admissible weight.

    Examples
    --------
    >>> import control
    >>> full = control.ss([[0, 1], [-4, 0]], [[0], [1]], [[1, 0]], 0)
    >>> reduced = control.ss([[0.0]], [[0.0]], [[0.0]], 0.25)   # DC gain only
    >>> cert = horizon_certificate(full, reduced, 10.0)
    >>> bool(0.25 <= cert.step <= 2.0)   # true error: |cos(2t)| / 4 <= 0.25
    True
    """
    horizon = check_positive_real(horizon, "horizon")
    A_e, B_e, C_e, D_e = error_system(full, reduced)
    N = A_e.shape[0]
    p, m = D_e.shape
    eigenvalues = np.linalg.eigvals(A_e) if N else np.zeros(0)
    rho = float(np.abs(eigenvalues).max()) if N else 0.0
    abscissa = float(eigenvalues.real.max()) if N else 0.0
    margin = 1e-9 * max(rho, 1.0)
    if weights is None:
        weights = _default_weights(abscissa, horizon, rho)
    weights = np.asarray(weights, dtype=float).ravel()
    weights = weights[weights > max(abscissa, 0.0) + margin]
    if weights.size == 0:
        raise FlexredValueError(
            f"weights: none exceeds the spectral abscissa {abscissa:.6g} of the error system (+{margin:.3g})"
        )
    step = np.full((p, m), np.inf)
    impulse = np.full((p, m), np.inf)
    step_weight = np.full((p, m), np.nan)
    impulse_weight = np.full((p, m), np.nan)
    identity = np.eye(N)
    for a in weights:
        growth = np.sqrt(np.expm1(2 * a * horizon) / (2 * a))  # sqrt((e^{2aT} - 1) / 2a)
        exp_aT = np.exp(a * horizon)
        A_hat = A_e - a * identity
        for j in range(m):
            b = B_e[:, j]
            if N:
                P = sla.solve_continuous_lyapunov(A_hat, -np.outer(b, b))
                P = (P + P.T) / 2
            F_hat = np.zeros((N + 1, N + 1))
            F_hat[:N, :N] = A_hat
            F_hat[:N, N] = b
            F_hat[N, N] = -a
            x0 = np.zeros(N + 1)
            x0[N] = 1.0
            X = sla.solve_continuous_lyapunov(F_hat, -np.outer(x0, x0))
            X = (X + X.T) / 2
            for i in range(p):
                c = C_e[i]
                d = D_e[i, j]
                # step, S1 and S2
                s1 = abs(d) + growth * np.sqrt(_quad(c, P)) if N else abs(d)
                h = np.append(c, d)
                s2 = exp_aT * np.sqrt(2.0 * np.sqrt(_quad(h, X)) * np.sqrt(_quad(h @ F_hat, X)))
                s_best = min(s1, s2)
                if s_best < step[i, j]:
                    step[i, j], step_weight[i, j] = s_best, a
                # impulse (regular part), I1 and I2
                if N:
                    i1 = abs(float(c @ b)) + growth * np.sqrt(_quad(c @ A_e, P))
                    i2 = exp_aT * np.sqrt(2.0 * np.sqrt(_quad(c, P)) * np.sqrt(_quad(c @ A_hat, P)))
                    i_best = min(i1, i2)
                else:
                    i_best = 0.0
                if i_best < impulse[i, j]:
                    impulse[i, j], impulse_weight[i, j] = i_best, a
    return HorizonCertificate(
        horizon=horizon, step_bound=step, impulse_bound=impulse, step_weight=step_weight,
        impulse_weight=impulse_weight, feedthrough_difference=D_e,
    )


@dataclass(frozen=True, eq=False)
class CertifiedChoice:
    """The reduction with the smallest certified step error bound among the candidates.

    Attributes
    ----------
    result : ReductionResult
        The chosen reduction.
    certificate : HorizonCertificate
        Its certificate on the horizon.
    candidates : tuple of (shift, order, bound or None, error message or None)
        Every candidate tried, in order (``bound`` = certified step bound).
    """

    result: object
    certificate: HorizonCertificate
    candidates: tuple


def certified_shift(sys, order: int, horizon: float, *, method: str = "shifted_bt", shifts=None,
                    **options) -> CertifiedChoice:
    """Choose the reduction shift ``a`` that minimizes the certified long-horizon step error bound.

    Parameters
    ----------
    sys : model accepted by the method
    order : int
    horizon : float
        ``T > 0``.
    method : str
        Name in :data:`reduction.methods.METHODS`.
    shifts : array_like, optional
        Candidate shifts; default ``logspace(-3, 1, 13) * max(1, ω_1)`` with ``ω_1`` the
        smallest nonzero pole modulus.
    **options
        Passed to the method.

    Raises
    ------
    FlexredValueError
        If no candidate shift gives a reduced model (the messages of the failures are listed).
    """
    from reduction.methods import METHODS

    if method not in METHODS:
        raise FlexredValueError(f"method: unknown {method!r} (allowed: {', '.join(sorted(METHODS))})")
    horizon = check_positive_real(horizon, "horizon")
    A, *_ = system_arrays(sys)
    if shifts is None:
        moduli = np.abs(np.linalg.eigvals(A))
        nonzero = moduli[moduli > 1e-6 * max(moduli.max(), 1.0)]
        scale = float(nonzero.min()) if nonzero.size else 1.0
        shifts = np.logspace(-3, 1, 13) * max(1.0, scale)
    full = sys
    best = None
    candidates = []
    for shift in np.asarray(shifts, dtype=float).ravel():
        try:
            result = METHODS[method](sys, order, float(shift), **options)
            cert = horizon_certificate(full, result.reduced, horizon)
        except (FlexredValueError, np.linalg.LinAlgError) as exc:
            candidates.append((float(shift), int(order), None, str(exc)))
            continue
        candidates.append((float(shift), int(order), cert.step, None))
        if best is None or cert.step < best[1].step:
            best = (result, cert)
    if best is None:
        raise FlexredValueError(
            f"shifts: no candidate shift gives an order-{order} model with {method}: "
            + "; ".join(f"a={s:.3g}: {msg}" for s, _, _, msg in candidates)
        )
    return CertifiedChoice(result=best[0], certificate=best[1], candidates=tuple(candidates))


def certified_order(sys, tolerance: float, horizon: float, *, method: str = "rigid_modal", shifts=None,
                    orders=None, **options) -> CertifiedChoice:
    """Smallest order whose certified step error bound on ``[0, T]`` is at most ``tolerance``.

    For each order (ascending) the shift is chosen by :func:`certified_shift`; the first
    order whose best bound is ``<= tolerance`` is returned.

    Parameters
    ----------
    sys : model accepted by the method
    tolerance : float
        Absolute bound on :math:`\\max_{ij}\\sup_{t\\le T}|s_{ij}(t)|` (output units per input unit).
    horizon : float
    method : str
    shifts : array_like, optional
    orders : iterable of int, optional
        Default ``1 .. n - 1``.

    Raises
    ------
    FlexredValueError
        If no order reaches the tolerance (the best bound per order is listed).
    """
    tolerance = check_positive_real(tolerance, "tolerance")
    A, *_ = system_arrays(sys)
    orders = range(1, A.shape[0]) if orders is None else orders
    tried = []
    for order in orders:
        try:
            choice = certified_shift(sys, order, horizon, method=method, shifts=shifts, **options)
        except FlexredValueError as exc:
            tried.append(f"order {order}: {exc}")
            continue
        if choice.certificate.step <= tolerance:
            return choice
        tried.append(f"order {order}: bound {choice.certificate.step:.3g}")
    raise FlexredValueError(
        f"tolerance={tolerance:.3g}: no order of {method} is certified on [0, {horizon:g}] ({'; '.join(tried)})"
    )
