r"""Sympy energies of a URDF serial chain, some links flexible, with gravity (input of ``ArmModel.from_energies``).

Each rigid body (a :class:`~flexred.models.urdf_chain.ChainBody`: mass ``m``, centre of mass ``c``
and inertia ``I_c`` in its joint's child frame) contributes

.. math::

    T_i = \tfrac12 m\,|v + ω × c|^2 + \tfrac12 ω^T I_c\, ω, \qquad U_{g,i} = -m\, g · (p + R c),

with ``v``, ``ω`` the linear velocity of the frame's origin and the angular velocity, both in
the body's own frame (propagated joint by joint: the frame ``G = F·(p_o, R_o)`` has
``v_G = R_oᵀ(v_F + ω_F × p_o + ṗ_o)``, ``ω_G = R_oᵀ ω_F + ω_rel``), and ``(p, R)`` its pose in
the base frame. ``g`` is the gravity vector in the base link's frame [m/s²] (e.g. ``(0, 0,
-9.81)``); ``∂U_g/∂q`` are the gravity torques (Pinocchio's ``computeGeneralizedGravity``).

A **flexible link** is a uniform beam from its joint to the next joint (a
:func:`flexred.models.links.flexible_link`, its integrals
:class:`~flexred.models.urdf_beam.BeamModalIntegrals`), bending in the plane of its joint's
motion: along ``e_x`` (towards the next joint's origin), with deflection ``w(s) e_b``, ``e_b = a ×
e_x / |a × e_x|`` (``a`` the link's joint axis), about the bending normal ``n = e_x × e_b``; a
pinned link's frame is turned back about ``n`` by the root slope (the chord). Its energies, with
``A = v``, ``B = ω × e_x``, ``C = ω × e_b``:

.. math::

    2T = ρL\,A·A + 2 S_1 A·B + S_2 B·B + 2(aᵀδ) A·C + 2(bᵀδ) B·C + (δᵀcδ) C·C
         + 2(aᵀ\dotδ) A·e_b + 2(bᵀ\dotδ) B·e_b + 2(δᵀc\dotδ) C·e_b + \dotδᵀ c \dotδ
         + 2∫ρu\,A·B + 2∫ρ s u\,B·B + 2∫ρ\dot u\,A·e_x,

``U_e = ½ δᵀ K δ`` and ``U_g = -g·(ρL p + R((S_1 + ∫ρu) e_x + (aᵀδ) e_b))``. The last three
terms of ``T`` are the foreshortening ``u(s) = -½∫_0^s w'²`` (with ``foreshortening=True``), to
first order in ``u`` as in :func:`~flexred.models.links.planar_chain`: they make axial loads
stiffen the link. The next joint sits on the beam's tip: moved by ``(L + u(L)) e_x + w(L) e_b``
and turned by the tip slope ``w'(L)`` about ``n``; a tip mass and inertia (about ``n``) move
with it. The link's own URDF ``<inertial>`` is replaced by the beam (links fixed to it stay rigid
at its joint).

A **spatial** link (``EI_out``, ``GJ``, ``tip_polar_inertia``) also bends along ``n`` and twists
about ``e_x``: :mod:`flexred.models.urdf_spatial_beam` gives those terms; with ``EI`` only, the
energies above are built exactly as before.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np
import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError, UrdfError
from flexred.models.gravity import GRAVITY_SYMBOLS
from flexred.models.urdf_beam import BeamModalIntegrals, beam_integrals, urdf_flexible_link
from flexred.models.urdf_chain import UrdfChain
from flexred.models.urdf_lengths import link_span
from flexred.models.urdf_spatial_beam import spatial_beam_terms, tip_body_energy

__all__ = ["UrdfEnergies", "chain_energies", "gravity_vector"]


@dataclass(frozen=True)
class UrdfEnergies:
    """The energies of a URDF chain in sympy, and what :meth:`ArmModel.from_energies` needs with them.

    Attributes
    ----------
    T : sympy.Expr
        Kinetic energy [J].
    U_elastic, U_gravity : sympy.Expr
        Strain energy of the flexible links and gravity potential [J] (``U = U_elastic + U_gravity``).
    coordinates, velocities : tuple of sympy.Symbol
        The free joint angles [rad] (named as the URDF joints), then each flexible link's modal
        coordinates ``<link>_e1..`` [m] (assumed modes) or ``<link>_w1, <link>_s1, ..`` [m], [rad]
        (elements); their velocities ``<name>_dot``.
    angles : tuple of sympy.Symbol
        The free joint angles.
    inputs : dict
        ``"tau_<joint>" -> {angle: 1}``: a torque [N m] on each free joint.
    outputs : dict
        ``"tip_x", "tip_y", "tip_z"`` -> the tip link origin in the base frame [m].
    beams : dict
        Flexible link name -> its :class:`BeamModalIntegrals`.
    gravity : numpy.ndarray, shape (3,)
        The gravity vector used [m/s²] (zeros without gravity).
    robot_name : str
        The URDF's ``<robot name=...>``.
    """

    T: sp.Expr
    U_elastic: sp.Expr
    U_gravity: sp.Expr
    coordinates: tuple
    velocities: tuple
    angles: tuple
    inputs: dict
    outputs: dict
    beams: dict
    gravity: np.ndarray
    robot_name: str = ""

    @property
    def U(self) -> sp.Expr:
        return self.U_elastic + self.U_gravity


def gravity_vector(gravity) -> np.ndarray:
    """``None`` -> zeros; otherwise a finite 3-vector [m/s²] in the base frame (e.g. ``(0, 0, -9.81)``)."""
    if gravity is None:
        return np.zeros(3)
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        raise FlexredTypeError(
            f"gravity = {gravity!r} must be None or a vector (gx, gy, gz) [m/s²] in the base frame"
        ) from None
    if g.shape != (3,) or not np.isfinite(g).all():
        raise FlexredValueError(
            f"gravity = {gravity!r} must be a finite vector of 3 numbers (gx, gy, gz) [m/s²] in the base frame"
        )
    return g


def _num(x: float):
    """A float as sympy: exact 0 and ±1 where the float is that up to rounding (|error| < 1e-14)."""
    x = float(x)
    if abs(x) < 1e-14:
        return sp.Integer(0)
    if abs(abs(x) - 1.0) < 1e-14:
        return sp.Integer(1 if x > 0 else -1)
    return sp.Float(x)


def _vec(x) -> sp.Matrix:
    return sp.Matrix([_num(v) for v in np.asarray(x, dtype=float).ravel()])


def _mat(X) -> sp.Matrix:
    X = np.asarray(X, dtype=float)
    return sp.Matrix(X.shape[0], X.shape[1], [_num(v) for v in X.ravel()])


def _rotation(axis: sp.Matrix, angle) -> sp.Matrix:
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``."""
    c, s = sp.cos(angle), sp.sin(angle)
    K = sp.Matrix([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return sp.eye(3) + s * K + (1 - c) * (K * K)


def _dot(x: sp.Matrix, y: sp.Matrix):
    return (x.T * y)[0]


def _checked_chain_arguments(chain: UrdfChain, flexible: dict, joints, locked):
    """The free joints, the locked angles and the chain index of each flexible link's joint, checked."""
    names = chain.joint_names
    if joints is None:
        joints = names
    elif isinstance(joints, str):
        raise FlexredTypeError(f"joints = {joints!r} must be a sequence of joint names, not one string")
    joints = tuple(joints)
    for name in joints:
        chain.joint(name)
    if len(set(joints)) != len(joints):
        raise FlexredValueError(f"joints = {list(joints)} names a joint twice")
    locked = dict(locked or {})
    for name, value in locked.items():
        j = chain.joint(name)
        if name in joints:
            raise FlexredValueError(f"locked names {name!r}, which is a free joint (in joints=); lock only the others")
        try:
            value = locked[name] = float(value)
        except (TypeError, ValueError):
            raise FlexredTypeError(f"locked[{name!r}] = {value!r} must be an angle [rad]") from None
        if not (np.isfinite(value) and j.lower <= value <= j.upper):
            raise FlexredValueError(
                f"locked[{name!r}] = {value} rad is outside the joint's limits [{j.lower}, {j.upper}] rad"
            )
    link_joint = {}
    for link in flexible:
        if link not in chain.links:
            raise UrdfError(f"flexible link {link!r} is not a link of the URDF; its links: {list(chain.links)}")
        index = next((i for i, j in enumerate(chain.joints) if j.link == link), None)
        if index is None:
            raise UrdfError(
                f"flexible link {link!r} is not moved directly by a movable joint of the chain "
                f"{chain.base!r} -> {chain.tip!r}; links that can be flexible: {[j.link for j in chain.joints]}"
            )
        link_joint[index] = link

    return joints, locked, link_joint


def _beam_of_link(chain: UrdfChain, i: int, joint, link: str, spec):
    """The beam that replaces ``link`` (moved by chain joint ``i``): its integrals in SI, its length along the
    chain and its axes in the joint's frame (``ex`` along the link, ``eb`` the bending direction, ``n`` the normal)."""
    _, to_next = link_span(chain, link)
    L_urdf = float(np.linalg.norm(to_next))
    if L_urdf == 0.0:
        raise UrdfError(
            f"flexible link {link!r}: the next joint (or the tip) sits at its joint's origin; "
            "a flexible link needs a length along which it bends"
        )
    beam = (
        spec
        if isinstance(spec, BeamModalIntegrals)
        else beam_integrals(urdf_flexible_link(spec, L_urdf, name=f"flexible link {link!r}"))
    )
    if abs(beam.length - L_urdf) > 1e-9 * L_urdf:
        raise UrdfError(f"flexible link {link!r}: the beam is {beam.length} m long, the URDF link {L_urdf} m")
    ex_n = to_next / L_urdf
    eb_n = np.cross(joint.axis, ex_n)
    if np.linalg.norm(eb_n) < 1e-9:
        raise UrdfError(
            f"flexible link {link!r}: its joint {joint.name!r} turns about the link's own axis "
            f"({joint.axis.tolist()} along {ex_n.tolist()}); bending in the plane of the joint's motion is undefined"
        )
    eb_n /= np.linalg.norm(eb_n)
    ex, eb, n_axis = _vec(ex_n), _vec(eb_n), _vec(np.cross(ex_n, eb_n))
    return beam, L_urdf, ex, eb, n_axis


def _rigid_joint_step(joint, q, qdot, R, p, v, w, skip_translation, gs):
    """One joint of :func:`chain_energies`: the frame moved through the joint's origin and turned by its
    angle (pose ``R, p`` in the base frame, body-frame velocities ``v, w``), and the kinetic and gravity
    energies of the joint's rigid body (``gs`` the gravity vector, or ``None`` without gravity)."""
    Ro, po = _mat(joint.origin[:3, :3]), (sp.zeros(3, 1) if skip_translation else _vec(joint.origin[:3, 3]))
    RoT = Ro.T
    v, w = RoT * (v + w.cross(po)), RoT * w
    R, p = R * Ro, p + R * po
    a = _vec(joint.axis)
    Rq = _rotation(a, q[joint.name])
    RqT = Rq.T
    v, w = RqT * v, RqT * w + a * qdot[joint.name]
    R = R * Rq
    body = joint.body
    dT, dU_g = sp.Integer(0), sp.Integer(0)
    if body.mass > 0 or np.any(body.inertia != 0):
        m, c, I = _num(body.mass), _vec(body.com), _mat(body.inertia)
        vc = v + w.cross(c)
        dT = sp.Rational(1, 2) * m * _dot(vc, vc) + sp.Rational(1, 2) * _dot(w, I * w)
        if gs is not None:
            dU_g = -m * _dot(gs, p + R * c)
    return R, p, v, w, dT, dU_g


def _beam_tip_step(beam, L_urdf, axes, deflection, shortening, spatial, frame, gs):
    """The frame moved to a flexible link's tip (the next joint's origin, before its rotation): by the tip's
    deflections and shortening, turned by its slopes (and twist); and the tip body's kinetic and gravity energies."""
    ex, eb, n_axis = axes
    dv, ddv = deflection
    u_tip, u_tip_d = shortening
    R, p, v, w = frame
    dT, dU_g = sp.Integer(0), sp.Integer(0)
    w_tip, wd_tip = _dot(_vec(beam.tip_deflection), dv), _dot(_vec(beam.tip_deflection), ddv)
    slope, slope_d = _dot(_vec(beam.tip_slope), dv), _dot(_vec(beam.tip_slope), ddv)
    P = (_num(L_urdf) + u_tip) * ex + w_tip * eb
    if spatial is not None:
        P = P + spatial.tip_offset
    v_tip, w_tip_frame = v + w.cross(P) + u_tip_d * ex + wd_tip * eb, w + n_axis * slope_d
    if spatial is not None:
        v_tip, w_tip_frame = v_tip + spatial.tip_offset_rate, w_tip_frame + spatial.tip_turn_rate
    if beam.tip_mass or beam.tip_inertia or beam.tip_polar_inertia:  # a point mass and rotary inertia at the tip
        dT = (sp.Rational(1, 2) * (_num(beam.tip_mass) * _dot(v_tip, v_tip)
                                   + _num(beam.tip_inertia) * _dot(n_axis, w_tip_frame) ** 2)
              if spatial is None else tip_body_energy(beam, v_tip, w_tip_frame, axes))  # fmt: skip
        if gs is not None:
            dU_g = -_num(beam.tip_mass) * _dot(gs, p + R * P)
    Rn = _rotation(n_axis, slope) if spatial is None else _rotation(n_axis, slope) * spatial.tip_turn
    return R * Rn, p + R * P, Rn.T * v_tip, Rn.T * w_tip_frame, dT, dU_g


def _joint_symbols(names, joints, locked):
    """Each joint's angle and rate (symbols for the free ``joints``, the ``locked`` numbers for the others), and
    the free ones' symbols in chain order: ``(q, qdot, coordinates, velocities)``."""
    q = {}  # joint name -> symbol or number
    coordinates, velocities, qdot = [], [], {}
    for name in names:
        if name in joints:
            q[name] = sp.Symbol(name, real=True)
            qdot[name] = sp.Symbol(f"{name}_dot", real=True)
            coordinates.append(q[name])
            velocities.append(qdot[name])
        else:
            q[name], qdot[name] = _num(locked.get(name, 0.0)), sp.Integer(0)
    return q, qdot, coordinates, velocities


def _flexible_link_step(chain, i, joint, link, spec, frame, energies, symbols, gs):
    """One flexible link of :func:`chain_energies` (moved by chain joint ``i``): its modal coordinates appended to
    ``symbols = (coordinates, velocities)``, its energies added to ``energies = (T, U_elastic, U_gravity)`` (in
    the order the terms are summed), and the frame ``(R, p, v, w)`` moved to its tip; ``gs`` the gravity vector or
    ``None``. Returns ``(R, p, v, w, energies, beam)``."""
    R, p, v, w = frame
    T, U_e, U_g = energies
    coordinates, velocities = symbols
    use_gravity = gs is not None
    beam, L_urdf, ex, eb, n_axis = _beam_of_link(chain, i, joint, link, spec)
    d = [sp.Symbol(f"{link}_{label}", real=True) for label in beam.labels]
    dd = [sp.Symbol(f"{link}_{label}_dot", real=True) for label in beam.labels]
    coordinates += d
    velocities += dd
    dv, ddv = sp.Matrix(d), sp.Matrix(dd)
    if beam.boundary == "pinned":  # the beam's frame is the chord: turned back by the root slope
        root, root_d = _dot(_vec(beam.root_slope), dv), _dot(_vec(beam.root_slope), ddv)
        Rr = _rotation(n_axis, -root)
        v, w = Rr.T * v, Rr.T * w - n_axis * root_d
        R = R * Rr
    av, bv = _vec(beam.a), _vec(beam.b)
    cm, Km = _mat(beam.c), _mat(beam.stiffness)
    A, B, C = v, w.cross(ex), w.cross(eb)
    a_d, b_d = _dot(av, dv), _dot(bv, dv)
    T += sp.Rational(1, 2) * (
        _num(beam.mass) * _dot(A, A) + 2 * _num(beam.first_moment) * _dot(A, B) + _num(beam.second_moment) * _dot(B, B)
        + 2 * a_d * _dot(A, C) + 2 * b_d * _dot(B, C) + _dot(dv, cm * dv) * _dot(C, C)
        + 2 * _dot(av, ddv) * _dot(A, eb) + 2 * _dot(bv, ddv) * _dot(B, eb) + 2 * _dot(dv, cm * ddv) * _dot(C, eb)
        + _dot(ddv, cm * ddv)
    )  # fmt: skip
    U_e += sp.Rational(1, 2) * _dot(dv, Km * dv)
    spatial = spatial_beam_terms(beam, link, v, w, (ex, eb, n_axis), dv, ddv) if beam.spatial else None
    if spatial is not None:  # out-of-plane bending and twist (models/urdf_spatial_beam.py)
        coordinates += spatial.coordinates
        velocities += spatial.velocities
        T += spatial.T
        U_e += spatial.U_elastic
    u_tip = u_tip_d = u_mean = 0
    if beam.foreshortening:  # u(s) = -½∫w'²: ∫ρu, ∫ρ s u, ∫ρ u̇ and u(L) (first order in u, as planar_chain)
        S0, S1, SL = _mat(beam.shortening_mean), _mat(beam.shortening_moment), _mat(beam.shortening_tip)
        u_mean, u_moment, u_mean_d = -_dot(dv, S0 * dv) / 2, -_dot(dv, S1 * dv) / 2, -_dot(dv, S0 * ddv)
        u_tip, u_tip_d = -_dot(dv, SL * dv) / 2, -_dot(dv, SL * ddv)
        if spatial is not None:
            u_mean, u_moment = u_mean + spatial.u_mean, u_moment + spatial.u_moment
            u_mean_d = u_mean_d + spatial.u_mean_rate
            u_tip, u_tip_d = u_tip + spatial.u_tip, u_tip_d + spatial.u_tip_rate
        T += u_mean * _dot(A, B) + u_moment * _dot(B, B) + u_mean_d * _dot(A, ex)
    if use_gravity:
        offset = a_d * eb if spatial is None else a_d * eb + spatial.mean_offset
        U_g += -_dot(gs, _num(beam.mass) * p + R * ((_num(beam.first_moment) + u_mean) * ex + offset))
    R, p, v, w, dT, dU_g = _beam_tip_step(beam, L_urdf, (ex, eb, n_axis), (dv, ddv), (u_tip, u_tip_d), spatial,
                                          (R, p, v, w), gs)  # fmt: skip
    T += dT
    U_g += dU_g
    return R, p, v, w, (T, U_e, U_g), beam


def chain_energies(
    chain: UrdfChain,
    *,
    flexible: Mapping | None = None,
    joints=None,
    locked: Mapping | None = None,
    gravity=None,
    symbolic_gravity: bool = False,
) -> UrdfEnergies:
    """The energies of ``chain`` with the links named in ``flexible`` made flexible.

    Parameters
    ----------
    chain : UrdfChain
        From :func:`flexred.models.urdf_chain.read_chain` (read with the flexible links'
        ``<inertial>`` dropped).
    flexible : mapping link name -> spec, optional
        Each a :func:`~flexred.models.links.flexible_link`, a mapping or ``(EI,
        mass_per_length, n_modes)`` (:func:`~flexred.models.urdf_beam.urdf_flexible_link`), or
        already a :class:`~flexred.models.urdf_beam.BeamModalIntegrals`.
    joints : sequence of str, optional
        The free joints (the configuration angles); default every movable joint of the chain.
    locked : mapping joint -> angle [rad], optional
        Angles of the joints not in ``joints`` (default 0).
    gravity : array_like of 3 or None
        Gravity vector in the base frame [m/s²].
    symbolic_gravity : bool
        Write ``U_gravity`` in the symbols :data:`flexred.models.gravity.GRAVITY_SYMBOLS` instead of
        the numbers of ``gravity`` (the form ``ArmModel.from_energies(..., gravity=)`` takes).

    Raises
    ------
    FlexredValueError
        (:class:`~flexred.errors.UrdfError`) a flexible link or joint not on the chain, a
        flexible link whose joint axis points along the link or with no next joint, a given
        length that is not the URDF's; a locked angle outside its joint's limits.
    """
    flexible = dict(flexible or {})
    g = gravity_vector(gravity)
    names = chain.joint_names
    joints, locked, link_joint = _checked_chain_arguments(chain, flexible, joints, locked)
    q, qdot, coordinates, velocities = _joint_symbols(names, joints, locked)
    angles = tuple(coordinates)

    T = sp.Integer(0)
    U_e = sp.Integer(0)
    U_g = sp.Integer(0)
    use_gravity = bool(np.any(g != 0))
    # symbolic_gravity: U_gravity in the symbols g_x, g_y, g_z (what ArmModel.from_energies(gravity=) takes)
    gs = sp.Matrix(GRAVITY_SYMBOLS) if symbolic_gravity and use_gravity else _vec(g)
    R = sp.eye(3)  # pose of the current frame in the base frame
    p = sp.zeros(3, 1)
    v = sp.zeros(3, 1)  # body-frame velocities of the current frame
    w = sp.zeros(3, 1)
    skip_translation = False  # the beam's tip already moved the frame to the next joint's origin
    beams = {}
    for i, joint in enumerate(chain.joints):
        R, p, v, w, dT, dU_g = _rigid_joint_step(
            joint, q, qdot, R, p, v, w, skip_translation, gs if use_gravity else None
        )
        T += dT
        U_g += dU_g
        skip_translation = False
        if i not in link_joint:
            continue
        link = link_joint[i]
        frame, energies, symbols = (R, p, v, w), (T, U_e, U_g), (coordinates, velocities)
        R, p, v, w, (T, U_e, U_g), beams[link] = _flexible_link_step(
            chain, i, joint, link, flexible[link], frame, energies, symbols, gs if use_gravity else None
        )
        skip_translation = True
    tip = chain.tip_origin
    p_tip = p + R * (sp.zeros(3, 1) if skip_translation else _vec(tip[:3, 3]))
    outputs = {"tip_x": p_tip[0], "tip_y": p_tip[1], "tip_z": p_tip[2]}
    inputs = {f"tau_{name}": {q[name]: 1} for name in joints}
    return UrdfEnergies(
        T=T,
        U_elastic=U_e,
        U_gravity=U_g,
        coordinates=tuple(coordinates),
        velocities=tuple(velocities),
        angles=angles,
        inputs=inputs,
        outputs=outputs,
        beams=beams,
        gravity=g,
        robot_name=chain.robot_name,
    )
