"""Linearization of the manipulator about a configuration at rest (report eq. 10).

About any configuration ``θ = (θ1, θ2, θ3)`` at rest (``q̇ = 0``) with zero deflection, the
linearized equations of motion are ``M(θ) δq̈ + K(θ) δq = f`` with

.. math::

    M(\\theta) = \\frac{\\partial^2 T}{\\partial \\dot q\\, \\partial \\dot q}\\Big|_{\\text{defl}=0},
    \\qquad
    K(\\theta) = \\frac{\\partial^2 U}{\\partial q\\, \\partial q}\\Big|_{\\text{defl}=0}.

The terms ``d/dt(∂T/∂q̇) - ∂T/∂q`` of Lagrange's equations contribute nothing else to first
order, because they are at least linear in ``q̈`` or quadratic in ``q̇`` (``T`` is a quadratic
form in the velocities); :func:`flexred.models.manipulator.lagrange.linearize_equations` checks this
by linearizing the nonlinear equations directly.

No matrix is inverted and nothing is simplified here: the entries are polynomials in
``sin``/``cos`` of the joint angles and the parameters. :func:`is_trig_zero` and
:func:`simplify_trig_rational` work modulo ``sin² + cos² = 1`` by polynomial arithmetic, which
is fast and exact (``sympy.trigsimp`` on these matrices takes seconds to minutes).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator.energies import Energies

__all__ = [
    "LinearizedModel",
    "linearize",
    "trig_symbols",
    "to_sin_cos_symbols",
    "from_sin_cos_symbols",
    "is_trig_zero",
    "simplify_trig_rational",
]


@dataclass(frozen=True)
class LinearizedModel:
    """``M(θ) q̈ + K(θ) q = B_f τ`` for the 13 generalized coordinates (physical units).

    Attributes
    ----------
    M : sympy.Matrix, shape (13, 13)
        Mass matrix (kg, kg m, kg m² blocks); symmetric, positive semidefinite, singular.
    K : sympy.Matrix, shape (13, 13)
        Stiffness matrix; symmetric positive semidefinite.
    force_matrix : sympy.Matrix, shape (13, 3)
        ``∂f/∂τ``: generalized forces per unit joint torque.
    energies : Energies
        The energies this was derived from.
    """

    M: sp.Matrix
    K: sp.Matrix
    force_matrix: sp.Matrix
    energies: Energies


def _rest_substitution(energies: Energies) -> dict:
    return {d: 0 for d in energies.deflections}


@functools.lru_cache(maxsize=8)
def linearize(energies: Energies) -> LinearizedModel:
    """Mass and stiffness matrices of eq. 10 as Hessians of ``T`` and ``U`` at rest.

    Parameters
    ----------
    energies : Energies
        ``T``, ``U`` and their symbols.

    Returns
    -------
    LinearizedModel
        Cached per ``energies``.

    Raises
    ------
    FlexredValueError
        The configurations at rest with zero deflection are not equilibria (``∂U/∂q ≠ 0`` there),
        so no linearization about them exists; or ``T`` is not a quadratic form in the
        velocities (its velocity Hessian still depends on the velocities).

    Examples
    --------
    >>> from flexred.models.manipulator.energies import default_energies
    >>> lin = linearize(default_energies())
    >>> lin.M.shape, lin.K.is_symmetric()
    ((13, 13), True)
    """
    rest = _rest_substitution(energies)
    q, qd = energies.coordinates, energies.velocities
    gradient = sp.Matrix([sp.diff(energies.U, s) for s in q]).subs(rest).applyfunc(sp.expand)
    if not gradient.is_zero_matrix:
        raise FlexredValueError(
            "energies.U has a nonzero gradient at zero deflection "
            f"({[str(g) for g in gradient if g != 0]}): the configurations at rest are not equilibria, "
            "so eq. 10 does not apply; allowed are potentials whose gradient vanishes at zero deflection (for gravity, "
            "write U with flexred.models.gravity.gravity_potential and pass gravity= to ArmModel.from_energies: the "
            "arm is then linearized about its static equilibrium)"
        )
    # The velocity Hessian commutes with substituting q, so substitute first (much smaller tree).
    M = sp.hessian(energies.T.xreplace(rest), qd)
    if M.free_symbols & set(qd):
        raise FlexredValueError(
            "energies.T is not a quadratic form in the velocities (its velocity Hessian depends on "
            f"{sorted(str(s) for s in M.free_symbols & set(qd))}); allowed is T = ½ q̇ᵀ M(q) q̇"
        )
    M = M.applyfunc(sp.expand)
    K = sp.hessian(energies.U, q).subs(rest).applyfunc(sp.expand)
    force_matrix = sp.Matrix(energies.generalized_forces).jacobian(energies.inputs)
    return LinearizedModel(M=M, K=K, force_matrix=force_matrix, energies=energies)


def trig_symbols(angles) -> dict:
    """``{sin(θ): s_θ, cos(θ): c_θ}`` with fresh real symbols for each angle."""
    mapping = {}
    for a in angles:
        mapping[sp.sin(a)] = sp.Symbol(f"_s_{a.name}", real=True)
        mapping[sp.cos(a)] = sp.Symbol(f"_c_{a.name}", real=True)
    return mapping


def to_sin_cos_symbols(expr, angles):
    """Rewrite ``expr`` as a rational function of ``sin θ_i``, ``cos θ_i`` symbols.

    Sums of angles (``cos(θ2 + θ3)``) are expanded first, so only single angles remain.

    Raises
    ------
    FlexredValueError
        An angle survives outside ``sin``/``cos`` (e.g. ``θ`` itself or ``tan(θ)``).
    """
    mapping = trig_symbols(angles)
    out = sp.expand_trig(sp.sympify(expr)).subs(mapping)
    left = out.free_symbols & set(angles)
    if left:
        raise FlexredValueError(
            f"expression {expr} depends on the angles {sorted(map(str, left))} other than through sin and cos"
        )
    return out


def from_sin_cos_symbols(expr, angles):
    """Inverse of :func:`to_sin_cos_symbols`."""
    mapping = trig_symbols(angles)
    return sp.sympify(expr).subs({v: k for k, v in mapping.items()})


def reduce_polynomial(poly_expr, angles):
    """Reduce a polynomial in the sin/cos symbols modulo ``s² + c² - 1`` (degree ≤ 1 in each ``s``)."""
    mapping = trig_symbols(angles)
    out = sp.expand(poly_expr)
    for a in angles:
        s, c = mapping[sp.sin(a)], mapping[sp.cos(a)]
        if out.has(s):
            out = sp.rem(out, s**2 + c**2 - 1, s)
    return sp.expand(out)


def is_trig_zero(expr, angles) -> bool:
    """Whether ``expr`` (rational in the parameters, ``sin``/``cos`` of ``angles``) is identically 0.

    Exact: the numerator of the expression over a common denominator is reduced modulo
    ``sin² θ + cos² θ = 1`` for every angle; the remainder (degree ≤ 1 in each ``sin θ``) is zero
    if and only if the expression vanishes for all angles.

    Examples
    --------
    >>> t = sp.Symbol("t", real=True)
    >>> is_trig_zero(sp.cos(t) ** 2 - 1 + sp.sin(t) ** 2, [t]), is_trig_zero(sp.cos(2 * t) - 1, [t])
    (True, False)
    """
    numerator, _ = sp.fraction(sp.together(to_sin_cos_symbols(expr, angles)))
    return reduce_polynomial(numerator, angles) == 0


def simplify_trig_rational(expr, angles):
    """Cancel a rational trigonometric expression and reduce it modulo ``sin² + cos² = 1``.

    Numerator and denominator are each reduced to degree ≤ 1 in every ``sin θ`` and factored.
    Cheap (polynomial arithmetic), exact, and good enough for the small condensed matrices.
    """
    x = sp.cancel(sp.together(to_sin_cos_symbols(expr, angles)))
    numerator, denominator = sp.fraction(x)
    numerator = reduce_polynomial(numerator, angles)
    denominator = reduce_polynomial(denominator, angles)
    if numerator == 0:
        return sp.Integer(0)
    result = sp.factor(numerator) / sp.factor(denominator)
    return from_sin_cos_symbols(result, angles)
