"""The matrices of eqs. 11-12 of CMU-RI-TR-92-08 (section 2.2), as printed, and as corrected.

The printed matrices are written as read from the OCR text (``shared/seeds/000_6c9dde9a63676b45.txt``),
in the normalized parameters and angle symbols of :func:`flexred.models.manipulator.energies.default_energies`.
The corrections are decided in ``tests/test_manipulator_condense.py`` by invariants (symmetry, the
θ3 = 0 case, a rigid link) and the printed transfer functions of Example 2, and recorded in
``docs/errata.md`` (Section 2.2, entries S2.2-4 to S2.2-6; Example 2, E2-2). The derived models
(:func:`flexred.models.manipulator.symbolic.symbolic_model`) equal the corrected matrices symbolically.

Attributes
----------
PRINTED_MT, PRINTED_KT : sympy.Matrix, shape (3, 3)
    M̄_t, K̄_t of eq. 11 (tangential model, q̄_t = [θ1, v̄_z2, v̄_z3]). Two OCR readings are
    applied already, both recorded in docs/errata.md: ``k_1`` in K̄_t(2,2) is ``k_t``, and
    K̄_t(2,3), printed ``-6cos θ3/(4ℓ)`` without its ``/Δ1``, carries the ``/Δ1`` of K̄_t(3,2)
    (S2.2-4; K̄_t is a Hessian, hence symmetric).
PRINTED_MR, PRINTED_KR : sympy.Matrix, shape (4, 4)
    M̄_r, K̄_r of eq. 12 (radial model, q̄_r = [θ2, v̄_y2, θ3, v̄_y3]).
CORRECTED_KT, CORRECTED_KR : sympy.Matrix
    The same with the errata applied (M̄_t and M̄_r are correct as printed).
DELTA1_PRINTED, DELTA1, DELTA2 : sympy.Expr
    Δ1 as printed and corrected; Δ2 = 4kℓ² + 3.
"""

from __future__ import annotations

import sympy as sp

from flexred.models.manipulator.energies import default_energies

__all__ = [
    "PRINTED_MT",
    "PRINTED_KT",
    "PRINTED_MR",
    "PRINTED_KR",
    "CORRECTED_KT",
    "CORRECTED_KR",
    "DELTA1_PRINTED",
    "DELTA1",
    "DELTA2",
]

_E = default_energies()
TH1, TH2, TH3 = _E.angles
J1, J2, J3, M_, L, K, KT = _E.normalized_parameters

# ---- the report's matrices, as printed (OCR read) --------------------------------------------
LX = L * sp.cos(TH2) + sp.cos(TH2 + TH3)  # ℓ_x (eq. 11)
PRINTED_MT = sp.Matrix([
    [J1 + M_ * L**2 * sp.cos(TH2) ** 2 + LX**2, M_ * L * sp.cos(TH2) + LX, LX],
    [M_ * L * sp.cos(TH2) + LX, M_ + 1, 1],
    [LX, 1, 1],
])  # fmt: skip
DELTA1_PRINTED = sp.cos(TH3) ** 2 / (4 * K * L) + sp.sin(TH3) ** 2 / KT + sp.Rational(1, 3)
PRINTED_KT = sp.Matrix([
    [0, 0, 0],
    [0, 3 * K * (sp.cos(TH3) ** 2 / (K * L**2) + sp.sin(TH3) ** 2 / KT + sp.Rational(1, 3)) / DELTA1_PRINTED,
     -(6 * sp.cos(TH3) / (4 * L)) / DELTA1_PRINTED],
    [0, -(6 * sp.cos(TH3) / (4 * L)) / DELTA1_PRINTED, 1 / DELTA1_PRINTED],
])  # fmt: skip
C3 = sp.cos(TH3)
PRINTED_MR = sp.Matrix([
    [J2 + M_ * L**2 + L**2 + 1 + 2 * L * C3, M_ * L + L + C3, 1 + L * C3, 1 + L * C3],
    [M_ * L + L + C3, M_ + 1, C3, C3],
    [1 + L * C3, C3, 1 + J3, 1],
    [1 + L * C3, C3, 1, 1],
])  # fmt: skip
DELTA2 = 4 * K * L**2 + 3
PRINTED_KR = sp.Matrix([
    [0, 0, 0, 0],
    [0, 12 * K * L * (K * L + 3) / DELTA2, 0, -18 * K * L / DELTA2],
    [0, 0, 0, 0],
    [0, -13 * K * L / DELTA2, 0, 12 * K * L**2 / DELTA2],
])  # fmt: skip

# ---- the corrections (docs/errata.md, Section 2.2) -------------------------------------------
DELTA1 = sp.cos(TH3) ** 2 / (4 * K * L**2) + sp.sin(TH3) ** 2 / KT + sp.Rational(1, 3)  # 4kℓ -> 4kℓ²
CORRECTED_KT = PRINTED_KT.subs(DELTA1_PRINTED, DELTA1)
CORRECTED_KR = PRINTED_KR.copy()
CORRECTED_KR[1, 1] = 12 * K * (K * L**2 + 3) / DELTA2  # 12kℓ(kℓ+3) -> 12k(kℓ²+3)
CORRECTED_KR[3, 1] = -18 * K * L / DELTA2  # -13kℓ -> -18kℓ (OCR / symmetry)
