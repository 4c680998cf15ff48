r"""Numbers printed for Example 1 (the one-link arm) in CMU-RI-TR-92-08, with provenance.

Every number is kept as the *text* the report prints, so that its precision is part of the
record: ``"15.42"`` carries 2 decimals, ``"1.6013e4"`` (printed :math:`1.6013 \times 10^4`)
carries 5 significant digits. :class:`PrintedNumber` turns the text into the interval of real
numbers that round to it, and tests compare computed values with exactly that interval.

Sources (section 4 of the report, "Example 1: Infinite-dimensional model"; the OCR text
``shared/seeds/000_6c9dde9a63676b45.txt`` carries no page numbers, so none are given):

* :data:`TABLE1_POLES`, :data:`TABLE1_ZEROS` -- Table 1, "Poles and zeros of the flexible
  manipulator", five rows ("pairs"). The pole column prints ``0.00`` in row 1 (the double pole
  of the rigid-body mode) and :math:`\pm\omega j` in rows 2-5; the zero column prints
  :math:`\pm\sigma` (real zeros) in every row. Both are stored without sign and ``j``.
* :data:`HR_NUMERATOR`, :data:`HR_DENOMINATOR` -- the displayed second-order model

  .. math::

      H_r(s) = \frac{s^2 + 1.6013\times 10^{4}\, s - 7.6801\times 10^{5}}
                    {s^2 + 3.3671\times 10^{-3}\, s - 3.3552\times 10^{-4}},

  coefficients highest power first. The leading 1 of each polynomial is printed implicitly
  (as :math:`s^2`) and is exact.

Corrections are not applied here; see ``docs/errata.md`` ("Example 1").

Examples
--------
>>> from flexred.models.report.example1 import TABLE1_POLES
>>> TABLE1_POLES[1].text, TABLE1_POLES[1].decimals
('15.42', 2)
>>> TABLE1_POLES[1].contains(15.4182)
True
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass, field

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = [
    "PrintedNumber",
    "TABLE1_POLES",
    "TABLE1_ZEROS",
    "HR_NUMERATOR",
    "HR_DENOMINATOR",
    "TABLE1_SOURCE",
    "HR_SOURCE",
]

TABLE1_SOURCE = "CMU-RI-TR-92-08, section 4, Example 1, Table 1"
HR_SOURCE = "CMU-RI-TR-92-08, section 4, Example 1, displayed H_r(s) below Table 1"

_FIXED = re.compile(r"^[+-]?\d+(\.(\d+))?$")
_SCIENTIFIC = re.compile(r"^[+-]?\d\.(\d+)e[+-]?\d+$")


@dataclass(frozen=True)
class PrintedNumber:
    """A number as printed in the report, with the precision its print carries.

    Parameters
    ----------
    text : str
        The printed digits, normalised to Python syntax: fixed point (``"15.42"``, 2 decimals)
        or scientific with one leading digit (``"-7.6801e5"`` for :math:`-7.6801\\times10^5`,
        5 significant digits). ``"1"`` is an exact integer (an implicit leading coefficient).
    source : str
        Where it is printed (table/equation and row or position).
    exact : bool, optional
        True if the value is exact rather than rounded (the implicit leading 1 of a monic
        polynomial). Default False.

    Attributes
    ----------
    value : float
        ``float(text)``.
    half_ulp : float
        Half a unit in the last printed digit (0 if ``exact``): every real number in
        ``[value - half_ulp, value + half_ulp]`` prints as ``text``.

    Raises
    ------
    FlexredTypeError
        ``text`` or ``source`` not a str.
    FlexredValueError
        ``text`` neither fixed point nor normalised scientific notation.
    """

    text: str
    source: str
    exact: bool = False
    value: float = field(init=False)
    half_ulp: float = field(init=False)

    def __post_init__(self) -> None:
        if not isinstance(self.text, str):
            raise FlexredTypeError(f"text must be a str, got {self.text!r} ({type(self.text).__name__})")
        if not isinstance(self.source, str):
            raise FlexredTypeError(f"source must be a str, got {self.source!r} ({type(self.source).__name__})")
        fixed = _FIXED.match(self.text)
        scientific = _SCIENTIFIC.match(self.text)
        if fixed is None and scientific is None:
            raise FlexredValueError(
                f"text must be a fixed-point ('15.42') or normalised scientific ('1.6013e4') number, got {self.text!r}"
            )
        value = float(self.text)
        if self.exact:
            half_ulp = 0.0
        elif fixed is not None:
            decimals = len(fixed.group(2) or "")
            half_ulp = 0.5 * 10.0**-decimals
        else:
            mantissa_decimals = len(scientific.group(1))
            exponent = int(self.text.split("e")[1])
            half_ulp = 0.5 * 10.0 ** (exponent - mantissa_decimals)
        object.__setattr__(self, "value", value)
        object.__setattr__(self, "half_ulp", half_ulp)

    @property
    def decimals(self) -> int | None:
        """Number of printed decimals of a fixed-point print, None for scientific notation."""
        match = _FIXED.match(self.text)
        if match is None:
            return None
        return len(match.group(2) or "")

    @property
    def significant_digits(self) -> int:
        """Number of printed significant digits (leading zeros not counted)."""
        digits = self.text.split("e")[0].lstrip("+-").replace(".", "").lstrip("0")
        return max(len(digits), 1)

    @property
    def interval(self) -> tuple[float, float]:
        """``(value - half_ulp, value + half_ulp)``: the reals that print as ``text``."""
        return (self.value - self.half_ulp, self.value + self.half_ulp)

    def contains(self, x: float) -> bool:
        """True if ``x`` rounds to the printed text (closed interval; a relative slack of
        ``1e-12`` absorbs the binary representation of the decimal bounds).

        Raises
        ------
        FlexredTypeError
            ``x`` is not a real number.
        """
        if isinstance(x, bool) or not isinstance(x, numbers.Real):
            raise FlexredTypeError(f"x must be a real number, got {x!r} ({type(x).__name__})")
        x = float(x)
        slack = 1e-12 * max(abs(self.value), self.half_ulp)
        return math.isfinite(x) and abs(x - self.value) <= self.half_ulp + slack


def _row(kind: str, row: int) -> str:
    return f"{TABLE1_SOURCE}, column '{kind}', pair {row}"


#: Table 1, column "Poles": imaginary parts (rad/s); row 1 ("0.00") is the rigid-body double pole.
TABLE1_POLES: tuple[PrintedNumber, ...] = tuple(
    PrintedNumber(text, _row("Poles", i + 1)) for i, text in enumerate(("0.00", "15.42", "49.97", "104.25", "178.27"))
)

#: Table 1, column "Zeros": the real zeros are at +-value (1/s).
TABLE1_ZEROS: tuple[PrintedNumber, ...] = tuple(
    PrintedNumber(text, _row("Zeros", i + 1)) for i, text in enumerate(("11.18", "60.45", "149.27", "277.58", "445.35"))
)

#: Numerator of the printed H_r(s), highest power first (s^2, s^1, s^0).
HR_NUMERATOR: tuple[PrintedNumber, ...] = (
    PrintedNumber("1", f"{HR_SOURCE}, numerator, s^2 (implicit)", exact=True),
    PrintedNumber("1.6013e4", f"{HR_SOURCE}, numerator, s^1"),
    PrintedNumber("-7.6801e5", f"{HR_SOURCE}, numerator, s^0"),
)

#: Denominator of the printed H_r(s), highest power first (monic).
HR_DENOMINATOR: tuple[PrintedNumber, ...] = (
    PrintedNumber("1", f"{HR_SOURCE}, denominator, s^2 (implicit)", exact=True),
    PrintedNumber("3.3671e-3", f"{HR_SOURCE}, denominator, s^1"),
    PrintedNumber("-3.3552e-4", f"{HR_SOURCE}, denominator, s^0"),
)
