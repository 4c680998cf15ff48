"""Tick labels of the summary figure's log axes in plain text (``10⁻²``, ``2×10⁻¹``) instead of mathtext.

matplotlib labels a log axis with mathtext strings (``$\\mathdefault{10^{-2}}$``); laying them out
builds matplotlib's mathtext parser and parses every label once per process: about a third of the
summary figure's cost in a fresh ``flexred sweep`` process (0.25–0.4 s of CPU under load). The same
numbers in Unicode superscripts are drawn as ordinary text. A label of another form (a fractional
exponent, TeX) is left to mathtext.
"""

from __future__ import annotations

import re

from matplotlib.ticker import Formatter, LogFormatterMathtext

__all__ = ["PlainLogFormatter", "plain_log_label", "use_plain_log_labels"]

_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
_MATHTEXT = re.compile(r"\$\\mathdefault\{(.*)\}\$")
_EXPONENT = re.compile(r"\^\{(-?[0-9]+)\}")


def plain_log_label(label: str) -> str:
    """``label`` of a log axis's mathtext formatter in plain text, or ``label`` unchanged.

    Examples
    --------
    >>> plain_log_label(r"$\\mathdefault{10^{-12}}$"), plain_log_label(r"$\\mathdefault{2\\times10^{-1}}$")
    ('10⁻¹²', '2×10⁻¹')
    >>> plain_log_label(r"$\\mathdefault{10^{-1.50}}$")  # a fractional exponent: left to mathtext
    '$\\\\mathdefault{10^{-1.50}}$'
    """
    match = _MATHTEXT.fullmatch(label)
    if match is None:
        return label
    body = _EXPONENT.sub(lambda m: m.group(1).translate(_SUPERSCRIPT), match.group(1).replace(r"\times", "×"))
    if any(c in body for c in "\\{}^_$"):
        return label
    return body[:1].replace("-", "−") + body[1:]  # a leading sign as mathtext draws it (U+2212)


class PlainLogFormatter(Formatter):
    """A log axis's formatter (``inner``, which decides which ticks get labels) with plain-text labels."""

    def __init__(self, inner: Formatter) -> None:
        self.inner = inner

    def set_axis(self, axis) -> None:
        super().set_axis(axis)
        self.inner.set_axis(axis)

    def set_locs(self, locs) -> None:
        super().set_locs(locs)
        self.inner.set_locs(locs)

    def __call__(self, x, pos=None) -> str:
        return plain_log_label(self.inner(x, pos))

    def format_data(self, value) -> str:
        return self.inner.format_data(value)

    def format_data_short(self, value) -> str:
        return self.inner.format_data_short(value)


def use_plain_log_labels(fig) -> None:
    """Give every log-scaled axis of ``fig`` (colorbars included) plain-text tick labels."""
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            if axis.get_scale() != "log":
                continue
            for formatter, setter in ((axis.get_major_formatter(), axis.set_major_formatter),
                                      (axis.get_minor_formatter(), axis.set_minor_formatter)):  # fmt: skip
                if isinstance(formatter, LogFormatterMathtext):
                    setter(PlainLogFormatter(formatter))
