"""Lagrange's equations of the manipulator (report eq. 8), nonlinear, inspectable and exportable.

For each generalized coordinate ``q_i``

.. math::

    \\frac{d}{dt}\\frac{\\partial T}{\\partial \\dot q_i} - \\frac{\\partial T}{\\partial q_i}
    + \\frac{\\partial U}{\\partial q_i} - f_i = 0,

with the total time derivative written out by the chain rule in independent symbols for
``q``, ``q̇`` and ``q̈``:
``d/dt g(q, q̇) = Σ_j (∂g/∂q_j) q̇_j + (∂g/∂q̇_j) q̈_j``.

The expressions are large (the full nonlinear kinematics); they are built on demand and cached,
and nothing downstream needs them: the linear models come from the Hessians of ``T`` and ``U``
(:mod:`flexred.models.manipulator.linearize`). :func:`linearize_equations` linearizes these equations
directly, which cross-checks those Hessians.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from pathlib import Path

import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.manipulator.energies import Energies

__all__ = ["LagrangeEquations", "lagrange_equations", "linearize_equations", "export_equations"]


@dataclass(frozen=True)
class LagrangeEquations:
    """The 13 residuals of eq. 8 (zero along every motion of the arm).

    Attributes
    ----------
    residuals : tuple of sympy.Expr
        ``d/dt ∂T/∂q̇_i - ∂T/∂q_i + ∂U/∂q_i - f_i`` in ``q``, ``q̇``, ``q̈``, parameters, torques.
    coordinates, velocities, accelerations : tuple of sympy.Symbol
        ``q``, ``q̇``, ``q̈`` (13 each, same order).
    energies : Energies
        The energies they come from.
    """

    residuals: tuple[sp.Expr, ...]
    coordinates: tuple[sp.Symbol, ...]
    velocities: tuple[sp.Symbol, ...]
    accelerations: tuple[sp.Symbol, ...]
    energies: Energies


@functools.lru_cache(maxsize=4)
def lagrange_equations(energies: Energies) -> LagrangeEquations:
    """Form Lagrange's equations (eq. 8) from ``T`` and ``U``.

    Parameters
    ----------
    energies : Energies

    Returns
    -------
    LagrangeEquations
        Cached per ``energies``.
    """
    q, qd = energies.coordinates, energies.velocities
    qdd = tuple(sp.Symbol(f"{s.name}_ddot", real=True) for s in q)
    T, U = energies.T, energies.U
    residuals = []
    for i, (qi, qdi) in enumerate(zip(q, qd)):
        p_i = sp.diff(T, qdi)
        ddt = sum(sp.diff(p_i, qj) * qdj for qj, qdj in zip(q, qd)) + sum(
            sp.diff(p_i, qdj) * qddj for qdj, qddj in zip(qd, qdd)
        )
        residuals.append(ddt - sp.diff(T, qi) + sp.diff(U, qi) - energies.generalized_forces[i])
    return LagrangeEquations(residuals=tuple(residuals), coordinates=q, velocities=qd,
                             accelerations=qdd, energies=energies)  # fmt: skip


@dataclass(frozen=True)
class EquationLinearization:
    """Jacobians of the residuals at rest with zero deflection.

    Attributes
    ----------
    mass, damping, stiffness : sympy.Matrix, shape (13, 13)
        ``∂r/∂q̈``, ``∂r/∂q̇``, ``∂r/∂q`` at ``q̇ = q̈ = 0``, deflections 0, zero torques.
    """

    mass: sp.Matrix
    damping: sp.Matrix
    stiffness: sp.Matrix


def linearize_equations(equations: LagrangeEquations) -> EquationLinearization:
    """Linearize the nonlinear equations directly (cross-check of eq. 10).

    For each Jacobian the variables it is taken with respect to are set to their rest values
    only *after* differentiating; the other (independent) variables are set to rest first,
    which keeps the expressions small. This checks, rather than assumes, that the ``T`` terms
    contribute nothing but ``M(θ) q̈`` to first order.
    """
    e = equations.energies
    defl = {s: 0 for s in e.deflections}
    vel = {s: 0 for s in equations.velocities}
    acc = {s: 0 for s in equations.accelerations}
    tau = {s: 0 for s in e.inputs}
    r = sp.Matrix(equations.residuals)

    def jac(first, symbols, after):
        reduced = r.xreplace({**first, **tau})
        return reduced.jacobian(symbols).xreplace(after).applyfunc(sp.expand)

    return EquationLinearization(
        mass=jac({**defl, **vel}, equations.accelerations, acc),
        damping=jac({**defl, **acc}, equations.velocities, vel),
        stiffness=jac({**vel, **acc}, equations.coordinates, defl),
    )


def export_equations(equations: LagrangeEquations, path, fmt: str = "srepr") -> Path:
    """Write the residuals to a file, one per coordinate.

    Parameters
    ----------
    equations : LagrangeEquations
    path : str or os.PathLike
        Output file (overwritten).
    fmt : {"srepr", "text", "latex"}
        ``srepr`` can be read back exactly with ``sympy.parse_expr``/``eval`` in a sympy namespace;
        ``text`` is ``str()``; ``latex`` is one ``align`` line per equation.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FlexredValueError
        Unknown ``fmt``.
    """
    printers = {"srepr": sp.srepr, "text": str, "latex": sp.latex}
    if fmt not in printers:
        raise FlexredValueError(f"fmt={fmt!r} is not allowed; use one of {sorted(printers)}")
    printer = printers[fmt]
    lines = []
    for q, r in zip(equations.coordinates, equations.residuals):
        if fmt == "latex":
            lines.append(f"% equation for {q.name}\n0 &= {printer(r)} \\\\")
        else:
            lines.append(f"# {q.name}\n{printer(r)}")
    from flexred.output import atomic_write_text

    out = Path(path)
    atomic_write_text(out, "\n".join(lines) + "\n")
    return out
