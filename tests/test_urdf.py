"""Arms from URDF (issue 19, items 2 and 4): small hand-written URDF strings, references in closed form.

* the rigid planar two-link arm: M(q) and the gravity torques equal the textbook formulas;
* one flexible link on a free joint with nothing else is the pinned-free uniform beam: its
  frequencies ``(βL)² sqrt(EI/(ρL⁴))``, ``βL = 3.926602, 7.068583`` (Blevins, Formulas for natural
  frequency and mode shape, table 8-1), approached from above by the Ritz shapes;
* a flexible first link carrying a rigid second link: at zero deflection the joint block of M is
  the rigid arm's with the beam as a uniform rod, and the gravity torques likewise; with the first
  joint locked, the frequencies equal an independent finite-element model (cubic Hermite beam
  elements, clamped, the second link on a free hinge at the tip);
* bad input: each a UrdfError naming the element.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sl
import sympy as sp

pytest.importorskip("yourdfpy", reason="URDF tests need yourdfpy (pip install 'flexred[urdf]')")

from flexred import ArmModel  # noqa: E402
from flexred.errors import FlexredTypeError, FlexredValueError, UrdfError  # noqa: E402
from flexred.models.urdf import urdf_energies  # noqa: E402

L1, LC1, M1, I1 = 1.0, 0.4, 2.0, 0.1
LC2, M2, I2, L2 = 0.3, 1.0, 0.05, 0.8


def link(name, mass=None, com=0.0, izz=0.0, inertia=True):
    if mass is None:
        return f'<link name="{name}"/>'
    tensor = f'<inertia ixx="0.01" iyy="0.02" izz="{izz}" ixy="0" ixz="0" iyz="0"/>' if inertia else ""
    return f'<link name="{name}"><inertial><origin xyz="{com} 0 0"/><mass value="{mass}"/>{tensor}</inertial></link>'


def joint(name, parent, child, kind="revolute", x=0.0, axis="0 0 1"):
    limit = '<limit lower="-3" upper="3" effort="10" velocity="1"/>' if kind in ("revolute", "prismatic") else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{x} 0 0"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def robot(*parts):
    return '<robot name="planar">' + "".join(parts) + "</robot>"


def two_link(kind2="revolute", inertia=True):
    return robot(
        link("base"),
        link("link1", M1, LC1, I1),
        link("link2", M2, LC2, I2, inertia=inertia),
        link("tip"),
        joint("j1", "base", "link1"),
        joint("j2", "link1", "link2", kind2, x=L1),
        joint("tool", "link2", "tip", "fixed", x=L2),
    )


def rigid_M(q2, m1=M1, lc1=LC1, i1=I1):
    c2 = np.cos(q2)
    m11 = i1 + m1 * lc1**2 + I2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2)
    m12 = I2 + M2 * (LC2**2 + L1 * LC2 * c2)
    return np.array([[m11, m12], [m12, I2 + M2 * LC2**2]])


def rigid_gravity(q1, q2, g=9.81, m1=M1, lc1=LC1):
    """∂U/∂q for gravity -g along y (U = g Σ m y_c)."""
    return g * np.array(
        [m1 * lc1 * np.cos(q1) + M2 * (L1 * np.cos(q1) + LC2 * np.cos(q1 + q2)), M2 * LC2 * np.cos(q1 + q2)]
    )


def numeric(E, expr_list):
    return sp.lambdify([E.coordinates], expr_list)


def test_rigid_two_link_mass_matrix_and_gravity_torques():
    E = urdf_energies(two_link(), gravity=(0.0, -9.81, 0.0))
    q1, q2 = E.coordinates
    M = numeric(E, sp.hessian(E.T, E.velocities))
    g = numeric(E, [sp.diff(E.U, s) for s in E.coordinates])
    tip = numeric(E, list(E.outputs.values()))
    rng = np.random.default_rng(1)
    for qv in rng.uniform(-np.pi, np.pi, (10, 2)):
        np.testing.assert_allclose(np.array(M(qv), float), rigid_M(qv[1]), rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(np.array(g(qv), float).ravel(), rigid_gravity(*qv), rtol=1e-13, atol=1e-13)
        expected = [L1 * np.cos(qv[0]) + L2 * np.cos(qv.sum()), L1 * np.sin(qv[0]) + L2 * np.sin(qv.sum()), 0.0]
        np.testing.assert_allclose(np.array(tip(qv), float), expected, atol=1e-14)
    arm = ArmModel.from_urdf(two_link())
    assert arm.coordinates == ("j1", "j2") and arm.inputs == ("tau_j1", "tau_j2") and arm.name == "planar"
    np.testing.assert_allclose(arm.second_order(theta_deg=[10.0, 70.0]).M, rigid_M(np.radians(70.0)), rtol=1e-13)


@pytest.mark.parametrize("n_modes, rtol", [(4, (2e-3, 3e-2)), (6, (2e-6, 3e-4))])
def test_one_flexible_link_is_the_pinned_free_beam(n_modes, rtol):
    EI, rho, L = 12.0, 0.7, 1.3
    urdf = robot(
        link("base"),
        link("beam"),
        link("tip"),
        joint("hub", "base", "beam"),
        joint("tool", "beam", "tip", "fixed", x=L),
    )
    arm = ArmModel.from_urdf(urdf, flexible={"beam": {"EI": EI, "mass_per_length": rho, "n_modes": n_modes}})
    assert arm.coordinates == ("hub",) + tuple(f"beam_e{k}" for k in range(1, n_modes + 1))
    model = arm.second_order(theta_rad=[0.3])
    w = np.sqrt(np.clip(sl.eigh(model.K, model.M, eigvals_only=True), 0, None))
    exact = np.array([3.926602312, 7.068582745]) ** 2 * np.sqrt(EI / (rho * L**4))
    assert w[0] < 1e-6 * exact[0]  # the rigid rotation
    err = (w[1:3] - exact) / exact
    assert (err > -1e-9).all(), err  # Ritz: from above
    assert (err < np.array(rtol)).all(), err
    C = arm.evaluate(np.array([[0.0]]))["C"][0]
    tip = [1.0, 1.0] + [0.0] * (
        n_modes - 2
    )  # Legendre-curvature shapes: the first two move the tip by 1, the others not
    np.testing.assert_allclose(C[1], [L] + tip, atol=1e-14)  # tip_y = L q + w(L)


def test_flexible_first_link_carries_the_second():
    EI, rho = 500.0, 1.5
    spec = {"link1": {"EI": EI, "mass_per_length": rho, "n_modes": 2}}
    E = urdf_energies(two_link(), flexible=spec, gravity=(0.0, -9.81, 0.0))
    assert [s.name for s in E.coordinates] == ["j1", "j2", "link1_e1", "link1_e2"]
    rest = {s: 0 for s in E.coordinates[2:]}
    M = numeric(E, sp.hessian(E.T, E.velocities[:2]).subs(rest))  # the joint block
    g = numeric(E, [sp.diff(E.U, s).subs(rest) for s in E.coordinates])
    rod = dict(m1=rho * L1, lc1=L1 / 2, i1=rho * L1**3 / 12)
    for qv in np.random.default_rng(2).uniform(-np.pi, np.pi, (3, 2)):
        x = np.concatenate([qv, [0.0, 0.0]])
        np.testing.assert_allclose(np.array(M(x), float), rigid_M(qv[1], **rod), rtol=1e-13)
        gq = np.array(g(x), float).ravel()
        np.testing.assert_allclose(gq[:2], rigid_gravity(*qv, m1=rod["m1"], lc1=rod["lc1"]), rtol=1e-12, atol=1e-12)
    # at q = 0 the beam bends along y, against gravity: ∂U/∂δ_k = 9.81 (∫ρφ_k + m2 (φ_k(L) + lc2 φ_k'(L))),
    # with the two clamped shapes φ_1 = (s/L)², φ_2 = 3(s/L)² - 2(s/L)³: ∫φ = L/3, L/2; φ(L) = 1, 1; φ'(L) = 2/L, 0
    gq = np.array(g(np.zeros(4)), float).ravel()
    mean, slope = np.array([1 / 3, 1 / 2]), np.array([2.0, 0.0])
    np.testing.assert_allclose(gq[2:], 9.81 * (rho * L1 * mean + M2 * (1 + LC2 * slope / L1)), rtol=1e-13)
    # the tip deflection moves link 2 and its tip: tip_y picks up w(L) + L2 w'(L) at q = 0
    C = sp.Matrix(list(E.outputs.values())).jacobian(E.coordinates).subs({s: 0 for s in E.coordinates})
    np.testing.assert_allclose(np.array(C, float)[1], [L1 + L2, L2, 1 + 2 * L2 / L1, 1.0], rtol=1e-13)


def test_locked_and_free_joints_and_the_saved_arm(tmp_path):
    arm = ArmModel.from_urdf(two_link(), joints=["j2"], locked={"j1": 0.5})
    assert arm.angle_names == ("j2",)
    np.testing.assert_allclose(arm.second_order(theta_rad=[1.0]).M, [[I2 + M2 * LC2**2]], rtol=1e-13)
    # saved once, the arm is read back without the URDF or sympy derivation (--model robot.nc)
    loaded = ArmModel.load(arm.save(tmp_path / "planar.nc"))
    assert loaded.source_hash == arm.source_hash and loaded.coordinates == arm.coordinates


# ------------------------------------------------------------------------------------------
# bad input (item 4): each a UrdfError naming the element


def test_missing_inertia_names_the_link():
    no_inertial = two_link().replace(link("link2", M2, LC2, I2), link("link2"))
    with pytest.raises(UrdfError, match="link 'link2' has no <inertial>"):
        urdf_energies(no_inertial)
    with pytest.raises(UrdfError, match="link 'link2': its <inertial> has no <inertia"):
        urdf_energies(two_link(inertia=False))


def test_flexible_link_not_in_the_urdf():
    with pytest.raises(UrdfError, match="flexible link 'forearm' is not a link of the URDF; its links: .*link1"):
        ArmModel.from_urdf(two_link(), flexible={"forearm": (1.0, 1.0, 2)})
    with pytest.raises(UrdfError, match="flexible link 'tip' is not moved directly"):
        ArmModel.from_urdf(two_link(), flexible={"tip": (1.0, 1.0, 2)})


def test_closed_kinematic_loop():
    loop = two_link().replace("</robot>", joint("back", "link2", "link1") + "</robot>")
    with pytest.raises(
        UrdfError, match="link 'link1' is the child of two joints \\('j1' and 'back'\\): a closed kinematic loop"
    ):
        urdf_energies(loop)


def test_closed_loop_without_a_double_parent():
    cycle = robot(link("a", 1.0, 0.1, 0.1), link("b", 1.0, 0.1, 0.1), joint("ab", "a", "b"), joint("ba", "b", "a"))
    with pytest.raises(UrdfError, match="the joints .* form a closed kinematic loop"):
        urdf_energies(cycle)


def test_missing_yourdfpy_names_the_extra(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "yourdfpy", None)  # import yourdfpy -> ImportError
    with pytest.raises(ImportError, match="pip install 'flexred\\[urdf\\]'"):
        urdf_energies(two_link())


def test_prismatic_joint_on_the_chain():
    with pytest.raises(
        UrdfError, match="joint 'j2' is 'prismatic'; the chain 'base' -> 'tip' may hold only revolute, continuous"
    ):
        urdf_energies(two_link(kind2="prismatic"))
    # a continuous joint is a revolute joint without limits: accepted
    E = urdf_energies(two_link(kind2="continuous"))
    assert [s.name for s in E.angles] == ["j1", "j2"]


def test_base_and_tip_not_connected():
    with pytest.raises(UrdfError, match="chain from base='link2' to tip='link1' is not connected"):
        urdf_energies(two_link(), base="link2", tip="link1")
    with pytest.raises(UrdfError, match="tip='hand' is not a link of the URDF"):
        urdf_energies(two_link(), tip="hand")


def test_urdf_arm_under_gravity_is_linearized_about_its_static_equilibrium():
    """ArmModel.from_urdf(gravity=): the holding torques are the textbook gravity torques of the rigid
    two-link arm, and K (the gravity stiffness ∂²U/∂q², no elastic part) its Jacobian, at four configurations."""
    from flexred.models.gravity_views import open_loop, static_equilibrium

    arm = ArmModel.from_urdf(two_link(), gravity=(0.0, -9.81, 0.0), outputs=("tip_x", "tip_y"))
    for q in ((0.0, 0.0), (0.4, -1.1), (-np.pi / 2, 0.3), (2.0, 2.5)):
        held = static_equilibrium(arm, theta_rad=q)
        np.testing.assert_allclose(
            [held.holding_torques[n] for n in ("tau_j1", "tau_j2")], rigid_gravity(*q), rtol=1e-12, atol=1e-12
        )
        h = 1e-6  # K = ∂τ*/∂q by central differences of the textbook torques (error ~h² |τ'''|)
        jac = np.column_stack(
            [
                (rigid_gravity(*(np.array(q) + h * e)) - rigid_gravity(*(np.array(q) - h * e))) / (2 * h)
                for e in np.eye(2)
            ]
        )
        matrices, stability = open_loop(arm, theta_rad=q)  # K may be indefinite (a joint above horizontal)
        np.testing.assert_allclose(matrices["K"], jac, rtol=1e-7, atol=1e-7)
        assert stability.unstable == bool(np.linalg.eigvalsh(jac).min() < -1e-9)


def test_other_bad_input():
    with pytest.raises(FlexredValueError, match="gravity = .* must be a finite vector of 3 numbers"):
        urdf_energies(two_link(), gravity=(0.0, 9.81))
    with pytest.raises(UrdfError, match="joint 'j3' is not a movable joint of the chain"):
        urdf_energies(two_link(), joints=["j1", "j3"])
    with pytest.raises(FlexredValueError, match="n_modes = 0 must be an integer from 1 to 8"):
        urdf_energies(two_link(), flexible={"link1": (1.0, 1.0, 0)})
    with pytest.raises(
        UrdfError, match="flexible link 'link1': length = 2.0 m, but the URDF puts the next joint 1.0 m"
    ):
        urdf_energies(two_link(), flexible={"link1": {"EI": 1.0, "mass_per_length": 1.0, "length": 2.0}})
    along = two_link().replace(joint("j1", "base", "link1"), joint("j1", "base", "link1", axis="1 0 0"))
    with pytest.raises(UrdfError, match="flexible link 'link1': its joint 'j1' turns about the link's own axis"):
        urdf_energies(along, flexible={"link1": (1.0, 1.0, 2)})
    with pytest.raises(UrdfError, match="urdf 'no_such.urdf': no such file"):
        urdf_energies("no_such.urdf")
    with pytest.raises(FlexredValueError, match="locked\\['j1'\\] = 4.0 rad is outside the joint's limits"):
        urdf_energies(two_link(), joints=["j2"], locked={"j1": 4.0})
    with pytest.raises(FlexredTypeError, match="locked\\['j1'\\] = 'up' must be an angle"):
        urdf_energies(two_link(), joints=["j2"], locked={"j1": "up"})


def hermite_beam_with_body(EI, rho, L, n_el, m2, lc2, i2, theta0, *, hinged):
    """An independent finite-element reference: a beam of ``n_el`` cubic Hermite elements with a rigid
    body at its tip, at ``theta0`` from the beam's axis.

    ``hinged=True``: the beam is clamped and the body turns on a free hinge (angle ``q2``);
    ``hinged=False``: the beam is pinned at its root (its root slope is the joint angle) and the
    body is clamped to its tip. Linear about rest: the body's angle is ``φ = w'(L) (+ q2)``; its
    centre of mass moves by ``w(L)`` across the beam and ``lc2 φ`` across the body, so
    ``T_body = ½ m2 (ẇ_L² + 2 lc2 cos θ0 ẇ_L φ̇ + lc2² φ̇²) + ½ i2 φ̇²``. Returns the natural
    frequencies [rad/s].
    """
    h = L / n_el
    me = (
        rho
        * h
        / 420
        * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h**2, 13 * h, -3 * h**2],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h**2, -22 * h, 4 * h**2],
            ]
        )
    )
    ke = (
        EI
        / h**3
        * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h**2, -6 * h, 2 * h**2],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h**2, -6 * h, 4 * h**2],
            ]
        )
    )
    n = 2 * (n_el + 1) + 1  # nodes' (w, w'), then q2
    M, K = np.zeros((n, n)), np.zeros((n, n))
    for e in range(n_el):
        idx = slice(2 * e, 2 * e + 4)
        M[idx, idx] += me
        K[idx, idx] += ke
    G = np.zeros((2, n))  # (ẇ_L, φ̇) = G q̇
    G[0, 2 * n_el], G[1, 2 * n_el + 1] = 1.0, 1.0
    if hinged:
        G[1, n - 1] = 1.0
    Mb = np.array([[m2, m2 * lc2 * np.cos(theta0)], [m2 * lc2 * np.cos(theta0), m2 * lc2**2 + i2]])
    M += G.T @ Mb @ G
    keep = np.arange(2, n) if hinged else np.arange(1, n - 1)  # clamped root / pinned root, no hinge
    w2 = sl.eigh(K[np.ix_(keep, keep)], M[np.ix_(keep, keep)], eigvals_only=True)
    return np.sqrt(np.clip(w2, 0, None))


@pytest.mark.parametrize("case", ["hinged at 0 deg", "clamped at 70 deg"])
def test_flexible_link_carrying_a_body_against_finite_elements(case):
    """The second link on a free hinge at the beam's tip (first joint locked), or clamped to it at 70
    deg (second joint locked, first free). Measured: the first two flexible frequencies agree to
    5e-10 and 4e-6 (hinged), 1.5e-9 and 4.1e-6 (clamped); the second is the Ritz error of 6 polynomial
    modes (40 elements converge further)."""
    EI, rho = 30.0, 1.2
    hinged = case.startswith("hinged")
    theta0 = 0.0 if hinged else np.radians(70.0)
    free, locked = (["j2"], {}) if hinged else (["j1"], {"j2": theta0})
    arm = ArmModel.from_urdf(
        two_link(), joints=free, locked=locked, flexible={"link1": {"EI": EI, "mass_per_length": rho, "n_modes": 6}}
    )
    model = arm.second_order(theta_rad=[theta0 if hinged else 0.0])
    w = np.sqrt(np.clip(sl.eigh(model.K, model.M, eigvals_only=True), 0, None))
    fe = hermite_beam_with_body(EI, rho, L1, 40, M2, LC2, I2, theta0, hinged=hinged)
    assert w[0] < 1e-6 * w[1] and fe[0] < 1e-3 * fe[1]  # the free joint (a zero eigenvalue: sqrt of rounding)
    err = (w[1:3] - fe[1:3]) / fe[1:3]
    assert (np.abs(err) < 1e-4).all(), err
