r"""Shape functions of flexible links and their integrals, exact (rational) and cached.

A link of length ``L`` deflects transversely by :math:`w(x) = \sum_k L^{p_k} \psi_k(\xi)\, e_k`
(:math:`\xi = x/L`): ``p_k = 0`` for a coordinate in metres (an assumed-mode amplitude, a nodal
deflection), ``p_k = 1`` for a nodal slope in radians. The shapes :math:`\psi_k` are piecewise
polynomials on ``[0, 1]`` with rational coefficients, so every integral the energies need is a
rational number, computed once per ``(kind, boundary, count)`` with :class:`fractions.Fraction`
(:func:`shape_integrals`, ``functools.lru_cache``):

* ``"modes"`` (assumed modes): :math:`\psi_k'' = \tilde P_{k-1}`, the shifted Legendre polynomial
  of degree ``k - 1`` on ``[0, 1]``, integrated twice from the root, so the bending stiffness
  :math:`\int \psi_i''\psi_j''\,d\xi = \delta_{ij}/(2i - 1)` is diagonal and the mass matrix well
  conditioned (no monomials). ``boundary="clamped"``: :math:`\psi(0) = \psi'(0) = 0` (the link's
  frame is the root tangent); the first two shapes are scaled to unit tip deflection
  (:math:`\psi_1 = \xi^2`, :math:`\psi_2 = 3\xi^2 - 2\xi^3`), the others have zero tip deflection
  and slope and unit curvature at the tip. ``boundary="pinned"``: :math:`\psi(0) = \psi(1) = 0`
  (the frame is the chord from the joint to the tip; the root slope is free), each shape
  :math:`\int_0^\xi\int_0^s \tilde P_{k-1} - \xi \int_0^1\int_0^s \tilde P_{k-1}`.
* ``"elements"``: ``N`` equal cubic Hermite elements, nodal deflection ``w_j`` [m] and slope
  ``s_j`` [rad] at ``ξ_j = j/N``; clamped: the root's ``w_0, s_0`` removed (``2 N`` coordinates);
  pinned: ``w_0`` and the tip's ``w_N`` removed (``2 N`` coordinates, root slope kept).

Integrals (over :math:`\xi \in [0, 1]`), with the foreshortening
:math:`S_{ij}(\xi) = \int_0^\xi \psi_i'\psi_j'\,d\eta` (the axial displacement of the
second-order theory is :math:`u(x) = -\tfrac12 \int_0^x w'^2 = -\tfrac{1}{2L}\sum_{ij} L^{p_i+p_j}
S_{ij}(\xi) e_i e_j`):

=====================  ==================================================
``mass``               :math:`\int \psi_i \psi_j`
``stiffness``          :math:`\int \psi_i'' \psi_j''`
``mean``               :math:`\int \psi_i`
``moment``             :math:`\int \xi\,\psi_i`
``tip``, ``tip_slope``  :math:`\psi_i(1)`, :math:`\psi_i'(1)`
``root_slope``         :math:`\psi_i'(0)`
``shortening``         :math:`S_{ij}(1)`
``shortening_mean``    :math:`\int S_{ij}`
``shortening_moment``  :math:`\int \xi\, S_{ij}`
=====================  ==================================================

Examples
--------
>>> s = shape_integrals("modes", "clamped", 2)
>>> s.stiffness
((Fraction(4, 1), Fraction(0, 1)), (Fraction(0, 1), Fraction(12, 1)))
>>> s.tip, s.mass[0][0]
((Fraction(1, 1), Fraction(1, 1)), Fraction(1, 5))
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = ["BOUNDARIES", "KINDS", "PiecewisePolynomial", "ShapeIntegrals", "shape_functions", "shape_integrals"]

#: Root conditions of a link's shapes (see the module docstring).
BOUNDARIES = ("clamped", "pinned")
#: Families of shapes: assumed modes (one polynomial piece) or cubic Hermite elements.
KINDS = ("modes", "elements")

Poly = tuple[Fraction, ...]  # ascending coefficients in ξ


def _trim(c) -> Poly:
    c = list(c)
    while len(c) > 1 and c[-1] == 0:
        c.pop()
    return tuple(Fraction(v) for v in c) or (Fraction(0),)


def _add(a: Poly, b: Poly) -> Poly:
    n = max(len(a), len(b))
    return _trim((a[i] if i < len(a) else 0) + (b[i] if i < len(b) else 0) for i in range(n))


def _scale(a: Poly, s) -> Poly:
    return _trim(v * s for v in a)


def _mul(a: Poly, b: Poly) -> Poly:
    out = [Fraction(0)] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        if x:
            for j, y in enumerate(b):
                out[i + j] += x * y
    return _trim(out)


def _der(a: Poly) -> Poly:
    return _trim(k * a[k] for k in range(1, len(a))) if len(a) > 1 else (Fraction(0),)


def _antider(a: Poly) -> Poly:
    """Antiderivative vanishing at ξ = 0."""
    return _trim([Fraction(0)] + [a[k] / (k + 1) for k in range(len(a))])


def _at(a: Poly, x: Fraction) -> Fraction:
    v = Fraction(0)
    for c in reversed(a):
        v = v * x + c
    return v


@dataclass(frozen=True)
class PiecewisePolynomial:
    """A piecewise polynomial on ``[0, 1]`` with exact rational coefficients.

    Attributes
    ----------
    breaks : tuple of Fraction
        ``0 = b_0 < b_1 < ... < b_N = 1``.
    pieces : tuple of tuple of Fraction
        ``N`` polynomials in the global ``ξ`` (ascending coefficients), one per interval.
    """

    breaks: tuple[Fraction, ...]
    pieces: tuple[Poly, ...]

    def _map(self, f) -> "PiecewisePolynomial":
        return PiecewisePolynomial(self.breaks, tuple(f(p) for p in self.pieces))

    def derivative(self) -> "PiecewisePolynomial":
        return self._map(_der)

    def __mul__(self, other: "PiecewisePolynomial") -> "PiecewisePolynomial":
        return PiecewisePolynomial(self.breaks, tuple(_mul(a, b) for a, b in zip(self.pieces, other.pieces)))

    def times_xi(self) -> "PiecewisePolynomial":
        return self._map(lambda p: _mul(p, (Fraction(0), Fraction(1))))

    def scaled(self, s) -> "PiecewisePolynomial":
        return self._map(lambda p: _scale(p, Fraction(s)))

    def cumulative(self) -> "PiecewisePolynomial":
        """:math:`\\int_0^\\xi f`, continuous across the breaks."""
        out, carry = [], Fraction(0)
        for (a, b), p in zip(zip(self.breaks[:-1], self.breaks[1:]), self.pieces):
            P = _antider(p)
            P = _add(P, (carry - _at(P, a),))
            out.append(P)
            carry = _at(P, b)
        return PiecewisePolynomial(self.breaks, tuple(out))

    def integral(self) -> Fraction:
        """:math:`\\int_0^1 f`."""
        total = Fraction(0)
        for (a, b), p in zip(zip(self.breaks[:-1], self.breaks[1:]), self.pieces):
            P = _antider(p)
            total += _at(P, b) - _at(P, a)
        return total

    def __call__(self, xi) -> Fraction:
        """Value at ``xi`` in ``[0, 1]`` (right-continuous; the last piece at 1)."""
        x = Fraction(xi)
        for k in range(len(self.pieces)):
            if x < self.breaks[k + 1] or k == len(self.pieces) - 1:
                return _at(self.pieces[k], x)
        raise AssertionError("unreachable")

    def evaluate(self, xi):
        """Float values at ``xi`` (array_like in ``[0, 1]``) (numpy)."""
        import numpy as np

        x = np.asarray(xi, dtype=float)
        out = np.zeros_like(x)
        edges = [float(b) for b in self.breaks]
        for k, p in enumerate(self.pieces):
            mask = (x >= edges[k]) & ((x < edges[k + 1]) if k < len(self.pieces) - 1 else (x <= edges[k + 1]))
            out[mask] = np.polynomial.polynomial.polyval(x[mask], [float(c) for c in p])
        return out


def _one_piece(p: Poly) -> PiecewisePolynomial:
    return PiecewisePolynomial((Fraction(0), Fraction(1)), (_trim(p),))


def _shifted_legendre(n: int) -> Poly:
    """Coefficients of :math:`\\tilde P_n(\\xi) = P_n(2\\xi - 1)` (exact)."""
    from math import comb

    return _trim((-1) ** (n + k) * comb(n, k) * comb(n + k, k) for k in range(n + 1))


def _check(kind, boundary, count) -> tuple[str, str, int]:
    if kind not in KINDS:
        raise FlexredValueError(f"kind={kind!r} is not allowed; one of {KINDS} is required")
    if boundary not in BOUNDARIES:
        raise FlexredValueError(f"boundary={boundary!r} is not allowed; one of {BOUNDARIES} is required")
    if isinstance(count, bool) or not isinstance(count, int):
        raise FlexredTypeError(f"the number of {kind} must be an integer >= 1, got {count!r} ({type(count).__name__})")
    if count < 1:
        raise FlexredValueError(f"the number of {kind} must be an integer >= 1, got {count!r}")
    return kind, boundary, count


@functools.lru_cache(maxsize=64)
def shape_functions(
    kind: str, boundary: str, count: int
) -> tuple[tuple[PiecewisePolynomial, ...], tuple[int, ...], tuple[str, ...]]:
    """The shapes ``ψ_k``, their length powers ``p_k`` and coordinate kinds (``"w"``: m, ``"s"``: rad).

    Parameters
    ----------
    kind : {"modes", "elements"}
    boundary : {"clamped", "pinned"}
    count : int
        Number of assumed modes, or of elements (then ``2 count`` shapes).

    Returns
    -------
    shapes : tuple of PiecewisePolynomial
    powers : tuple of int
    labels : tuple of str
        ``"e<k>"`` (modes), ``"w<j>"`` / ``"s<j>"`` (elements: node ``j`` deflection / slope).
    """
    kind, boundary, count = _check(kind, boundary, count)
    if kind == "modes":
        shapes, labels = [], []
        for k in range(1, count + 1):
            psi = _antider(_antider(_shifted_legendre(k - 1)))
            if boundary == "pinned":
                psi = _add(psi, (Fraction(0), -_at(psi, Fraction(1))))
            elif k <= 2:  # clamped: unit tip deflection for the two shapes that move the tip
                psi = _scale(psi, 1 / _at(psi, Fraction(1)))
            shapes.append(_one_piece(psi))
            labels.append(f"e{k}")
        return tuple(shapes), (0,) * count, tuple(labels)
    N = count
    breaks = tuple(Fraction(j, N) for j in range(N + 1))
    h = Fraction(1, N)
    zero = (Fraction(0),)

    def hermite(node: int, slope: bool) -> PiecewisePolynomial:
        pieces = []
        for e in range(N):
            a = breaks[e]
            if node not in (e, e + 1):
                pieces.append(zero)
                continue
            # local t = (ξ - a)/h in [0, 1]; t as a polynomial in ξ
            t = (-a / h, 1 / h)
            one_t = _add((Fraction(1),), _scale(t, -1))
            t2, t3 = _mul(t, t), _mul(_mul(t, t), t)
            if node == e:  # left end
                p = (
                    _add(_add((Fraction(1),), _scale(t2, -3)), _scale(t3, 2))
                    if not slope
                    else _scale(_mul(t, _mul(one_t, one_t)), h)
                )
            else:  # right end
                p = _add(_scale(t2, 3), _scale(t3, -2)) if not slope else _scale(_mul(t2, _add(t, (Fraction(-1),))), h)
            pieces.append(_trim(p))
        return PiecewisePolynomial(breaks, tuple(pieces))

    shapes, powers, labels = [], [], []
    for j in range(N + 1):
        for slope in (False, True):
            if j == 0 and (boundary == "clamped" or not slope):
                continue
            if j == N and boundary == "pinned" and not slope:
                continue
            shapes.append(hermite(j, slope))
            powers.append(1 if slope else 0)
            labels.append(f"{'s' if slope else 'w'}{j}")
    return tuple(shapes), tuple(powers), tuple(labels)


Matrix = tuple[tuple[Fraction, ...], ...]


@dataclass(frozen=True)
class ShapeIntegrals:
    """Exact integrals of a family of shapes over ``ξ ∈ [0, 1]`` (see the module docstring).

    Attributes
    ----------
    kind, boundary : str
    count : int
    labels : tuple of str
        Coordinate label of each shape (``n`` shapes).
    powers : tuple of int
        Length power ``p_k`` of each shape's coordinate (0: m, 1: rad).
    mass, stiffness, shortening, shortening_mean, shortening_moment : tuple of tuple of Fraction, (n, n)
    mean, moment, tip, tip_slope, root_slope : tuple of Fraction, (n,)
    """

    kind: str
    boundary: str
    count: int
    labels: tuple[str, ...]
    powers: tuple[int, ...]
    mass: Matrix
    stiffness: Matrix
    shortening: Matrix
    shortening_mean: Matrix
    shortening_moment: Matrix
    mean: tuple[Fraction, ...]
    moment: tuple[Fraction, ...]
    tip: tuple[Fraction, ...]
    tip_slope: tuple[Fraction, ...]
    root_slope: tuple[Fraction, ...]

    @property
    def n(self) -> int:
        """Number of shapes (coordinates of the link)."""
        return len(self.labels)


@functools.lru_cache(maxsize=64)
def shape_integrals(kind: str, boundary: str, count: int) -> ShapeIntegrals:
    """The exact integrals of :func:`shape_functions` ``(kind, boundary, count)`` (computed once, cached).

    Raises
    ------
    FlexredValueError, FlexredTypeError
        An unknown ``kind`` or ``boundary``, a ``count`` that is not an integer >= 1.
    """
    shapes, powers, labels = shape_functions(kind, boundary, count)
    d1 = [s.derivative() for s in shapes]
    d2 = [s.derivative() for s in d1]
    n = len(shapes)

    def matrix(f) -> Matrix:
        rows = [[Fraction(0)] * n for _ in range(n)]
        for i in range(n):
            for j in range(i, n):
                rows[i][j] = rows[j][i] = f(i, j)
        return tuple(tuple(r) for r in rows)

    S = {}
    for i in range(n):
        for j in range(i, n):
            S[i, j] = S[j, i] = (d1[i] * d1[j]).cumulative()
    one, zero = Fraction(1), Fraction(0)
    return ShapeIntegrals(
        kind=kind, boundary=boundary, count=count, labels=labels, powers=powers,
        mass=matrix(lambda i, j: (shapes[i] * shapes[j]).integral()),
        stiffness=matrix(lambda i, j: (d2[i] * d2[j]).integral()),
        shortening=matrix(lambda i, j: S[i, j](one)),
        shortening_mean=matrix(lambda i, j: S[i, j].integral()),
        shortening_moment=matrix(lambda i, j: S[i, j].times_xi().integral()),
        mean=tuple(s.integral() for s in shapes),
        moment=tuple(s.times_xi().integral() for s in shapes),
        tip=tuple(s(one) for s in shapes),
        tip_slope=tuple(d(one) for d in d1),
        root_slope=tuple(d(zero) for d in d1),
    )  # fmt: skip
