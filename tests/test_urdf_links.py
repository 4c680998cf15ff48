"""One flexible-link implementation for URDF robots and planar chains (issues 19.1/19.2, 18.3).

A planar two-link URDF (link 1 flexible, link 2 rigid) and the same geometry built by
:func:`~flexred.models.links.planar_chain` are two derivations of the same energies (the URDF's
spatial frame propagation, the chain's planar one) from the same ``flexible_link`` spec and shape
integrals; their linearizations must give the same frequencies to rounding (1e-10 relative):
joints locked (at rest, spinning at a constant rate, hanging under gravity: the last two only
through the foreshortening terms) and joints free.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

pytest.importorskip("yourdfpy", reason="URDF tests need yourdfpy (pip install 'flexred[urdf]')")

from flexred import ArmModel  # noqa: E402
from flexred.errors import FlexredTypeError, UrdfError  # noqa: E402
from flexred.models.links import ChainEnergies, flexible_link, locked_linearization, planar_chain, rigid_link  # noqa: E402
from flexred.models.urdf import urdf_energies  # noqa: E402

L1, L2, LC2, M2, I2 = 1.0, 0.8, 0.3, 1.0, 0.05
EI, RHO = 30.0, 1.2


def two_link_urdf() -> str:
    limit = '<limit lower="-4" upper="4" effort="10" velocity="1"/>'
    return (
        '<robot name="planar"><link name="base"/>'
        '<link name="link1"><inertial><origin xyz="0.4 0 0"/><mass value="2"/>'
        '<inertia ixx="0.01" iyy="0.02" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        f'<link name="link2"><inertial><origin xyz="{LC2} 0 0"/><mass value="{M2}"/>'
        f'<inertia ixx="0.01" iyy="0.02" izz="{I2}" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="tip"/>'
        f'<joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>{limit}</joint>'
        f'<joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="{L1} 0 0"/>'
        f'<axis xyz="0 0 1"/>{limit}</joint>'
        f'<joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="{L2} 0 0"/></joint></robot>'
    )


def as_chain(T, U, coordinates, velocities, angles) -> ChainEnergies:
    return ChainEnergies(T=T, U=U, U_gravity=sp.Integer(0), coordinates=tuple(coordinates), velocities=tuple(velocities),
                         angles=tuple(angles), inputs={}, outputs={}, units={})  # fmt: skip


def both(link, gravity=False):
    """The URDF's and the planar chain's energies (as ChainEnergies) of the same arm."""
    E = urdf_energies(two_link_urdf(), flexible={"link1": link}, gravity=(0.0, -9.81, 0.0) if gravity else None)
    urdf = as_chain(E.T, E.U, E.coordinates, E.velocities, [s.name for s in E.angles])
    planar = planar_chain(
        [link, rigid_link(L2, M2, center_of_mass=LC2, inertia=I2)], gravity=(0.0, -9.81) if gravity else None
    )
    return urdf, planar


def free(chain: ChainEnergies, angles):
    """All coordinates (joint angles too) linearized about ``angles`` at rest: shift, then hold nothing."""
    shift = {chain.coordinate(a): chain.coordinate(a) + x for a, x in zip(chain.angles, angles)}
    return locked_linearization(
        as_chain(chain.T.subs(shift), chain.U.subs(shift), chain.coordinates, chain.velocities, ()), []
    )


LINKS = {
    "3 clamped modes": dict(n_modes=3),
    "2 pinned elements, tip mass": dict(n_elements=2, boundary="pinned", tip_mass=0.4, tip_inertia=0.01),
}


@pytest.mark.parametrize("case", list(LINKS))
def test_urdf_and_planar_chain_give_the_same_frequencies(case):
    """Joints locked at (0.3, 0.7) rad at rest, at (0.3, 0) spinning (j1 at 3 rad/s; straight, so
    that zero deflection is an equilibrium), and free at (0.3, 0.7)."""
    urdf, planar = both(flexible_link(L1, EI, RHO, **LINKS[case]))
    for angles, rates in (([0.3, 0.7], [0.0, 0.0]), ([0.3, 0.0], [3.0, 0.0])):
        w_urdf = locked_linearization(urdf, angles, rates).frequencies()
        w_planar = locked_linearization(planar, angles, rates).frequencies()
        np.testing.assert_allclose(w_urdf, w_planar, rtol=1e-10)
    w_urdf, w_planar = free(urdf, [0.3, 0.7]).frequencies(), free(planar, [0.3, 0.7]).frequencies()
    assert len(w_urdf) == len(w_planar) and np.abs(w_urdf[:2]).max() < 1e-6 * w_urdf[2]  # the two free joints
    np.testing.assert_allclose(w_urdf[2:], w_planar[2:], rtol=1e-10)


def test_foreshortening_stiffens_the_urdf_link_as_the_planar_chain():
    """Hanging under gravity (j1 at -90 deg, a tip mass and link 2 pulling the beam) and spinning, the URDF link's
    frequencies are the planar chain's; without foreshortening the tension and the centrifugal
    load do not stiffen it (a check that the terms are there: the first frequency rises by > 1 %)."""
    link = flexible_link(L1, EI, RHO, n_modes=3, tip_mass=0.3)
    urdf, planar = both(link, gravity=True)
    hanging = [-np.pi / 2, 0.0]
    w_urdf = locked_linearization(urdf, hanging).frequencies()
    np.testing.assert_allclose(w_urdf, locked_linearization(planar, hanging).frequencies(), rtol=1e-10)
    flat, _ = both(flexible_link(L1, EI, RHO, n_modes=3, tip_mass=0.3, foreshortening=False), gravity=True)
    w_flat = locked_linearization(flat, hanging).frequencies()
    assert w_urdf[0] > 1.01 * w_flat[0], (w_urdf, w_flat)
    spin = [0.0, 0.0], [6.0, 0.0]
    urdf0, planar0 = both(link)
    w_spin = locked_linearization(urdf0, *spin).frequencies()
    np.testing.assert_allclose(w_spin, locked_linearization(planar0, *spin).frequencies(), rtol=1e-10)
    flat0, _ = both(flexible_link(L1, EI, RHO, n_modes=3, tip_mass=0.3, foreshortening=False))
    assert w_spin[0] > 1.01 * locked_linearization(flat0, *spin).frequencies()[0]


def test_the_shorthand_is_flexible_link_and_bad_links_are_refused():
    E_short = urdf_energies(two_link_urdf(), flexible={"link1": {"EI": EI, "mass_per_length": RHO, "n_modes": 2}})
    E_link = urdf_energies(two_link_urdf(), flexible={"link1": flexible_link(L1, EI, RHO, n_modes=2)})
    assert sp.simplify(E_short.T - E_link.T) == 0 and sp.simplify(E_short.U - E_link.U) == 0
    assert E_short.beams["link1"].foreshortening and E_short.beams["link1"].describe() == "2 modes, clamped"
    E_flat = urdf_energies(
        two_link_urdf(), flexible={"link1": {"EI": EI, "mass_per_length": RHO, "foreshortening": False}}
    )
    assert not E_flat.beams["link1"].foreshortening
    with pytest.raises(
        UrdfError,
        match=r"flexible link 'link1': length = 2.0 m, but the URDF puts the next joint 1.0 m .*"
        r"give flexible_link\(length=1.0",
    ):
        urdf_energies(two_link_urdf(), flexible={"link1": flexible_link(2.0, EI, RHO, n_modes=2)})
    E_out = urdf_energies(two_link_urdf(), flexible={"link1": flexible_link(L1, EI, RHO, n_modes=2, EI_out=5.0)})
    assert [s.name for s in E_out.coordinates][-2:] == ["link1_v1", "link1_v2"]  # spatial links: test_urdf_spatial.py
    with pytest.raises(FlexredTypeError, match=r"flexible link 'link1': EI = EI is symbolic"):
        urdf_energies(
            two_link_urdf(), flexible={"link1": flexible_link(L1, sp.Symbol("EI", positive=True), RHO, n_modes=2)}
        )
    with pytest.raises(FlexredTypeError, match=r"flexible link 'link1': foreshortening = 'yes' must be True or False"):
        urdf_energies(two_link_urdf(), flexible={"link1": {"EI": EI, "mass_per_length": RHO, "foreshortening": "yes"}})


def test_from_urdf_takes_the_link_builders_elements():
    """``ArmModel.from_urdf`` with a pinned Hermite element: the coordinates are the element's nodal
    deflection and slopes, and the locked-j1 arm's frequency at j2 = 0.7 rad is the planar chain's."""
    link = flexible_link(L1, EI, RHO, n_elements=1, boundary="pinned")
    arm = ArmModel.from_urdf(two_link_urdf(), joints=["j2"], flexible={"link1": link}, outputs=("tip_x", "tip_y"))
    assert arm.coordinates == ("j2", "link1_s0", "link1_s1") and "link1 (1 element, pinned)" in arm.description
    model = arm.second_order(theta_rad=[0.7])
    import scipy.linalg as sl

    w2 = np.sort(sl.eigh(model.K, model.M, eigvals_only=True))
    _, planar = both(link)
    shift = {planar.coordinate("q2"): planar.coordinate("q2") + 0.7}
    reference = as_chain(planar.T.subs(shift), planar.U.subs(shift), planar.coordinates, planar.velocities, ("q1",))
    w_ref = locked_linearization(reference, [0.0]).frequencies()
    np.testing.assert_allclose(np.sqrt(w2[1:]), w_ref[1:], rtol=1e-10)
