"""Example 2 of CMU-RI-TR-92-08 (section 4): the radial model at θ2 = θ3 = 60°, as printed.

The report prints the full 8th-order transfer matrix ``NUM_ij / DEN`` of the radial model
(eq. 12) at ``θ2 = θ3 = 60°`` and the 7th-order model ``NR_ij / DENR`` its shifted balanced
truncation gives. Nothing else of the example is printed (no parameter values, no shift).

Conventions of this module (see ``docs/errata.md``, section "Example 2"):

* ``i`` of ``NUM_ij`` is the **output** (1..4: ``θ2, v̄_y2, θ3, v̄_y3``, the order of
  :math:`\\bar q_r`) and ``j`` the **input** (1..2: ``τ̄2, τ̄3``). The report's sentence "from the
  torque τ_i to the angle θ_j" has the indices the wrong way round (``j`` only runs to 2, and
  ``NUM_12 = NUM_31`` is the reciprocity ``θ2/τ̄3 = θ3/τ̄2``), and outputs 2 and 4 are
  deflections, not angles.
* Polynomials are in the normalized Laplace variable (time normalized by
  ``ω = sqrt(K_b3 / m3)``); ``DEN`` and ``DENR`` are monic as printed.
* Powers of ``s`` that the report does not print are exactly zero in the report (structural
  zeros: e.g. only even powers in ``NUM_ij``); they are kept as absent terms here.
* Each coefficient is stored as the decimal literal printed (after the OCR corrections listed
  in ``corrections``); its number of significant digits is that of the printed mantissa. Every
  coefficient of Example 2 carries **5 significant digits** (mantissas ``d.dddd``, including
  ``3.7313``, ``7.9596`` and ``3.6426`` which the report prints without exponent).

Provenance: CMU-RI-TR-92-08, section 4 "Model Reduction of Flexible manipulators", Example 2
"Finite-dimensional model" (the last example page, above Figure 4); the OCR text is
``shared/seeds/000_6c9dde9a63676b45.txt`` (lines 429-465), quoted verbatim in ``ocr``.

Examples
--------
>>> from flexred.models.report.example2 import FULL_NUMERATORS, FULL_DENOMINATOR
>>> FULL_NUMERATORS[0][1].name, FULL_NUMERATORS[0][1].output, FULL_NUMERATORS[0][1].input
('NUM_12', 'theta2', 'taubar3')
>>> FULL_DENOMINATOR.coefficients().tolist()
[1.0, 0.0, 230.1, 0.0, 11032.0, 0.0, 0.0, 0.0, 0.0]
>>> FULL_DENOMINATOR.significant_digits()
{6: 5, 4: 5}
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexred.errors import FlexredValueError

__all__ = [
    "ANGLES_DEG",
    "OUTPUTS",
    "INPUTS",
    "SOURCE",
    "PrintedPolynomial",
    "FULL_NUMERATORS",
    "FULL_DENOMINATOR",
    "REDUCED_NUMERATORS",
    "REDUCED_DENOMINATOR",
    "REDUCED_ORDER",
    "all_polynomials",
]

#: Configuration of Example 2: θ2 = θ3 = 60° (the only configuration printed).
ANGLES_DEG: dict[str, float] = {"theta2": 60.0, "theta3": 60.0}
#: Outputs in the order of the report's q̄_r (eq. 12): the row index i of NUM_ij.
OUTPUTS: tuple[str, ...] = ("theta2", "vbar_y2", "theta3", "vbar_y3")
#: Inputs (normalized joint torques τ̄2, τ̄3): the column index j of NUM_ij.
INPUTS: tuple[str, ...] = ("taubar2", "taubar3")
#: Order of the printed reduced model ("reduced to 7th order").
REDUCED_ORDER: int = 7
#: Where the numbers are printed.
SOURCE = "CMU-RI-TR-92-08, section 4, Example 2 (finite-dimensional model), theta2 = theta3 = 60 deg"


def _mantissa_digits(literal: str) -> int:
    mantissa = literal.lower().split("e")[0].lstrip("+-")
    return len(mantissa.replace(".", "").lstrip("0"))


@dataclass(frozen=True)
class PrintedPolynomial:
    """One polynomial in ``s`` printed in Example 2.

    Attributes
    ----------
    name : str
        The report's name, e.g. ``"NUM_12"`` or ``"DENR"``.
    terms : tuple of (int, str)
        ``(power of s, printed literal)`` for every printed term, powers counted in the whole
        polynomial (a printed factor ``s^2(...)`` is multiplied out). Absent powers are zero.
    degree : int
        Length of the coefficient vector minus 1 (8 for the full, 7 for the reduced model),
        so that numerators and denominators line up.
    ocr : str
        The OCR text of the line, verbatim (with its damage).
    corrections : tuple of str
        OCR or print corrections applied to obtain ``terms``; each is an entry of
        ``docs/errata.md`` ("Example 2").
    output, input : str or None
        Output and input names for a numerator (``None`` for a denominator).
    source : str
        Provenance (report section).
    """

    name: str
    terms: tuple[tuple[int, str], ...]
    degree: int
    ocr: str
    corrections: tuple[str, ...] = ()
    output: str | None = None
    input: str | None = None
    source: str = SOURCE

    def __post_init__(self) -> None:
        powers = [p for p, _ in self.terms]
        if len(set(powers)) != len(powers) or any(not 0 <= p <= self.degree for p in powers):
            raise FlexredValueError(f"terms of {self.name}: powers {powers} must be distinct and in 0..{self.degree}")

    def coefficients(self) -> np.ndarray:
        """Coefficients, highest power first, shape ``(degree + 1,)``; zeros where not printed."""
        out = np.zeros(self.degree + 1)
        for power, literal in self.terms:
            out[self.degree - power] = float(literal)
        return out

    def printed_powers(self) -> tuple[int, ...]:
        """Powers of ``s`` that carry a printed (non-zero) coefficient, descending."""
        return tuple(sorted((p for p, _ in self.terms), reverse=True))

    def significant_digits(self) -> dict[int, int]:
        """``{power: number of significant digits of the printed coefficient}``.

        The monic leading coefficient ``1`` of a denominator is exact and not included.
        """
        return {p: _mantissa_digits(lit) for p, lit in self.terms if lit != "1"}


def _num(name, out, inp, degree, ocr, terms, corrections=()):
    return PrintedPolynomial(
        name=name, terms=tuple(terms), degree=degree, ocr=ocr, corrections=tuple(corrections),
        output=OUTPUTS[out], input=INPUTS[inp],
    )  # fmt: skip


_F = 8  # degree of the full model's polynomials (DEN = s^4 (s^4 + ...))
_R = 7  # degree of the reduced model's polynomials (DENR = s^2 (s^5 + ...))
_INDEX = "index convention: i = output, j = input (docs/errata.md, Example 2, E2-1)"

#: ``FULL_NUMERATORS[i][j]`` is the printed ``NUM_(i+1)(j+1)`` (i: output, j: input).
FULL_NUMERATORS: tuple[tuple[PrintedPolynomial, ...], ...] = (
    (
        _num("NUM_11", 0, 0, _F, "NUM_{11} = s^{2}(2.6823e + 01s^{4} + 3.7052e + 03s^{2} + 9.1806e + 03)",
             [(6, "2.6823e+01"), (4, "3.7052e+03"), (2, "9.1806e+03")], [_INDEX]),
        _num("NUM_12", 0, 1, _F, "NUM_{12} = s^{2}(1.7131e + 03s^{2} - 1.3589e + 04)",
             [(4, "1.7131e+03"), (2, "-1.3589e+04")], [_INDEX]),
    ),
    (
        _num("NUM_21", 1, 0, _F, "NUM_{21} = s^{4}(-2.6823e + 01s^{2} - 3.5937e + 03)",
             [(6, "-2.6823e+01"), (4, "-3.5937e+03")], [_INDEX]),
        _num("NUM_22", 1, 1, _F, "NUM_{22} = -1.9382e + 03s^{4}",
             [(4, "-1.9382e+03")], [_INDEX]),
    ),
    (
        _num("NUM_31", 2, 0, _F, "NUM_{31} = s^{2}(1.7131e + 03s^{2} - 1.3589e + 04)",
             [(4, "1.7131e+03"), (2, "-1.3589e+04")], [_INDEX]),
        _num("NUM_32", 2, 1, _F, "NUM_{32} = s^{2}(7.4510e + 01s^{4} + 7.6274e + 03s^{2} + 3.0999e + 04)",
             [(6, "7.4510e+01"), (4, "7.6274e+03"), (2, "3.0999e+04")], [_INDEX]),
    ),
    (
        _num("NUM_41", 3, 0, _F, "NUM_{41} = s^{4}(-2.6823e + 01s^{2} - 5.4970e + 03)",
             [(6, "-2.6823e+01"), (4, "-5.4970e+03")], [_INDEX]),
        _num("NUM_42", 3, 1, _F, "NUM_{42} = s^4(-7.4510e + 01s^2 - 9.1002e + 03)",
             [(6, "-7.4510e+01"), (4, "-9.1002e+03")], [_INDEX]),
    ),
)  # fmt: skip

#: The printed ``DEN = s^4 (s^4 + 2.3010e+02 s^2 + 1.1032e+04)``.
FULL_DENOMINATOR = PrintedPolynomial(
    name="DEN", degree=_F, ocr="DEN = s^4(s^4 + 2.3010e + 02s^2 + 1.1032e + 04)",
    terms=((8, "1"), (6, "2.3010e+02"), (4, "1.1032e+04")),
)  # fmt: skip

#: ``REDUCED_NUMERATORS[i][j]`` is the printed ``NR_(i+1)(j+1)`` of the 7th-order model.
REDUCED_NUMERATORS: tuple[tuple[PrintedPolynomial, ...], ...] = (
    (
        _num("NR_11", 0, 0, _R,
             "NR_{11} = 3.4686e - 01s^6 + 2.6394e + 01s^5 + 7.6040e + 01s^4 + 3.6210e + 03s^3 + 3.3186e + 03s^2 + 7.0192e + 03s - 9.9127e + 02",
             [(6, "3.4686e-01"), (5, "2.6394e+01"), (4, "7.6040e+01"), (3, "3.6210e+03"),
              (2, "3.3186e+03"), (1, "7.0192e+03"), (0, "-9.9127e+02")], [_INDEX]),
        _num("NR_12", 0, 1, _R,
             "NR_{12} = 1.6638e - 01s^{6} - 3.4956e - 01s^{5} + 3.8582e + 01s^{4} + 1.6517e + 03s^{3} + 1.6239e + 03s^{2} - 1.4633e + 04s + 2.0666e + 03)",
             [(6, "1.6638e-01"), (5, "-3.4956e-01"), (4, "3.8582e+01"), (3, "1.6517e+03"),
              (2, "1.6239e+03"), (1, "-1.4633e+04"), (0, "2.0666e+03")],
             [_INDEX, "unbalanced ')' at the end dropped (E2-5)"]),
    ),
    (
        _num("NR_21", 1, 0, _R,
             "NR_{21} = s^{2}(-4.6450e - 04s^{4} - 2.6773e + 01s^{3} + 3.7313s^{2} - 3.5851D + 03s + 5.0513e + 02)",
             [(6, "-4.6450e-04"), (5, "-2.6773e+01"), (4, "3.7313e+00"), (3, "-3.5851e+03"),
              (2, "5.0513e+02")],
             [_INDEX, "'3.5851D + 03' read as -3.5851e+03 (Fortran-style exponent D, E2-6)",
              "'3.7313' printed without exponent: 3.7313e+00, 5 digits (E2-7)"]),
        _num("NR_22", 1, 1, _R,
             "NR_{22} = s^{2}(-2.2280e - 04s^{4} + 2.4323e - 02s^{3} - 6.9621e - 02s^{2} - 1.9340e + 03s + 2.7257e + 02)",
             [(6, "-2.2280e-04"), (5, "2.4323e-02"), (4, "-6.9621e-02"), (3, "-1.9340e+03"),
              (2, "2.7257e+02")], [_INDEX]),
    ),
    (
        _num("NR_31", 2, 0, _R,
             "NR_{31} = 1.6667e - 01s^{6} - 2.5671e - 01s^{5} + 3.8477e + 01s^{4} + 1.6660e + 03s^{3} + 1.6091e + 03s^{2} - 1.4628e + 04s^{2}.0660e + 03)",
             [(6, "1.6667e-01"), (5, "-2.5671e-01"), (4, "3.8477e+01"), (3, "1.6660e+03"),
              (2, "1.6091e+03"), (1, "-1.4628e+04"), (0, "2.0660e+03")],
             [_INDEX, "'- 1.4628e + 04s^{2}.0660e + 03)' read as '- 1.4628e+04 s + 2.0660e+03' (E2-8)",
              "unbalanced ')' at the end dropped (E2-5)"]),
        _num("NR_32", 2, 1, _R,
             "NR_{32} = 7.9945e - 02s^6 + 7.4317e + 01s^5 + 7.9596s^4 + 7.5946e + 03s^3 - 1.7942e + 02s^2 + 3.0496e + 04s - 4.3073e + 03)",
             [(6, "7.9945e-02"), (5, "7.4317e+01"), (4, "7.9596e+00"), (3, "7.5946e+03"),
              (2, "-1.7942e+02"), (1, "3.0496e+04"), (0, "-4.3073e+03")],
             [_INDEX, "'7.9596' printed without exponent: 7.9596e+00, 5 digits (E2-7)",
              "unbalanced ')' at the end dropped (E2-5)"]),
    ),
    (
        _num("NR_41", 3, 0, _R,
             "NR_{41} = s^2(-4.1424e - 04s^4 - 2.6699e + 01s^3 + 3.6426s^2 - 5.4776e + 03s + 7.7092e + 02)",
             [(6, "-4.1424e-04"), (5, "-2.6699e+01"), (4, "3.6426e+00"), (3, "-5.4776e+03"),
              (2, "7.7092e+02")],
             [_INDEX, "'3.6426' printed without exponent: 3.6426e+00, 5 digits (E2-7)"]),
        _num("NR_42", 3, 1, _R,
             "NR_{42} = s^2(-1.9869e - 04s^4 - 7.4450e + 01s^3 + 1.0504e + 01s^2 - 9.0908e + 03s + 1.2826e + 03)",
             [(6, "-1.9869e-04"), (5, "-7.4450e+01"), (4, "1.0504e+01"), (3, "-9.0908e+03"),
              (2, "1.2826e+03")], [_INDEX]),
    ),
)  # fmt: skip

#: The printed ``DENR = s^2 (s^5 - 1.4289e-01 s^4 + 2.3010e+02 s^3 - 3.2765e+01 s^2
#: + 1.1032e+04 s - 1.5582e+03)``.
REDUCED_DENOMINATOR = PrintedPolynomial(
    name="DENR", degree=_R,
    ocr="DENR = s^2(s^5-1.4289e-01s^4+2.3010e+02s^3-3.2765e+01s^2+1.1032e+04s-1.5582e+03)",
    terms=((7, "1"), (6, "-1.4289e-01"), (5, "2.3010e+02"), (4, "-3.2765e+01"),
           (3, "1.1032e+04"), (2, "-1.5582e+03")),
)  # fmt: skip


def all_polynomials() -> tuple[PrintedPolynomial, ...]:
    """Every printed polynomial of Example 2: 8 NUM, DEN, 8 NR, DENR (18)."""
    out = [p for row in FULL_NUMERATORS for p in row] + [FULL_DENOMINATOR]
    out += [p for row in REDUCED_NUMERATORS for p in row] + [REDUCED_DENOMINATOR]
    return tuple(out)
