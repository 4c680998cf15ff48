r"""Torsion shapes of a flexible link (a clamped-free shaft) and the cross integrals of its two bending planes.

Exact (rational) and cached, as :mod:`flexred.models.link_shapes`. The twist of a link of length
``L`` about its axis is :math:`φ(x) = \sum_k χ_k(\xi)\, t_k` (:math:`\xi = x/L`, coordinates
``t_k`` [rad]); the shapes vanish at the root (the joint's bearing holds the twist):

* ``"modes"``: :math:`χ_k' = \tilde P_{k-1}` (the shifted Legendre polynomial of degree
  ``k - 1``), so :math:`χ_k = \int_0^\xi \tilde P_{k-1}` and the stiffness
  :math:`\int χ_i'χ_j'\,d\xi = \delta_{ij}/(2i - 1)` is diagonal; :math:`χ_1 = \xi`, the others
  vanish at the tip.
* ``"elements"``: ``N`` equal linear elements, the nodal twists ``t_j`` at ``ξ_j = j/N``,
  ``j = 1..N`` (the root's removed).

:func:`torsion_integrals` gives ``mass`` :math:`\int χ_iχ_j`, ``stiffness`` :math:`\int
χ_i'χ_j'`, ``mean`` :math:`\int χ_i` and ``tip`` :math:`χ_i(1)`; :func:`cross_mass` the mass integral
:math:`\int ψ_i ψ^{o}_j` between the in-plane bending shapes of one boundary and the out-of-plane
ones (always clamped: the bearing holds the out-of-plane slope), which differ for a pinned link.

Examples
--------
>>> t = torsion_integrals("modes", 2)
>>> t.stiffness, t.tip
(((Fraction(1, 1), Fraction(0, 1)), (Fraction(0, 1), Fraction(1, 3))), (Fraction(1, 1), Fraction(0, 1)))
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction
from math import comb

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.link_shapes import KINDS, PiecewisePolynomial, shape_functions

__all__ = ["TorsionIntegrals", "cross_mass", "torsion_functions", "torsion_integrals"]

Matrix = tuple[tuple[Fraction, ...], ...]


def _legendre_piece(n: int) -> tuple[Fraction, ...]:
    """Ascending coefficients of :math:`\\tilde P_n(\\xi) = P_n(2\\xi - 1)`."""
    return tuple(Fraction((-1) ** (n + k) * comb(n, k) * comb(n + k, k)) for k in range(n + 1))


def _hat(j: int, N: int) -> PiecewisePolynomial:
    """The linear element's shape of node ``j`` (1..N) on ``N`` equal elements."""
    breaks = tuple(Fraction(i, N) for i in range(N + 1))
    pieces = []
    for e in range(N):
        if e == j - 1:  # rising: (ξ - ξ_e) N
            pieces.append((Fraction(-e), Fraction(N)))
        elif e == j:  # falling: 1 - (ξ - ξ_j) N
            pieces.append((Fraction(1 + j), Fraction(-N)))
        else:
            pieces.append((Fraction(0),))
    return PiecewisePolynomial(breaks, tuple(pieces))


@functools.lru_cache(maxsize=32)
def torsion_functions(kind: str, count: int) -> tuple[tuple[PiecewisePolynomial, ...], tuple[str, ...]]:
    """The twist shapes ``χ_k`` and their labels (``"t<k>"`` modes, ``"t<j>"`` nodes), see the module docstring.

    Raises
    ------
    FlexredValueError, FlexredTypeError
        An unknown ``kind``; a ``count`` that is not an integer >= 1.
    """
    if kind not in KINDS:
        raise FlexredValueError(f"kind={kind!r} is not allowed; one of {KINDS} is required")
    if isinstance(count, bool) or not isinstance(count, int):
        raise FlexredTypeError(
            f"the number of torsion {kind} must be an integer >= 1, got {count!r} ({type(count).__name__})"
        )
    if count < 1:
        raise FlexredValueError(f"the number of torsion {kind} must be an integer >= 1, got {count!r}")
    one = (Fraction(0), Fraction(1))
    if kind == "modes":
        shapes = tuple(PiecewisePolynomial(one, (_legendre_piece(k - 1),)).cumulative() for k in range(1, count + 1))
    else:
        shapes = tuple(_hat(j, count) for j in range(1, count + 1))
    return shapes, tuple(f"t{k}" for k in range(1, count + 1))


@dataclass(frozen=True)
class TorsionIntegrals:
    """Exact integrals of the twist shapes over ``ξ ∈ [0, 1]``.

    Attributes
    ----------
    kind : str
    count : int
    labels : tuple of str
        ``n = count`` labels.
    mass, stiffness : tuple of tuple of Fraction, (n, n)
        ``∫ χ_i χ_j``, ``∫ χ_i' χ_j'``.
    mean, tip : tuple of Fraction, (n,)
        ``∫ χ_i``, ``χ_i(1)``.
    """

    kind: str
    count: int
    labels: tuple[str, ...]
    mass: Matrix
    stiffness: Matrix
    mean: tuple[Fraction, ...]
    tip: tuple[Fraction, ...]


def _gram(f, g) -> Matrix:
    return tuple(tuple((a * b).integral() for b in g) for a in f)


@functools.lru_cache(maxsize=32)
def torsion_integrals(kind: str, count: int) -> TorsionIntegrals:
    """The exact integrals of :func:`torsion_functions` ``(kind, count)`` (computed once, cached)."""
    shapes, labels = torsion_functions(kind, count)
    d1 = [s.derivative() for s in shapes]
    mean, tip = tuple(s.integral() for s in shapes), tuple(s(1) for s in shapes)
    return TorsionIntegrals(kind, count, labels, _gram(shapes, shapes), _gram(d1, d1), mean, tip)


@functools.lru_cache(maxsize=32)
def cross_mass(kind: str, boundary: str, count: int) -> Matrix:
    """``∫ ψ_i ψ^o_j``: the in-plane shapes ``(kind, boundary, count)`` against the clamped out-of-plane ones."""
    inplane, _, _ = shape_functions(kind, boundary, count)
    outplane, _, _ = shape_functions(kind, "clamped", count)
    return _gram(inplane, outplane)
