"""Kinetic and potential energy of the two-link Self-Mobile Space Manipulator (report eqs. 6-7).

The arm of CMU-RI-TR-92-08, section 2.2 (Figure 2), in the 13 generalized coordinates

.. math::

    q = [\\theta_1\\; \\theta_2\\; v_{y2}\\; v_{z2}\\; \\varphi_{x2}\\; \\varphi_{y2}\\; \\varphi_{z2}\\;
         \\theta_3\\; v_{y3}\\; v_{z3}\\; \\varphi_{x3}\\; \\varphi_{y3}\\; \\varphi_{z3}]^T

and the generalized forces :math:`f = [\\tau_1\\; \\tau_2\\; 0 \\cdots 0\\; \\tau_3\\; 0 \\cdots 0]^T`.

Kinematics (all frames right-handed)
------------------------------------
* Base frame ``(X, Y, Z)``; joint 1 turns about ``Z`` by ``θ1``: frame 1 is ``Rz(θ1)``.
* Link 2's root frame is ``R2 = Rz(θ1) Rx(-π/2) Rz(θ2)``: its ``x2`` axis runs along the
  undeformed link, its ``z2`` axis is the pitch axis of joints 2 and 3 (the horizontal ``y``
  axis of frame 1, i.e. the direction in which ``θ1`` moves the arm) and ``y2`` lies in the
  plane of the arm. ``θ2 = 0`` is the stretched, horizontal link; ``θ2 > 0`` turns it about
  ``z2`` (towards ``-Z``; there is no gravity, so "up" has no meaning). Joint 2 lies on the
  axis of joint 1 (the report's lever arm ``ℓ_x = ℓ2 cos θ2 + ℓ3 cos(θ2 + θ3)`` implies it).
* Link 2 is a massless cantilever of length ``ℓ2`` clamped in ``R2``; its tip (joint 3, point
  mass ``m2``) is displaced by ``(v_y2, v_z2)`` along ``(y2, z2)`` and rotated by the small
  right-handed angles ``φ_x2`` (torsion), ``φ_y2``, ``φ_z2`` (bending):
  ``R2tip = R2 Rx(φ_x2) Ry(φ_y2) Rz(φ_z2)``.
* Joint 3 turns link 3 about the (deformed) ``z`` axis of link 2's tip: ``R3 = R2tip Rz(θ3)``.
  All three tip rotations of link 2 therefore carry link 3's frame.
* Link 3 is a massless cantilever of length ``ℓ3`` clamped in ``R3``; its tip carries the
  point mass ``m3`` displaced by ``(v_y3, v_z3)``; its tip rotations ``φ_x3, φ_y3, φ_z3``
  move no mass and enter only the strain energy.

Energies
--------
Kinetic energy (eq. 6): the joint inertias ``J_j`` are motor rotor inertias seen through high
gear ratios (``J_j = n_j² J_mj``), so only the joint rates enter, ``½ J_j θ̇_j²`` (the rates of
the carrying links are smaller by the factor ``n_j`` and neglected, as in the report); plus the
translational energy ``½ m_j |ṗ_j|²`` of the two point masses.

Potential energy (eq. 7, re-derived; the print is damaged and differs, see docs/errata.md): a
massless Euler-Bernoulli link loaded only at its tip deflects as an exact cubic, so its strain
energy in the tip deflection ``v`` and tip slope ``s`` is exactly

.. math::

    U_b = \\tfrac12 [v\\; s] \\frac{EI}{\\ell^3}
          \\begin{bmatrix} 12 & -6\\ell \\\\ -6\\ell & 4\\ell^2 \\end{bmatrix} [v\\; s]^T
        = 2 K_b (3 v^2 - 3 \\ell v s + \\ell^2 s^2), \\qquad K_b = EI/\\ell^3 .

In the ``x-y`` plane the slope is ``s = +φ_z`` (a right-handed rotation about ``z`` turns ``x``
towards ``y``); in the ``x-z`` plane it is ``s = -φ_y`` (a right-handed rotation about ``y`` turns
``x`` towards ``-z``), hence

.. math::

    U = \\sum_{j=2}^{3} \\Big[ \\tfrac12 K_{tj} \\varphi_{xj}^2
        + 2 K_{bj} (3 v_{yj}^2 - 3 \\ell_j v_{yj} \\varphi_{zj} + \\ell_j^2 \\varphi_{zj}^2)
        + 2 K_{bj} (3 v_{zj}^2 + 3 \\ell_j v_{zj} \\varphi_{yj} + \\ell_j^2 \\varphi_{yj}^2) \\Big],

with the torsional stiffness ``K_tj = G_j I_pj / ℓ_j``. The same stiffness ``K_bj`` is used in
both bending planes (round tubing, as in the report).

Everything downstream (Lagrange's equations, M(θ), K(θ), the condensed models) is derived from
the ``T`` and ``U`` held in an :class:`Energies` object: pass a modified one to
:func:`flexred.models.manipulator.symbolic.derive` to change the model.

Examples
--------
>>> e = default_energies()
>>> len(e.coordinates), [str(s) for s in e.angles]
(13, ['theta1', 'theta2', 'theta3'])
>>> sorted(str(s) for s in e.U.free_symbols)[:3]
['Kb2', 'Kb3', 'Kt2']
"""

from __future__ import annotations

import functools
import types
from dataclasses import dataclass, field

import sympy as sp

__all__ = [
    "COORDINATE_NAMES",
    "PHYSICAL_PARAMETER_NAMES",
    "INPUT_NAMES",
    "Energies",
    "default_energies",
    "rotation_x",
    "rotation_y",
    "rotation_z",
    "cantilever_bending_energy",
    "mass_positions",
]

#: Names of the 13 generalized coordinates, in the report's order (eq. 8).
COORDINATE_NAMES: tuple[str, ...] = (
    "theta1", "theta2", "v_y2", "v_z2", "phi_x2", "phi_y2", "phi_z2",
    "theta3", "v_y3", "v_z3", "phi_x3", "phi_y3", "phi_z3",
)  # fmt: skip

#: Physical parameters (SI units): joint inertias [kg m²], point masses [kg], link lengths [m],
#: bending stiffnesses K_b = EI/ℓ³ [N/m], torsional stiffnesses K_t = G I_p/ℓ [N m/rad].
PHYSICAL_PARAMETER_NAMES: tuple[str, ...] = (
    "J1", "J2", "J3", "m2", "m3", "l2", "l3", "Kb2", "Kb3", "Kt2", "Kt3",
)  # fmt: skip

#: Joint torques [N m].
INPUT_NAMES: tuple[str, ...] = ("tau1", "tau2", "tau3")


def rotation_x(angle: sp.Expr) -> sp.Matrix:
    """Right-handed rotation matrix about ``x`` by ``angle`` [rad] (3 x 3)."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rotation_y(angle: sp.Expr) -> sp.Matrix:
    """Right-handed rotation matrix about ``y`` by ``angle`` [rad] (3 x 3)."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rotation_z(angle: sp.Expr) -> sp.Matrix:
    """Right-handed rotation matrix about ``z`` by ``angle`` [rad] (3 x 3)."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def cantilever_bending_energy(stiffness, length, deflection, slope) -> sp.Expr:
    """Strain energy of a massless Euler-Bernoulli cantilever loaded at its tip.

    Parameters
    ----------
    stiffness : sympy.Expr
        ``K_b = EI/ℓ³`` [N/m].
    length : sympy.Expr
        ``ℓ`` [m].
    deflection, slope : sympy.Expr
        Tip deflection ``v`` [m] and tip slope ``s = dv/dx`` [rad].

    Returns
    -------
    sympy.Expr
        ``2 K_b (3 v² - 3 ℓ v s + ℓ² s²)`` [J], i.e. ``½ [v s] K [v s]^T`` with the exact tip
        stiffness ``K = (EI/ℓ³) [[12, -6ℓ], [-6ℓ, 4ℓ²]]``.
    """
    v, s, ell = deflection, slope, length
    return 2 * stiffness * (3 * v**2 - 3 * ell * v * s + ell**2 * s**2)


@dataclass(frozen=True)
class Energies:
    """The energies that define the manipulator model, and the symbols they are written in.

    Attributes
    ----------
    T : sympy.Expr
        Kinetic energy [J] in ``coordinates``, ``velocities`` and ``parameters``; a quadratic
        form in the velocities.
    U : sympy.Expr
        Potential (strain) energy [J] in ``coordinates`` and ``parameters``.
    coordinates : tuple of sympy.Symbol
        The 13 generalized coordinates ``q`` (angles [rad], deflections [m]).
    velocities : tuple of sympy.Symbol
        Their rates ``q̇`` (same order), as independent symbols.
    angles : tuple of sympy.Symbol
        ``θ1, θ2, θ3`` (a subset of ``coordinates``): the configuration the linear models depend on.
    deflections : tuple of sympy.Symbol
        The 10 remaining coordinates; the linearization is about ``deflections = 0``.
    parameters : tuple of sympy.Symbol
        Physical parameter symbols, in the order of :data:`PHYSICAL_PARAMETER_NAMES` (plus any
        a user added at the end).
    inputs : tuple of sympy.Symbol
        Joint torques ``τ1, τ2, τ3`` [N m].
    generalized_forces : tuple of sympy.Expr
        ``f`` (13 entries, linear in ``inputs``), the right-hand side of eq. 8.
    normalization : mapping (read-only)
        ``{physical symbol: expression}`` writing each physical parameter in the normalized
        parameters of eqs. 11-12 times the reference scales ``m3, l3, Kb3`` (which stay as they
        are). A parameter mapped to itself is expected to drop out of the condensed models.
    normalized_parameters : tuple of sympy.Symbol
        The dimensionless parameters of the condensed models, in their fixed order.
    reference_scales : tuple of sympy.Symbol
        ``(m3, l3, Kb3)``: mass, length and stiffness scales of the normalization.
    """

    T: sp.Expr
    U: sp.Expr
    coordinates: tuple[sp.Symbol, ...]
    velocities: tuple[sp.Symbol, ...]
    angles: tuple[sp.Symbol, ...]
    deflections: tuple[sp.Symbol, ...]
    parameters: tuple[sp.Symbol, ...]
    inputs: tuple[sp.Symbol, ...]
    generalized_forces: tuple[sp.Expr, ...]
    normalization: dict = field(hash=False, compare=False)
    normalized_parameters: tuple[sp.Symbol, ...] = ()
    reference_scales: tuple[sp.Symbol, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "normalization", types.MappingProxyType(dict(self.normalization)))

    def __hash__(self) -> int:  # T and U identify the model; the mapping is derived data
        return hash((self.T, self.U, self.coordinates, self.parameters, self.generalized_forces))

    def __eq__(self, other) -> bool:
        if not isinstance(other, Energies):
            return NotImplemented
        return (self.T, self.U, self.coordinates, self.parameters, self.generalized_forces) == (
            other.T, other.U, other.coordinates, other.parameters, other.generalized_forces,
        )  # fmt: skip

    def symbol(self, name: str) -> sp.Symbol:
        """The coordinate, velocity, parameter or input symbol called ``name``."""
        for group in (self.coordinates, self.velocities, self.parameters, self.inputs,
                      self.normalized_parameters):  # fmt: skip
            for s in group:
                if s.name == name:
                    return s
        from flexred.errors import FlexredValueError

        known = [s.name for g in (self.coordinates, self.velocities, self.parameters, self.inputs) for s in g]
        raise FlexredValueError(f"name={name!r} is not a symbol of these energies; known names: {known}")

    def with_energies(self, *, T: sp.Expr | None = None, U: sp.Expr | None = None,
                      parameters: tuple[sp.Symbol, ...] | None = None,
                      normalization: dict | None = None) -> "Energies":  # fmt: skip
        """A copy with a modified ``T`` and/or ``U`` (and extra parameters with their normalization).

        Parameters
        ----------
        T, U : sympy.Expr, optional
            Replacement energies, written in this object's symbols (and new parameter symbols).
        parameters : tuple of sympy.Symbol, optional
            Extra physical parameter symbols appended to ``parameters``.
        normalization : dict, optional
            Normalization of the extra parameters (see the class attribute): each written in
            the reference scales and a new dimensionless symbol, which becomes a normalized
            parameter of the condensed models (appended to ``normalized_parameters``).
        """
        import dataclasses

        extra = tuple(parameters or ())
        norm = dict(self.normalization)
        norm.update(normalization or {})
        # symbols that the new normalizations introduce are new normalized parameters (in order)
        known = set(self.parameters) | set(extra) | set(self.normalized_parameters) | set(self.reference_scales)
        new_normalized: list[sp.Symbol] = []
        for value in (normalization or {}).values():
            for s in sorted(sp.sympify(value).free_symbols - known, key=lambda s: s.name):
                if s not in new_normalized:
                    new_normalized.append(s)
        return dataclasses.replace(
            self,
            T=self.T if T is None else sp.sympify(T),
            U=self.U if U is None else sp.sympify(U),
            parameters=self.parameters + extra,
            normalization=norm,
            normalized_parameters=self.normalized_parameters + tuple(new_normalized),
        )


def _symbols():
    q = tuple(sp.Symbol(n, real=True) for n in COORDINATE_NAMES)
    qd = tuple(sp.Symbol(f"{n}_dot", real=True) for n in COORDINATE_NAMES)
    p = tuple(sp.Symbol(n, positive=True) for n in PHYSICAL_PARAMETER_NAMES)
    return q, qd, p


def mass_positions(coordinates, parameters, *, frame: str = "base") -> tuple[sp.Matrix, sp.Matrix]:
    """Positions of the point masses ``m2`` (joint 3) and ``m3`` (tip).

    Parameters
    ----------
    coordinates : sequence of 13 sympy.Symbol
        ``q`` in the order of :data:`COORDINATE_NAMES`.
    parameters : sequence of sympy.Symbol
        Physical parameters in the order of :data:`PHYSICAL_PARAMETER_NAMES`.
    frame : {"base", "joint1"}
        Components in the base frame, or in frame 1 (the base frame turned by ``θ1`` about
        ``Z``; these components do not depend on ``θ1``).

    Returns
    -------
    p2, p3 : sympy.Matrix, shape (3, 1)
        Position vectors [m] (nonlinear in all coordinates).

    Raises
    ------
    FlexredValueError
        ``frame`` is not one of the allowed values.
    """
    th1, th2, vy2, vz2, px2, py2, pz2, th3, vy3, vz3, _px3, _py3, _pz3 = coordinates
    P = dict(zip(PHYSICAL_PARAMETER_NAMES, parameters))
    l2, l3 = P["l2"], P["l3"]
    R2 = rotation_x(-sp.pi / 2) * rotation_z(th2)  # in frame 1
    R2tip = R2 * rotation_x(px2) * rotation_y(py2) * rotation_z(pz2)
    R3 = R2tip * rotation_z(th3)
    p2 = R2 * sp.Matrix([l2, vy2, vz2])
    p3 = p2 + R3 * sp.Matrix([l3, vy3, vz3])
    if frame == "joint1":
        return p2, p3
    if frame == "base":
        R1 = rotation_z(th1)
        return R1 * p2, R1 * p3
    from flexred.errors import FlexredValueError

    raise FlexredValueError(f"frame={frame!r} is not allowed; use 'base' or 'joint1'")


def _velocity_in_frame1(position_1: sp.Matrix, coordinates, velocities) -> sp.Matrix:
    """Base-frame velocity of a point, in frame-1 components: ``ṗ_1 + θ̇1 e_z × p_1``.

    Exact: ``v_base = Rz(θ1) (ṗ_1 + ω × p_1)`` with ``ω = θ̇1 e_z``, so ``|v_base| = |v_1|``.
    """
    qd_vec = sp.Matrix(velocities)
    omega = sp.Matrix([0, 0, velocities[0]])
    return position_1.jacobian(coordinates) * qd_vec + omega.cross(position_1)


@functools.lru_cache(maxsize=1)
def default_energies() -> Energies:
    """The manipulator's ``T`` (eq. 6) and corrected ``U`` (eq. 7), see the module docstring.

    Returns
    -------
    Energies
        Cached; treat it as immutable.
    """
    q, qd, p = _symbols()
    P = dict(zip(PHYSICAL_PARAMETER_NAMES, p))
    th1, th2, vy2, vz2, px2, py2, pz2, th3, vy3, vz3, px3, py3, pz3 = q
    angles = (th1, th2, th3)
    deflections = tuple(s for s in q if s not in angles)
    p2, p3 = mass_positions(q, p, frame="joint1")
    v2 = _velocity_in_frame1(p2, q, qd)
    v3 = _velocity_in_frame1(p3, q, qd)
    J = (P["J1"], P["J2"], P["J3"])
    rates = (qd[0], qd[1], qd[7])
    T = sum(sp.Rational(1, 2) * Jj * w**2 for Jj, w in zip(J, rates))
    T += sp.Rational(1, 2) * P["m2"] * (v2.T * v2)[0, 0] + sp.Rational(1, 2) * P["m3"] * (v3.T * v3)[0, 0]
    U = 0
    for j, (vy, vz, px, py, pz) in ((2, (vy2, vz2, px2, py2, pz2)), (3, (vy3, vz3, px3, py3, pz3))):
        Kb, Kt, ell = P[f"Kb{j}"], P[f"Kt{j}"], P[f"l{j}"]
        U += sp.Rational(1, 2) * Kt * px**2
        U += cantilever_bending_energy(Kb, ell, vy, pz)  # x-y plane: slope = +φ_z
        U += cantilever_bending_energy(Kb, ell, vz, -py)  # x-z plane: slope = -φ_y
    U = sp.expand(U)
    taus = tuple(sp.Symbol(n, real=True) for n in INPUT_NAMES)
    f = [sp.Integer(0)] * 13
    f[0], f[1], f[7] = taus
    norm_syms = tuple(sp.Symbol(n, positive=True) for n in ("j1", "j2", "j3", "m", "l", "k", "kt"))
    j1, j2, j3, m, ell, k, kt = norm_syms
    m3, l3, Kb3 = P["m3"], P["l3"], P["Kb3"]
    normalization = {
        P["J1"]: j1 * m3 * l3**2,
        P["J2"]: j2 * m3 * l3**2,
        P["J3"]: j3 * m3 * l3**2,
        P["m2"]: m * m3,
        P["l2"]: ell * l3,
        P["Kb2"]: k * Kb3,
        P["Kt2"]: kt * Kb3 * l3**2,
        P["Kt3"]: P["Kt3"],  # link 3's torsion carries no mass: it drops out of the condensed models
    }
    return Energies(
        T=T,
        U=U,
        coordinates=q,
        velocities=qd,
        angles=angles,
        deflections=deflections,
        parameters=p,
        inputs=taus,
        generalized_forces=tuple(f),
        normalization=normalization,
        normalized_parameters=norm_syms,
        reference_scales=(m3, l3, Kb3),
    )
