r"""Error measures of a reduced model against the full one.

* :func:`step_error`, :func:`impulse_error`: time-domain errors on a horizon ``[0, T]``, from
  responses that are exact at the sample times (zero-order-hold discretization of the state
  equation with :func:`scipy.linalg.expm` of an augmented matrix, advanced in blocks of about
  ``sqrt(N)`` samples by :func:`free_response_samples`), so they also work for marginally stable and
  unstable systems whose responses grow;
* :func:`shifted_hinf_error`: the frequency-domain error on the line ``Re s = a``,

  .. math::

      \| (G - G_r)(\,\cdot + a) \|_\infty
      = \sup_{\omega \in \mathbb R} \bigl\| G(a + j\omega) - G_r(a + j\omega) \bigr\|_2 ,

  the quantity bounded by shifted balanced truncation's ``error_bound``.

The systems may be given as ``control.StateSpace``, ``control.TransferFunction``,
``SecondOrderModel``, ``ReductionResult`` (its reduced model) or a tuple ``(A, B, C, D)``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.reduction._validation import check_positive_real, check_real_scalar, system_arrays
from flexred.reduction.algorithms.gramians import DEFAULT_STABILITY_MARGIN_RTOL
from flexred.reduction.result import read_only

__all__ = [
    "CHANNEL_PEAK_RTOL",
    "channel_relative_errors",
    "channel_step_errors",
    "free_response_samples",
    "impulse_samples",
    "responding_channels",
    "ResponseError",
    "impulse_error",
    "sampled_impulse_response",
    "sampled_step_response",
    "shifted_hinf_error",
    "step_error",
    "step_samples",
]

#: Default number of samples on ``[0, T]`` (including both ends).
DEFAULT_N_SAMPLES = 2001


#: a channel whose peak is at most this fraction of the largest peak in its output row or input
#: column is taken as not responding (its response is rounding: e.g. a mode without effect on an
#: output at a symmetric configuration); its relative error is NaN
CHANNEL_PEAK_RTOL = 1e-10


def responding_channels(peak: np.ndarray) -> np.ndarray:
    """Which channels of ``peak`` (..., p, m), the largest |full response| per output and input,
    respond: ``peak > CHANNEL_PEAK_RTOL * max(largest peak of the row, of the column)`` (False for NaN)."""
    peak = np.asarray(peak, dtype=float)
    with np.errstate(invalid="ignore"):
        row = peak.max(axis=-1, keepdims=True, initial=0.0) if peak.shape[-1] else peak
        col = peak.max(axis=-2, keepdims=True, initial=0.0) if peak.shape[-2] else peak
        return peak > CHANNEL_PEAK_RTOL * np.maximum(row, col)


def channel_relative_errors(error: np.ndarray, peak: np.ndarray) -> np.ndarray:
    """``error / peak`` per channel (..., p, m) where the channel responds (:func:`responding_channels`), else NaN."""
    responds = responding_channels(peak)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(responds, np.asarray(error, dtype=float) / np.where(responds, peak, 1.0), np.nan)


def channel_step_errors(error: np.ndarray, peak: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The sweep's step-error numbers from per-channel errors and peaks (N, p, m).

    Returns
    -------
    step_error : ndarray, shape (N,)
        ``max |y - y_r|`` over outputs and inputs (NaN where any channel is NaN).
    step_error_rel : ndarray, shape (N,)
        The largest relative error over the responding channels; NaN where ``step_error`` is NaN
        or no channel responds.
    step_error_rel_channel : ndarray, shape (N, p, m)
        ``max |y_ij - y_r,ij| / max |y_ij|`` per output i and input j, NaN where the channel does
        not respond (:func:`responding_channels`: its peak is rounding
        next to the others of its row or column): each channel relative to its own peak, so
        outputs of different units do not mix.
    """
    N = error.shape[0]
    step_error = error.reshape(N, -1).max(axis=1) if error[0].size else np.full(N, np.nan)
    rel = channel_relative_errors(error, peak)
    responds = responding_channels(peak).reshape(N, -1)
    flat = np.where(responds, rel.reshape(N, -1), -np.inf)
    rel_max = np.where(responds.any(axis=1) & np.isfinite(step_error), flat.max(axis=1, initial=-np.inf), np.nan)
    return step_error, rel_max, rel


@dataclass(frozen=True, eq=False)
class ResponseError:
    """Error of a reduced model's step or impulse responses on a time horizon.

    Responses are indexed ``[time, output, input]``: entry ``[k, i, j]`` is output ``i`` at
    ``times[k]`` for a unit step (or impulse) on input ``j`` from zero initial state.

    Attributes
    ----------
    kind : str
        ``"step"`` or ``"impulse"``.
    times : numpy.ndarray, shape (N,)
        Uniform sample times on ``[0, T]`` (s).
    full, reduced : numpy.ndarray, shape (N, p, m)
        Responses of the full and reduced model (output units per input unit; for impulses per
        input unit times second).
    channel_max_abs_error : numpy.ndarray, shape (p, m)
        ``max_k |full[k, i, j] - reduced[k, i, j]|``.
    channel_peak : numpy.ndarray, shape (p, m)
        ``max_k |full[k, i, j]|``.
    max_abs_error : float
        Largest absolute error over all channels and samples.
    full_peak : float
        Largest absolute full response over all channels and samples.
    relative_error : float
        ``max_abs_error / full_peak`` (mixes the units of the outputs; see
        :attr:`channel_relative_error` and :attr:`max_channel_relative_error`).
    """

    kind: str
    times: np.ndarray
    full: np.ndarray
    reduced: np.ndarray
    channel_max_abs_error: np.ndarray
    channel_peak: np.ndarray
    max_abs_error: float
    full_peak: float
    relative_error: float

    def __post_init__(self) -> None:
        for name in ("times", "full", "reduced", "channel_max_abs_error", "channel_peak"):
            object.__setattr__(self, name, read_only(getattr(self, name)))

    @property
    def horizon(self) -> float:
        """End of the time horizon ``T`` (s)."""
        return float(self.times[-1])

    @property
    def channel_relative_error(self) -> np.ndarray:
        """``channel_max_abs_error / channel_peak`` per output and input, shape (p, m); NaN where
        the channel does not respond (:func:`responding_channels`). Each channel is relative to
        its own peak, so outputs (and inputs) of different units do not mix."""
        return read_only(channel_relative_errors(self.channel_max_abs_error, self.channel_peak))

    @property
    def max_channel_relative_error(self) -> float:
        """The largest :attr:`channel_relative_error` over the responding channels (:func:`channel_step_errors`)."""
        return float(channel_step_errors(self.channel_max_abs_error[None], self.channel_peak[None])[1][0])


def _time_grid(horizon: Any, n_samples: Any) -> np.ndarray:
    horizon = check_positive_real(horizon, "horizon")
    if isinstance(n_samples, bool) or not isinstance(n_samples, numbers.Integral):
        raise FlexredTypeError(f"n_samples must be an integer, got {type(n_samples).__name__} {n_samples!r}")
    if n_samples < 2:
        raise FlexredValueError(f"n_samples must be >= 2, got n_samples={n_samples}")
    return np.linspace(0.0, horizon, int(n_samples))


def free_response_samples(F: np.ndarray, Z0: np.ndarray, H: np.ndarray, h: float, n_samples: int) -> np.ndarray:
    """``H expm(F t_k) Z0`` at ``t_k = k h``, ``k = 0 .. n_samples - 1``, shape (n_samples, p, m).

    Exact transition matrices ``expm(F h)`` and ``expm(F h L)`` advance blocks of ``L ≈ sqrt(N)``
    samples: ``L + N / L`` matrix products instead of a Python loop over all ``N`` samples (the
    comparison of methods samples up to 400 001 times), and fewer products, so less accumulated
    round-off, than stepping sample by sample.

    Parameters
    ----------
    F : ndarray, shape (n, n)
    Z0 : ndarray, shape (n, m)
        Initial states, one column per input.
    H : ndarray, shape (p, n)
    h : float
        Sample spacing [time].
    n_samples : int
    """
    block = max(1, int(math.isqrt(n_samples)))
    first = np.empty((block,) + Z0.shape)
    z = Z0.copy()
    step = scipy.linalg.expm(F * h)
    for k in range(block):
        first[k] = z
        z = step @ z
    jump = scipy.linalg.expm(F * (h * block))
    out = np.empty((n_samples, H.shape[0], Z0.shape[1]))
    current = first
    for start in range(0, n_samples, block):
        stop = min(start + block, n_samples)
        out[start:stop] = np.einsum("pk,tkm->tpm", H, current[: stop - start])
        current = np.einsum("jk,tkm->tjm", jump, current)
    return out


def _step_system(A, B, C, D):
    """``(F, Z0, H)`` of the unit step: ``z = [x; u]``, ``z' = [[A, B], [0, 0]] z``, ``z(0) = [0; I]``, ``y = [C, D] z``."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    n, m = B.shape
    F = np.zeros((n + m, n + m))
    F[:n, :n] = A
    F[:n, n:] = B
    Z0 = np.vstack([np.zeros((n, m)), np.eye(m)])
    return F, Z0, np.hstack([C, D])


def step_samples(A, B, C, D, horizon: float, n_samples: int) -> np.ndarray:
    """Exact unit-step responses at ``n_samples`` uniform times on ``[0, horizon]``, shape (n_samples, p, m).

    The state ``z = [x; u]`` of ``z' = [[A, B], [0, 0]] z``, ``z(0) = [0; I]`` is advanced with
    exact transition matrices (:func:`free_response_samples`; only round-off), so integrators and
    unstable poles are fine. No validation (array level; :func:`sampled_step_response` checks).

    Parameters
    ----------
    A, B, C, D : array_like, shapes (n, n), (n, m), (p, n), (p, m)
    horizon : float
        ``T > 0`` [time].
    n_samples : int
        ``>= 2``.
    """
    F, Z0, H = _step_system(A, B, C, D)
    return free_response_samples(F, Z0, H, horizon / (n_samples - 1), n_samples)


def impulse_samples(A, B, C, horizon: float, n_samples: int) -> np.ndarray:
    """Exact samples of ``C expm(A t) B`` (impulse response without ``D δ(t)``), shape (n_samples, p, m)."""
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    return free_response_samples(A, B.copy(), C, horizon / (n_samples - 1), n_samples)


def _sampled_response(A, B, C, D, times: np.ndarray, kind: str) -> np.ndarray:
    """Exact samples of the step or impulse response on a uniform grid, shape (N, p, m)."""
    h = times[1] - times[0]
    if kind == "step":
        F, Z0, H = _step_system(A, B, C, D)
    else:  # the D * delta(t) part of the impulse response is not a function
        F, Z0, H = np.asarray(A, dtype=float), np.array(B, dtype=float), np.asarray(C, dtype=float)
    # overflow of a fast-growing (unstable) response is detected and reported here
    with np.errstate(over="ignore", invalid="ignore"):
        out = free_response_samples(F, Z0, H, h, times.size)
    if not np.isfinite(out).all():
        raise FlexredValueError(
            f"the {kind} response overflows on the horizon T={times[-1]!r} s (an unstable model "
            "grows too fast); use a shorter horizon"
        )
    return out


def _uniform_times(times: Any) -> np.ndarray:
    """Validate a uniform time grid starting at 0 and return it as a float64 array."""
    if isinstance(times, (str, bytes)) or times is None:
        raise FlexredTypeError(f"times must be a 1-d array of sample times, got {type(times).__name__} {times!r}")
    grid = np.asarray(times)
    if grid.dtype.kind not in "iuf":
        raise FlexredTypeError(f"times must be real numbers, got dtype {grid.dtype}")
    grid = grid.astype(np.float64)
    if grid.ndim != 1 or grid.size < 2:
        raise DimensionError(f"times must be a 1-d array with at least 2 samples, got shape {grid.shape}")
    if not np.isfinite(grid).all():
        bad = int(np.argmax(~np.isfinite(grid)))
        raise NonFiniteError(f"times must contain only finite numbers, got times[{bad}]={float(grid[bad])!r}")
    step = grid[1] - grid[0]
    if grid[0] != 0.0 or not step > 0.0:
        raise FlexredValueError(f"times must start at 0 and increase, got times[0]={grid[0]!r}, times[1]={grid[1]!r}")
    deviation = float(np.max(np.abs(np.diff(grid) - step)))
    if deviation > 1e-9 * step:
        raise FlexredValueError(
            f"times must be uniformly spaced (the exact discretization uses one step), got step "
            f"deviations up to {deviation:.3g} s for a step of {step:.6g} s; use np.linspace(0, T, N)"
        )
    return grid


def sampled_step_response(sys: Any, times: Any) -> np.ndarray:
    """Exact samples of the unit step responses of ``sys`` (zero initial state).

    Parameters
    ----------
    sys : system-like
        See the module docstring; continuous time.
    times : array_like, shape (N,)
        Uniform sample times starting at 0 (s), e.g. ``np.linspace(0, T, N)``.

    Returns
    -------
    numpy.ndarray, shape (N, p, m)
        ``response[k, i, j]``: output ``i`` at ``times[k]`` for a unit step on input ``j``.

    Raises
    ------
    FlexredValueError
        Non-uniform grid, grid not starting at 0, or a response that overflows.
    DimensionError, FlexredTypeError, NonFiniteError
        Bad ``sys`` or ``times``.

    Examples
    --------
    >>> import control, numpy as np
    >>> from flexred.reduction.algorithms.metrics import sampled_step_response
    >>> y = sampled_step_response(control.tf([1.0], [1.0, 0.0]), np.linspace(0.0, 2.0, 5))
    >>> y[:, 0, 0]
    array([0. , 0.5, 1. , 1.5, 2. ])
    """
    grid = _uniform_times(times)
    A, B, C, D = system_arrays(sys)
    return _sampled_response(A, B, C, D, grid, "step")


def sampled_impulse_response(sys: Any, times: Any) -> np.ndarray:
    """Exact samples of ``C exp(A t) B`` (the impulse response without its ``D delta(t)`` part).

    Parameters, Returns and Raises as :func:`sampled_step_response`.

    Examples
    --------
    >>> import control, numpy as np
    >>> from flexred.reduction.algorithms.metrics import sampled_impulse_response
    >>> h = sampled_impulse_response(control.tf([1.0], [1.0, 0.0, 0.0]), np.linspace(0.0, 2.0, 5))
    >>> h[:, 0, 0]   # 1/s^2: h(t) = t
    array([0. , 0.5, 1. , 1.5, 2. ])
    """
    grid = _uniform_times(times)
    A, B, C, D = system_arrays(sys)
    return _sampled_response(A, B, C, D, grid, "impulse")


def _response_error(full: Any, reduced: Any, horizon: Any, n_samples: Any, kind: str) -> ResponseError:
    times = _time_grid(horizon, n_samples)
    full_arrays = system_arrays(full, "full")
    reduced_arrays = system_arrays(reduced, "reduced")
    p, m = full_arrays[3].shape
    if reduced_arrays[3].shape != (p, m):
        raise DimensionError(
            f"reduced must have the same numbers of outputs and inputs as full, (p, m) = ({p}, {m}); "
            f"got {reduced_arrays[3].shape}"
        )
    y_full = _sampled_response(*full_arrays, times, kind)
    y_reduced = _sampled_response(*reduced_arrays, times, kind)
    channel_error = np.max(np.abs(y_full - y_reduced), axis=0)
    channel_peak = np.max(np.abs(y_full), axis=0)
    max_abs_error = float(np.max(channel_error))
    full_peak = float(np.max(channel_peak))
    if full_peak == 0.0:
        raise FlexredValueError(
            f"the full model's {kind} response is identically zero on [0, {times[-1]!r}] s, so "
            "the relative error is undefined; check B, C (and D)"
        )
    return ResponseError(
        kind=kind,
        times=times,
        full=y_full,
        reduced=y_reduced,
        channel_max_abs_error=channel_error,
        channel_peak=channel_peak,
        max_abs_error=max_abs_error,
        full_peak=full_peak,
        relative_error=max_abs_error / full_peak,
    )


def step_error(full: Any, reduced: Any, horizon: float, *, n_samples: int = DEFAULT_N_SAMPLES) -> ResponseError:
    r"""Step-response error of ``reduced`` against ``full`` on ``[0, horizon]``.

    .. math::

        e_\infty = \max_{k, i, j} |y_{ij}(t_k) - y_{r,ij}(t_k)|, \qquad
        e_\mathrm{rel} = e_\infty / \max_{k, i, j} |y_{ij}(t_k)|,

    where :math:`y_{ij}` is output ``i`` for a unit step on input ``j`` and the samples
    :math:`t_k` are uniform. The samples are exact (zero-order-hold discretization with the
    matrix exponential; only rounding errors), also for models with integrators whose step
    responses grow; the error between samples is not checked.

    Parameters
    ----------
    full, reduced : system-like
        See the module docstring; same numbers of inputs ``m`` and outputs ``p``.
    horizon : float
        ``T > 0`` (s).
    n_samples : int, optional
        Number of samples including 0 and ``T``; default 2001.

    Returns
    -------
    ResponseError

    Raises
    ------
    DimensionError
        Different numbers of inputs or outputs.
    FlexredValueError
        ``horizon <= 0``, ``n_samples < 2``, responses overflowing, or a full response that is
        identically zero (relative error undefined).
    FlexredTypeError, NonFiniteError
        Bad systems or arguments.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.algorithms.metrics import step_error
    >>> full = control.tf([1.0], [1.0, 1.0]) * control.tf([1.0], [0.01, 1.0])
    >>> err = step_error(full, control.tf([1.0], [1.0, 1.0]), horizon=5.0)
    >>> err.full.shape, bool(0.005 < err.relative_error < 0.02)
    ((2001, 1, 1), True)
    """
    return _response_error(full, reduced, horizon, n_samples, "step")


def impulse_error(full: Any, reduced: Any, horizon: float, *, n_samples: int = DEFAULT_N_SAMPLES) -> ResponseError:
    r"""Impulse-response error of ``reduced`` against ``full`` on ``[0, horizon]``.

    As :func:`step_error` with the impulse responses :math:`C e^{At} B` (samples exact). The
    distributional part :math:`D\,\delta(t)` is not included (it cannot be sampled); compare
    ``D`` matrices separately if they may differ (balanced truncation keeps ``D``).

    Parameters, Returns, Raises
        As :func:`step_error`.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.algorithms.metrics import impulse_error
    >>> err = impulse_error(control.tf([1.0], [1.0, 0.0]), control.tf([1.0], [1.0, 0.0]), 1.0)
    >>> err.max_abs_error, err.full_peak
    (0.0, 1.0)
    """
    return _response_error(full, reduced, horizon, n_samples, "impulse")


def shifted_hinf_error(full: Any, reduced: Any, shift: float, *, tol: float = 1e-10) -> float:
    r"""Peak error gain on the line ``Re s = shift``: :math:`\|(G - G_r)(\cdot + a)\|_\infty`.

    .. math::

        \sup_{\omega \in \mathbb R}
        \sigma_{\max}\bigl( G(a + j\omega) - G_r(a + j\omega) \bigr),

    computed by SLICOT ``AB13DD`` (through ``slycot.ab13dd``, the routine behind
    :func:`control.linfnorm`) on the error system
    :math:`\bigl(\operatorname{diag}(A - aI, A_r - aI), [B; B_r], [C, -C_r], D - D_r\bigr)`.
    When the shifted error system is stable (always so for shifted balanced truncation with
    :math:`\sigma_r > \sigma_{r+1}`) this is its H-infinity norm; otherwise it is the L-infinity
    norm on the line, and it is reported as infinite if a pole of the error system lies on the
    line to within ``DEFAULT_STABILITY_MARGIN_RTOL * ||A_e - aI||_F`` (the rounding resolution
    of defective poles).

    Parameters
    ----------
    full, reduced : system-like
        See the module docstring; same numbers of inputs and outputs.
    shift : float
        The abscissa ``a`` (1/s) of the line; 0 gives the error on the imaginary axis.
    tol : float, optional
        Relative accuracy of ``AB13DD``, in (0, 1).

    Returns
    -------
    float
        The norm (units of the transfer function), ``inf`` if a pole lies on the line.

    Raises
    ------
    DimensionError, FlexredTypeError, NonFiniteError, FlexredValueError
        Bad systems or arguments.

    Examples
    --------
    >>> import control
    >>> from flexred.reduction.algorithms.metrics import shifted_hinf_error
    >>> G = control.tf([1.0], [1.0, 0.0])      # 1/s; on Re s = 1 the error to 0 is 1/|1 + jw|
    >>> round(shifted_hinf_error(G, (0.0, 0.0, 0.0, 0.0), 1.0), 10)   # zero model, one state
    1.0
    """
    from slycot import ab13dd

    shift = check_real_scalar(shift, "shift")
    tol = check_real_scalar(tol, "tol")
    if not 0.0 < tol < 1.0:
        raise FlexredValueError(f"tol must be in (0, 1), got tol={tol!r}")
    A, B, C, D = system_arrays(full, "full")
    Ar, Br, Cr, Dr = system_arrays(reduced, "reduced")
    if Dr.shape != D.shape:
        raise DimensionError(
            f"reduced must have the same numbers of outputs and inputs as full, (p, m) = {D.shape}; got {Dr.shape}"
        )
    n, r = A.shape[0], Ar.shape[0]
    Ae = scipy.linalg.block_diag(A, Ar)
    Ae.flat[:: n + r + 1] -= shift
    Be = np.vstack([B, Br])
    Ce = np.hstack([C, -Cr])
    De = D - Dr
    # a pole within the rounding resolution of the line (defective poles such as a rigid-body
    # double pole are determined only to about sqrt(eps) ||A||) counts as lying on it
    if np.any(np.abs(np.linalg.eigvals(Ae).real) <= DEFAULT_STABILITY_MARGIN_RTOL * np.linalg.norm(Ae)):
        return float("inf")
    p, m = De.shape
    jobd = "Z" if not De.any() else "D"
    gpeak, _ = ab13dd("C", "I", "S", jobd, n + r, m, p, Ae, np.eye(n + r), Be, Ce, De, tol)
    return float(gpeak)
