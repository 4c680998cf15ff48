"""The summary figure's log axes are labelled in plain text, without matplotlib's mathtext parser
(issue 16, item 3: building the parser and parsing the labels was a third of the figure's cost in a
fresh ``flexred sweep`` process)."""

from __future__ import annotations

import io

import matplotlib.mathtext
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


def test_the_summary_figure_is_drawn_without_the_mathtext_parser(monkeypatch):
    def refuse(self, s, *args, **kwargs):
        raise AssertionError(f"mathtext parsed {s!r}")

    monkeypatch.setattr(matplotlib.mathtext.MathTextParser, "parse", refuse)
    for depends in (("theta2", "theta3"),):  # maps with log colorbars, the HSVs on a log axis
        fig = summary_figure(synthetic(3, 4, depends=depends))
        fig.savefig(io.BytesIO(), format="png", dpi=30)
        log_axes = [axis for ax in fig.axes for axis in (ax.xaxis, ax.yaxis) if axis.get_scale() == "log"]
        checked = 0
        for axis in log_axes:
            lo, hi = sorted(axis.get_view_interval())
            ticks = [t for t in axis.get_major_ticks() + axis.get_minor_ticks()
                     if lo <= t.get_loc() <= hi and t.label1.get_visible() and t.label1.get_text()]  # fmt: skip
            for tick in ticks:  # each label shows its tick's value
                assert _value(tick.label1.get_text()) == pytest.approx(tick.get_loc(), rel=1e-12)
            checked += len(ticks)
        assert len(log_axes) >= 2 and checked >= 4
