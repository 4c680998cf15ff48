r"""Identification of the radial model's normalized parameters from Example 2's printed numbers.

The report prints no parameter values; it prints the transfer matrix ``NUM_ij / DEN`` of the
radial model (eq. 12) at ``θ2 = θ3 = 60°`` (:mod:`flexred.models.report.example2`). The radial model has
five normalized parameters (``j2, j3, m, l, k``), the print has 19 non-zero coefficients of 5
significant digits. This module finds the parameters for which **every** printed coefficient
is reproduced when rounded to its printed digits, and the range of each parameter over the set
of such parameter vectors.

Method (:func:`fit_to_printed_digits`)
--------------------------------------
1. Least squares in the relative coefficient error, in ``log`` of the (positive) unknowns, from
   the neutral start ``x = 1`` (the fit converges to the same point from any start tried, see
   ``tests/test_identify.py``).
2. Feasibility in *rounding units*: with :math:`h_i = \tfrac12 10^{e_i - d_i + 1}` half a unit in
   the last printed digit of coefficient :math:`c_i` (exponent :math:`e_i`, :math:`d_i` digits),
   a parameter vector reproduces the print iff :math:`|c_i(x) - c_i^{\rm printed}| \le h_i` for
   all :math:`i`. Linearizing :math:`c(x)` (the feasible set is tiny, relative size ~1e-5), the
   point of largest margin :math:`t` (:math:`|e_i| \le 1 - t`, a Chebyshev centre) is a linear
   program; it is iterated to convergence with the nonlinear :math:`c(x)`.
3. The range of each unknown is the min/max over the linearized feasible polytope (two linear
   programs each); the nonlinear rounding error at the end points of each range is recorded
   (``endpoint_errors``; ~1 within the linearization error).

The radial model (:func:`radial_matrices`), derived independently of :mod:`flexred.models.manipulator.symbolic`
-----------------------------------------------------------------------------------------------------
A planar two-link arm: massless Euler-Bernoulli links of lengths ``ℓ2, ℓ3``, a point mass ``m2`` at
joint 3 and ``m3`` at the tip, joint (rotor) inertias ``J2, J3`` entering as ``½ J_j θ̇_j²``
(eq. 6), link 3 clamped to the rotated tip of link 2. Coordinates
:math:`\bar q_r = [\theta_2,\ v_{y2}/\ell_3,\ \theta_3,\ (v_{y3} + \ell_3\varphi_{z2})/\ell_3]`.
The velocity of ``m2`` is :math:`\ell_3(\ell\dot\theta_2 + \dot{\bar v}_2)` along link 2's normal,
that of ``m3`` adds :math:`\ell_3(\dot\theta_2 + \dot\theta_3 + \dot{\bar v}_3)` along link 3's
normal (angle ``θ3`` between the normals), which gives exactly the printed :math:`\bar M_r`.
The strain energy (cantilever, tip deflection ``v``, tip slope ``φ``, ``K_b = EI/ℓ³``) is
:math:`2K_b(3v^2 - 3\ell v\varphi + \ell^2\varphi^2)`; the tip rotations ``φ_z2, φ_z3`` move no
mass and are condensed statically (minimizing ``U``), which gives, normalized by
:math:`K_{b3}\ell_3^2`, with :math:`\Delta_2 = 4k\ell^2 + 3`,

.. math::

    \bar K_r[2,2] = \frac{12k(k\ell^2 + 3)}{\Delta_2}, \quad
    \bar K_r[2,4] = \bar K_r[4,2] = -\frac{18k\ell}{\Delta_2}, \quad
    \bar K_r[4,4] = \frac{12k\ell^2}{\Delta_2},

and zeros in the rows and columns of ``θ2, θ3``. The print's ``12kℓ(kℓ+3)`` and ``-13kℓ`` are
errata (``docs/errata.md``, Example 2). Inputs are :math:`\bar\tau_2, \bar\tau_3` (columns 1 and 3
of the identity), outputs all four coordinates.

Examples
--------
>>> import numpy as np
>>> fit = identify_radial_parameters()
>>> [round(v, 4) for v in fit.x.tolist()]
[0.0373, 0.0134, 0.3846, 1.0, 1.0]
>>> bool(fit.max_error <= 1.0)          # every printed coefficient reproduced at 5 digits
True
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from flexred.arrays import read_only_copy
from flexred.errors import FlexredTypeError, FlexredValueError, ParameterError

__all__ = [
    "RADIAL_PARAMETER_NAMES",
    "RadialParameters",
    "RoundingFit",
    "radial_matrices",
    "radial_state_space",
    "radial_second_order",
    "second_order_transfer_coefficients",
    "state_space_transfer_coefficients",
    "half_units",
    "fit_to_printed_digits",
    "printed_full_model_data",
    "full_model_coefficients",
    "identify_radial_parameters",
]

#: Normalized parameters of the radial model (eq. 12), in this order.
RADIAL_PARAMETER_NAMES: tuple[str, ...] = ("j2", "j3", "m", "l", "k")


@dataclass(frozen=True)
class RadialParameters:
    """Normalized parameters of the radial model (report eq. 12), all dimensionless and > 0.

    Attributes
    ----------
    j2, j3 : float
        Joint inertias :math:`J_j / (m_3 \\ell_3^2)`.
    m : float
        Mass ratio :math:`m_2 / m_3`.
    l : float
        Length ratio :math:`\\ell_2 / \\ell_3`.
    k : float
        Bending stiffness ratio :math:`K_{b2} / K_{b3}` (``K_b = EI/ℓ³``).
    """

    j2: float
    j3: float
    m: float
    l: float  # noqa: E741 - the report's symbol
    k: float

    def __post_init__(self) -> None:
        for name in RADIAL_PARAMETER_NAMES:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise FlexredTypeError(f"{name}: got {value!r} of type {type(value).__name__}, expected a real number")
            if not np.isfinite(value) or value <= 0:
                raise ParameterError(f"{name}: got {value!r}, expected a finite number > 0")
            object.__setattr__(self, name, float(value))

    @classmethod
    def from_array(cls, values: Sequence[float]) -> "RadialParameters":
        """Build from ``[j2, j3, m, l, k]``."""
        values = np.asarray(values, dtype=float).ravel()
        if values.shape != (5,):
            raise FlexredValueError(f"values: got shape {values.shape}, expected (5,) = {RADIAL_PARAMETER_NAMES}")
        return cls(*values.tolist())

    def as_array(self) -> np.ndarray:
        """``[j2, j3, m, l, k]`` (5,)."""
        return np.array([getattr(self, n) for n in RADIAL_PARAMETER_NAMES])


def _check_angle(theta3, name: str = "theta3", unit: str = "rad") -> float:
    if isinstance(theta3, bool) or not isinstance(theta3, (int, float, np.floating, np.integer)):
        raise FlexredTypeError(f"{name}: got {theta3!r}, expected a real number [{unit}]")
    if not np.isfinite(theta3):
        raise FlexredValueError(f"{name}: got {theta3!r}, expected a finite angle [{unit}]")
    return float(theta3)


def radial_matrices(theta3: float, params: RadialParameters) -> tuple[np.ndarray, np.ndarray]:
    """Normalized mass and stiffness matrices of the radial model, independently derived.

    Parameters
    ----------
    theta3 : float
        Joint angle θ3 [rad] (the radial model does not depend on θ2).
    params : RadialParameters
        Normalized parameters.

    Returns
    -------
    M, K : numpy.ndarray, shape (4, 4)
        :math:`\\bar M_r` (symmetric positive definite) and :math:`\\bar K_r` (symmetric, rank 2),
        coordinates ``θ2, v̄_y2, θ3, v̄_y3``.

    Raises
    ------
    FlexredTypeError
        ``params`` not a :class:`RadialParameters`, ``theta3`` not a real number.
    FlexredValueError
        ``theta3`` not finite.
    """
    if not isinstance(params, RadialParameters):
        raise FlexredTypeError(f"params: got {type(params).__name__}, expected RadialParameters")
    c = np.cos(_check_angle(theta3))
    j2, j3, m, l, k = params.as_array()  # noqa: E741
    M = np.array(
        [
            [j2 + m * l**2 + l**2 + 1 + 2 * l * c, m * l + l + c, 1 + l * c, 1 + l * c],
            [m * l + l + c, m + 1, c, c],
            [1 + l * c, c, 1 + j3, 1],
            [1 + l * c, c, 1, 1],
        ]
    )
    delta2 = 4 * k * l**2 + 3
    K = np.zeros((4, 4))
    K[1, 1] = 12 * k * (k * l**2 + 3) / delta2
    K[1, 3] = K[3, 1] = -18 * k * l / delta2
    K[3, 3] = 12 * k * l**2 / delta2
    return M, K


#: Input matrix of the radial model: τ̄2 acts on θ2, τ̄3 on θ3.
RADIAL_B = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0], [0.0, 0.0]])
RADIAL_B.flags.writeable = False
#: Output matrix: all four coordinates.
RADIAL_C = np.eye(4)
RADIAL_C.flags.writeable = False


def radial_state_space(theta3: float, params: RadialParameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State-space realization ``x = [q; q']`` of the radial model (8 states, 2 inputs, 4 outputs).

    Parameters
    ----------
    theta3 : float
        Joint angle θ3 [rad].
    params : RadialParameters

    Returns
    -------
    A (8, 8), B (8, 2), C (4, 8) : numpy.ndarray
        ``A = [[0, I], [-M⁻¹K, 0]]``, ``B = [0; M⁻¹ B_r]``, ``C = [I, 0]`` (normalized time).
    """
    A, B, C, _ = radial_second_order(theta3, params).state_matrices()
    return A, B, C


def radial_second_order(theta3: float, params: RadialParameters):
    """The radial model as a :class:`flexred.models.second_order.SecondOrderModel` (named coordinates).

    Parameters
    ----------
    theta3 : float
        Joint angle θ3 [rad].
    params : RadialParameters

    Returns
    -------
    SecondOrderModel
        ``M, K`` of :func:`radial_matrices`, ``B`` = inputs ``taubar2, taubar3``, ``C = I`` (outputs
        ``theta2, vbar_y2, theta3, vbar_y3``, the names of :mod:`flexred.models.manipulator.condense`), normalized units.
    """
    from flexred.models.second_order import SecondOrderModel

    M, K = radial_matrices(theta3, params)
    names = ("theta2", "vbar_y2", "theta3", "vbar_y3")
    return SecondOrderModel(
        M=M, K=K, B=RADIAL_B, C=RADIAL_C, coordinates=names, inputs=("taubar2", "taubar3"), outputs=names
    )


def second_order_transfer_coefficients(M, K, B, C) -> tuple[np.ndarray, np.ndarray]:
    """Transfer matrix ``C (M s² + K)⁻¹ B`` as polynomial coefficients in ``s``.

    By Cramer's rule the numerators and ``det(M σ + K)`` are polynomials of degree ≤ n in
    ``σ = s²``; they are obtained exactly (up to rounding) by interpolation at n + 1 nodes.

    Parameters
    ----------
    M, K : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)

    Returns
    -------
    num : numpy.ndarray, shape (p, m, 2n + 1)
        Numerator coefficients, highest power of ``s`` first.
    den : numpy.ndarray, shape (2n + 1,)
        Monic denominator ``det(M s² + K) / det(M)``, highest power first.
    """
    M, K, B, C = (np.asarray(a, dtype=float) for a in (M, K, B, C))
    n = M.shape[0]
    scale = max(1.0, float(np.max(np.abs(np.linalg.eigvals(np.linalg.solve(M, K))))))
    nodes = -scale * np.cos(np.pi * (np.arange(n + 1) + 0.5) / (n + 1)) - 0.5 * scale
    dets = np.empty(n + 1)
    nums = np.empty((C.shape[0], B.shape[1], n + 1))
    for a, sigma in enumerate(nodes):
        S = M * sigma + K
        dets[a] = np.linalg.det(S)
        X = np.linalg.solve(S, B)  # C X = C adj(S) B / det(S)
        nums[:, :, a] = (C @ X) * dets[a]
    V = np.vander(nodes, n + 1)
    den_sigma = np.linalg.solve(V, dets)
    num_sigma = np.linalg.solve(V, nums.reshape(-1, n + 1).T).T.reshape(C.shape[0], B.shape[1], n + 1)
    lead = den_sigma[0]
    den = np.zeros(2 * n + 1)
    den[::2] = den_sigma / lead
    num = np.zeros((C.shape[0], B.shape[1], 2 * n + 1))
    num[:, :, ::2] = num_sigma / lead
    return num, den


def state_space_transfer_coefficients(A, B, C) -> tuple[np.ndarray, np.ndarray]:
    """Transfer matrix ``C (sI - A)⁻¹ B`` of a (small) realization as polynomial coefficients.

    Uses :math:`c^T (sI - A)^{-1} b = [\\det(sI - A + b c^T) - \\det(sI - A)] / \\det(sI - A)`.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)

    Returns
    -------
    num : numpy.ndarray, shape (p, m, n + 1)
        Numerators (leading entry 0), highest power first, aligned with ``den``.
    den : numpy.ndarray, shape (n + 1,)
        Monic characteristic polynomial of ``A``.
    """
    A, B, C = (np.asarray(a, dtype=float) for a in (A, B, C))
    den = np.real(np.poly(A))
    num = np.zeros((C.shape[0], B.shape[1], den.size))
    for i in range(C.shape[0]):
        for j in range(B.shape[1]):
            num[i, j] = np.real(np.poly(A - np.outer(B[:, j], C[i]))) - den
    num[:, :, 0] = 0.0
    return num, den


def half_units(printed: np.ndarray, digits: np.ndarray) -> np.ndarray:
    """Half a unit in the last printed digit of each printed value.

    Parameters
    ----------
    printed : array_like, shape (N,)
        Non-zero printed values.
    digits : array_like of int, shape (N,)
        Their numbers of significant digits.

    Returns
    -------
    numpy.ndarray, shape (N,)
        :math:`\\tfrac12 10^{\\lfloor \\log_{10}|c| \\rfloor - d + 1}`.
    """
    printed = np.asarray(printed, dtype=float)
    digits = np.asarray(digits, dtype=float)
    if np.any(printed == 0) or np.any(~np.isfinite(printed)):
        raise FlexredValueError("printed: every value must be finite and non-zero")
    return 0.5 * 10.0 ** (np.floor(np.log10(np.abs(printed))) - digits + 1)


@dataclass(frozen=True, eq=False)
class RoundingFit:
    """Unknowns that reproduce printed numbers at their printed digits, with their ranges.

    Attributes
    ----------
    names : tuple of str
        Names of the unknowns.
    x : numpy.ndarray, shape (q,)
        The Chebyshev centre of the feasible set (largest common rounding margin).
    lower, upper : numpy.ndarray, shape (q,)
        Range of each unknown over the (linearized) set of unknowns for which every printed value
        is reproduced at its digits.
    errors : numpy.ndarray, shape (N,)
        Signed rounding errors at ``x`` in half units of the last printed digit
        (``|errors| <= 1``: the value rounds to the print).
    margin : float
        ``1 - max |errors|`` at ``x``; > 0 means every value is reproduced.
    endpoint_errors : numpy.ndarray, shape (q, 2)
        ``max |errors|`` (nonlinear) at the parameter vectors realizing ``lower`` and ``upper``.
    least_squares_x : numpy.ndarray, shape (q,)
        The least-squares solution in relative error (step 1).
    labels : tuple of str
        A label for each printed value (e.g. ``"NUM_11 s^6"``).
    """

    names: tuple[str, ...]
    x: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    errors: np.ndarray
    margin: float
    endpoint_errors: np.ndarray
    least_squares_x: np.ndarray
    labels: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("x", "lower", "upper", "errors", "endpoint_errors", "least_squares_x"):
            object.__setattr__(self, name, read_only_copy(getattr(self, name)))

    @property
    def max_error(self) -> float:
        """``max |errors|`` at ``x`` (in half units of the last printed digit)."""
        return float(np.max(np.abs(self.errors)))

    def as_dict(self) -> dict[str, float]:
        """``{name: value}`` at the centre."""
        return dict(zip(self.names, self.x.tolist()))


def _linearize(fun, x, printed, h, rel_step):
    c0 = fun(x)
    e0 = (c0 - printed) / h
    J = np.empty((printed.size, x.size))
    for a in range(x.size):
        step = rel_step * abs(x[a])
        xp, xm = x.copy(), x.copy()
        xp[a] += step
        xm[a] -= step
        J[:, a] = (fun(xp) - fun(xm)) / (2 * step) * abs(x[a]) / h  # per relative change
    return e0, J


def fit_to_printed_digits(
    fun: Callable[[np.ndarray], np.ndarray],
    printed: np.ndarray,
    digits: np.ndarray,
    names: Sequence[str],
    x0: np.ndarray,
    *,
    labels: Sequence[str] = (),
    least_squares_first: bool = True,
    centre_iterations: int = 4,
    rel_step: float = 1e-8,
) -> RoundingFit:
    """Find positive unknowns ``x`` with ``fun(x)`` equal to ``printed`` at ``digits`` digits.

    Parameters
    ----------
    fun : callable
        ``fun(x: ndarray (q,)) -> ndarray (N,)``, the computed values of the printed numbers.
    printed : array_like, shape (N,)
        Non-zero printed values.
    digits : array_like of int, shape (N,)
        Their printed significant digits.
    names : sequence of str, length q
    x0 : array_like, shape (q,)
        Positive starting point.
    labels : sequence of str, optional
        Labels of the printed values (for reports).
    least_squares_first : bool, optional
        Run the least-squares step (1) from ``x0``; if False, ``x0`` must already be close.
    centre_iterations : int, optional
        Number of relinearizations of the Chebyshev-centre linear program.
    rel_step : float, optional
        Relative finite-difference step of the Jacobian (the feasible set is ~1e-5 wide in
        relative terms, so the step must be well below that).

    Returns
    -------
    RoundingFit

    Raises
    ------
    FlexredValueError
        Shapes that do not fit, non-positive ``x0``, or no feasible point found (the printed
        values cannot all be reproduced: the message lists the worst ones).
    """
    from scipy.optimize import least_squares, linprog

    printed = np.asarray(printed, dtype=float).ravel()
    digits = np.asarray(digits, dtype=int).ravel()
    x0 = np.asarray(x0, dtype=float).ravel()
    if printed.shape != digits.shape:
        raise FlexredValueError(f"digits: got shape {digits.shape}, expected {printed.shape} like printed")
    if x0.size != len(names):
        raise FlexredValueError(f"x0: got {x0.size} values, expected {len(names)} (names={tuple(names)})")
    if np.any(x0 <= 0) or not np.all(np.isfinite(x0)):
        raise FlexredValueError(f"x0: got {x0.tolist()}, expected finite values > 0")
    h = half_units(printed, digits)

    x = x0.copy()
    if least_squares_first:
        sol = least_squares(
            lambda z: (fun(np.exp(z)) - printed) / np.abs(printed), np.log(x0), xtol=1e-15, ftol=1e-15, gtol=1e-15
        )
        x = np.exp(sol.x)
    x_ls = x.copy()

    q = x.size
    t = -np.inf
    for _ in range(centre_iterations):
        e0, J = _linearize(fun, x, printed, h, rel_step)
        n = e0.size
        A_ub = np.vstack([np.hstack([J, np.ones((n, 1))]), np.hstack([-J, np.ones((n, 1))])])
        b_ub = np.concatenate([1 - e0, 1 + e0])
        res = linprog(np.r_[np.zeros(q), -1.0], A_ub=A_ub, b_ub=b_ub, bounds=[(-0.01, 0.01)] * q + [(None, 1)])
        if res.status != 0:
            raise FlexredValueError(f"printed: the linear program for the centre failed ({res.message})")
        x = x * (1 + res.x[:q])
        t = res.x[-1]
    errors = (fun(x) - printed) / h
    margin = 1 - float(np.max(np.abs(errors)))
    if margin < 0:
        worst = np.argsort(-np.abs(errors))[:5]
        detail = ", ".join(
            f"{labels[i] if labels else i}: computed {fun(x)[i]:.6g}, printed {printed[i]:.6g}" for i in worst
        )
        raise FlexredValueError(
            f"printed: no unknowns reproduce every value at its digits (best margin {margin:.3g}, "
            f"linearized {t:.3g}); worst: {detail}"
        )

    e0, J = _linearize(fun, x, printed, h, rel_step)
    A_ub = np.vstack([J, -J])
    b_ub = np.concatenate([1 - e0, 1 + e0])
    lower, upper = np.empty(q), np.empty(q)
    endpoint_errors = np.empty((q, 2))
    for a in range(q):
        for side, sign in enumerate((1.0, -1.0)):
            res = linprog(sign * np.eye(q)[a], A_ub=A_ub, b_ub=b_ub, bounds=[(-0.01, 0.01)] * q)
            if res.status != 0:
                raise FlexredValueError(f"printed: range of {names[a]} failed ({res.message})")
            xe = x * (1 + res.x)
            (lower if side == 0 else upper)[a] = xe[a]
            endpoint_errors[a, side] = np.max(np.abs((fun(xe) - printed) / h))
    return RoundingFit(
        names=tuple(names), x=x, lower=lower, upper=upper, errors=errors, margin=margin,
        endpoint_errors=endpoint_errors, least_squares_x=x_ls, labels=tuple(labels),
    )  # fmt: skip


def printed_full_model_data():
    """Printed non-zero coefficients of ``NUM_ij`` and ``DEN`` of Example 2.

    Returns
    -------
    printed : numpy.ndarray, shape (19,)
    digits : numpy.ndarray of int, shape (19,)
    labels : tuple of str
        ``"NUM_ij s^p"`` / ``"DEN s^p"``.
    index : list of tuple
        ``("den", position)`` or ``("num", i, j, position)``: where each value sits in the
        coefficient arrays of :func:`second_order_transfer_coefficients` (degree 8).
    """
    from flexred.models.report import example2 as rep

    return printed_polynomial_data(rep.FULL_NUMERATORS, rep.FULL_DENOMINATOR)


def printed_polynomial_data(numerators, denominator):
    """Flatten printed ``NUM_ij``-type polynomials and their denominator into arrays.

    Parameters
    ----------
    numerators : sequence of sequences of PrintedPolynomial
        ``numerators[i][j]``: output ``i``, input ``j`` (:mod:`flexred.models.report.example2`).
    denominator : PrintedPolynomial
        The common denominator.

    Returns
    -------
    printed, digits, labels, index
        As :func:`printed_full_model_data`.
    """
    printed, digits, labels, index = [], [], [], []
    for i, row in enumerate(numerators):
        for j, poly in enumerate(row):
            coef, dig = poly.coefficients(), poly.significant_digits()
            for p in poly.printed_powers():
                printed.append(coef[poly.degree - p])
                digits.append(dig[p])
                labels.append(f"{poly.name} s^{p}")
                index.append(("num", i, j, poly.degree - p))
    coef, dig = denominator.coefficients(), denominator.significant_digits()
    for p in denominator.printed_powers():
        if p in dig:
            printed.append(coef[denominator.degree - p])
            digits.append(dig[p])
            labels.append(f"{denominator.name} s^{p}")
            index.append(("den", denominator.degree - p))
    return np.array(printed), np.array(digits), tuple(labels), index


def full_model_coefficients(theta3: float, params: RadialParameters) -> tuple[np.ndarray, np.ndarray]:
    """Transfer matrix coefficients of the radial model (closed form of :func:`radial_matrices`).

    Parameters
    ----------
    theta3 : float
        Joint angle θ3 [rad].
    params : RadialParameters

    Returns
    -------
    num : numpy.ndarray, shape (4, 2, 9)
        ``num[i, j]``: output i (θ2, v̄_y2, θ3, v̄_y3), input j (τ̄2, τ̄3), highest power first.
    den : numpy.ndarray, shape (9,)
        Monic denominator (normalized Laplace variable).
    """
    M, K = radial_matrices(theta3, params)
    return second_order_transfer_coefficients(M, K, RADIAL_B, RADIAL_C)


def pick_coefficients(num, den, index) -> np.ndarray:
    """The coefficients at ``index`` (from :func:`printed_polynomial_data`) of ``num``, ``den``.

    Parameters
    ----------
    num : numpy.ndarray, shape (p, m, d + 1)
    den : numpy.ndarray, shape (d + 1,)
    index : list of tuple
        ``("den", position)`` or ``("num", i, j, position)``.

    Returns
    -------
    numpy.ndarray, shape (len(index),)
    """
    return np.array([den[e[1]] if e[0] == "den" else num[e[1], e[2], e[3]] for e in index])


def identify_radial_parameters(theta3_deg: float = 60.0, x0: Sequence[float] | None = None) -> RoundingFit:
    """Identify ``j2, j3, m, l, k`` from the printed ``NUM_ij / DEN`` of Example 2.

    Parameters
    ----------
    theta3_deg : float, optional
        θ3 of the printed configuration [deg] (60, the report's).
    x0 : sequence of 5 floats, optional
        Start of the least-squares step; default all ones.

    Returns
    -------
    RoundingFit
        Over the 19 printed non-zero coefficients (5 significant digits each).

    Raises
    ------
    FlexredValueError
        ``theta3_deg`` not finite, or no parameters reproduce every printed coefficient.
    FlexredTypeError
        ``theta3_deg`` not a real number.
    """
    printed, digits, labels, index = printed_full_model_data()
    theta3 = np.deg2rad(_check_angle(theta3_deg, "theta3_deg", "deg"))

    def fun(x):
        num, den = full_model_coefficients(theta3, RadialParameters.from_array(x))
        return pick_coefficients(num, den, index)

    start = np.ones(5) if x0 is None else np.asarray(x0, dtype=float)
    return fit_to_printed_digits(fun, printed, digits, RADIAL_PARAMETER_NAMES, start, labels=labels)
