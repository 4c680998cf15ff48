r"""Example 2 of CMU-RI-TR-92-08: the radial model at θ2 = θ3 = 60° and its 7th-order reduction.

What the report prints and what is recovered here (``flexred reproduce example2``):

1. The parameters ``j2, j3, m, l, k`` are not printed; they are identified from the printed
   ``NUM_ij / DEN`` (:func:`flexred.models.manipulator.identify.identify_radial_parameters`).
2. The shift ``a`` of the shifted balanced truncation is not printed either; it is recovered from
   ``DENR`` with the identified parameters (:func:`shift_from_denominator`: the ``s^6``
   coefficient of ``DENR`` is ``-(sum of the reduced poles)``, monotone in ``a``), and then
   parameters and shift are refined together so that **all** printed ``NUM/DEN`` and ``NR/DENR``
   coefficients round to their printed 5 digits (:func:`identify_parameters_and_shift`).
3. Every printed coefficient is compared with the computed one at its printed digits, and the
   powers the report does not print must vanish (:func:`compare_with_print`).
4. Figure 4: step responses of the full and the reduced model (:func:`plot_step_responses`).

The identification evaluates the closed-form radial model of
:func:`flexred.models.manipulator.identify.radial_matrices` (fast, derived independently); the models
reported by :func:`reproduce` are evaluated from the generated code of the sympy derivation
(:func:`generated_full_model`, ``flexred.codegen.load("radial")``) and reduced by
:func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation`; ``result["cross_check"]`` records that
both paths agree.

All quantities are normalized (time by ``ω = sqrt(K_b3/m3)``, torques by ``K_b3 ℓ3²``).
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import numpy as np

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.manipulator.identify import (
    RADIAL_PARAMETER_NAMES,
    RadialParameters,
    RoundingFit,
    fit_to_printed_digits,
    full_model_coefficients,
    identify_radial_parameters,
    pick_coefficients,
    printed_full_model_data,
    printed_polynomial_data,
    radial_matrices,
    radial_state_space,
    second_order_transfer_coefficients,
    state_space_transfer_coefficients,
)
from flexred.models.report import example2 as printed_report
from flexred.reduction.reductors.shifted import shifted_balanced_truncation, shifted_balanced_truncation_arrays

__all__ = [
    "THETA3",
    "ReducedModel",
    "reduce_radial",
    "printed_reduced_model_data",
    "shift_from_denominator",
    "identify_parameters_and_shift",
    "compare_with_print",
    "generated_full_model",
    "step_responses",
    "plot_step_responses",
    "reproduce",
    "reproduced",
    "format_text",
]

#: θ3 of Example 2 [rad] (the radial model does not depend on θ2).
THETA3 = float(np.deg2rad(printed_report.ANGLES_DEG["theta3"]))
#: Relative size (to the polynomial's largest coefficient) below which a computed coefficient
#: counts as the zero the report prints by leaving the power out.
STRUCTURAL_ZERO_RTOL = 1e-8
#: Normalized time horizon of Figure 4.
FIGURE_HORIZON = 10.0
#: The file :func:`reproduce` writes into ``outdir``.
FIGURE_NAME = "example2_figure4.png"


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """The 7th-order model of Example 2 for given parameters and shift.

    Attributes
    ----------
    A (r, r), B (r, 2), C (4, r) : numpy.ndarray
        Reduced realization (shift added back), normalized time.
    num : numpy.ndarray, shape (4, 2, r + 1)
        Numerators, highest power first (``num[i, j]``: output i, input j).
    den : numpy.ndarray, shape (r + 1,)
        Monic denominator.
    hankel_singular_values : numpy.ndarray, shape (8,)
        Of the shifted full model.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    num: np.ndarray
    den: np.ndarray
    hankel_singular_values: np.ndarray


def reduce_radial(params: RadialParameters, shift: float, order: int = printed_report.REDUCED_ORDER) -> ReducedModel:
    """Shifted balanced truncation of the radial model at θ3 = 60°.

    Parameters
    ----------
    params : RadialParameters
    shift : float
        ``a > 0`` (normalized 1/time).
    order : int, optional
        States kept (7, the report's).

    Returns
    -------
    ReducedModel

    Raises
    ------
    FlexredValueError, FlexredTypeError
        From :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation_arrays` (e.g. ``shift <= 0``).
    """
    A, B, C = radial_state_space(THETA3, params)
    red = shifted_balanced_truncation_arrays(A, B, C, np.zeros((C.shape[0], B.shape[1])), order, shift)
    num, den = state_space_transfer_coefficients(red.A, red.B, red.C)
    return ReducedModel(red.A, red.B, red.C, num, den, np.asarray(red.hankel_singular_values))


def printed_reduced_model_data():
    """Printed non-zero coefficients of ``NR_ij`` and ``DENR`` (48 + 5 = 53 values).

    Returns
    -------
    printed (53,), digits (53,), labels, index
        As :func:`flexred.models.manipulator.identify.printed_full_model_data`, for degree 7.
    """
    return printed_polynomial_data(printed_report.REDUCED_NUMERATORS, printed_report.REDUCED_DENOMINATOR)


def shift_from_denominator(params: RadialParameters, bracket: tuple[float, float] = (0.02, 2.0)) -> float:
    """The shift for which the reduced model's ``s^6`` coefficient equals the printed ``DENR``'s.

    The ``s^6`` coefficient of the monic ``DENR`` is minus the sum of the reduced poles; for this
    model it decreases monotonically with ``a`` on ``bracket`` (about ``-0.71 a``), so the root is
    unique there.

    Parameters
    ----------
    params : RadialParameters
    bracket : (float, float), optional
        Search interval of ``a``.

    Returns
    -------
    float

    Raises
    ------
    FlexredValueError
        If the printed coefficient is not bracketed.
    """
    from scipy.optimize import brentq

    target = printed_report.REDUCED_DENOMINATOR.coefficients()[1]

    def f(a):
        return reduce_radial(params, a).den[1] - target

    lo, hi = bracket
    if not 0 < lo < hi or f(lo) * f(hi) > 0:
        raise FlexredValueError(f"bracket: got {bracket}, expected 0 < lo < hi with the printed DENR s^6 between")
    return float(brentq(f, lo, hi, xtol=1e-14, rtol=1e-14))


def identify_parameters_and_shift(full_fit: RoundingFit | None = None) -> tuple[RoundingFit, RoundingFit]:
    """Parameters and shift that reproduce every printed coefficient of Example 2 at 5 digits.

    Starts from the parameters identified from ``NUM/DEN`` and the shift from
    :func:`shift_from_denominator`, then finds the Chebyshev centre (in rounding units) of all 72
    printed coefficients (19 of ``NUM/DEN``, 48 of ``NR``, 5 of ``DENR``) over the six unknowns.

    Returns
    -------
    full_fit : RoundingFit
        Parameters from ``NUM/DEN`` alone (5 unknowns, 19 values).
    joint_fit : RoundingFit
        ``j2, j3, m, l, k, a`` from all 72 values.
    """
    if full_fit is None:
        full_fit = identify_radial_parameters(printed_report.ANGLES_DEG["theta3"])
    a0 = shift_from_denominator(RadialParameters.from_array(full_fit.x))
    pf, df, lf, idx_f = printed_full_model_data()
    pr, dr, lr, idx_r = printed_reduced_model_data()
    printed = np.concatenate([pf, pr])
    digits = np.concatenate([df, dr])

    def fun(x):
        params = RadialParameters.from_array(x[:5])
        num, den = full_model_coefficients(THETA3, params)
        red = reduce_radial(params, x[5])
        return np.concatenate([pick_coefficients(num, den, idx_f), pick_coefficients(red.num, red.den, idx_r)])

    joint = fit_to_printed_digits(
        fun, printed, digits, RADIAL_PARAMETER_NAMES + ("a",), np.r_[full_fit.x, a0],
        labels=lf + lr, least_squares_first=False, centre_iterations=5,
    )  # fmt: skip
    return full_fit, joint


def compare_with_print(computed_num, computed_den, polys_grid, den_poly) -> list[dict]:
    """Compare computed polynomials with printed ones, coefficient by coefficient.

    Parameters
    ----------
    computed_num : array_like, shape (4, 2, d + 1)
    computed_den : array_like, shape (d + 1,)
    polys_grid : tuple of tuple of PrintedPolynomial
        ``printed_report.FULL_NUMERATORS`` or ``REDUCED_NUMERATORS``.
    den_poly : PrintedPolynomial

    Returns
    -------
    list of dict
        One row per power of every polynomial: ``name``, ``power``, ``printed`` (or None where the
        report prints no term), ``digits``, ``computed``, ``rounded`` (the computed value rounded
        to the printed digits), ``ok`` (``rounded == printed``; for unprinted powers
        ``|computed| <= STRUCTURAL_ZERO_RTOL * max|coefficients|``).
    """
    rows = []
    polys = [(p, np.asarray(computed_num)[i, j]) for i, r in enumerate(polys_grid) for j, p in enumerate(r)]
    polys.append((den_poly, np.asarray(computed_den)))
    for poly, comp in polys:
        if comp.size != poly.degree + 1:
            raise FlexredValueError(f"computed {poly.name}: got {comp.size} coefficients, expected {poly.degree + 1}")
        pr, dig = poly.coefficients(), poly.significant_digits()
        scale = np.max(np.abs(comp))
        for p in range(poly.degree, -1, -1):
            c = float(comp[poly.degree - p])
            if p in dig:
                rounded = float(f"{c:.{dig[p] - 1}e}")
                ok = rounded == float(pr[poly.degree - p])
                rows.append(dict(name=poly.name, power=p, printed=float(pr[poly.degree - p]), digits=dig[p],
                                 computed=c, rounded=rounded, ok=bool(ok)))  # fmt: skip
            elif poly.degree - p == 0 and poly is den_poly:
                rows.append(dict(name=poly.name, power=p, printed=1.0, digits=None, computed=c, rounded=c,
                                 ok=bool(abs(c - 1.0) < 1e-12)))  # fmt: skip
            else:
                rows.append(dict(name=poly.name, power=p, printed=None, digits=None, computed=c, rounded=None,
                                 ok=bool(abs(c) <= STRUCTURAL_ZERO_RTOL * scale)))  # fmt: skip
    return rows


def generated_full_model(params: RadialParameters):
    """The radial model at θ2 = θ3 = 60° from the generated code of the sympy derivation.

    ``flexred.codegen.load("radial")`` evaluates :func:`flexred.models.manipulator.symbolic.symbolic_model`
    ("radial", derived from the 13-coordinate energies) without recompiling; ``j1`` and ``kt``,
    which the radial model does not contain, are taken from
    :data:`flexred.models.manipulator.parameters.DEFAULT_NORMALIZED`.

    Parameters
    ----------
    params : RadialParameters
        ``j2, j3, m, l, k`` (normalized).

    Returns
    -------
    models.second_order.SecondOrderModel
        Coordinates/outputs ``theta2, vbar_y2, theta3, vbar_y3``, inputs ``taubar2, taubar3``.

    Raises
    ------
    FlexredValueError
        If the generated model's coordinates or inputs are not those of Example 2.
    """
    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED

    if not isinstance(params, RadialParameters):
        raise FlexredTypeError(f"params: got {type(params).__name__}, expected RadialParameters")
    generated = codegen.load("radial", compile=False)
    values = DEFAULT_NORMALIZED.replace(**params.__dict__)
    angles = np.deg2rad([0.0, printed_report.ANGLES_DEG["theta2"], printed_report.ANGLES_DEG["theta3"]])
    model = generated.second_order(angles, values)
    if tuple(model.outputs) != printed_report.OUTPUTS or tuple(model.inputs) != printed_report.INPUTS:
        raise FlexredValueError(
            f"codegen radial model: outputs {model.outputs}, inputs {model.inputs}; expected "
            f"{printed_report.OUTPUTS}, {printed_report.INPUTS}"
        )
    return model


def step_responses(full_model, reduced: ReducedModel, horizon: float = FIGURE_HORIZON, n: int = 801):
    """Unit-step responses of the full (8 states) and the reduced model, both inputs.

    Parameters
    ----------
    full_model : models.second_order.SecondOrderModel
        The full radial model (e.g. :func:`generated_full_model`).
    reduced : ReducedModel
    horizon : float, optional
        End of the normalized time interval (> 0).
    n : int, optional
        Number of time points.

    Returns
    -------
    t : numpy.ndarray, shape (n,)
        Normalized time.
    y_full, y_reduced : numpy.ndarray, shape (4, 2, n)
        ``y[i, j]``: output i for a unit step of input j.

    Raises
    ------
    FlexredValueError
        ``horizon`` not a finite number > 0.
    FlexredTypeError
        ``full_model`` without ``to_statespace()``.
    """
    import control

    if isinstance(horizon, bool) or not (isinstance(horizon, (int, float)) and np.isfinite(horizon) and horizon > 0):
        raise FlexredValueError(f"horizon: got {horizon!r}, expected a finite number > 0")
    if not callable(getattr(full_model, "to_statespace", None)):
        raise FlexredTypeError(f"full_model: got {type(full_model).__name__}, expected a SecondOrderModel")
    t = np.linspace(0.0, float(horizon), n)
    full = full_model.to_statespace()
    red = control.ss(reduced.A, reduced.B, reduced.C, np.zeros((reduced.C.shape[0], reduced.B.shape[1])))
    y_full = np.asarray(control.step_response(full, T=t).outputs)
    y_red = np.asarray(control.step_response(red, T=t).outputs)
    return t, y_full, y_red


def plot_step_responses(t, y_full, y_reduced, path: pathlib.Path, *, shift: float) -> pathlib.Path:
    """Draw Figure 4 (responses and their errors, 4 outputs x 2 inputs) into ``path`` (PNG).

    Parameters
    ----------
    t : numpy.ndarray, shape (n,)
        Normalized time.
    y_full, y_reduced : numpy.ndarray, shape (4, 2, n)
        Unit-step responses (:func:`step_responses`), ``y[i, j]``: output i, input j.
    path : pathlib.Path
        Output file (PNG).
    shift : float
        The shift ``a`` used for the reduced model (for the legend).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    # the object-oriented API: no pyplot state, and the caller's backend is left alone
    from matplotlib.figure import Figure

    names = ["θ2 [rad]", "v̄_y2 [-]", "θ3 [rad]", "v̄_y3 [-]"]
    inputs = ["τ̄2", "τ̄3"]
    fig = Figure(figsize=(13, 10), layout="constrained")
    axes = fig.subplots(4, 4, sharex=True)
    for j in range(2):
        for i in range(4):
            ax = axes[i, 2 * j]
            ax.plot(t, y_full[i, j], "-", color="C0", lw=1.6, label="full model (8 states)")
            ax.plot(t, y_reduced[i, j], "--", color="C3", lw=1.4, label=f"reduced (7 states, a = {shift:.4g})")
            ax.set_ylabel(names[i])
            ax.grid(alpha=0.3)
            if i == 0:
                ax.set_title(f"step of {inputs[j]}: response")
            axe = axes[i, 2 * j + 1]
            axe.plot(t, y_reduced[i, j] - y_full[i, j], color="k", lw=1.0)
            axe.grid(alpha=0.3)
            axe.ticklabel_format(axis="y", style="sci", scilimits=(-2, 3))
            if i == 0:
                axe.set_title(f"step of {inputs[j]}: error reduced - full")
    for ax in axes[-1]:
        ax.set_xlabel("normalized time ω t")
    axes[0, 0].legend(loc="upper left", fontsize=8)
    fig.suptitle("Example 2 (Figure 4): radial model at θ2 = θ3 = 60°, unit steps of the normalized torques")
    from flexred.output import save_figure

    return save_figure(fig, pathlib.Path(path), dpi=120)


def _max_rel(a, b) -> float:
    """Largest relative difference over the entries of ``b`` that are not structural zeros."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    keep = np.abs(b) > STRUCTURAL_ZERO_RTOL * np.max(np.abs(b))
    return float(np.max(np.abs(a[keep] - b[keep]) / np.abs(b[keep])))


def _fit_dict(fit: RoundingFit) -> dict:
    return {
        name: {"value": float(v), "lower": float(lo), "upper": float(hi)}
        for name, v, lo, hi in zip(fit.names, fit.x, fit.lower, fit.upper)
    }


def reproduce(outdir) -> dict:
    """Identify, reduce, compare with the print and draw Figure 4 into ``outdir``.

    Parameters
    ----------
    outdir : str or pathlib.Path
        Existing or new directory for ``example2_figure4.png``.

    Returns
    -------
    dict
        JSON-serialisable; keys documented in ``docs/reproduce.md`` ("Example 2").

    Raises
    ------
    FlexredTypeError
        ``outdir`` not a path.
    """
    if not isinstance(outdir, (str, pathlib.Path)):
        raise FlexredTypeError(f"outdir: got {type(outdir).__name__}, expected str or pathlib.Path")
    outdir = pathlib.Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)

    full_fit, joint = identify_parameters_and_shift()
    params = RadialParameters.from_array(joint.x[:5])
    shift = float(joint.x[5])
    shift_from_den = shift_from_denominator(RadialParameters.from_array(full_fit.x))
    # the reported models come from the generated code of the sympy derivation; the
    # identification used the closed form of identify.radial_matrices: both must agree
    model = generated_full_model(params)
    M_ref, K_ref = radial_matrices(THETA3, params)
    num, den = second_order_transfer_coefficients(model.M, model.K, model.B, model.C)
    reduction = shifted_balanced_truncation(model, order=printed_report.REDUCED_ORDER, shift=shift)
    r_ss = reduction.reduced
    r_num, r_den = state_space_transfer_coefficients(r_ss.A, r_ss.B, r_ss.C)
    red = ReducedModel(np.asarray(r_ss.A), np.asarray(r_ss.B), np.asarray(r_ss.C), r_num, r_den,
                       np.asarray(reduction.hankel_singular_values))  # fmt: skip
    closed = reduce_radial(params, shift)
    num_closed, den_closed = full_model_coefficients(THETA3, params)
    cross_check = {
        "model": "flexred.codegen.load('radial') (sympy derivation) vs identify.radial_matrices (closed form)",
        "max_abs_difference_M": float(np.max(np.abs(model.M - M_ref))),
        "max_abs_difference_K": float(np.max(np.abs(model.K - K_ref))),
        "max_rel_difference_full_coefficients": _max_rel(np.r_[num.ravel(), den], np.r_[num_closed.ravel(), den_closed]),
        "max_rel_difference_reduced_coefficients": _max_rel(np.r_[red.num.ravel(), red.den],
                                                            np.r_[closed.num.ravel(), closed.den]),
    }  # fmt: skip
    full_rows = compare_with_print(num, den, printed_report.FULL_NUMERATORS, printed_report.FULL_DENOMINATOR)
    red_rows = compare_with_print(
        red.num, red.den, printed_report.REDUCED_NUMERATORS, printed_report.REDUCED_DENOMINATOR
    )
    poles = np.linalg.eigvals(red.A)
    rhp = poles[np.real(poles) > 1e-6]
    t, y_full, y_red = step_responses(model, red)
    fig = plot_step_responses(t, y_full, y_red, outdir / FIGURE_NAME, shift=shift)
    err = np.max(np.abs(y_red - y_full), axis=2)
    scale = np.max(np.abs(y_full), axis=2)

    def counts(rows):
        printed_rows = [r for r in rows if r["digits"] is not None]
        return {
            "printed_coefficients": len(printed_rows),
            "matched": sum(r["ok"] for r in printed_rows),
            "structural_zeros": sum(r["printed"] is None for r in rows),
            "structural_zeros_ok": sum(r["ok"] for r in rows if r["printed"] is None),
        }

    return {
        "theta_deg": dict(printed_report.ANGLES_DEG),
        "outputs": list(printed_report.OUTPUTS),
        "inputs": list(printed_report.INPUTS),
        "parameters": {name: float(v) for name, v in zip(RADIAL_PARAMETER_NAMES, joint.x[:5])},
        "parameter_ranges": _fit_dict(joint),
        "parameter_ranges_full_only": _fit_dict(full_fit),
        "margin": {"full_only": full_fit.margin, "joint": joint.margin},
        "shift": shift,
        "shift_interval": [float(joint.lower[5]), float(joint.upper[5])],
        "shift_from_denominator": shift_from_den,
        "full": {
            "num": num.tolist(), "den": den.tolist(),
            "comparison": full_rows, "summary": counts(full_rows),
        },
        "reduced": {
            "num": red.num.tolist(), "den": red.den.tolist(),
            "comparison": red_rows, "summary": counts(red_rows),
            "poles": [[float(p.real), float(p.imag)] for p in poles],
            "rhp_poles": [[float(p.real), float(p.imag)] for p in rhp],
            "hankel_singular_values": red.hankel_singular_values.tolist(),
        },
        "step": {
            "horizon": FIGURE_HORIZON,
            "max_abs_error": err.tolist(),
            "max_abs_full": scale.tolist(),
        },
        "cross_check": cross_check,
        "figure": str(fig),
    }  # fmt: skip


def reproduced(result: dict) -> tuple[bool, str]:
    """Whether :func:`reproduce`'s result still reproduces every printed coefficient of Example 2.

    The criterion: all printed coefficients of NUM/DEN (full model, 19) and NR/DENR (reduced
    model, 53) are reproduced at their printed digits, and every unprinted power vanishes. The
    numbers come from the generated model (``flexred.codegen.load("radial")``, i.e. the energies),
    so an edit of the energies that changes the model shows here.

    Returns
    -------
    (bool, str)
    """
    parts, ok = [], True
    for key, title in (("full", "NUM/DEN"), ("reduced", "NR/DENR")):
        s = result[key]["summary"]
        ok &= s["matched"] == s["printed_coefficients"] and s["structural_zeros_ok"] == s["structural_zeros"]
        parts.append(
            f"{title} {s['matched']}/{s['printed_coefficients']} printed coefficients, "
            f"{s['structural_zeros_ok']}/{s['structural_zeros']} unprinted powers vanish"
        )
    return bool(ok), "; ".join(parts)


def _poly_str(coefs) -> str:
    return "[" + ", ".join(f"{c: .5e}" for c in coefs) + "]"


def format_text(result: dict) -> str:
    """Human-readable report of :func:`reproduce`'s result."""
    lines = ["Example 2: radial model at theta2 = theta3 = 60 deg (CMU-RI-TR-92-08, section 4)", ""]
    lines.append("Identified normalized parameters (all 72 printed coefficients at 5 digits; range = feasible set):")
    for name, d in result["parameter_ranges"].items():
        if name == "a":
            continue
        f = result["parameter_ranges_full_only"][name]
        lines.append(
            f"  {name:2s} = {d['value']:.8g}   in [{d['lower']:.8g}, {d['upper']:.8g}]"
            f"   (NUM/DEN alone: [{f['lower']:.8g}, {f['upper']:.8g}])"
        )
    lines.append(
        f"  rounding margin: NUM/DEN alone {result['margin']['full_only']:.3f}, all coefficients "
        f"{result['margin']['joint']:.3f} (half units of the last digit; > 0: every value reproduced)"
    )
    lines.append("")
    lo, hi = result["shift_interval"]
    lines.append(f"Recovered shift a = {result['shift']:.8g}  in [{lo:.8g}, {hi:.8g}]"
                 f"  (from DENR s^6 alone: {result['shift_from_denominator']:.8g})")  # fmt: skip
    for key, title in (("full", "Full model NUM_ij / DEN"), ("reduced", "Reduced model NR_ij / DENR")):
        s = result[key]["summary"]
        lines.append("")
        lines.append(
            f"{title}: {s['matched']}/{s['printed_coefficients']} printed coefficients reproduced at their printed "
            f"digits; {s['structural_zeros_ok']}/{s['structural_zeros']} unprinted powers vanish"
        )
        lines.append(f"  {'poly':7s} {'pow':>3s} {'printed':>12s} {'computed':>16s}  ok")
        for r in result[key]["comparison"]:
            if r["digits"] is None:
                continue
            lines.append(
                f"  {r['name']:7s} {r['power']:3d} {r['printed']:12.4e} {r['computed']:16.8e}  {'yes' if r['ok'] else 'NO'}"
            )
    rhp = result["reduced"]["rhp_poles"]
    lines.append("")
    lines.append("Reduced-model poles with Re > 0: " + ", ".join(f"{re:+.6f}{im:+.6f}j" for re, im in rhp))
    cc = result["cross_check"]
    lines.append(
        f"Cross-check {cc['model']}: max |dM| = {cc['max_abs_difference_M']:.1e}, max |dK| = "
        f"{cc['max_abs_difference_K']:.1e}, coefficients rel. {cc['max_rel_difference_full_coefficients']:.1e} "
        f"(full), {cc['max_rel_difference_reduced_coefficients']:.1e} (reduced)"
    )
    lines.append(f"Figure 4: {result['figure']}")
    return "\n".join(lines)
