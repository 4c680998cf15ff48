r"""Example 1 of CMU-RI-TR-92-08: the one-link flexible arm as an Euler-Bernoulli beam.

The model that reproduces the report's Table 1 (see ``docs/errata.md``, "Example 1": the report's
section 2.1 states free-free boundary conditions, :math:`\cosh\mu l\cos\mu l = 1`, which do *not*
give Table 1) is a **pinned-free** uniform Euler-Bernoulli beam of length :math:`l`, flexural
rigidity :math:`EI` and mass per length :math:`\rho A`, with no hub inertia, driven by a torque
:math:`\tau` at the pin, and observed at the **tip**:

.. math::

    EI\,\frac{\partial^4 y}{\partial x^4} + \rho A\,\frac{\partial^2 y}{\partial t^2} = 0,
    \qquad 0 < x < l,

    y(0,t) = 0, \quad EI\,y''(0,t) = -\tau(t), \quad y''(l,t) = 0, \quad y'''(l,t) = 0,

    \text{output } y(l,t)\ \text{(tip displacement, including the rigid rotation: } y(l) \approx l\theta + w(l)).

With :math:`a = \sqrt{EI/\rho A}` (m²/s), :math:`\mu^4 = -s^2/a^2` and :math:`\lambda = \mu l`,
the exact transfer function from hub torque (N m) to tip displacement (m) is

.. math::

    G(s) = \frac{Y(l,s)}{T(s)}
         = \frac{\sin\lambda + \sinh\lambda}
                {EI\,\mu^2\,(\cos\lambda\sinh\lambda - \sin\lambda\cosh\lambda)}
         = \frac{3}{\rho A\, l^2}\;\frac{1}{s^2}\;
           \prod_{n\ge 1}\frac{1 - s^2/\sigma_n^2}{1 + s^2/\omega_n^2},

(even in :math:`s`; the product converges, :math:`G` being of order 1/2 in :math:`s`). Its poles
and zeros:

* a double pole at :math:`s = 0` (rigid rotation about the pin; :math:`G \approx 3/(\rho A l^2 s^2)`);
* poles :math:`s = \pm j\omega_n`, :math:`\omega_n = (a/l^2)\lambda_n^2`, where
  :math:`\tan\lambda_n = \tanh\lambda_n` (the pinned-free beam), equivalently the well
  conditioned fixed-point form
  :math:`\lambda_n = (n + \tfrac14)\pi - \arctan e^{-2\lambda_n}`;
* real zeros :math:`s = \pm\sigma_n` (non-minimum phase: the output is not collocated with the
  input), :math:`\sigma_n = 2(a/l^2)c_n^2`, where :math:`\tan c_n = -\tanh c_n`, i.e.
  :math:`c_n = (n - \tfrac14)\pi + \arctan e^{-2c_n}`. (At real :math:`s` the numerator
  :math:`\sin\lambda + \sinh\lambda` with :math:`\lambda = c(1+j)` equals
  :math:`(1+j)(\sinh c\cos c + \cosh c\sin c)`; :math:`\sqrt{\sigma_n} \approx \sqrt2\,(n-\tfrac14)\pi`
  for :math:`a = l = 1`.)

With :math:`a = 1` m²/s and :math:`l = 1` m (only :math:`a/l^2` matters) these are the numbers of
Table 1 (rad/s): poles 0, ±15.418j, ±49.965j, ±104.248j, ±178.270j and zeros ±11.187, ±60.452,
±149.278, ±277.583, ±445.366 (see ``docs/errata.md`` for the digits the report prints).

Model objects:

* :class:`OneLinkArm` -- the physical beam (roots, exact :math:`G(s)`, N-mode models);
* :class:`PoleZeroModel` -- a truncated product :math:`g_0 \prod(1 - s^2/\sigma_i^2) /
  (s^2 \prod(1 + s^2/\omega_j^2))`, evaluated and realized without polynomial coefficients;
* :class:`ModalModel` -- a partial-fraction (modal) sum
  :math:`D + g_0/s^2 + \sum_i R_i/(s^2 + \omega_i^2)` with a real block-diagonal realization;
* :func:`report_tenth_order_model` -- the tenth-order model the report actually reduced: built
  from Table 1's printed (rounded) roots with numerator and denominator *monic*,
  :math:`H(s) = \prod_{i=1}^5 (s^2 - \sigma_i^2) / (s^2 \prod_{j=1}^4 (s^2 + \omega_j^2))`
  (biproper, :math:`D = 1`; see ``docs/errata.md``).

Examples
--------
>>> from flexred.models.one_link import OneLinkArm
>>> arm = OneLinkArm()
>>> [round(float(w), 2) for w in arm.natural_frequencies(4)]
[15.42, 49.96, 104.25, 178.27]
>>> [round(float(z), 2) for z in arm.zeros(5)]
[11.19, 60.45, 149.28, 277.58, 445.37]
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq

from flexred.models.checks import check_integer, check_positive_real, check_real_scalar
from flexred.errors import FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.arrays import read_only_copy

__all__ = [
    "pinned_free_roots",
    "tip_zero_roots",
    "pole_equation",
    "zero_equation",
    "OneLinkArm",
    "PoleZeroModel",
    "ModalModel",
    "SymbolicDerivation",
    "symbolic_tip_transfer_function",
    "report_tenth_order_model",
]

#: Largest model order for which :meth:`PoleZeroModel.polynomials` forms coefficients.
MAX_POLYNOMIAL_ORDER = 24


# --------------------------------------------------------------------------- validation helpers


def _check_increasing_positive(values: Any, name: str, allow_empty: bool = True) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{name} must be a 1-D array of positive reals, got {values!r}") from exc
    if array.ndim != 1:
        raise FlexredValueError(f"{name} must be 1-D, got shape {array.shape}")
    if array.size == 0 and not allow_empty:
        raise FlexredValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} must be finite, got {array}")
    if np.any(array <= 0.0):
        raise FlexredValueError(f"{name} must be > 0 (the values of the +- pairs), got {array}")
    if np.any(np.diff(array) <= 0.0):
        raise FlexredValueError(f"{name} must be strictly increasing, got {array}")
    array = array.copy()
    array.flags.writeable = False
    return array


def _check_frequencies_s(s: Any) -> np.ndarray:
    try:
        array = np.asarray(s, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"s must be a complex number or array (rad/s), got {s!r}") from exc
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"s must be finite, got {s!r}")
    if np.any(array == 0):
        raise FlexredValueError("s must not be 0: the rigid-body mode puts a double pole at s = 0")
    return array


# --------------------------------------------------------------------------- characteristic equations


def pole_equation(lam: Any) -> np.ndarray:
    r"""Pinned-free frequency equation in its bounded form, :math:`\sin\lambda - \cos\lambda\tanh\lambda`.

    Equal to :math:`(\sin\lambda\cosh\lambda - \cos\lambda\sinh\lambda)/\cosh\lambda`; its positive
    roots are :math:`\lambda_n` (:func:`pinned_free_roots`) and :math:`|d/d\lambda| \to \sqrt2`, so
    the residual at a computed root measures its absolute error.

    Parameters
    ----------
    lam : array_like of float
        Dimensionless :math:`\lambda = \mu l`.

    Returns
    -------
    numpy.ndarray
        Same shape as ``lam``.
    """
    lam = np.asarray(lam, dtype=float)
    return np.sin(lam) - np.cos(lam) * np.tanh(lam)


def zero_equation(c: Any) -> np.ndarray:
    r"""Zero equation of the tip output in its bounded form, :math:`\sin c + \cos c\tanh c`.

    Equal to :math:`(\sinh c\cos c + \cosh c\sin c)/\cosh c`; its positive roots are :math:`c_n`
    (:func:`tip_zero_roots`); the zeros of :math:`G` are :math:`s = \pm 2(a/l^2)c_n^2`.

    Parameters
    ----------
    c : array_like of float
        Dimensionless :math:`c = |\lambda|/\sqrt2` at real :math:`s`.

    Returns
    -------
    numpy.ndarray
        Same shape as ``c``.
    """
    c = np.asarray(c, dtype=float)
    return np.sin(c) + np.cos(c) * np.tanh(c)


def _branch_roots(count: int, base_offset: float, sign: float) -> np.ndarray:
    """Roots ``x_n = (n + base_offset) pi + sign * eps_n`` with ``tan(eps_n) = exp(-2 x_n)``."""
    roots = np.empty(count)
    for index in range(count):
        n = index + 1
        base = (n + base_offset) * math.pi

        def fixed_point_residual(eps: float, base: float = base) -> float:
            return eps - math.atan(math.exp(-2.0 * (base + sign * eps)))

        # bracket: residual(0) = -atan(exp(-2 base)) <= 0, residual(pi/4) > 0 for n >= 1
        if fixed_point_residual(0.0) == 0.0:  # exp underflowed: eps below the resolution of base
            eps = 0.0
        else:
            eps = brentq(
                fixed_point_residual, 0.0, math.pi / 4.0, xtol=1e-300, rtol=4.0 * np.finfo(float).eps, maxiter=200
            )
        roots[index] = base + sign * eps
    return roots


def pinned_free_roots(count: int) -> np.ndarray:
    r"""The first ``count`` positive roots of :math:`\tan\lambda = \tanh\lambda` (pinned-free beam).

    Each root is found by bracketed root finding (Brent) on the equivalent, well-conditioned
    fixed-point form :math:`\lambda_n = (n+\tfrac14)\pi - \varepsilon_n`,
    :math:`\varepsilon_n = \arctan e^{-2\lambda_n} \in (0, \pi/4)`, whose residual in
    :math:`\varepsilon` is bracketed by :math:`[0, \pi/4]` for every :math:`n \ge 1`. The
    correction :math:`\varepsilon_n \approx e^{-2(n+1/4)\pi}` is computed to full *relative*
    accuracy, so :math:`\lambda_n` is correct to rounding for any :math:`n` (the root
    :math:`\lambda = 0`, the rigid-body mode, is not returned).

    Parameters
    ----------
    count : int
        Number of roots, >= 1.

    Returns
    -------
    numpy.ndarray, shape (count,)
        :math:`\lambda_1 < \lambda_2 < \dots` (dimensionless), :math:`\lambda_1 = 3.92660231...`.

    Raises
    ------
    FlexredTypeError
        ``count`` not an integer.
    FlexredValueError
        ``count < 1``.

    Examples
    --------
    >>> from flexred.models.one_link import pinned_free_roots
    >>> [round(float(x), 4) for x in pinned_free_roots(3)]
    [3.9266, 7.0686, 10.2102]
    """
    count = check_integer(count, "count")
    return read_only_copy(_branch_roots(count, 0.25, -1.0))


def tip_zero_roots(count: int) -> np.ndarray:
    r"""The first ``count`` positive roots of :math:`\tan c = -\tanh c` (zeros of the tip output).

    Solved like :func:`pinned_free_roots` on :math:`c_n = (n-\tfrac14)\pi + \varepsilon_n`,
    :math:`\varepsilon_n = \arctan e^{-2c_n}`.

    Parameters
    ----------
    count : int
        Number of roots, >= 1.

    Returns
    -------
    numpy.ndarray, shape (count,)
        :math:`c_1 < c_2 < \dots` (dimensionless), :math:`c_1 = 2.36502037...`.

    Raises
    ------
    FlexredTypeError
        ``count`` not an integer.
    FlexredValueError
        ``count < 1``.

    Examples
    --------
    >>> from flexred.models.one_link import tip_zero_roots
    >>> [round(float(2 * c**2), 3) for c in tip_zero_roots(2)]
    [11.187, 60.452]
    """
    count = check_integer(count, "count")
    return read_only_copy(_branch_roots(count, -0.25, 1.0))


# --------------------------------------------------------------------------- model objects


def _signed_log_products(values: np.ndarray) -> tuple[float, float]:
    """(sign, log|prod|) of a product of nonzero reals, without overflow."""
    if values.size == 0:
        return 1.0, 0.0
    sign = float(np.prod(np.sign(values)))
    return sign, float(np.sum(np.log(np.abs(values))))


@dataclass(frozen=True, eq=False)
class ModalModel:
    r"""Modal (partial-fraction) form of a SISO model with a rigid-body mode.

    .. math::

        H(s) = D + \frac{g_0}{s^2} + \sum_{i=1}^{N} \frac{R_i}{s^2 + \omega_i^2},

    with ``s`` in rad/s. Poles: a double pole at 0 and :math:`\pm j\omega_i`; no damping.

    Parameters
    ----------
    rigid_residue : float
        :math:`g_0` (output unit / (input unit s²)); for the arm 3/(ρA l²) in m/(N m s²).
    residues : array_like, shape (N,)
        :math:`R_i` (output unit / (input unit s²)).
    frequencies : array_like, shape (N,)
        :math:`\omega_i > 0`, strictly increasing (rad/s).
    feedthrough : float, optional
        :math:`D` (output unit / input unit), default 0.
    input_name, output_name : str, optional
        Physical meaning of input and output (used in figure labels).

    Raises
    ------
    FlexredTypeError, FlexredValueError, NonFiniteError, DimensionError
        Non-real, non-finite, non-positive or non-increasing frequencies, shape mismatch.
    """

    rigid_residue: float
    residues: np.ndarray
    frequencies: np.ndarray
    feedthrough: float = 0.0
    input_name: str = "hub torque [N m]"
    output_name: str = "tip displacement [m]"

    def __post_init__(self) -> None:
        from flexred.errors import DimensionError

        object.__setattr__(self, "rigid_residue", check_real_scalar(self.rigid_residue, "rigid_residue"))
        object.__setattr__(self, "feedthrough", check_real_scalar(self.feedthrough, "feedthrough"))
        frequencies = _check_increasing_positive(self.frequencies, "frequencies")
        try:
            residues = np.asarray(self.residues, dtype=float)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(f"residues must be a 1-D array of reals, got {self.residues!r}") from exc
        if residues.shape != frequencies.shape:
            raise DimensionError(
                f"residues must have the shape of frequencies {frequencies.shape}, got {residues.shape}"
            )
        if not np.all(np.isfinite(residues)):
            raise NonFiniteError(f"residues must be finite, got {residues}")
        object.__setattr__(self, "frequencies", frequencies)
        object.__setattr__(self, "residues", read_only_copy(residues))

    @property
    def order(self) -> int:
        """Number of states of :meth:`to_statespace`: 2 (rigid body) + 2 per flexible mode."""
        return 2 + 2 * self.frequencies.size

    def poles(self) -> np.ndarray:
        """Poles (rad/s): ``[0, 0, +j w_1, -j w_1, ...]``, complex array of shape (order,)."""
        out = np.zeros(self.order, dtype=complex)
        out[2::2] = 1j * self.frequencies
        out[3::2] = -1j * self.frequencies
        return out

    def evaluate(self, s: Any) -> np.ndarray:
        """:math:`H(s)` at complex ``s`` (rad/s, not 0); array of the shape of ``s``.

        Raises
        ------
        FlexredTypeError
            ``s`` not convertible to complex numbers.
        NonFiniteError
            NaN or infinite ``s``.
        FlexredValueError
            ``s = 0`` (the rigid-body double pole).
        """
        s = _check_frequencies_s(s)
        s2 = s**2
        total = self.feedthrough + self.rigid_residue / s2
        if self.frequencies.size:
            total = total + np.sum(self.residues / (s2[..., None] + self.frequencies**2), axis=-1)
        return total

    def step_response(self, t: Any) -> np.ndarray:
        r"""Exact unit-step response :math:`y(t) = D + g_0 t^2/2 + \sum_i R_i (1-\cos\omega_i t)/\omega_i^2`.

        Parameters
        ----------
        t : array_like of float
            Times (s), >= 0.

        Returns
        -------
        numpy.ndarray
            Output for a unit step of the input (output unit), shape of ``t``.

        Raises
        ------
        NonFiniteError, FlexredValueError
            Non-finite or negative times.
        """
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise NonFiniteError(f"t must be finite, got {t}")
        if np.any(t < 0):
            raise FlexredValueError(f"t must be >= 0 (s), got min {t.min()}")
        y = self.feedthrough + 0.5 * self.rigid_residue * t**2
        if self.frequencies.size:
            w = self.frequencies
            # 1 - cos(w t) = 2 sin^2(w t / 2): no cancellation at small w t
            y = y + np.sum(self.residues * 2.0 * np.sin(0.5 * t[..., None] * w) ** 2 / w**2, axis=-1)
        return y

    def to_statespace(self):
        r"""Real block-diagonal (modal) realization, ``control.StateSpace``.

        Rigid body: :math:`A_0 = \begin{bmatrix}0&1\\0&0\end{bmatrix}`,
        :math:`B_0 = [0, \sqrt{|g_0|}]^T`, :math:`C_0 = [\operatorname{sgn} g_0 \sqrt{|g_0|}, 0]`;
        mode :math:`i`: :math:`A_i = \begin{bmatrix}0&\omega_i\\-\omega_i&0\end{bmatrix}`,
        :math:`B_i = [0, \beta_i]^T`, :math:`C_i = [\operatorname{sgn} R_i\,\beta_i, 0]` with
        :math:`\beta_i = \sqrt{|R_i|/\omega_i}` (input and output couplings of equal size: no
        badly scaled states even for hundreds of modes). States: scaled modal displacement and
        velocity of each mode; units of ``A``: rad/s.

        Returns
        -------
        control.StateSpace
            ``order`` states, one input, one output, ``D = feedthrough``.
        """
        import control

        n = self.order
        A = np.zeros((n, n))
        B = np.zeros((n, 1))
        C = np.zeros((1, n))
        A[0, 1] = 1.0
        root = math.sqrt(abs(self.rigid_residue))
        B[1, 0] = root
        C[0, 0] = math.copysign(root, self.rigid_residue)
        for index, (w, r) in enumerate(zip(self.frequencies, self.residues)):
            k = 2 + 2 * index
            A[k, k + 1] = w
            A[k + 1, k] = -w
            beta = math.sqrt(abs(r) / w)
            B[k + 1, 0] = beta
            C[0, k] = math.copysign(beta, r)
        return control.ss(A, B, C, np.array([[self.feedthrough]]))


@dataclass(frozen=True, eq=False)
class PoleZeroModel:
    r"""SISO model with a double integrator, undamped modes and real zero pairs, in product form.

    .. math::

        H(s) = \frac{g_0}{s^2}\,
               \frac{\prod_{i=1}^{N_z} (1 - s^2/\sigma_i^2)}{\prod_{j=1}^{N_f} (1 + s^2/\omega_j^2)},
        \qquad N_z \le N_f + 1,

    i.e. poles ``0, 0, ±j ω_j`` and zeros ``±σ_i`` (``s`` in rad/s). The product form is kept
    (no polynomial coefficients), so evaluation, residues and realizations stay accurate for
    hundreds of modes. :math:`N_z = N_f + 1` gives a biproper model (feedthrough
    :math:`D \ne 0`), :math:`N_z \le N_f` a strictly proper one.

    Parameters
    ----------
    rigid_body_gain : float
        :math:`g_0 = \lim_{s\to0} s^2 H(s)` (output unit / (input unit s²)), nonzero.
    zeros : array_like, shape (N_z,)
        :math:`\sigma_i > 0`, strictly increasing (1/s): the zeros are at :math:`\pm\sigma_i`.
    frequencies : array_like, shape (N_f,)
        :math:`\omega_j > 0`, strictly increasing (rad/s): the poles are at :math:`\pm j\omega_j`.
    input_name, output_name : str, optional
        Physical meaning of input and output.

    Raises
    ------
    FlexredTypeError, FlexredValueError, NonFiniteError
        Invalid numbers, ``rigid_body_gain == 0``, or ``N_z > N_f + 1`` (improper).

    Examples
    --------
    >>> from flexred.models.one_link import PoleZeroModel
    >>> H = PoleZeroModel.from_monic(1.0, zeros=[2.0, 3.0], frequencies=[1.0])
    >>> # H(s) = (s^2 - 4)(s^2 - 9) / (s^2 (s^2 + 1)): biproper
    >>> round(H.feedthrough, 12), round(H.rigid_body_gain, 12)
    (1.0, 36.0)
    """

    rigid_body_gain: float
    zeros: np.ndarray
    frequencies: np.ndarray
    input_name: str = "hub torque [N m]"
    output_name: str = "tip displacement [m]"

    def __post_init__(self) -> None:
        gain = check_real_scalar(self.rigid_body_gain, "rigid_body_gain")
        if gain == 0.0:
            raise FlexredValueError("rigid_body_gain must be nonzero, got 0.0")
        zeros = _check_increasing_positive(self.zeros, "zeros")
        frequencies = _check_increasing_positive(self.frequencies, "frequencies")
        if zeros.size > frequencies.size + 1:
            raise FlexredValueError(
                f"zeros: at most len(frequencies) + 1 = {frequencies.size + 1} zero pairs give a proper "
                f"model, got {zeros.size}"
            )
        object.__setattr__(self, "rigid_body_gain", gain)
        object.__setattr__(self, "zeros", zeros)
        object.__setattr__(self, "frequencies", frequencies)

    @classmethod
    def from_monic(
        cls,
        gain: float,
        zeros: Any,
        frequencies: Any,
        *,
        input_name: str = "hub torque [N m]",
        output_name: str = "tip displacement [m]",
    ) -> "PoleZeroModel":
        r"""Build :math:`H(s) = k\,\prod_i (s^2 - \sigma_i^2) / (s^2 \prod_j (s^2 + \omega_j^2))`.

        Parameters
        ----------
        gain : float
            :math:`k`, the leading coefficient of the numerator over a monic denominator
            (for :math:`N_z = N_f + 1` it is the feedthrough :math:`D`).
        zeros, frequencies
            As in the class; products are formed in logarithms (no overflow).

        Returns
        -------
        PoleZeroModel
            With :math:`g_0 = k (-1)^{N_z} \prod\sigma_i^2 / \prod\omega_j^2`.

        Raises
        ------
        FlexredTypeError, NonFiniteError
            Non-numeric or non-finite ``gain``, ``zeros`` or ``frequencies``.
        FlexredValueError
            ``gain == 0``, values not positive and strictly increasing, or more than
            ``len(frequencies) + 1`` zero pairs (improper).
        """
        gain = check_real_scalar(gain, "gain")
        if gain == 0.0:
            raise FlexredValueError("gain must be nonzero, got 0.0")
        zeros = _check_increasing_positive(zeros, "zeros")
        frequencies = _check_increasing_positive(frequencies, "frequencies")
        log_g0 = math.log(abs(gain)) + 2.0 * float(np.sum(np.log(zeros))) - 2.0 * float(np.sum(np.log(frequencies)))
        sign = math.copysign(1.0, gain) * (-1.0) ** zeros.size
        return cls(sign * math.exp(log_g0), zeros, frequencies, input_name=input_name, output_name=output_name)

    @property
    def order(self) -> int:
        """Number of poles (and of states of :meth:`to_statespace`): 2 + 2 N_f."""
        return 2 + 2 * self.frequencies.size

    @property
    def feedthrough(self) -> float:
        r""":math:`D = H(\infty)`: :math:`g_0 (-1)^{N_z} \prod\omega_j^2/\prod\sigma_i^2` if
        :math:`N_z = N_f + 1`, else 0."""
        if self.zeros.size != self.frequencies.size + 1:
            return 0.0
        log_d = (
            math.log(abs(self.rigid_body_gain))
            + 2.0 * float(np.sum(np.log(self.frequencies)))
            - 2.0 * float(np.sum(np.log(self.zeros)))
        )
        return math.copysign(1.0, self.rigid_body_gain) * (-1.0) ** self.zeros.size * math.exp(log_d)

    def poles(self) -> np.ndarray:
        """Poles (rad/s): ``[0, 0, +j w_1, -j w_1, ...]``, complex array of shape (order,)."""
        out = np.zeros(self.order, dtype=complex)
        out[2::2] = 1j * self.frequencies
        out[3::2] = -1j * self.frequencies
        return out

    def transmission_zeros(self) -> np.ndarray:
        """Zeros (1/s): ``[+s_1, -s_1, +s_2, ...]``, real array of shape (2 N_z,)."""
        out = np.empty(2 * self.zeros.size)
        out[0::2] = self.zeros
        out[1::2] = -self.zeros
        return out

    def evaluate(self, s: Any) -> np.ndarray:
        """:math:`H(s)` at complex ``s`` (rad/s, not 0) from the product; shape of ``s``.

        Raises
        ------
        FlexredTypeError, NonFiniteError, FlexredValueError
            As :meth:`ModalModel.evaluate` (non-numeric, non-finite or zero ``s``).
        """
        s = _check_frequencies_s(s)
        s2 = s**2
        numerator = np.prod(1.0 - s2[..., None] / self.zeros**2, axis=-1)
        denominator = np.prod(1.0 + s2[..., None] / self.frequencies**2, axis=-1)
        return self.rigid_body_gain * numerator / (s2 * denominator)

    def to_modal(self) -> ModalModel:
        r"""Partial fractions :math:`D + g_0/s^2 + \sum_j R_j/(s^2+\omega_j^2)`, as a :class:`ModalModel`.

        .. math::

            R_j = -g_0\,\frac{\prod_i (1 + \omega_j^2/\sigma_i^2)}{\prod_{k\ne j}(1 - \omega_j^2/\omega_k^2)},

        each product formed as a sum of logarithms with the factors
        :math:`1 - \omega_j^2/\omega_k^2 = (\omega_k-\omega_j)(\omega_k+\omega_j)/\omega_k^2`
        (no cancellation), so the residues are accurate to about ``N * 1e-15`` relative.
        """
        w = self.frequencies
        residues = np.empty(w.size)
        sign_g0 = math.copysign(1.0, self.rigid_body_gain)
        log_g0 = math.log(abs(self.rigid_body_gain))
        for j in range(w.size):
            num_sign, num_log = _signed_log_products(1.0 + (w[j] / self.zeros) ** 2)
            others = np.delete(w, j)
            den_sign, den_log = _signed_log_products((others - w[j]) * (others + w[j]) / others**2)
            residues[j] = -sign_g0 * num_sign * den_sign * math.exp(log_g0 + num_log - den_log)
        return ModalModel(
            rigid_residue=self.rigid_body_gain,
            residues=residues,
            frequencies=w,
            feedthrough=self.feedthrough,
            input_name=self.input_name,
            output_name=self.output_name,
        )

    def to_statespace(self):
        """Real block-diagonal realization (see :meth:`ModalModel.to_statespace`), ``control.StateSpace``."""
        return self.to_modal().to_statespace()

    def step_response(self, t: Any) -> np.ndarray:
        """Exact unit-step response (see :meth:`ModalModel.step_response`)."""
        return self.to_modal().step_response(t)

    def polynomials(self) -> tuple[np.ndarray, np.ndarray]:
        """Numerator and monic denominator coefficients, highest power first (small models only).

        Returns
        -------
        numerator, denominator : numpy.ndarray
            Of :math:`H(s)`; the denominator is :math:`s^2 \\prod_j (s^2 + \\omega_j^2)`.

        Raises
        ------
        FlexredValueError
            ``order > MAX_POLYNOMIAL_ORDER`` (24): coefficients of larger models lose all
            precision or overflow; use :meth:`evaluate`, :meth:`to_modal` instead.
        """
        if self.order > MAX_POLYNOMIAL_ORDER:
            raise FlexredValueError(
                f"polynomials(): order {self.order} exceeds MAX_POLYNOMIAL_ORDER={MAX_POLYNOMIAL_ORDER}; "
                "coefficients of larger models are meaningless in floating point"
            )
        den = np.poly(self.poles()).real
        k = self.rigid_body_gain * float(np.prod(-1.0 / self.zeros**2)) * float(np.prod(self.frequencies**2))
        num = k * np.poly(self.transmission_zeros()).real  # np.poly([]) == [1.0]
        return read_only_copy(num), read_only_copy(den)


@dataclass(frozen=True)
class OneLinkArm:
    r"""Pinned-free Euler-Bernoulli beam driven by a hub torque, tip displacement output.

    See the module docstring for the equations. Defaults give :math:`a = 1` m²/s and
    :math:`l = 1` m, the values for which the poles and zeros are Table 1's; only
    :math:`a/l^2` (rad/s) affects the roots.

    Parameters
    ----------
    flexural_rigidity : float, optional
        :math:`EI` (N m²), default 1.
    mass_per_length : float, optional
        :math:`\rho A` (kg/m), default 1.
    length : float, optional
        :math:`l` (m), default 1.

    Raises
    ------
    FlexredTypeError, FlexredValueError, NonFiniteError
        Non-real, non-positive or non-finite parameters.

    Examples
    --------
    >>> from flexred.models.one_link import OneLinkArm
    >>> arm = OneLinkArm()
    >>> H = arm.pole_zero_truncation(50)
    >>> bool(abs(H.evaluate(3.0j) / arm.transfer_function(3.0j) - 1) < 1e-3)
    True
    """

    flexural_rigidity: float = 1.0
    mass_per_length: float = 1.0
    length: float = 1.0

    def __post_init__(self) -> None:
        for name in ("flexural_rigidity", "mass_per_length", "length"):
            object.__setattr__(self, name, check_positive_real(getattr(self, name), name))

    @property
    def beam_constant(self) -> float:
        r""":math:`a = \sqrt{EI/\rho A}` (m²/s)."""
        return math.sqrt(self.flexural_rigidity / self.mass_per_length)

    @property
    def frequency_scale(self) -> float:
        r""":math:`a/l^2` (rad/s): :math:`\omega_n = (a/l^2)\lambda_n^2`."""
        return self.beam_constant / self.length**2

    @property
    def rigid_body_gain(self) -> float:
        r""":math:`g_0 = 3/(\rho A l^2)` (m/(N m s²)): :math:`G(s) \approx g_0/s^2` as :math:`s\to0`
        (tip displacement :math:`l\theta` of the rigid beam, inertia :math:`\rho A l^3/3`)."""
        return 3.0 / (self.mass_per_length * self.length**2)

    def natural_frequencies(self, count: int) -> np.ndarray:
        r"""The first ``count`` flexible natural frequencies :math:`\omega_n = (a/l^2)\lambda_n^2` (rad/s).

        Raises
        ------
        FlexredTypeError, FlexredValueError
            ``count`` not an integer >= 1.
        """
        return read_only_copy(self.frequency_scale * pinned_free_roots(count) ** 2)

    def zeros(self, count: int) -> np.ndarray:
        r"""The first ``count`` zero values :math:`\sigma_n = 2(a/l^2)c_n^2` (1/s); zeros at :math:`\pm\sigma_n`.

        Raises
        ------
        FlexredTypeError, FlexredValueError
            ``count`` not an integer >= 1.
        """
        return read_only_copy(2.0 * self.frequency_scale * tip_zero_roots(count) ** 2)

    def modal_residues(self, count: int) -> np.ndarray:
        r"""Residues :math:`R_n` of the flexible modes (m/(N m s²)), :math:`n = 1..` ``count``.

        From the mode shapes :math:`\varphi_n(x) = \sin\lambda_n\sinh(\lambda_n x/l) +
        \sinh\lambda_n\sin(\lambda_n x/l)` with :math:`\int_0^l\varphi_n^2\,dx = l\varphi_n(l)^2/4`:

        .. math::

            R_n = \frac{\varphi_n'(0)\,\varphi_n(l)}{\rho A\int_0^l \varphi_n^2\,dx}
                = \frac{2\lambda_n}{\rho A\, l^2}\,\frac{1 + \sin\lambda_n/\sinh\lambda_n}{\sin\lambda_n},

        alternating in sign (:math:`\approx (-1)^n 2\sqrt2\lambda_n/(\rho A l^2)`): the output is
        not collocated with the input.

        Returns
        -------
        numpy.ndarray, shape (count,)
            Read-only.

        Raises
        ------
        FlexredTypeError, FlexredValueError
            ``count`` not an integer >= 1.
        """
        lam = pinned_free_roots(count)
        ratio = np.sin(lam) * 2.0 * np.exp(-lam) / (1.0 - np.exp(-2.0 * lam))  # sin/sinh, no overflow
        return read_only_copy(2.0 * lam * (1.0 + ratio) / (self.mass_per_length * self.length**2 * np.sin(lam)))

    def transfer_function(self, s: Any) -> np.ndarray:
        r"""Exact :math:`G(s)` (m/(N m)) at complex ``s`` (rad/s, not 0), shape of ``s``.

        Evaluated from the closed form with exponentials scaled so that nothing overflows, and by
        its Taylor series in :math:`\lambda^4` for :math:`|\lambda| < 2` (no cancellation near
        :math:`s = 0`):

        .. math::

            G = \frac{1}{2\rho A l^2 s^2}\,
                \frac{\sum_m \lambda^{4m}/(4m+1)!}{\sum_m (-4\lambda^4)^m/(4m+3)!},
            \qquad \lambda^4 = -\frac{\rho A}{EI}\, l^4 s^2 .

        Raises
        ------
        FlexredTypeError, NonFiniteError, FlexredValueError
            Non-numeric, non-finite or zero ``s`` (the rigid-body double pole is at 0).
        """
        s = _check_frequencies_s(s)
        u = -(self.mass_per_length / self.flexural_rigidity) * self.length**4 * s**2  # lambda^4
        lam = u**0.25  # principal root, arg in (-pi/4, pi/4]
        lam = np.where(lam.imag < 0, 1j * lam, lam)  # first quadrant: Re, Im >= 0
        result = np.empty(s.shape, dtype=complex)
        small = np.abs(lam) < 2.0
        if np.any(small):
            us = u[small]
            num = np.zeros_like(us)
            den = np.zeros_like(us)
            for m in range(16):
                num = num + us**m / math.factorial(4 * m + 1)
                den = den + (-4.0 * us) ** m / math.factorial(4 * m + 3)
            result[small] = num / (2.0 * self.mass_per_length * self.length**2 * s[small] ** 2 * den)
        large = ~small
        if np.any(large):
            x = lam[large]
            a1 = np.exp(-2.0 * x)  # e^{-2 lambda}, |.| <= 1
            b1 = np.exp(2j * x)  # e^{2 j lambda}, |.| <= 1
            inv_e = np.exp(-x)  # 1/e^{lambda}
            inv_f = np.exp(1j * x)  # 1/e^{-j lambda}
            ratio = (
                2.0
                * (1j * (1.0 - b1) * inv_e + (1.0 - a1) * inv_f)
                / ((1.0 + b1) * (1.0 - a1) - 1j * (1.0 - b1) * (1.0 + a1))
            )  # (sin + sinh) / (cos sinh - sin cosh)
            result[large] = self.length**2 * ratio / (self.flexural_rigidity * x**2)
        return result

    def modal_truncation(self, n_flexible: int) -> ModalModel:
        """Rigid body + the first ``n_flexible`` modes with their exact residues (strictly proper).

        Poles are exact; the zeros of the truncation only approximate :meth:`zeros` (slowly).

        Raises
        ------
        FlexredTypeError, FlexredValueError
            ``n_flexible`` not an integer >= 1.
        """
        n_flexible = check_integer(n_flexible, "n_flexible")
        return ModalModel(
            rigid_residue=self.rigid_body_gain,
            residues=self.modal_residues(n_flexible),
            frequencies=self.natural_frequencies(n_flexible),
        )

    def pole_zero_truncation(self, n_flexible: int, n_zeros: int | None = None) -> PoleZeroModel:
        """Truncated product of :math:`G`: the first ``n_zeros`` zero pairs and ``n_flexible`` modes.

        Poles and zeros are exact; the physical gain :math:`g_0 = 3/(\\rho A l^2)` is kept.

        Parameters
        ----------
        n_flexible : int
            Number of flexible pole pairs, >= 1.
        n_zeros : int, optional
            Number of zero pairs, ``0 <= n_zeros <= n_flexible + 1``; default ``n_flexible``
            (strictly proper, like :math:`G`).

        Raises
        ------
        FlexredTypeError, FlexredValueError
            Counts of the wrong type or range.
        """
        n_flexible = check_integer(n_flexible, "n_flexible")
        n_zeros = n_flexible if n_zeros is None else check_integer(n_zeros, "n_zeros", minimum=0)
        if n_zeros > n_flexible + 1:
            raise FlexredValueError(
                f"n_zeros must be <= n_flexible + 1 = {n_flexible + 1} (proper model), got {n_zeros}"
            )
        zeros = self.zeros(n_zeros) if n_zeros else np.empty(0)
        return PoleZeroModel(self.rigid_body_gain, zeros, self.natural_frequencies(n_flexible))


# --------------------------------------------------------------------------- the report's model


def report_tenth_order_model(values: str = "printed") -> PoleZeroModel:
    r"""The tenth-order model of Example 1 that the report reduced to its printed :math:`H_r`.

    .. math::

        H(s) = \frac{\prod_{i=1}^{5}(s^2 - \sigma_i^2)}{s^2\prod_{j=1}^{4}(s^2 + \omega_j^2)},

    numerator and denominator monic (biproper, :math:`D = 1`; low-frequency gain
    :math:`-\prod\sigma_i^2/\prod\omega_j^2 \approx -7.58\times10^5` instead of the physical
    :math:`+3/(\rho A l^2)`), with the 5 zero pairs and the 4 flexible pole pairs of Table 1.
    With ``values="printed"`` (Table 1's rounded numbers) shifted balanced truncation to order 2
    reproduces all four printed coefficients of :math:`H_r` at their 5 significant digits; the
    exact roots do not (see ``docs/errata.md``).

    Parameters
    ----------
    values : {"printed", "exact"}
        ``"printed"``: the numbers of Table 1 (:mod:`flexred.models.report.example1`);
        ``"exact"``: the roots computed by :class:`OneLinkArm` (``a = l = 1``).

    Returns
    -------
    PoleZeroModel
        Input and output named as in the report's normalisation (dimensionless).

    Raises
    ------
    FlexredValueError
        Unknown ``values``.
    """
    if values == "printed":
        from flexred.models.report.example1 import TABLE1_POLES, TABLE1_ZEROS

        zeros = [p.value for p in TABLE1_ZEROS]
        frequencies = [p.value for p in TABLE1_POLES[1:]]
    elif values == "exact":
        arm = OneLinkArm()
        zeros = arm.zeros(5)
        frequencies = arm.natural_frequencies(4)
    else:
        raise FlexredValueError(f"values must be 'printed' or 'exact', got {values!r}")
    return PoleZeroModel.from_monic(
        1.0,
        zeros,
        frequencies,
        input_name="input (report's normalisation)",
        output_name="output (report's normalisation)",
    )


# --------------------------------------------------------------------------- symbolic derivation


@dataclass(frozen=True)
class SymbolicDerivation:
    """Result of :func:`symbolic_tip_transfer_function` (sympy objects).

    Attributes
    ----------
    transfer_function : sympy.Expr
        :math:`G = Y(l)/T` in ``mu`` (with :math:`\\mu^4 = -\\rho A s^2/EI`), ``length``,
        ``flexural_rigidity``.
    numerator, denominator : sympy.Expr
        ``transfer_function == numerator / denominator``.
    mu, length, flexural_rigidity, mass_per_length : sympy.Symbol
    boundary_conditions : tuple of sympy.Expr
        The four conditions (each ``== 0``) imposed on the general solution.
    """

    transfer_function: Any
    numerator: Any
    denominator: Any
    mu: Any
    length: Any
    flexural_rigidity: Any
    mass_per_length: Any
    boundary_conditions: tuple = field(default=())


def symbolic_tip_transfer_function() -> SymbolicDerivation:
    r"""Derive :math:`G(s) = Y(l,s)/T(s)` of the pinned-free beam with sympy.

    The Laplace-transformed beam equation :math:`EI\,Y'''' + \rho A s^2 Y = 0` has the general
    solution :math:`Y = A\cosh\mu x + B\sinh\mu x + C\cos\mu x + D\sin\mu x`; the boundary
    conditions :math:`Y(0) = 0`, :math:`EI\,Y''(0) = -T`, :math:`Y''(l) = 0`, :math:`Y'''(l) = 0`
    fix :math:`A..D`, and :math:`G = Y(l)/T`. (Imports sympy; not used by :mod:`flexred.reduction`.)

    Returns
    -------
    SymbolicDerivation
    """
    import sympy as sp

    x = sp.Symbol("x", real=True)
    length, ei, rho_a, torque = sp.symbols("l EI rhoA T", positive=True)
    mu = sp.Symbol("mu")
    ca, cb, cc, cd = sp.symbols("c_A c_B c_C c_D")
    y = ca * sp.cosh(mu * x) + cb * sp.sinh(mu * x) + cc * sp.cos(mu * x) + cd * sp.sin(mu * x)
    conditions = (
        y.subs(x, 0),
        (ei * sp.diff(y, x, 2)).subs(x, 0) + torque,
        sp.diff(y, x, 2).subs(x, length),
        sp.diff(y, x, 3).subs(x, length),
    )
    solution = sp.solve(conditions, [ca, cb, cc, cd], dict=True)[0]
    transfer = sp.simplify(y.subs(solution).subs(x, length) / torque)
    numerator, denominator = sp.fraction(sp.together(transfer))
    return SymbolicDerivation(
        transfer_function=transfer,
        numerator=numerator,
        denominator=denominator,
        mu=mu,
        length=length,
        flexural_rigidity=ei,
        mass_per_length=rho_a,
        boundary_conditions=conditions,
    )
