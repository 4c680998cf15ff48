r"""Reproduction of Example 1 of CMU-RI-TR-92-08 (the one-link arm, Table 1, :math:`H_r`, Figure 3).

What is reproduced, and how (details and evidence in ``docs/errata.md``, "Example 1"):

* **Table 1** -- the poles and zeros of a pinned-free Euler-Bernoulli beam with hub-torque input
  and tip-displacement output (:class:`flexred.models.one_link.OneLinkArm`, ``a = l = 1``), compared with
  the printed values at their 2 printed decimals.
* **The tenth-order model** the report reduced -- :func:`flexred.models.one_link.report_tenth_order_model`:
  :math:`H(s) = \prod_{i=1}^5(s^2-\sigma_i^2)/(s^2\prod_{j=1}^4(s^2+\omega_j^2))` with Table 1's
  *printed* roots.
* **The shift** ``a`` -- not printed; recovered by :func:`recover_shift`: fit ``a`` so that
  :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation` (order 2) reproduces the printed
  coefficients of :math:`H_r`, then bracket the interval of ``a`` for which every coefficient
  rounds to its printed 5 significant digits.
* **Figure 3** -- step responses of the full and the reduced model, with their difference, on a
  short and a long horizon (PNG).

The module follows the interface of :mod:`flexred.reduction.studies`: :func:`reproduce` and
:func:`format_text`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from flexred.errors import FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.models.one_link import OneLinkArm, PoleZeroModel, report_tenth_order_model
from flexred.models.report.example1 import (
    HR_DENOMINATOR,
    HR_NUMERATOR,
    TABLE1_POLES,
    TABLE1_ZEROS,
    PrintedNumber,
)
from flexred.reduction.reductors.shifted import shifted_balanced_truncation

__all__ = [
    "COEFFICIENT_NAMES",
    "ShiftRecovery",
    "reduced_coefficients",
    "recover_shift",
    "simplest_decimal",
    "step_responses",
    "reproduce",
    "reproduced",
    "format_text",
    "FIGURE_NAME",
]

#: The four printed (non-trivial) coefficients of H_r, in the order of :func:`reduced_coefficients`.
COEFFICIENT_NAMES: tuple[str, ...] = ("num s^1", "num s^0", "den s^1", "den s^0")

#: File name of Figure 3 inside ``outdir``.
FIGURE_NAME = "example1_figure3_step_responses.png"

#: Horizons (s) of the columns of Figure 3: short (flexible modes visible), the report-like
#: horizon, and a long one on which the reduced model's right-half-plane pole shows.
HORIZONS: tuple[float, ...] = (1.0, 50.0, 200.0)

#: Coarse logarithmic scan of the shift (1/s) that brackets the best fit.
_SCAN = np.geomspace(1e-3, 10.0, 81)


def _printed_targets() -> tuple[PrintedNumber, ...]:
    return (HR_NUMERATOR[1], HR_NUMERATOR[2], HR_DENOMINATOR[1], HR_DENOMINATOR[2])


def _transfer_coefficients(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and monic denominator of a SISO realization (Faddeev-LeVerrier; small n only)."""
    n = A.shape[0]
    den = np.zeros(n + 1)
    den[0] = 1.0
    num = np.zeros(n + 1)
    num[0] = D[0, 0]
    adjugate_term = np.eye(n)  # M_0
    for k in range(1, n + 1):
        product = A @ adjugate_term
        den[k] = -np.trace(product) / k
        num[k] = (C @ adjugate_term @ B)[0, 0] + D[0, 0] * den[k]
        adjugate_term = product + den[k] * np.eye(n)
    return num, den


def reduced_coefficients(full: Any, shift: float, order: int = 2) -> np.ndarray:
    """Coefficients of the shifted-balanced-truncation model of ``full``, as printed in the report.

    Parameters
    ----------
    full : control.StateSpace or PoleZeroModel
        The full SISO model (a :class:`PoleZeroModel` is realized in modal form).
    shift : float
        The shift ``a > 0`` (1/s).
    order : int, optional
        Reduced order, default 2.

    Returns
    -------
    numpy.ndarray, shape (2 * order,)
        Numerator coefficients below the leading one, then the monic denominator's, highest power
        first; for order 2: ``[num s^1, num s^0, den s^1, den s^0]`` (numerator divided by the
        denominator's leading coefficient, like the print).

    Raises
    ------
    FlexredValueError, StabilityError, MinimalityError
        From :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation`; FlexredValueError also for a
        model that is not SISO.
    """
    if isinstance(full, PoleZeroModel):
        full = full.to_statespace()
    result = shifted_balanced_truncation(full, order=order, shift=shift)
    reduced = result.reduced
    if (reduced.noutputs, reduced.ninputs) != (1, 1):
        raise FlexredValueError(
            "full must be a SISO model (1 output, 1 input), got "
            f"{reduced.noutputs} outputs and {reduced.ninputs} inputs"
        )
    num, den = _transfer_coefficients(
        np.asarray(reduced.A), np.asarray(reduced.B), np.asarray(reduced.C), np.asarray(reduced.D)
    )
    return np.concatenate([num[1:] / den[0], den[1:] / den[0]])


@dataclass(frozen=True, eq=False)
class ShiftRecovery:
    """The shift recovered from printed reduced-model coefficients.

    Attributes
    ----------
    shift : float
        Best fit (1/s): minimises the sum of squared deviations from the printed coefficients in
        units of half their last printed digit.
    interval : tuple of float or None
        ``(lower, upper)`` (1/s): the connected range of shifts around ``shift`` for which *every*
        coefficient rounds to its printed digits; None if no shift does.
    coefficient_intervals : tuple
        Per coefficient, ``(lower, upper)`` around ``shift`` where that coefficient rounds to its
        print, or None if it does not at ``shift``.
    coefficients : numpy.ndarray, shape (4,)
        The reduced coefficients at ``shift`` (order of :data:`COEFFICIENT_NAMES`).
    printed : tuple of PrintedNumber
        The printed coefficients.
    deviation_in_half_ulps : numpy.ndarray, shape (4,)
        ``(coefficients - printed) / half_ulp``; ``|.| <= 1`` means the printed digits are reproduced.
    simplest_decimal : float or None
        The decimal number with fewest digits inside ``interval`` (None without an interval).
    """

    shift: float
    interval: tuple[float, float] | None
    coefficient_intervals: tuple
    coefficients: np.ndarray
    printed: tuple
    deviation_in_half_ulps: np.ndarray
    simplest_decimal: float | None

    @property
    def matches(self) -> np.ndarray:
        """Boolean array (4,): coefficient rounds to its print at :attr:`shift`."""
        return np.array([p.contains(c) for p, c in zip(self.printed, self.coefficients)])


def _interval_edge(g, start: float, direction: float) -> float:
    """Walk from ``start`` (where g <= 0) in ``direction`` until g > 0, then bisect the sign change."""
    step = 1e-9 * start
    inner = start
    for _ in range(200):
        outer = start + direction * step
        if outer <= 0.0:
            raise FlexredValueError(f"the consistent shift interval reaches shift <= 0 from {start}")
        if g(outer) > 0.0:
            return brentq(g, min(inner, outer), max(inner, outer), xtol=1e-15 * start, rtol=1e-14)
        inner = outer
        step *= 2.0
    raise FlexredValueError(f"no end of the consistent shift interval found from {start} (direction {direction})")


def simplest_decimal(lower: float, upper: float) -> float:
    """The number with the fewest decimals in ``[lower, upper]`` (closest to the midpoint).

    Raises
    ------
    FlexredValueError
        ``lower > upper``.
    """
    if lower > upper:
        raise FlexredValueError(f"lower must be <= upper, got lower={lower}, upper={upper}")
    middle = 0.5 * (lower + upper)
    for decimals in range(0, 17):
        scale = 10.0**decimals
        candidate = round(middle * scale) / scale
        if lower <= candidate <= upper:
            return candidate
    return middle


def recover_shift(
    full: Any,
    printed: Sequence[PrintedNumber] | None = None,
    order: int = 2,
) -> ShiftRecovery:
    """Recover the unprinted shift ``a`` from the printed coefficients of the reduced model.

    1. scan ``a`` on a logarithmic grid over [1e-3, 10] 1/s and refine the best grid point by a
       bounded scalar minimisation of :math:`\\sum_k ((c_k(a) - p_k)/h_k)^2` (:math:`c_k`: the
       coefficients of :func:`reduced_coefficients`, :math:`p_k` the print, :math:`h_k` half its
       last digit);
    2. for each coefficient that rounds to its print at the best ``a``, walk outwards and bisect
       the two ends of the range of ``a`` where it still does; intersect the ranges.

    Parameters
    ----------
    full : control.StateSpace or PoleZeroModel
        The full model.
    printed : sequence of PrintedNumber, optional
        The printed coefficients in the order of :data:`COEFFICIENT_NAMES` (default: the report's
        :math:`H_r`, :mod:`flexred.models.report.example1`).
    order : int, optional
        Reduced order, default 2.

    Returns
    -------
    ShiftRecovery

    Raises
    ------
    FlexredTypeError
        An entry of ``printed`` that is not a :class:`PrintedNumber`.
    FlexredValueError
        ``printed`` not of length ``2 * order``, an entry marked exact (no rounding interval to
        fit), or errors of :func:`reduced_coefficients`.
    """
    if isinstance(full, PoleZeroModel):
        full = full.to_statespace()
    printed = tuple(_printed_targets() if printed is None else printed)
    if len(printed) != 2 * order:
        raise FlexredValueError(f"printed must hold {2 * order} coefficients for order {order}, got {len(printed)}")
    for index, item in enumerate(printed):
        if not isinstance(item, PrintedNumber):
            raise FlexredTypeError(f"printed[{index}] must be a PrintedNumber, got {type(item).__name__} {item!r}")
        if item.half_ulp <= 0.0:
            raise FlexredValueError(
                f"printed[{index}] must be a rounded print with half_ulp > 0 (the fit is measured in its "
                f"last digit), got the exact {item.text!r}"
            )
    values = np.array([p.value for p in printed])
    half = np.array([p.half_ulp for p in printed])

    def misfit(a: float) -> float:
        return float(np.sum(((reduced_coefficients(full, a, order) - values) / half) ** 2))

    scan = np.array([misfit(a) for a in _SCAN])
    best = int(np.argmin(scan))
    lower_bound = _SCAN[max(best - 1, 0)]
    upper_bound = _SCAN[min(best + 1, _SCAN.size - 1)]
    fit = minimize_scalar(misfit, bounds=(lower_bound, upper_bound), method="bounded", options={"xatol": 1e-13})
    shift = float(fit.x)
    coefficients = reduced_coefficients(full, shift, order)

    intervals = []
    for k, target in enumerate(printed):

        def outside(a: float, k: int = k, target: PrintedNumber = target) -> float:
            return abs(reduced_coefficients(full, a, order)[k] - target.value) - target.half_ulp

        if outside(shift) > 0.0:
            intervals.append(None)
            continue
        intervals.append((_interval_edge(outside, shift, -1.0), _interval_edge(outside, shift, +1.0)))
    if any(item is None for item in intervals):
        interval = None
    else:
        lower = max(item[0] for item in intervals)
        upper = min(item[1] for item in intervals)
        interval = (lower, upper) if lower <= upper else None
    return ShiftRecovery(
        shift=shift,
        interval=interval,
        coefficient_intervals=tuple(intervals),
        coefficients=coefficients,
        printed=printed,
        deviation_in_half_ulps=(coefficients - values) / half,
        simplest_decimal=None if interval is None else simplest_decimal(*interval),
    )


def step_responses(full: PoleZeroModel, reduced: Any, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""Unit-step responses of the full model (exact, modal sum) and of the reduced state space.

    The reduced response is propagated exactly on the evenly spaced grid: with
    :math:`z = [x; u]`, :math:`\dot z = M z`, :math:`M = [[A, B], [0, 0]]`, one matrix exponential
    :math:`\Phi = e^{M\,\Delta t}` gives :math:`z_{k+1} = \Phi z_k` (no inverse of ``A``, which
    may be singular, and one ``expm`` for the whole grid).

    Parameters
    ----------
    full : PoleZeroModel
        The full model.
    reduced : control.StateSpace
        SISO reduced model.
    t : array_like, shape (K,)
        Evenly spaced times starting at 0 (s), K >= 2.

    Returns
    -------
    y_full, y_reduced : numpy.ndarray, shape (K,)

    Raises
    ------
    FlexredValueError
        ``t`` not an evenly spaced grid starting at 0.
    NonFiniteError
        ``t`` with NaN or infinite entries.
    """
    from scipy.linalg import expm

    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or t[0] != 0.0:
        first = float(t.flat[0]) if t.size else None
        raise FlexredValueError(
            f"t must be a 1-D grid of >= 2 times starting at 0, got shape {t.shape} and t[0]={first!r}"
        )
    if not np.all(np.isfinite(t)):
        raise NonFiniteError(f"t must contain only finite times, got {float(t[~np.isfinite(t)][0])!r}")
    dt = t[1] - t[0]
    if dt <= 0.0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
        deviation = float(np.max(np.abs(np.diff(t) - dt)))
        raise FlexredValueError(
            f"t must be evenly spaced and increasing (e.g. np.linspace(0, T, K)), got step t[1]-t[0]={dt!r} "
            f"and step deviations up to {deviation:.3g} s"
        )
    y_full = full.step_response(t)
    A = np.asarray(reduced.A)
    B = np.asarray(reduced.B)
    C = np.asarray(reduced.C)
    D = float(np.asarray(reduced.D)[0, 0])
    n = A.shape[0]
    augmented = np.zeros((n + 1, n + 1))
    augmented[:n, :n] = A
    augmented[:n, n:] = B
    transition = expm(augmented * dt)
    state = np.zeros(n + 1)
    state[n] = 1.0  # unit step input, zero initial state
    y_reduced = np.empty(t.size)
    for k in range(t.size):
        y_reduced[k] = C[0] @ state[:n] + D
        state = transition @ state
    return y_full, y_reduced


def _plot_figure3(full: PoleZeroModel, reduced: Any, shift: float, path: Path) -> dict:
    # the object-oriented API: no pyplot state, and the caller's backend is left alone
    from matplotlib.figure import Figure

    horizons = HORIZONS
    fig = Figure(figsize=(5.2 * len(horizons), 7))
    axes = fig.subplots(2, len(horizons), sharex="col", gridspec_kw={"height_ratios": [2, 1]})
    summary = {}
    for column, horizon in enumerate(horizons):
        t = np.linspace(0.0, horizon, 1201)
        y_full, y_reduced = step_responses(full, reduced, t)
        error = y_full - y_reduced
        top, bottom = axes[0, column], axes[1, column]
        top.plot(t, y_full, "-", color="C0", lw=1.6, label="full model (10th order)")
        top.plot(t, y_reduced, "--", color="C3", lw=1.6, label=f"reduced model (2nd order, a = {shift:.4g} 1/s)")
        top.set_title(f"t in [0, {horizon:g}] s")
        if column == 0:
            top.set_ylabel("unit-step response y(t)\n(report's normalised output, dimensionless)")
        top.grid(True, alpha=0.3)
        top.legend(loc="lower left", fontsize=9)
        bottom.plot(t, error, color="k", lw=1.2)
        bottom.set_xlabel("time t [s]")
        if column == 0:
            bottom.set_ylabel("error y(t) - y_r(t)")
        bottom.grid(True, alpha=0.3)
        relative = float(np.max(np.abs(error)) / np.max(np.abs(y_full)))
        bottom.set_title(f"max |y - y_r| / max |y| = {relative:.2%}", fontsize=10)
        for ax in (top, bottom):
            ax.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
        summary[f"{horizon:g}"] = {
            "horizon": horizon,
            "max_abs_error": float(np.max(np.abs(error))),
            "max_abs_full": float(np.max(np.abs(y_full))),
            "relative_error": relative,
            "relative_error_at_end": float(abs(error[-1]) / abs(y_full[-1])),
        }
    fig.suptitle(
        "Example 1 (Figure 3 of CMU-RI-TR-92-08): unit-step responses of the full and the reduced model",
        fontsize=12,
    )
    fig.tight_layout()
    from flexred.output import save_figure

    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=130)
    return summary


def _table1_rows(arm: OneLinkArm) -> list[dict]:
    omegas = np.concatenate([[0.0], arm.natural_frequencies(len(TABLE1_POLES) - 1)])
    sigmas = arm.zeros(len(TABLE1_ZEROS))
    rows = []
    for pair, (pole_print, zero_print, omega, sigma) in enumerate(zip(TABLE1_POLES, TABLE1_ZEROS, omegas, sigmas), 1):
        rows.append(
            {
                "pair": pair,
                "pole": float(omega),
                "pole_printed": pole_print.text,
                "pole_matches": bool(pole_print.contains(float(omega))),
                "zero": float(sigma),
                "zero_printed": zero_print.text,
                "zero_matches": bool(zero_print.contains(float(sigma))),
            }
        )
    return rows


def _recovery_dict(recovery: ShiftRecovery) -> dict:
    return {
        "shift": recovery.shift,
        "interval": None if recovery.interval is None else list(recovery.interval),
        "simplest_decimal": recovery.simplest_decimal,
        "coefficients": recovery.coefficients.tolist(),
        "matches": recovery.matches.tolist(),
        "deviation_in_half_ulps": recovery.deviation_in_half_ulps.tolist(),
        "coefficient_intervals": [None if item is None else list(item) for item in recovery.coefficient_intervals],
    }


def reproduce(outdir: Path) -> dict:
    """Compute Example 1, write Figure 3 into ``outdir`` and return the results.

    Parameters
    ----------
    outdir : pathlib.Path
        Directory for the PNG (created if missing).

    Returns
    -------
    dict
        JSON-serialisable; keys documented in ``docs/reproduce.md`` ("Example 1").
    """
    outdir = Path(outdir)
    arm = OneLinkArm()
    table = _table1_rows(arm)
    full = report_tenth_order_model("printed")
    full_ss = full.to_statespace()
    recovery = recover_shift(full_ss)
    result = shifted_balanced_truncation(full_ss, order=2, shift=recovery.shift)
    num, den = _transfer_coefficients(
        np.asarray(result.reduced.A),
        np.asarray(result.reduced.B),
        np.asarray(result.reduced.C),
        np.asarray(result.reduced.D),
    )
    reduced_poles = np.sort(np.roots(den).real)
    reduced_zeros = np.sort(np.roots(num).real)
    printed_poles = np.sort(np.roots([p.value for p in HR_DENOMINATOR]).real)

    exact_recovery = recover_shift(report_tenth_order_model("exact"))
    full_num, full_den = full.polynomials()
    figure_path = outdir / FIGURE_NAME
    figure = _plot_figure3(full, result.reduced, recovery.shift, figure_path)

    return {
        "poles": [row["pole"] for row in table],
        "zeros": [row["zero"] for row in table],
        "table1": table,
        "shift": recovery.shift,
        "shift_interval": None if recovery.interval is None else list(recovery.interval),
        "shift_simplest_decimal": recovery.simplest_decimal,
        "shift_fit": _recovery_dict(recovery),
        "full": {
            "form": "prod_{i=1..5}(s^2 - z_i^2) / (s^2 prod_{j=1..4}(s^2 + w_j^2)), Table 1 printed roots",
            "num": full_num.tolist(),
            "den": full_den.tolist(),
            "feedthrough": full.feedthrough,
            "rigid_body_gain": full.rigid_body_gain,
        },
        "reduced": {
            "num": (num / den[0]).tolist(),
            "den": (den / den[0]).tolist(),
            "printed_num": [p.text for p in HR_NUMERATOR],
            "printed_den": [p.text for p in HR_DENOMINATOR],
            "matches": recovery.matches.tolist(),
            "poles": reduced_poles.tolist(),
            "zeros": reduced_zeros.tolist(),
            "printed_poles": printed_poles.tolist(),
            "hankel_singular_values": result.hankel_singular_values.tolist(),
            "error_bound": result.error_bound,
        },
        "exact_roots_fit": _recovery_dict(exact_recovery),
        "figure": str(figure_path),
        "figure_errors": figure,
    }


def reproduced(result: dict) -> tuple[bool, str]:
    """Whether :func:`reproduce`'s result still reproduces the printed reduced model ``H_r``.

    The criterion: every one of the four printed coefficients of ``H_r`` (section 4, 5
    significant digits) is matched at the recovered shift. Table 1's printed roots are the input
    of the full model (their own errata are in ``docs/errata.md``), so they are not part of it.

    Returns
    -------
    (bool, str)
        The verdict and a one-line summary, e.g. ``"4/4 printed H_r coefficients at 5 digits"``.
    """
    matches = list(result["reduced"]["matches"])
    return all(matches) and len(matches) == len(COEFFICIENT_NAMES), (
        f"{sum(bool(m) for m in matches)}/{len(COEFFICIENT_NAMES)} printed H_r coefficients at their printed 5 digits"
    )


def _fmt_interval(interval) -> str:
    if interval is None:
        return "none (not every coefficient can be matched)"
    return f"[{interval[0]:.9f}, {interval[1]:.9f}] 1/s"


def _second_order_text(n1: str, n0: str, d1: str, d0: str) -> str:
    """``(s^2 + n1 s + n0) / (s^2 + d1 s + d0)`` with the signs pulled out of the numbers' text."""

    def term(text: str, power: str) -> str:
        sign = "-" if text.startswith("-") else "+"
        return f" {sign} {text.lstrip('+-')}{power}"

    return f"(s^2{term(n1, ' s')}{term(n0, '')}) / (s^2{term(d1, ' s')}{term(d0, '')})"


def format_text(result: dict) -> str:
    """Human-readable report of :func:`reproduce`'s result (printed by ``flexred reproduce example1``)."""
    lines = [
        "Example 1: one-link flexible arm (pinned-free Euler-Bernoulli beam, a = l = 1,",
        "           hub torque -> tip displacement)",
        "",
        "Table 1 (computed vs printed; 'ok' = rounds to the printed 2 decimals)",
        f"{'pair':>4}  {'pole w [rad/s]':>15} {'printed':>8}      {'zero s [1/s]':>15} {'printed':>8}",
    ]
    for row in result["table1"]:
        pole_mark = "ok" if row["pole_matches"] else "NO"
        zero_mark = "ok" if row["zero_matches"] else "NO"
        lines.append(
            f"{row['pair']:>4}  {row['pole']:>15.6f} {row['pole_printed']:>8} {pole_mark:>3}  "
            f"{row['zero']:>15.6f} {row['zero_printed']:>8} {zero_mark:>3}"
        )
    lines.append("  poles are 0 (double) and +-j w; zeros are +-s (real)")
    lines.append("")
    fit = result["shift_fit"]
    lines.append("Full model reduced by the report: H(s) = prod(s^2 - z_i^2) / (s^2 prod(s^2 + w_j^2)),")
    lines.append("  Table 1's printed roots, monic numerator and denominator (D = 1)")
    lines.append(f"Recovered shift a = {result['shift']:.9f} 1/s (best fit)")
    lines.append(f"  interval consistent with all printed digits: {_fmt_interval(result['shift_interval'])}")
    if result["shift_simplest_decimal"] is not None:
        lines.append(f"  simplest decimal in the interval: a = {result['shift_simplest_decimal']:g}")
    lines.append("")
    num, den = result["reduced"]["num"], result["reduced"]["den"]
    pnum, pden = result["reduced"]["printed_num"], result["reduced"]["printed_den"]
    lines.append(f"Reduced model (order 2) at a = {result['shift']:.9f} 1/s:")
    computed_text = [f"{value:.5e}" for value in (num[1], num[2], den[1], den[2])]
    lines.append(f"  computed: H_r(s) = {_second_order_text(*computed_text)}")
    lines.append(f"  printed:  H_r(s) = {_second_order_text(pnum[1], pnum[2], pden[1], pden[2])}")
    lines.append("Coefficients at their printed 5 significant digits:")
    lines.append(f"{'coefficient':>12} {'computed':>16} {'printed':>12} {'dev [half ulp]':>15}  match")
    for name, value, printed, dev, ok in zip(
        COEFFICIENT_NAMES,
        fit["coefficients"],
        result["reduced"]["printed_num"][1:] + result["reduced"]["printed_den"][1:],
        fit["deviation_in_half_ulps"],
        fit["matches"],
    ):
        lines.append(f"{name:>12} {value:>16.8e} {printed:>12} {dev:>15.3f}  {'ok' if ok else 'NO'}")
    red = result["reduced"]
    lines.append(
        f"  reduced poles: {', '.join(f'{p:.6g}' for p in red['poles'])} 1/s "
        f"(printed H_r: {', '.join(f'{p:.6g}' for p in red['printed_poles'])}): one in the right half plane"
    )
    lines.append(
        f"  Hankel singular values of H(s + a): {', '.join(f'{h:.4g}' for h in red['hankel_singular_values'][:4])}, ..."
    )
    lines.append("")
    exact = result["exact_roots_fit"]
    lines.append("Same fit with the exact roots instead of Table 1's rounded ones:")
    lines.append(
        f"  best a = {exact['shift']:.9f} 1/s, deviations [half ulp] = "
        f"{', '.join(f'{d:+.1f}' for d in exact['deviation_in_half_ulps'])}; "
        f"interval: {_fmt_interval(exact['interval'])}"
    )
    lines.append("")
    lines.append(f"Figure 3 written to {result['figure']}")
    for key, err in result["figure_errors"].items():
        lines.append(
            f"  t in [0, {key}] s: max|y - y_r| / max|y| = {err['relative_error']:.3%}, "
            f"at t = {key} s: |y - y_r| / |y| = {err['relative_error_at_end']:.3%}"
        )
    return "\n".join(lines)
