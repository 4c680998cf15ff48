r"""A two-link arm in a vertical plane: link 1 rigid, link 2 a flexible aluminium strip with a tip mass.

The arm of the Exudyn gravity cross-check (issue 18, item 5; ``docs/links.md``):
:func:`gravity_arm_chain` builds it with :func:`flexred.models.links.planar_chain` (assumed modes
with foreshortening, so the gravity preload stiffens a hanging link and softens a standing one),
:mod:`flexred.models.examples.gravity_arm_exudyn` builds the same arm in Exudyn. Both take
:class:`GravityArmParameters`.

Link 2 is a flat aluminium strip (``E = 70 GPa``, ``ρ = 2700 kg/m³``) 1 m long, 20 mm wide
(out of the plane) and 8 mm high (in the plane): ``EI = 59.7 N m²``, ``ρA = 0.432 kg/m``, with a
0.1 kg tip mass; its first frequency is about 30 rad/s, its horizontal sag under gravity 14 mm
(1.4 % of the length, small enough that the second-order (foreshortening) theory and a
geometrically exact beam agree to ~1e-4, large enough that gravity moves the first frequency by
~1 % between hanging and standing).

Examples
--------
>>> p = GravityArmParameters()
>>> round(p.EI2, 2), round(p.rhoA2, 3)
(59.73, 0.432)
>>> chain = gravity_arm_chain(p, n_modes=2)
>>> chain.angles, [c.name for c in chain.coordinates]
(('q1', 'q2'), ['q1', 'q2', 'e2_1', 'e2_2'])
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["GravityArmParameters", "gravity_arm_chain", "link2_angle"]


@dataclass(frozen=True)
class GravityArmParameters:
    """The gravity arm's parameters (SI).

    Attributes
    ----------
    L1 : float
        Rigid link 1, joint to joint [m].
    m1 : float
        Mass of link 1 [kg] (a uniform rod).
    m_joint : float
        Stator mass at joint 2 [kg].
    L2 : float
        Flexible link 2 [m].
    E, density : float
        Young's modulus [Pa], density [kg/m³] of link 2 (aluminium).
    width, height : float
        Link 2's cross-section [m]: ``width`` out of the plane, ``height`` in the plane (bending).
    tip_mass : float
        Point mass at link 2's tip [kg].
    g : float
        Gravitational acceleration [m/s²], along ``-y`` of the base frame (y up).
    """

    L1: float = 0.5
    m1: float = 1.0
    m_joint: float = 0.3
    L2: float = 1.0
    E: float = 70e9
    density: float = 2700.0
    width: float = 0.020
    height: float = 0.008
    tip_mass: float = 0.1
    g: float = 9.81

    @property
    def EI2(self) -> float:
        """Bending stiffness of link 2 in the plane [N m²]."""
        return self.E * self.width * self.height**3 / 12

    @property
    def rhoA2(self) -> float:
        """Mass per length of link 2 [kg/m]."""
        return self.density * self.width * self.height


def link2_angle(angles_rad) -> float:
    """The absolute angle of link 2's root tangent from the base's x axis [rad]: ``q1 + q2``."""
    q1, q2 = (float(a) for a in angles_rad)
    return q1 + q2


def gravity_arm_chain(parameters: GravityArmParameters | None = None, *, n_modes: int = 6, gravity: bool = True,
                      foreshortening: bool = True):  # fmt: skip
    """The arm as a :func:`flexred.models.links.planar_chain` (joints: direct drives, stator mass at joint 2).

    Parameters
    ----------
    parameters : GravityArmParameters, optional
    n_modes : int
        Assumed modes of link 2 (clamped at its root).
    gravity : bool
        ``gravity=(0, -g)`` (the vertical plane) or none (a horizontal plane).
    foreshortening : bool
        The second-order axial displacement of link 2 (geometric stiffening).

    Returns
    -------
    flexred.models.links.ChainEnergies
        Coordinates ``q1, q2, e2_1, ..., e2_<n_modes>``; output ``defl2`` is link 2's tip deflection
        from its root tangent [m].
    """
    from flexred.models.links import flexible_link, joint, planar_chain, rigid_link

    p = GravityArmParameters() if parameters is None else parameters
    return planar_chain(
        [rigid_link(p.L1, p.m1),
         flexible_link(p.L2, p.EI2, p.rhoA2, tip_mass=p.tip_mass, n_modes=n_modes, foreshortening=foreshortening)],
        [joint(), joint(mass=p.m_joint)],
        gravity=(0.0, -p.g) if gravity else None,
    )  # fmt: skip
