r"""Link and joint builders, and the energies of a planar serial chain of them (no hand-written integrals).

A chain is a sequence of joints and links: joint ``i`` (a revolute joint about the plane's
normal, angle ``q<i>`` [rad] of link ``i``'s root tangent relative to the tip tangent of link
``i - 1``, or to the base's x axis) carries link ``i``. :func:`planar_chain` writes the kinetic
and potential energies ``T``, ``U`` (sympy) in these coordinates, ready for
:meth:`flexred.models.arm.ArmModel.from_energies` and
:func:`flexred.models.nonlinear.nonlinear_plant_from_arm_energies`:

* :func:`joint` — a motor of rotor inertia ``J_m`` behind a gear of ratio ``n`` (the rotor turns
  at ``ω_stator + n q̇``: ``T = ½ J_m (ω_stator + n q̇)²``), an optional point mass (stator) at the
  joint. Its input ``tau<i>`` is the motor torque [N m]; its generalized force is ``n tau<i>`` on
  ``q<i>``.
* :func:`rigid_link` — mass, centre of mass on the link's axis, inertia, tip mass and inertia.
* :func:`flexible_link` — an Euler–Bernoulli link in a floating frame, bending in the plane
  (``EI``) and, on the last link of a chain, out of the plane (``EI_out``), with assumed modes or
  finite elements whose integrals are exact rationals computed once
  (:mod:`flexred.models.link_shapes`).

Energies of a flexible link
---------------------------
In the link's frame (angle ``φ``, rate ``Ω``, root velocity ``(a, b)`` in the frame) a point
at ``x`` is at ``(x + u, w, v)`` with, when ``foreshortening=True``, the second-order axial
displacement of an inextensible beam :math:`u(x) = -\tfrac12\int_0^x (w'^2 + v'^2)\,d\xi`:

.. math::

    2T = \int_0^L \rho A \Big[(a + \dot u - \Omega w)^2 + (b + \dot w + \Omega (x + u))^2 + \dot v^2\Big] dx
         \; (\text{to second order in the link's own deflection}) + m_t |\dot p_t|^2 + J_t (\Omega + \dot w'(L))^2,

    2U = \int_0^L EI\, w''^2 + EI_\mathrm{out}\, v''^2\, dx \;-\; 2\, g\cdot\Big(\int \rho A\, p\, dx + m_t p_t\Big).

The distributed mass's terms of third and fourth order in the link's own deflection
(:math:`\Omega\dot w u`, :math:`\Omega w\dot u`, :math:`\dot u^2`, :math:`\Omega^2 u^2`) are dropped,
as in the "first-order" theory of Kane, Ryan and Banerjee (1987); the tip point ``p_t = (L + u(L),
w(L), v(L))`` and the next link's root move exactly. The foreshortening terms
:math:`2\Omega^2\int\rho A\, x u`, :math:`2 b\Omega\int\rho A u`, :math:`2 a\int \rho A\dot u`, the
tip's :math:`u(L)` and the gravity potential of :math:`\int\rho A u` are what make axial loads
(centrifugal, gravity, the outer links' inertia) change the bending stiffness: geometric
stiffening. They vanish at rest, so the linear model at rest of a chain without gravity is the
same with and without them; they enter the nonlinear plant (rotation) and the equilibria under
gravity. The next link's frame is turned by the tip slope ``w'(L)`` plus its joint angle (minus its
own root slope, for a pinned link).

Examples
--------
>>> chain = planar_chain([flexible_link(1.0, 60.0, 1.2, n_modes=2)], [joint(motor_inertia=0.05)])
>>> [str(c) for c in chain.coordinates], chain.angles, tuple(chain.inputs)
(['q1', 'e1_1', 'e1_2'], ('q1',), ('tau1',))
>>> arm = chain.arm_model(name="one_link")
>>> arm.n
3
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.link_shapes import ShapeIntegrals
from flexred.models.link_specs import FlexibleLink, Joint, RigidLink, checked_signed, flexible_link, joint, rigid_link

__all__ = [
    "ChainEnergies",
    "FlexibleLink",
    "Joint",
    "LockedLinearization",
    "RigidLink",
    "flexible_link",
    "joint",
    "locked_linearization",
    "planar_chain",
    "rigid_link",
]


@dataclass(frozen=True)
class ChainEnergies:
    """The energies of a planar chain and everything ``ArmModel.from_energies`` needs.

    Attributes
    ----------
    T, U : sympy.Expr
        Kinetic and potential energy [J] (``U`` includes the gravity potential ``U_gravity``).
    U_gravity : sympy.Expr
        The gravity potential alone (0 without gravity) [J].
    coordinates, velocities : tuple of sympy.Symbol
        Joint angles ``q<i>`` [rad] and link coordinates, and their rates ``<name>_dot``.
    angles : tuple of str
        The joint angles (the configuration).
    inputs : dict
        ``tau<i>`` -> ``{q<i>: gear ratio}`` (motor torques [N m]).
    outputs : dict
        ``tip<i>_x``, ``tip<i>_y`` [m] (base frame) of every link; ``defl<i>`` [m], the tip's
        deflection from the root tangent ``w(L) - L w'(0)`` of every flexible link;
        ``out<i>`` [m], the out-of-plane tip deflection where there is one.
    units : dict
        For ``ArmModel.from_energies(units=)``.
    """

    T: sp.Expr
    U: sp.Expr
    U_gravity: sp.Expr
    coordinates: tuple
    velocities: tuple
    angles: tuple[str, ...]
    inputs: dict = field(repr=False)
    outputs: dict = field(repr=False)
    units: dict = field(repr=False)

    def coordinate(self, name: str) -> sp.Symbol:
        """The coordinate symbol called ``name``."""
        for c in self.coordinates:
            if c.name == name:
                return c
        raise FlexredValueError(
            f"{name!r} is not a coordinate of the chain; coordinates are {[c.name for c in self.coordinates]}"
        )

    def arm_model(
        self, *, name: str = "planar_chain", outputs=None, units=None, parameters=None, damping=None, **options
    ):
        """``ArmModel.from_energies`` of these energies.

        ``outputs`` default :attr:`outputs` (the tip positions cost most of the derivation's time:
        pass fewer for a faster one); ``units`` default :attr:`units` with every output in m.
        Other keywords go to ``ArmModel.from_energies``.
        """
        from flexred.models.arm.model import ArmModel

        outs = self.outputs if outputs is None else outputs
        if units is None:
            units = dict(self.units)
            units["outputs"] = {str(k): "m" for k in outs}
        return ArmModel.from_energies(
            self.T, self.U, coordinates=list(self.coordinates), velocities=list(self.velocities), angles=list(self.angles),
            inputs=self.inputs, outputs=outs, parameters=parameters, damping=damping, units=units, name=name, **options,
        )  # fmt: skip

    def nonlinear_plant(self, *, parameters=None, outputs=None, name: str = "planar_chain", **options):
        """``nonlinear_plant_from_arm_energies`` of these energies (``parameters``: symbol -> value)."""
        from flexred.models.nonlinear import nonlinear_plant_from_arm_energies

        return nonlinear_plant_from_arm_energies(
            self.T, self.U, coordinates=list(self.coordinates), velocities=list(self.velocities), angles=list(self.angles),
            inputs=self.inputs, parameters={} if parameters is None else parameters,
            outputs=self.outputs if outputs is None else outputs, name=name, **options,
        )  # fmt: skip


@dataclass(frozen=True)
class LockedLinearization:
    r"""Small vibrations of a chain's links with the joints locked (or turning at constant rates).

    ``M ë + G ė + K e = 0`` in the link coordinates ``e`` (the frame turning with the joints),
    with ``K = ∂²(U - T)/∂e²`` at ``e = ė = 0``: the bending stiffness plus the geometric
    stiffness of the axial loads (gravity preload, centrifugal tension) and the centrifugal
    softening.

    Attributes
    ----------
    coordinates : tuple of str
        The link coordinates ``e`` (n).
    M, G, K : numpy.ndarray, shape (n, n)
        Mass (symmetric), gyroscopic (skew) and stiffness (symmetric) matrices (SI).
    """

    coordinates: tuple[str, ...]
    M: Any = field(repr=False)
    G: Any = field(repr=False)
    K: Any = field(repr=False)

    def frequencies(self, count: int | None = None):
        """The natural frequencies [rad/s], ascending (of ``K φ = ω² M φ`` when ``G = 0``;
        otherwise the positive imaginary parts of the quadratic eigenvalues). A negative value
        ``-sqrt(|ω²|)`` marks a divergence (a buckled or overspun link)."""
        import numpy as np
        import scipy.linalg

        if not np.any(self.G):
            w2 = scipy.linalg.eigh(self.K, self.M, eigvals_only=True)
            w = np.sign(w2) * np.sqrt(np.abs(w2))
        else:
            n = self.M.shape[0]
            A = np.block(
                [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(self.M, self.K), -np.linalg.solve(self.M, self.G)]]
            )
            lam = np.linalg.eigvals(A)
            w = np.sort(np.abs(lam.imag[lam.imag > 0]))
        return w if count is None else w[:count]


def locked_linearization(chain: "ChainEnergies", angles_rad: Sequence[float], rates: Sequence[float] | None = None,
                         *, parameters: Mapping | None = None) -> LockedLinearization:  # fmt: skip
    r"""Linearize a chain's link coordinates about zero deflection with the joints held.

    The joint angles are prescribed, ``q_i(t) = angles_rad[i] + rates[i] t`` (a locked joint,
    or a hub turning at a constant rate), and the equations of the link coordinates are
    linearized about ``e = 0`` in the frames turning with them. Used for the rotating-beam
    (Southwell) and the gravity-loaded (hanging, standing) checks.

    Parameters
    ----------
    chain : ChainEnergies
    angles_rad : sequence of float
        Joint angles [rad], in the order of ``chain.angles``.
    rates : sequence of float, optional
        Constant joint rates [rad/s] (default zeros).
    parameters : mapping symbol -> value, optional
        Values of the energies' free symbols.

    Returns
    -------
    LockedLinearization

    Raises
    ------
    FlexredValueError
        Zero deflection is no equilibrium there (e.g. gravity across a link): ``∂(U - T)/∂e ≠ 0``.
    """
    import casadi
    import numpy as np

    from flexred.codegen.generate import sympy_to_casadi

    angle_syms = [chain.coordinate(a) for a in chain.angles]
    rate_of = dict(zip(chain.coordinates, chain.velocities))
    rates = [0.0] * len(angle_syms) if rates is None else list(rates)
    if len(angles_rad) != len(angle_syms) or len(rates) != len(angle_syms):
        raise FlexredValueError(
            f"give {len(angle_syms)} joint angles and rates, got angles_rad={angles_rad!r}, rates={rates!r}"
        )
    params = dict(parameters or {})
    e = [c for c in chain.coordinates if c not in angle_syms]
    ed = [rate_of[c] for c in e]
    held = angle_syms + [rate_of[s] for s in angle_syms] + list(params)
    held_values = [float(v) for v in angles_rad] + [float(r) for r in rates] + [float(v) for v in params.values()]
    x, xd, h = casadi.SX.sym("e", len(e)), casadi.SX.sym("e_dot", len(e)), casadi.SX.sym("held", len(held))
    T, U = sympy_to_casadi([chain.T, chain.U], e + ed + held,
                           [x[i] for i in range(len(e))] + [xd[i] for i in range(len(e))] + [h[i] for i in range(len(held))])  # fmt: skip
    Lag = T - U
    parts = casadi.Function("lin", [x, xd, h], [casadi.gradient(Lag, x), casadi.hessian(T, xd)[0],
                                                casadi.jacobian(casadi.gradient(T, xd), x), casadi.hessian(Lag, x)[0]])  # fmt: skip
    grad, M, C, H = (np.array(v) for v in parts(np.zeros(len(e)), np.zeros(len(e)), held_values))
    values = grad.ravel()
    scale = max(1.0, float(np.abs(H).max()))
    if np.any(np.abs(values) > 1e-9 * scale):
        raise FlexredValueError(
            f"zero deflection is no equilibrium at angles_rad={list(angles_rad)!r}, rates={rates!r}: ∂(U - T)/∂e = "
            f"{values.tolist()!r} (a load across a link); no linearization about e = 0 there"
        )
    K = -H
    return LockedLinearization(tuple(s.name for s in e), M, C - C.T, K)


def _rotate(c, s, vec):
    """Components in a frame turned by the angle with cosine ``c``, sine ``s`` (in-plane)."""
    return (c * vec[0] + s * vec[1], -s * vec[0] + c * vec[1])


def _quadratic(A, x, y=None):
    y = x if y is None else y
    return sp.Add(*[A[i][j] * x[i] * y[j] for i in range(len(x)) for j in range(len(y)) if A[i][j] != 0])


def _linear(b, x):
    return sp.Add(*[b[i] * x[i] for i in range(len(x)) if b[i] != 0])


class _Field:
    """One deflection field of a link: coordinates, rates and the dimensional integrals."""

    def __init__(self, integrals: ShapeIntegrals, L, rhoA, EI, prefix: str, index: int):
        R = sp.Rational
        if integrals.kind == "modes":  # e<i>_<k> (in plane), v<i>_<k> (out of plane)
            names = [f"{prefix}{index}_{lab[1:]}" for lab in integrals.labels]
        else:  # w<i>_<j>, s<i>_<j> (in plane), vw<i>_<j>, vs<i>_<j> (out of plane)
            names = [f"{'' if prefix == 'e' else prefix}{lab[0]}{index}_{lab[1:]}" for lab in integrals.labels]
        self.q = [sp.Symbol(n_, real=True) for n_ in names]
        self.qd = [sp.Symbol(f"{s.name}_dot", real=True) for s in self.q]
        self.units = ["rad" if p else "m" for p in integrals.powers]
        n, P = integrals.n, integrals.powers

        def mat(A, scale):
            return [
                [scale * L ** (P[i] + P[j]) * R(A[i][j].numerator, A[i][j].denominator) for j in range(n)]
                for i in range(n)
            ]

        def vec(b, scale, extra=0):
            return [scale * L ** (P[i] + extra) * R(b[i].numerator, b[i].denominator) for i in range(n)]

        e, ed = self.q, self.qd
        self.kinetic = _quadratic(mat(integrals.mass, rhoA * L), ed)  # ∫ρA ẇ²
        self.centrifugal = _quadratic(mat(integrals.mass, rhoA * L), e)  # ∫ρA w²
        self.strain = _quadratic(mat(integrals.stiffness, EI / L**3), e)  # ∫EI w''²
        self.mean, self.mean_rate = (
            _linear(vec(integrals.mean, rhoA * L), e),
            _linear(vec(integrals.mean, rhoA * L), ed),
        )
        self.moment_rate = _linear(vec(integrals.moment, rhoA * L**2), ed)  # ∫ρA x ẇ
        self.tip, self.tip_rate = _linear(vec(integrals.tip, 1), e), _linear(vec(integrals.tip, 1), ed)
        self.tip_slope = _linear(vec(integrals.tip_slope, 1, -1), e)
        self.tip_slope_rate = _linear(vec(integrals.tip_slope, 1, -1), ed)
        self.root_slope = _linear(vec(integrals.root_slope, 1, -1), e)
        self.root_slope_rate = _linear(vec(integrals.root_slope, 1, -1), ed)
        half = R(1, 2)
        self.shortening = -half / L * _quadratic(mat(integrals.shortening, 1), e)  # u(L)
        self.shortening_rate = -1 / L * _quadratic(mat(integrals.shortening, 1), e, ed)
        self.axial_mean = -half * rhoA * _quadratic(mat(integrals.shortening_mean, 1), e)  # ∫ρA u
        self.axial_mean_rate = -rhoA * _quadratic(mat(integrals.shortening_mean, 1), e, ed)  # ∫ρA u̇
        self.axial_moment = -half * rhoA * L * _quadratic(mat(integrals.shortening_moment, 1), e)  # ∫ρA x u


def planar_chain(links: Sequence, joints: Sequence | None = None, *, gravity=None) -> ChainEnergies:
    r"""The energies of a planar serial chain ``joint 1, link 1, joint 2, link 2, ...``.

    Parameters
    ----------
    links : sequence of RigidLink or FlexibleLink
        From the base outwards; link ``i`` is attached to the tip of link ``i - 1``.
    joints : sequence of Joint, optional
        One per link (default: :func:`joint` ``()``, a massless direct drive).
    gravity : (float, float), optional
        The gravitational acceleration in the base frame [m/s²], e.g. ``(0, -9.81)`` for a chain
        in a vertical plane with y up; default none (a horizontal plane).

    Returns
    -------
    ChainEnergies
        Coordinates ``q1, <link 1's>, q2, <link 2's>, ...``.

    Raises
    ------
    FlexredTypeError, FlexredValueError
        A link or joint of the wrong type, a number of joints different from the number of links,
        out-of-plane bending on a link that is not the last, a bad ``gravity``.
    """
    links = tuple(links)
    if not links:
        raise FlexredValueError("links must hold at least one link, got an empty sequence")
    joints = tuple(joint() for _ in links) if joints is None else tuple(joints)
    if len(joints) != len(links):
        raise FlexredValueError(f"give one joint per link: {len(links)} links, {len(joints)} joints")
    for k, item in enumerate(links):
        if not isinstance(item, (RigidLink, FlexibleLink)):
            raise FlexredTypeError(
                f"links[{k}] must be made by rigid_link() or flexible_link(), got {type(item).__name__}"
            )
        if isinstance(item, FlexibleLink) and item.EI_out is not None and k != len(links) - 1:
            raise FlexredValueError(
                f"links[{k}] has EI_out (out-of-plane bending), which is supported on the last link only "
                "(an out-of-plane deflection would carry the outer links out of the plane)"
            )
        if isinstance(item, FlexibleLink):
            _check_planar_link(item, k)
    for k, item in enumerate(joints):
        if not isinstance(item, Joint):
            raise FlexredTypeError(f"joints[{k}] must be made by joint(), got {type(item).__name__}")
    if gravity is None:
        g = None
    else:
        if isinstance(gravity, (str, bytes)) or not hasattr(gravity, "__len__") or len(gravity) != 2:
            raise FlexredValueError(
                f"gravity must be a pair (gx, gy) [m/s²] in the plane of the chain, got {gravity!r}"
            )
        g = tuple(checked_signed(v, f"gravity[{k}]") for k, v in enumerate(gravity))
    cached = _chain(links, joints, g)
    # the expressions are immutable; the mappings are copied so that a caller cannot change the cache
    return dataclasses.replace(
        cached, inputs={k: dict(v) for k, v in cached.inputs.items()}, outputs=dict(cached.outputs),
        units={k: dict(v) if isinstance(v, dict) else v for k, v in cached.units.items()},
    )  # fmt: skip


def _check_planar_link(link: FlexibleLink, k: int) -> None:
    """Refuse what a planar chain does not model: a URDF-only length (None), torsion, a polar tip inertia."""
    if link.length is None:
        raise FlexredValueError(
            f"links[{k}] has length=None (the URDF's length), which only ArmModel.from_urdf fills in; "
            "give the link's length [m]"
        )
    if link.GJ is not None or link.tip_polar_inertia != 0:
        raise FlexredValueError(
            f"links[{k}] has GJ={link.GJ} / tip_polar_inertia={link.tip_polar_inertia} (torsion), which a "
            "planar chain does not model (no load twists a link in the plane); use ArmModel.from_urdf for spatial links"
        )


@functools.lru_cache(maxsize=32)
def _chain(links: tuple, joints: tuple, g) -> ChainEnergies:
    half = sp.Rational(1, 2)
    coords, rates, units = [], [], {}
    inputs, outputs = {}, {}
    T = sp.Integer(0)
    U_el = sp.Integer(0)
    U_g = sp.Integer(0)
    # state of the outer end of the previous link: velocity in its tip frame, tip-frame rate,
    # absolute tip-frame angle, base-frame position
    a, b, Om, phi = sp.Integer(0), sp.Integer(0), sp.Integer(0), sp.Integer(0)
    px, py = sp.Integer(0), sp.Integer(0)

    def potential(mass, x, y):
        return -mass * (g[0] * x + g[1] * y) if g is not None else sp.Integer(0)

    for i, (link, jnt) in enumerate(zip(links, joints), start=1):
        q = sp.Symbol(f"q{i}", real=True)
        qd = sp.Symbol(f"q{i}_dot", real=True)
        coords.append(q)
        rates.append(qd)
        units[q.name] = "rad"
        inputs[f"tau{i}"] = {q: jnt.gear_ratio}
        # the joint: stator mass at the previous tip, rotor spinning at ω_stator + n q̇
        T += half * jnt.mass * (a**2 + b**2) + half * jnt.motor_inertia * (Om + jnt.gear_ratio * qd) ** 2
        U_g += potential(jnt.mass, px, py)
        fld = out = None
        if isinstance(link, FlexibleLink):
            fld = _Field(link.integrals, link.length, link.mass_per_length, link.EI, "e", i)
            if link.EI_out is not None:
                out = _Field(link.out_of_plane_integrals, link.length, link.mass_per_length, link.EI_out, "v", i)
            for f in (fld, out):
                if f is not None:
                    coords.extend(f.q)
                    rates.extend(f.qd)
                    units.update({s.name: u for s, u in zip(f.q, f.units)})
            turn, turn_rate = q - fld.root_slope, qd - fld.root_slope_rate
        else:
            turn, turn_rate = q, qd
        # the link's frame
        c, s = sp.cos(turn), sp.sin(turn)
        a, b = _rotate(c, s, (a, b))
        Om = Om + turn_rate
        phi = phi + turn
        C, S = sp.cos(phi), sp.sin(phi)
        L = link.length
        if isinstance(link, RigidLink):
            m, lc = link.mass, link.center_of_mass
            T += half * m * (a**2 + (b + Om * lc) ** 2) + half * link.inertia * Om**2
            U_g += potential(m, px + C * lc, py + S * lc)
            tip_local, tip_vel, tip_rate, slope = (L, sp.Integer(0)), (a, b + Om * L), Om, sp.Integer(0)
        else:
            rhoA, m = link.mass_per_length, link.mass_per_length * link.length
            fs = link.foreshortening
            parts = [f for f in (fld, out) if f is not None]
            kin = sum((f.kinetic for f in parts), sp.Integer(0))
            u_mean = sum((f.axial_mean for f in parts), sp.Integer(0)) if fs else 0
            u_mean_rate = sum((f.axial_mean_rate for f in parts), sp.Integer(0)) if fs else 0
            u_moment = sum((f.axial_moment for f in parts), sp.Integer(0)) if fs else 0
            uL = sum((f.shortening for f in parts), sp.Integer(0)) if fs else 0
            uL_rate = sum((f.shortening_rate for f in parts), sp.Integer(0)) if fs else 0
            two_T = (m * (a**2 + b**2) + b * Om * rhoA * L**2 + Om**2 * rhoA * L**3 / 3
                     + 2 * a * u_mean_rate - 2 * a * Om * fld.mean + Om**2 * fld.centrifugal + kin
                     + 2 * b * fld.mean_rate + 2 * b * Om * u_mean + 2 * Om * fld.moment_rate + 2 * Om**2 * u_moment)  # fmt: skip
            T += half * two_T
            U_el += half * sum((f.strain for f in parts), sp.Integer(0))
            ax, ay = rhoA * L**2 / 2 + u_mean, fld.mean  # ∫ρA (x + u), ∫ρA w in the frame
            U_g += potential(m, px, py) + potential(1, C * ax - S * ay, S * ax + C * ay)
            tip_local = (L + uL, fld.tip)
            tip_vel = (a + uL_rate - Om * fld.tip, b + fld.tip_rate + Om * (L + uL))
            tip_rate, slope = Om + fld.tip_slope_rate, fld.tip_slope
            if out is not None:
                T += half * link.tip_mass * out.tip_rate**2
                outputs[f"out{i}"] = out.tip
            outputs[f"defl{i}"] = fld.tip - L * fld.root_slope
        # tip mass and inertia (exact motion of the tip point)
        T += half * link.tip_mass * (tip_vel[0] ** 2 + tip_vel[1] ** 2) + half * link.tip_inertia * tip_rate**2
        px, py = px + C * tip_local[0] - S * tip_local[1], py + S * tip_local[0] + C * tip_local[1]
        U_g += potential(link.tip_mass, px, py)
        outputs[f"tip{i}_x"], outputs[f"tip{i}_y"] = px, py
        # hand over to the next joint: the tip frame (turned by the tip slope)
        c, s = sp.cos(slope), sp.sin(slope)
        a, b = _rotate(c, s, tip_vel)
        Om, phi = tip_rate, phi + slope
    unit_spec = {"time": "s", "coordinates": units, "inputs": "N m", "outputs": "m"}
    return ChainEnergies(
        T=T, U=U_el + U_g, U_gravity=U_g, coordinates=tuple(coords), velocities=tuple(rates),
        angles=tuple(f"q{i}" for i in range(1, len(links) + 1)), inputs=inputs, outputs=outputs, units=unit_spec,
    )  # fmt: skip
