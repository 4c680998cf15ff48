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

**(S3), (I3) energy.** For any :math:`W \succ 0` with :math:`\hat F^T W + W \hat F \preceq 0`,
:math:`\hat x^T W \hat x` does not increase along :math:`\hat x' = \hat F \hat x`, and by
Cauchy–Schwarz in the ``W`` inner product :math:`|h\hat x| \le \sqrt{hW^{-1}h^T}\sqrt{\hat x^TW\hat x}`:

.. math::

    |s(t)| \le e^{aT}\sqrt{h W^{-1} h^T\; x_0^T W x_0},\qquad
    \hat F^T W + W\hat F = -(h^T h + \epsilon\|h\|^2 I),\ \epsilon > 0,

and the same with :math:`(\hat A, b, c)` for the impulse error. For an undamped error
oscillation this is tight (``W`` is its energy), where S1/S2 lose a factor
:math:`\sqrt{\omega T}`. It needs a realization without growing states whose outputs cancel,
so the error system is also split (real Schur form + Sylvester equation, an exact similarity)
into its eigenvalue cluster at 0 (the rigid-body blocks of ``G`` and ``G_r``, whose outputs
cancel when the rigid modes are kept exactly) and the rest, and the per-channel bounds of the
two parts are added; the smaller of the split and the unsplit bound is kept.

Every line holds for every admissible ``a``; the certificate is the minimum over the routes
and over a grid of weights ``a`` (a minimum of valid bounds is valid), separately per channel.

**Floating point.** Lyapunov solutions are only approximate (badly so for tiny ``a`` and
Jordan blocks), so none is trusted: with the residual norm ``r`` of the computed
:math:`\tilde P` (its own rounding included) and :math:`P_I` computed for the right-hand side
``I`` (residual :math:`r_I < 1/2`), monotonicity of the inverse Lyapunov operator gives
:math:`|v(\tilde P - P)v^T| \le r\, vP_Iv^T/(1 - r_I)`, which is added (plus
:math:`64N\varepsilon\|v\|^2\|\tilde P\|` for the quadratic form); for S3/I3 the computed
``W`` is used only if its residual proves :math:`\hat F^T W + W\hat F \preceq 0` exactly
(:math:`r_h + \epsilon\|h\|^2 r_I \le \epsilon\|h\|^2`). The check :math:`P_I \succ 0` with
:math:`\hat A P_I + P_I \hat A^T = -I + R`, :math:`\|R\| \le r_I < 1/2` also proves (Lyapunov's
theorem) that :math:`\hat A` is stable, so a weight below the true abscissa (a pole whose
computed real part is too small) is rejected rather than trusted. Weights failing the checks are skipped.
The split at the zero cluster uses a computed Schur form and Sylvester solution; their rounding
(backward error :math:`O(\varepsilon\|A_e\|)`, amplified by :math:`\|X\| \le 10^8`) is not
accounted for. This is the one step that is not verified; the tests compare the result with exactly
sampled errors.
The bounds grow with ``T`` like :math:`e^{aT}/\sqrt a` (optimum near :math:`a \approx 1/(2T)`
for marginally stable error systems, later for unstable ones), so double poles at 0 that
do not cancel, or right-half-plane poles of a reduced model, are reflected by the bound
instead of invalidating it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.errors import FlexredValueError
from flexred.reduction._validation import check_positive_real, system_arrays
from flexred.reduction.result import read_only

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
    from flexred.errors import DimensionError

    A, B, C, D = system_arrays(full, "full")
    Ar, Br, Cr, Dr = system_arrays(reduced, "reduced")
    if B.shape[1] != Br.shape[1] or C.shape[0] != Cr.shape[0]:
        raise DimensionError(
            f"reduced: has {Cr.shape[0]} outputs and {Br.shape[1]} inputs, full has {C.shape[0]} and {B.shape[1]}"
        )
    return sla.block_diag(A, Ar), np.vstack([B, Br]), np.hstack([C, -Cr]), D - Dr


#: relative regularizations ε / ‖h‖² tried by the energy route (S3, I3)
ENERGY_REGULARIZATIONS = (1e-4, 1e-7, 1e-10)


class _ShiftedLyapunov:
    """Lyapunov equations of ``A - aI`` for many shifts ``a`` from one real Schur form ``A = V S Vᵀ``.

    ``solve(a, Q)`` returns ``X`` with ``(A - aI) X + X (A - aI)ᵀ = -Q``; ``solve(a, Q, True)``
    the one with ``(A - aI)ᵀ X + X (A - aI) = -Q`` (LAPACK ``dtrsyl`` on ``S - aI``, which stays
    in Schur canonical form).
    """

    def __init__(self, A: np.ndarray) -> None:
        self.A = A
        self.S, self.V = sla.schur(A, output="real")
        self.identity = np.eye(A.shape[0])

    def solve_checked(self, a: float, Q: np.ndarray, transpose: bool = False) -> tuple[np.ndarray, float]:
        """``(X, r)``: the solution and an upper bound ``r`` of the 2-norm of its residual.

        ``r = ‖R‖_F + (n + 2) ε (2 ‖Â‖_F ‖X‖_F + ‖Q‖_F)`` covers the rounding in computing the
        residual ``R`` itself.
        """
        X = self.solve(a, Q, transpose)
        A_hat = self.A - a * self.identity
        R = (A_hat.T @ X + X @ A_hat + Q) if transpose else (A_hat @ X + X @ A_hat.T + Q)
        n = X.shape[0]
        fro = np.linalg.norm
        r = fro(R) + (n + 2) * _EPS * (2 * fro(A_hat) * fro(X) + fro(Q))
        return X, float(r)

    def solve(self, a: float, Q: np.ndarray, transpose: bool = False) -> np.ndarray:
        from scipy.linalg.lapack import dtrsyl

        Sa = self.S - a * self.identity
        rhs = -(self.V.T @ Q @ self.V)
        if transpose:
            x, scale, info = dtrsyl(Sa, Sa, rhs, trana="T", tranb="N", isgn=1)
        else:
            x, scale, info = dtrsyl(Sa, Sa, rhs, trana="N", tranb="T", isgn=1)
        if info < 0 or scale == 0.0:  # pragma: no cover - LAPACK argument errors
            raise np.linalg.LinAlgError(f"dtrsyl failed (info={info})")
        X = self.V @ (x / scale) @ self.V.T
        return (X + X.T) / 2


def _energy_bound(
    W_h: np.ndarray, r_h: float, W_identity: np.ndarray, r_identity: float, x0: np.ndarray, h: np.ndarray
) -> float:
    """``min_ε sqrt(h W⁻¹ hᵀ · x0ᵀ W x0)`` with ``W = W_h + ε‖h‖² W_I`` (route S3/I3).

    ``W_h`` and ``W_I`` are computed solutions of ``F̂ᵀ W + W F̂ = -hᵀh`` and ``= -I`` with
    residual norms at most ``r_h``, ``r_I``. Then ``F̂ᵀ W + W F̂ = -(hᵀh + ε‖h‖² I) + R`` with
    ``‖R‖ <= r_h + ε‖h‖² r_I``, so ``W`` is an exact Lyapunov function (``F̂ᵀW + WF̂ ⪯ 0``)
    whenever ``r_h + ε‖h‖² r_I <= ε‖h‖²``; only such ``ε`` are used, and only if ``W ≻ 0``.
    The rounding of the Cholesky solve is covered by the factor ``1 + 1e3 N ε_mach κ(W)``.
    Returns ``inf`` when no ``ε`` qualifies.
    """
    n = W_h.shape[0]
    scale = float(h @ h)
    if scale == 0.0:
        return 0.0
    best = np.inf
    for eta in ENERGY_REGULARIZATIONS:
        regularization = eta * scale
        if r_h + regularization * r_identity > regularization:
            continue
        W = W_h + regularization * W_identity
        w = np.linalg.eigvalsh(W)
        if w[0] <= 0.0:
            continue
        allowance = 1.0 + 1e3 * n * _EPS * (w[-1] / w[0])
        if allowance >= 2.0:
            continue
        try:
            factor = sla.cho_factor(W)
        except np.linalg.LinAlgError:
            continue
        value = float(h @ sla.cho_solve(factor, h)) * float(x0 @ W @ x0)
        if value >= 0.0:
            best = min(best, np.sqrt(value) * allowance)
    return best


class _GramianForm:
    """Upper bounds of ``v P vᵀ`` for the exact Gramian ``P`` from a computed one.

    With ``P̃`` computed (residual ``<= r``) and ``P_I`` computed for ``Q = I`` (residual
    ``<= r_I < 1/2``), monotonicity of the inverse Lyapunov operator of a stable ``Â`` gives
    ``|v (P̃ - P) vᵀ| <= r · v P_I,exact vᵀ <= r · v P_I vᵀ / (1 - r_I)``; the bound adds this
    and the rounding of the quadratic form. ``valid`` is False when the check fails (the
    weight is then skipped for the routes using ``P``).
    """

    def __init__(self, P: np.ndarray, r: float, P_identity: np.ndarray, r_identity: float) -> None:
        self.P, self.r, self.P_identity, self.r_identity = P, r, P_identity, r_identity
        self.valid = r_identity < 0.5 and np.linalg.eigvalsh(P_identity)[0] > 0.0
        self.norm = float(np.linalg.norm(P, 2))

    def quad(self, v: np.ndarray) -> float:
        if not self.valid:
            return np.inf
        value = float(v @ self.P @ v)
        correction = self.r * float(v @ self.P_identity @ v) / (1.0 - self.r_identity)
        allowance = 64.0 * self.P.shape[0] * _EPS * float(v @ v) * self.norm
        return max(value + correction, 0.0) + allowance


def _default_weights(abscissa: float, horizon: float, rho: float) -> np.ndarray:
    base = max(abscissa, 0.0)
    offsets = np.logspace(-4.0, 2.0, 25) / horizon
    offsets = np.maximum(offsets, 1e-9 * max(rho, 1.0) + 1e-12)
    return base + offsets


def horizon_certificate(full, reduced, horizon: float, *, weights=None, energy: bool = True) -> HorizonCertificate:
    """Certified step and impulse response error bounds of ``reduced`` against ``full`` on ``[0, T]``.

    See the module docstring for the derivation (routes S1-S3 for the step error, I1-I3 for
    the impulse error, each also on the split of the error system at its zero cluster).

    Parameters
    ----------
    full, reduced : control.StateSpace, SecondOrderModel, ReductionResult or (A, B, C, D)
        Continuous-time models with the same inputs and outputs; any pole locations.
    horizon : float
        ``T > 0``.
    weights : array_like, optional
        Candidate weights ``a``; those not exceeding the spectral abscissa of the error system
        (plus a margin) are dropped. Default: ``max(0, abscissa) + logspace(-4, 2, 25) / T``.
    energy : bool, optional
        Also use the energy routes S3/I3 (default; tighter for oscillating errors, 3 more
        Lyapunov solves per channel and weight).

    Returns
    -------
    HorizonCertificate
        Infinite bounds when the error system grows faster than ``e^{300 t / T}`` (a
        right-half-plane pole with ``Re λ · T > 300``).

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
    p, m = D_e.shape
    eigenvalues = np.linalg.eigvals(A_e)
    rho = float(np.abs(eigenvalues).max())
    abscissa = float(eigenvalues.real.max())
    margin = 1e-9 * max(rho, 1.0)
    if weights is None:
        weights = _default_weights(abscissa, horizon, rho)
    weights = np.asarray(weights, dtype=float).ravel()
    weights = weights[weights > max(abscissa, 0.0) + margin]
    if weights.size == 0:
        raise FlexredValueError(
            f"weights: none exceeds the spectral abscissa {abscissa:.6g} of the error system (+{margin:.3g})"
        )
    # e^{aT} beyond e^{MAX_EXPONENT} only gives astronomically large bounds (and overflows)
    weights = weights[weights * horizon <= MAX_EXPONENT]
    if weights.size == 0:
        infinite = np.full((p, m), np.inf)
        return HorizonCertificate(
            horizon=horizon,
            step_bound=infinite,
            impulse_bound=infinite,
            step_weight=np.full((p, m), np.nan),
            impulse_weight=np.full((p, m), np.nan),
            feedthrough_difference=D_e,
        )
    # the whole error realization, and (when it has a separated cluster at 0) the sum of the
    # bounds of its two block-diagonal parts; the smaller is taken per channel
    step, impulse, step_weight, impulse_weight = _route_bounds(A_e, B_e, C_e, D_e, horizon, weights, energy)
    parts = _split_zero_cluster(A_e, B_e, C_e, rho)
    if len(parts) == 2:
        (A0, B0, C0), (A1, B1, C1) = parts
        s0, i0, _, _ = _route_bounds(A0, B0, C0, np.zeros((p, m)), horizon, weights, energy)
        s1, i1, sw1, iw1 = _route_bounds(A1, B1, C1, D_e, horizon, weights, energy)
        better_s = s0 + s1 < step
        better_i = i0 + i1 < impulse
        step = np.where(better_s, s0 + s1, step)
        step_weight = np.where(better_s, sw1, step_weight)
        impulse = np.where(better_i, i0 + i1, impulse)
        impulse_weight = np.where(better_i, iw1, impulse_weight)
    return HorizonCertificate(
        horizon=horizon,
        step_bound=step,
        impulse_bound=impulse,
        step_weight=step_weight,
        impulse_weight=impulse_weight,
        feedthrough_difference=D_e,
    )


#: largest ``a T`` used; a reduced pole with ``Re λ · T`` above it gives infinite bounds
MAX_EXPONENT = 300.0

#: the zero cluster is split off when its radius is below ZERO_CLUSTER_RTOL ρ and the next eigenvalue
#: modulus above ZERO_CLUSTER_GAP times that radius
ZERO_CLUSTER_RTOL = 1e-6
ZERO_CLUSTER_GAP = 1e3


def _split_zero_cluster(A, B, C, rho):
    r"""Split ``(A, B, C)`` into the eigenvalue cluster at 0 and the rest (exact similarity, block diagonal).

    Ordered real Schur form (cluster first) and the Sylvester equation
    :math:`T_{11}X - XT_{22} = -T_{12}` give :math:`S^{-1} A S = T_{11} \oplus T_{22}`. Returns
    ``[(A, B, C)]`` unchanged when there is no well-separated cluster (or the transformation
    would be ill-conditioned, ``‖X‖ > 1e8``). The rigid-body parts of a full and a reduced model
    that cancel in ``G - G_r`` then meet in the small cluster part, where the Gramian-based routes
    see their (round-off sized) difference, while the energy route (S3) works on the rest.
    """
    moduli = np.sort(np.abs(np.linalg.eigvals(A)))
    radius = ZERO_CLUSTER_RTOL * max(rho, 1.0)
    k = int(np.count_nonzero(moduli <= radius))
    n = A.shape[0]
    if k == 0 or k == n or moduli[k] <= ZERO_CLUSTER_GAP * max(moduli[k - 1], 1e-300):
        if not (k and k < n and moduli[k - 1] == 0.0):
            return [(A, B, C)]
    T, Z, k_sorted = sla.schur(A, output="real", sort=lambda re, im: abs(complex(re, im)) <= radius)
    if k_sorted != k:
        return [(A, B, C)]
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = sla.solve_sylvester(T11, -T22, -T12)
    if not np.all(np.isfinite(X)) or np.abs(X).max() > 1e8:
        return [(A, B, C)]
    Bz = Z.T @ B
    Cz = C @ Z
    return [(T11, Bz[:k] - X @ Bz[k:], Cz[:, :k]), (T22, Bz[k:], Cz[:, k:] + Cz[:, :k] @ X)]


def _route_bounds(A_e, B_e, C_e, D_e, horizon, weights, energy):
    """Per-channel minimum over the weights and routes S1-S3 / I1-I3 for one realization."""
    N = A_e.shape[0]
    p, m = D_e.shape
    step = np.full((p, m), np.inf)
    impulse = np.full((p, m), np.inf)
    step_weight = np.full((p, m), np.nan)
    impulse_weight = np.full((p, m), np.nan)
    lyap_A = _ShiftedLyapunov(A_e)
    x0 = np.zeros(N + 1)
    x0[N] = 1.0
    for j in range(m):
        b = B_e[:, j]
        F = np.zeros((N + 1, N + 1))
        F[:N, :N] = A_e
        F[:N, N] = b
        lyap_F = _ShiftedLyapunov(F)
        for a in weights:
            growth = np.sqrt(np.expm1(2 * a * horizon) / (2 * a))  # sqrt((e^{2aT} - 1) / 2a)
            exp_aT = np.exp(a * horizon)
            A_hat = A_e - a * np.eye(N)
            F_hat = F - a * np.eye(N + 1)
            P = _GramianForm(*lyap_A.solve_checked(a, np.outer(b, b)), *lyap_A.solve_checked(a, np.eye(N)))
            X = _GramianForm(*lyap_F.solve_checked(a, np.outer(x0, x0)), *lyap_F.solve_checked(a, np.eye(N + 1)))
            if energy:
                WF_identity, rF_identity = lyap_F.solve_checked(a, np.eye(N + 1), transpose=True)
                WA_identity, rA_identity = lyap_A.solve_checked(a, np.eye(N), transpose=True)
            for i in range(p):
                c = C_e[i]
                d = D_e[i, j]
                h = np.append(c, d)
                # step: S1, S2, S3
                s1 = abs(d) + growth * np.sqrt(P.quad(c))
                s2 = exp_aT * np.sqrt(2.0 * np.sqrt(X.quad(h)) * np.sqrt(X.quad(h @ F_hat)))
                s3 = np.inf
                if energy:
                    W_h, r_h = lyap_F.solve_checked(a, np.outer(h, h), transpose=True)
                    s3 = exp_aT * _energy_bound(W_h, r_h, WF_identity, rF_identity, x0, h)
                s_best = min(s1, s2, s3)
                if s_best < step[i, j]:
                    step[i, j], step_weight[i, j] = s_best, a
                # impulse (regular part): I1, I2, I3
                i1 = abs(float(c @ b)) + growth * np.sqrt(P.quad(c @ A_e))
                i2 = exp_aT * np.sqrt(2.0 * np.sqrt(P.quad(c)) * np.sqrt(P.quad(c @ A_hat)))
                i3 = np.inf
                if energy:
                    W_c, r_c = lyap_A.solve_checked(a, np.outer(c, c), transpose=True)
                    i3 = exp_aT * _energy_bound(W_c, r_c, WA_identity, rA_identity, b, c)
                i_best = min(i1, i2, i3)
                if i_best < impulse[i, j]:
                    impulse[i, j], impulse_weight[i, j] = i_best, a
    return step, impulse, step_weight, impulse_weight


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


def certified_shift(
    sys, order: int, horizon: float, *, method: str = "shifted_bt", shifts=None, **options
) -> CertifiedChoice:
    """Choose the reduction shift ``a`` that minimizes the certified long-horizon step error bound.

    Parameters
    ----------
    sys : model accepted by the method
    order : int
    horizon : float
        ``T > 0``.
    method : str
        Name in :data:`flexred.reduction.reductors.methods.METHODS`.
    shifts : array_like, optional
        Candidate shifts; default ``logspace(-3, 1, 13) * max(1, ω_1)`` with ``ω_1`` the
        smallest nonzero pole modulus, together with ``logspace(-1, 1, 5) / T`` (on long horizons
        the bound's optimum lies near ``a ~ 1/T`` independently of ``ω_1``).
    **options
        Passed to the method.

    Raises
    ------
    FlexredValueError
        If no candidate shift gives a reduced model (the messages of the failures are listed).
    """
    from flexred.reduction.reductors.methods import METHODS

    if method not in METHODS:
        raise FlexredValueError(f"method: unknown {method!r} (allowed: {', '.join(sorted(METHODS))})")
    horizon = check_positive_real(horizon, "horizon")
    A, *_ = system_arrays(sys)
    if shifts is None:
        moduli = np.abs(np.linalg.eigvals(A))
        nonzero = moduli[moduli > 1e-6 * max(moduli.max(), 1.0)]
        scale = float(nonzero.min()) if nonzero.size else 1.0
        shifts = np.union1d(np.logspace(-3, 1, 13) * max(1.0, scale), np.logspace(-1, 1, 5) / horizon)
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
        # one line per distinct reason (usually the same for every shift, e.g. an odd order)
        reasons: dict[str, list[float]] = {}
        for s, _, _, msg in candidates:
            reasons.setdefault(msg, []).append(s)
        raise FlexredValueError(
            f"shifts: no candidate shift gives an order-{order} model with {method}: "
            + "; ".join(
                (
                    f"all {len(shifts_)} shifts"
                    if len(shifts_) == len(candidates)
                    else "a=" + ", ".join(f"{x:.3g}" for x in shifts_)
                )
                + f": {msg}"
                for msg, shifts_ in reasons.items()
            )
        )
    return CertifiedChoice(result=best[0], certificate=best[1], candidates=tuple(candidates))


def certified_order(
    sys, tolerance: float, horizon: float, *, method: str = "rigid_modal", shifts=None, orders=None, **options
) -> CertifiedChoice:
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
