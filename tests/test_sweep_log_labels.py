"""The summary figure's log axes are labelled in plain text, without matplotlib's mathtext parser
(issue 16, item 3: building the parser and parsing the labels was a third of the figure's cost in a
fresh ``flexred sweep`` process). The labels are those the axes' formatters give for their locators'
ticks, as drawing asks for them (no figure is drawn: the test stays fast)."""

from __future__ import annotations

import pytest

from flexred.reduction.sweep.log_labels import plain_log_label
from flexred.reduction.sweep.summary import summary_figure
from test_sweep_figure import synthetic

_NORMAL = str.maketrans("⁻⁰¹²³⁴⁵⁶⁷⁸⁹−", "-0123456789-")


def _value(label: str) -> float:
    """The number a plain label shows: ``10⁻²`` -> 0.01, ``2×10⁻¹`` -> 0.2."""
    mantissa, _, power = label.rpartition("×")
    base, exponent = power[:2], power[2:].translate(_NORMAL)
    return (float(mantissa) if mantissa else 1.0) * float(base) ** int(exponent or 1)


@pytest.mark.parametrize(
    "mathtext, plain",
    [
        (r"$\mathdefault{10^{-12}}$", "10⁻¹²"),
        (r"$\mathdefault{10^{0}}$", "10⁰"),
        (r"$\mathdefault{10^{3}}$", "10³"),
        (r"$\mathdefault{2\times10^{-1}}$", "2×10⁻¹"),
        (r"$\mathdefault{-10^{2}}$", "−10²"),
        (r"$\mathdefault{10^{-1.50}}$", r"$\mathdefault{10^{-1.50}}$"),  # fractional exponent: mathtext's
        ("", ""),
        ("0.5", "0.5"),
    ],
)
def test_mathtext_labels_become_plain_text(mathtext, plain):
    assert plain_log_label(mathtext) == plain


def test_the_summary_figures_log_axes_are_labelled_without_mathtext():
    """Every log axis (the HSVs, the colorbars of the bound and step-error maps) labels its ticks in
    plain text, each label its tick's value (the labels as drawing asks for them; before: mathtext)."""
    fig = summary_figure(synthetic(3, 4))
    log_axes = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis) if axis.get_scale() == "log"]
    assert len(log_axes) >= 3
    checked = 0
    for axis in log_axes:
        lo, hi = sorted(axis.get_view_interval())
        for locator, formatter in ((axis.get_major_locator(), axis.get_major_formatter()),
                                   (axis.get_minor_locator(), axis.get_minor_formatter())):  # fmt: skip
            locs = [v for v in locator() if lo <= v <= hi]
            for loc, label in zip(locs, formatter.format_ticks(locs)):
                assert "$" not in label, label
                if label:  # each label shows its tick's value
                    assert _value(label) == pytest.approx(loc, rel=1e-12)
                    checked += 1
    assert checked >= 4
