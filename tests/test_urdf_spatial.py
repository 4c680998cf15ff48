"""Spatial flexible URDF links: bending in both planes and torsion, against references written here (issue 19.1).

* A straight link on a locked joint: its in-plane and out-of-plane bending against the
  Euler-Bernoulli cantilever (the roots of ``1 + cos β cosh β = 0``, started from the printed
  1.8751, 4.6941, 7.8548), with a tip mass and inertia against a Hermite finite-element
  cantilever written here; its torsion against the clamped-free shaft ``(2k - 1)π/2`` and, with a
  tip inertia, the root of ``β tan β = ρI_p L / J``.
* A two-joint spatial arm (shoulder about z, elbow about y, the forearm flexible in both planes
  and in torsion, with a tip body), joints free, at two configurations: against a model of 3D
  frame elements (12 DOF per element, inextensible) with the upper arm a rigid body, written here.
* A planar URDF with ``EI`` only gives the matrices of the code before the spatial terms (1e-14).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import scipy.linalg as sl
import sympy as sp
from scipy.optimize import brentq

pytest.importorskip("yourdfpy", reason="URDF tests need yourdfpy (pip install 'flexred[urdf]')")

from flexred.errors import FlexredValueError, UrdfError  # noqa: E402
from flexred.models.links import ChainEnergies, flexible_link, locked_linearization, planar_chain, rigid_link  # noqa: E402
from flexred.models.urdf import urdf_energies  # noqa: E402
from flexred.models.urdf_lengths import urdf_link_length  # noqa: E402

LIMIT = '<limit lower="-4" upper="4" effort="10" velocity="1"/>'
INERTIA = '<inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/>'


def one_link_urdf(length: float) -> str:
    """A link on a joint about z, along x (in-plane bending along y, out-of-plane along z)."""
    return (
        '<robot name="one"><link name="base"/>'
        f'<link name="link1"><inertial><mass value="1"/>{INERTIA}</inertial></link><link name="tip"/>'
        f'<joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>{LIMIT}</joint>'
        f'<joint name="tool" type="fixed"><parent link="link1"/><child link="tip"/><origin xyz="{length} 0 0"/></joint>'
        "</robot>"
    )


def as_chain(E, angles) -> ChainEnergies:
    return ChainEnergies(T=E.T, U=E.U, U_gravity=sp.Integer(0), coordinates=E.coordinates, velocities=E.velocities,
                         angles=tuple(angles), inputs={}, outputs={}, units={})  # fmt: skip


def field_of(name: str) -> str:
    """``"t"`` (twist), ``"v"`` (out-of-plane) or ``"e"`` (in-plane: modes e.., elements w.., s..) of ``link1_<label>``."""
    label = name.split("_", 1)[1]
    return label[0] if label[0] in "tv" else "e"


def block_frequencies(lin, field: str) -> np.ndarray:
    """The frequencies [rad/s] of one field's coordinates alone (a decoupled block)."""
    idx = [i for i, name in enumerate(lin.coordinates) if field_of(name) == field]
    w2 = sl.eigh(lin.K[np.ix_(idx, idx)], lin.M[np.ix_(idx, idx)], eigvals_only=True)
    return np.sqrt(np.sort(w2))


def locked_link(link, length):
    """The link on its locked joint, straight at rest; its three fields are uncoupled (checked)."""
    E = urdf_energies(one_link_urdf(length), flexible={"link1": link})
    lin = locked_linearization(as_chain(E, ["j1"]), [0.0])
    fields = np.array([field_of(name) for name in lin.coordinates])
    coupled = fields[:, None] != fields[None, :]
    assert np.all(lin.M[coupled] == 0.0) and np.all(lin.K[coupled] == 0.0)
    return lin


def cantilever_roots() -> np.ndarray:
    """The roots of 1 + cos β cosh β = 0 near the printed 1.8751, 4.6941, 7.8548."""
    roots = [brentq(lambda b: 1 + np.cos(b) * np.cosh(b), x - 0.01, x + 0.01) for x in (1.8751, 4.6941, 7.8548)]
    np.testing.assert_allclose(roots, [1.8751, 4.6941, 7.8548], atol=5e-5)
    return np.array(roots)


def hermite_cantilever(L, EI, rho, n, tip_mass=0.0, tip_inertia=0.0) -> np.ndarray:
    """Frequencies [rad/s] of a cantilever of ``n`` cubic Hermite elements with a tip mass and rotary inertia."""
    h = L / n
    k = EI / h**3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                              [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])  # fmt: skip
    m = rho * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                  [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])  # fmt: skip
    K, M = np.zeros((2 * n + 2, 2 * n + 2)), np.zeros((2 * n + 2, 2 * n + 2))
    for e in range(n):
        K[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += k
        M[2 * e : 2 * e + 4, 2 * e : 2 * e + 4] += m
    M[-2, -2] += tip_mass
    M[-1, -1] += tip_inertia
    return np.sqrt(np.sort(sl.eigh(K[2:, 2:], M[2:, 2:], eigvals_only=True)))


L, EI, EI_OUT, RHO, GJ, IP = 0.9, 40.0, 25.0, 1.5, 30.0, 2e-3
TIP_MASS, TIP_INERTIA, TIP_POLAR = 0.35, 4e-3, 1.5e-3


@functools.lru_cache(maxsize=None)
def locked_spatial_link(with_tip_body: bool):
    """Eight assumed modes in each plane and in torsion, with or without a tip body, on the locked joint."""
    tip = dict(tip_mass=TIP_MASS, tip_inertia=TIP_INERTIA, tip_polar_inertia=TIP_POLAR) if with_tip_body else {}
    return locked_link(
        flexible_link(L, EI, RHO, n_modes=8, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP, **tip), L
    )


def test_straight_link_bends_in_both_planes_as_the_euler_bernoulli_cantilever():
    lin = locked_spatial_link(False)
    beta = cantilever_roots()
    for field, stiffness in (("e", EI), ("v", EI_OUT)):
        exact = beta**2 * np.sqrt(stiffness / (RHO * L**4))
        np.testing.assert_allclose(block_frequencies(lin, field)[:3], exact, rtol=1e-4)
    fe = hermite_cantilever(L, EI, RHO, 60)[:3]
    np.testing.assert_allclose(fe, beta**2 * np.sqrt(EI / (RHO * L**4)), rtol=1e-6)  # the FE reference itself


def test_link_with_a_tip_body_bends_as_the_finite_element_cantilever():
    lin = locked_spatial_link(True)
    for field, stiffness in (("e", EI), ("v", EI_OUT)):
        reference = hermite_cantilever(L, stiffness, RHO, 60, tip_mass=TIP_MASS, tip_inertia=TIP_INERTIA)[:3]
        np.testing.assert_allclose(block_frequencies(lin, field)[:3], reference, rtol=1e-4)


@pytest.mark.parametrize("with_tip_body", [False, True])
def test_link_twists_as_the_clamped_free_shaft(with_tip_body):
    w = block_frequencies(locked_spatial_link(with_tip_body), "t")[:3]
    scale = np.sqrt(GJ / (IP * L**2))
    if not with_tip_body:
        beta = (2 * np.arange(1, 4) - 1) * np.pi / 2
    else:  # β tan β = ρI_p L / J, one root in each (kπ, kπ + π/2)
        ratio = IP * L / TIP_POLAR
        beta = np.array([brentq(lambda b: b * np.tan(b) - ratio, k * np.pi + 1e-9, k * np.pi + np.pi / 2 - 1e-9)
                         for k in range(3)])  # fmt: skip
    np.testing.assert_allclose(w, beta * scale, rtol=1e-4)


def test_elements_bend_out_of_plane_and_twist_too():
    """4 Hermite elements per plane and 4 linear torsion elements: from above (Ritz), within their discretization
    error (the cubic's h⁴, the linear element's h²)."""
    lin = locked_link(flexible_link(L, EI, RHO, n_elements=4, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP), L)
    exact = cantilever_roots()[:2] ** 2 * np.sqrt(EI_OUT / (RHO * L**4))
    error = block_frequencies(lin, "v")[:2] / exact - 1
    assert 0 < error[0] < 5e-5 and 0 < error[1] < 2e-3, error
    np.testing.assert_allclose(block_frequencies(lin, "v"), hermite_cantilever(L, EI_OUT, RHO, 4), rtol=1e-12)
    error_t = block_frequencies(lin, "t")[0] / (np.pi / 2 * np.sqrt(GJ / (IP * L**2))) - 1
    assert 0 < error_t < 0.02, error_t


# --- the two-joint spatial arm and its 3D frame-element model -----------------------------------------------------

UA_LENGTH, UA_MASS, UA_COM = 0.3, 1.4, np.array([0.12, 0.01, -0.02])
UA_INERTIA = np.array([[0.004, 0.0005, 0.0], [0.0005, 0.011, 0.0003], [0.0, 0.0003, 0.012]])
FA_LENGTH, FA_TIP_MASS, FA_TIP_INERTIA, FA_TIP_POLAR = 0.5, 0.25, 2e-3, 1e-3
HAND_MASS, HAND_COM, HAND_ANGLE = 0.3, np.array([0.06, 0.03, -0.02]), 0.5  # the wrist locked at HAND_ANGLE [rad]
HAND_INERTIA = np.array([[6e-4, 1e-4, 0.0], [1e-4, 9e-4, 2e-4], [0.0, 2e-4, 8e-4]])


def _inertia_xml(I) -> str:  # noqa: E741
    return (f'<inertia ixx="{I[0, 0]}" iyy="{I[1, 1]}" izz="{I[2, 2]}" ixy="{I[0, 1]}" ixz="{I[0, 2]}" '
            f'iyz="{I[1, 2]}"/>')  # fmt: skip


def spatial_arm_urdf() -> str:
    """Shoulder about z, a rigid upper arm, elbow about y, the forearm (flexible) along x, a wrist about the
    forearm's axis at its tip carrying a rigid hand (off-axis centre of mass: the tip's slopes and twist move it)."""
    com, hand_com = " ".join(str(x) for x in UA_COM), " ".join(str(x) for x in HAND_COM)
    return (
        '<robot name="spatial"><link name="base"/>'
        f'<link name="upper"><inertial><origin xyz="{com}"/><mass value="{UA_MASS}"/>{_inertia_xml(UA_INERTIA)}'
        f'</inertial></link><link name="fore"><inertial><mass value="1"/>{INERTIA}</inertial></link>'
        f'<link name="hand"><inertial><origin xyz="{hand_com}"/><mass value="{HAND_MASS}"/>{_inertia_xml(HAND_INERTIA)}'
        '</inertial></link><link name="tool"/>'
        f'<joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>{LIMIT}</joint>'
        f'<joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="{UA_LENGTH} 0 0"/>'
        f'<axis xyz="0 1 0"/>{LIMIT}</joint>'
        f'<joint name="wrist" type="revolute"><parent link="fore"/><child link="hand"/><origin xyz="{FA_LENGTH} 0 0"/>'
        f'<axis xyz="1 0 0"/>{LIMIT}</joint>'
        '<joint name="flange" type="fixed"><parent link="hand"/><child link="tool"/><origin xyz="0.1 0 0"/></joint>'
        "</robot>"
    )


def frame_element(h):
    """Local 12-DOF (u, v, w, θx, θy, θz at both nodes) stiffness and mass per unit property of a 3D frame element.

    Returns functions of (EI_y for w, EI_z for v, GJ) and (ρA, ρI_p); bending in x-y uses ``θz = v'``,
    in x-z ``θy = -w'``. No axial stiffness: the arm's link is inextensible (imposed by the caller).
    """
    kb = np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                   [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]]) / h**3  # fmt: skip
    mb = np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                   [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]]) * h / 420  # fmt: skip
    flip = np.diag([1, -1, 1, -1])  # θy = -w'
    v_dofs, w_dofs, t_dofs, u_dofs = [1, 5, 7, 11], [2, 4, 8, 10], [3, 9], [0, 6]
    pair = np.array([[1, -1], [-1, 1]])
    pair_m = np.array([[2, 1], [1, 2]]) * h / 6

    def stiffness(EI_w, EI_v, GJ):
        K = np.zeros((12, 12))
        K[np.ix_(v_dofs, v_dofs)] += EI_v * kb
        K[np.ix_(w_dofs, w_dofs)] += EI_w * flip @ kb @ flip
        K[np.ix_(t_dofs, t_dofs)] += GJ / h * pair
        return K

    def mass(rhoA, rhoIp):
        M = np.zeros((12, 12))
        M[np.ix_(v_dofs, v_dofs)] += rhoA * mb
        M[np.ix_(w_dofs, w_dofs)] += rhoA * flip @ mb @ flip
        M[np.ix_(u_dofs, u_dofs)] += rhoA * pair_m
        M[np.ix_(t_dofs, t_dofs)] += rhoIp * pair_m
        return M

    return stiffness, mass


def _rz(a):
    return np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])


def _ry(a):
    return np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])


def _cross_matrix(x):
    return np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])


def frame_model_frequencies(q_shoulder, q_elbow, n_elements=24) -> np.ndarray:
    """The arm's frequencies [rad/s] at rest at the configuration, joints free (two zeros first), by 3D frame elements.

    Coordinates: the shoulder and elbow rotations, then per forearm node (1..N) the two transverse
    displacements and three rotations in the forearm's axes (e_f along it, e1 the elbow axis, e2 =
    e_f × e1). The axial displacement of every node is the root's (inextensible). The upper arm is
    a rigid body (mass and inertia at its centre of mass); the tip body sits on the last node.
    """
    z = np.array([0.0, 0.0, 1.0])
    R_upper = _rz(q_shoulder)
    R_fore = R_upper @ _ry(q_elbow)
    Q = R_fore[:, [0, 1, 2]]  # forearm axes in the base frame: e_f = x, e1 = y (the elbow axis), e2 = z
    elbow_axis, elbow = R_upper @ np.array([0.0, 1.0, 0.0]), R_upper @ np.array([UA_LENGTH, 0.0, 0.0])
    com = R_upper @ UA_COM
    N = n_elements
    n_gen, n_full = 2 + 5 * N, 6 + 6 * (N + 1) + 6
    Tm = np.zeros((n_full, n_gen))  # full DOFs <- generalized
    Tm[0:3, 0], Tm[3:6, 0] = np.cross(z, com), z  # the upper arm's centre of mass, rotation
    root = slice(6, 12)  # forearm node 0, in the forearm's axes
    Tm[root, 0] = np.concatenate([Q.T @ np.cross(z, elbow), Q.T @ z])
    Tm[9:12, 1] = Q.T @ elbow_axis
    for j in range(1, N + 1):
        r = 6 + 6 * j
        Tm[r, :] = Tm[6, :]  # axial: the root's
        for k in range(5):
            Tm[r + 1 + k, 2 + 5 * (j - 1) + k] = 1.0
    M_full, K_full = np.zeros((n_full, n_full)), np.zeros((n_full, n_full))
    M_full[0:3, 0:3] = UA_MASS * np.eye(3)
    M_full[3:6, 3:6] = R_upper @ UA_INERTIA @ R_upper.T
    stiffness, mass = frame_element(FA_LENGTH / N)
    k_e, m_e = stiffness(EI, EI_OUT, GJ), mass(RHO, IP)  # w along e2 = -e_b: in-plane (EI); v along e1 = n: EI_out
    for e in range(N):
        s = slice(6 + 6 * e, 18 + 6 * e)
        K_full[s, s] += k_e
        M_full[s, s] += m_e
    tip = 6 + 6 * N
    M_full[tip : tip + 3, tip : tip + 3] += FA_TIP_MASS * np.eye(3)
    M_full[tip + 3 : tip + 6, tip + 3 : tip + 6] += np.diag([FA_TIP_POLAR, FA_TIP_INERTIA, FA_TIP_INERTIA])
    R_hand = R_fore @ np.array([[1, 0, 0], [0, np.cos(HAND_ANGLE), -np.sin(HAND_ANGLE)],
                                [0, np.sin(HAND_ANGLE), np.cos(HAND_ANGLE)]])  # fmt: skip
    d = R_hand @ HAND_COM  # from the tip node to the hand's centre of mass
    hand = n_full - 6  # rigid on the tip node: u_c = u_N + θ_N × d, θ = θ_N (the node's DOFs in the forearm's axes)
    Tm[hand : hand + 3] = Q @ Tm[tip : tip + 3] - _cross_matrix(d) @ Q @ Tm[tip + 3 : tip + 6]
    Tm[hand + 3 : hand + 6] = Q @ Tm[tip + 3 : tip + 6]
    M_full[hand : hand + 3, hand : hand + 3] = HAND_MASS * np.eye(3)
    M_full[hand + 3 :, hand + 3 :] = R_hand @ HAND_INERTIA @ R_hand.T
    w2 = sl.eigh(Tm.T @ K_full @ Tm, Tm.T @ M_full @ Tm, eigvals_only=True)
    return np.sqrt(np.abs(np.sort(w2)))


def free_linearization(E, angles):
    """Every coordinate (the joint angles too) linearized about ``angles`` at rest, nothing held."""
    shift = {s: s + x for s, x in zip(E.angles, angles)}
    chain = ChainEnergies(T=E.T.subs(shift), U=E.U.subs(shift), U_gravity=sp.Integer(0), coordinates=E.coordinates,
                          velocities=E.velocities, angles=(), inputs={}, outputs={}, units={})  # fmt: skip
    return locked_linearization(chain, [])


@pytest.mark.slow
def test_spatial_arm_agrees_with_a_3d_frame_element_model():
    """Joints free, at rest, the elbow straight and at 0.8 rad (shoulder at 0.3 rad): out-of-plane bending couples
    to the shoulder; at 0.8 rad the twist too (the shoulder axis has a share along the forearm). The lowest five
    flexible frequencies (six modes per field) against 24 frame elements, to 1e-3. A rigid hand on the forearm's tip
    (the wrist locked) is moved by the tip's deflections and turned by its slopes and twist."""
    link = flexible_link(FA_LENGTH, EI, RHO, n_modes=6, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP,
                         tip_mass=FA_TIP_MASS, tip_inertia=FA_TIP_INERTIA, tip_polar_inertia=FA_TIP_POLAR)  # fmt: skip
    E = urdf_energies(spatial_arm_urdf(), flexible={"fore": link}, joints=["shoulder", "elbow"],
                      locked={"wrist": HAND_ANGLE})  # fmt: skip
    for angles in ((0.3, 0.0), (0.3, 0.8)):
        lin = free_linearization(E, angles)
        w = np.sqrt(np.abs(np.sort(sl.eigh(lin.K, lin.M, eigvals_only=True))))
        reference = frame_model_frequencies(*angles)
        assert w[:2].max() < 1e-4 * w[2] and reference[:2].max() < 1e-4 * reference[2]  # the two free joints
        np.testing.assert_allclose(w[2:7], reference[2:7], rtol=1e-3)


# --- the planar path unchanged, the link-length helper, bad input -------------------------------------------------

PLANAR_M_BEFORE = [  # computed with the code before the spatial terms (commit 2358356), see the test
    [2.408905312370693, 0.36945265618534656, 2.6883579685560397, 2.0494526561853466],
    [0.36945265618534656, 0.14, 0.5094526561853465, 0.22945265618534655],
    [2.6883579685560397, 0.5094526561853465, 3.157810624741386, 2.178905312370693],
    [2.0494526561853466, 0.22945265618534655, 2.178905312370693, 1.8457142857142856],
]


def planar_two_link_urdf() -> str:
    return (
        '<robot name="planar"><link name="base"/>'
        '<link name="link1"><inertial><origin xyz="0.4 0 0"/><mass value="2"/>'
        '<inertia ixx="0.01" iyy="0.02" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
        '<link name="link2"><inertial><origin xyz="0.3 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0.01" iyy="0.02" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link><link name="tip"/>'
        f'<joint name="j1" type="revolute"><parent link="base"/><child link="link1"/><axis xyz="0 0 1"/>{LIMIT}</joint>'
        '<joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/><origin xyz="1.0 0 0"/>'
        f'<axis xyz="0 0 1"/>{LIMIT}</joint>'
        '<joint name="tool" type="fixed"><parent link="link2"/><child link="tip"/><origin xyz="0.8 0 0"/></joint></robot>'
    )


def test_planar_urdf_link_keeps_the_matrices_of_before():
    """EI only: M and K of the planar two-link URDF of tests/test_urdf_links.py (2 modes, a tip body), all
    coordinates free at (0.3, 0.7) rad, are those the code gave before the spatial terms (printed above, 17 digits),
    to 1e-14; and a link bending out of its plane whose out-of-plane coordinates are held at zero has the planar T."""
    link = flexible_link(1.0, 30.0, 1.2, n_modes=2, tip_mass=0.4, tip_inertia=0.01)
    E = urdf_energies(planar_two_link_urdf(), flexible={"link1": link})
    lin = free_linearization(E, [0.3, 0.7])
    np.testing.assert_allclose(lin.M, PLANAR_M_BEFORE, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(lin.K, np.diag([0.0, 0.0, 120.0, 360.0]), rtol=1e-14, atol=1e-14)
    spatial = urdf_energies(planar_two_link_urdf(), flexible={"link1": flexible_link(1.0, 30.0, 1.2, n_modes=2,
                            tip_mass=0.4, EI_out=9.0)})  # fmt: skip
    planar = urdf_energies(planar_two_link_urdf(), flexible={"link1": flexible_link(1.0, 30.0, 1.2, n_modes=2,
                           tip_mass=0.4)})  # fmt: skip
    held = {s: 0 for s in spatial.coordinates + spatial.velocities if "_v" in s.name}
    assert sp.expand(spatial.T.subs(held) - planar.T) == 0 and sp.expand(spatial.U.subs(held) - planar.U) == 0


def test_urdf_link_length_and_flexible_links_that_take_it():
    urdf = spatial_arm_urdf()
    assert urdf_link_length(urdf, "fore") == FA_LENGTH and urdf_link_length(urdf, "upper") == UA_LENGTH
    E_none = urdf_energies(urdf, flexible={"fore": flexible_link(None, EI, RHO, n_modes=2, EI_out=EI_OUT)})
    E_given = urdf_energies(urdf, flexible={"fore": flexible_link(FA_LENGTH, EI, RHO, n_modes=2, EI_out=EI_OUT)})
    assert sp.expand(E_none.T - E_given.T) == 0 and E_none.beams["fore"].length == FA_LENGTH
    with pytest.raises(UrdfError, match=r"link 'forearm' is not a link of the URDF; its links: \['base'"):
        urdf_link_length(urdf, "forearm")
    with pytest.raises(UrdfError, match=r"link 'tool' is not moved directly by a movable joint"):
        urdf_link_length(urdf, "tool")
    with pytest.raises(UrdfError, match=r"length = 0.4 m, but the URDF puts the next joint 0.5 m"):
        urdf_energies(urdf, flexible={"fore": flexible_link(0.4, EI, RHO, n_modes=2)})


def test_bad_spatial_links_are_refused_naming_the_argument():
    with pytest.raises(FlexredValueError, match=r"give both GJ .* and polar_inertia_per_length .* got GJ=30.0, "
                       r"polar_inertia_per_length=None"):  # fmt: skip
        flexible_link(L, EI, RHO, n_modes=2, GJ=30.0)
    with pytest.raises(FlexredValueError, match=r"got GJ=None, polar_inertia_per_length=0.002"):
        flexible_link(L, EI, RHO, n_modes=2, polar_inertia_per_length=2e-3)
    for key, value in (("EI_out", -1.0), ("GJ", 0.0), ("polar_inertia_per_length", -2e-3)):
        spatial = {"GJ": 30.0, "polar_inertia_per_length": 2e-3, key: value}
        with pytest.raises(FlexredValueError, match=rf"{key} must be > 0, got {key}={value}"):
            flexible_link(L, EI, RHO, n_modes=2, **spatial)
    with pytest.raises(FlexredValueError, match=r"tip_polar_inertia must be >= 0, got tip_polar_inertia=-1"):
        flexible_link(L, EI, RHO, n_modes=2, tip_polar_inertia=-1.0)
    twisting = flexible_link(1.0, EI, RHO, n_modes=2, GJ=30.0, polar_inertia_per_length=2e-3)
    with pytest.raises(
        FlexredValueError, match=r"links\[0\] has GJ=30 / tip_polar_inertia=0 \(torsion\).* use ArmModel.from_urdf"
    ):
        planar_chain([twisting])
    with pytest.raises(FlexredValueError, match=r"links\[1\] has length=None .* give the link's length"):
        planar_chain([rigid_link(1.0, 1.0), flexible_link(None, EI, RHO, n_modes=2)])
    with pytest.raises(FlexredValueError, match=r"links\[0\] has EI_out .* last link only"):
        planar_chain([flexible_link(1.0, EI, RHO, n_modes=1, EI_out=1.0), rigid_link(1.0, 1.0)])
    with pytest.raises(FlexredValueError, match=r"flexible link 'fore': give both GJ"):
        urdf_energies(spatial_arm_urdf(), flexible={"fore": {"EI": EI, "mass_per_length": RHO, "GJ": 3.0}})
    with pytest.raises(FlexredValueError, match=r"flexible link 'fore': EI_out = -2.0 must be positive"):
        urdf_energies(spatial_arm_urdf(), flexible={"fore": {"EI": EI, "mass_per_length": RHO, "EI_out": -2.0}})


@pytest.mark.parametrize("module", ["flexred.models.link_torsion", "flexred.models.urdf_lengths"])
def test_docstring_examples_run(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module))
    assert result.failed == 0 and result.attempted > 0


# --- the energies term by term: an independent derivation of the beam's kinetic and gravity energy ----------------

TILTED_AXIS = np.array([0.0, 0.6, 0.8])


def tilted_elbow_urdf() -> str:
    """A massless upper arm, the elbow axis tilted so that the shoulder's rate has shares along both bending normals
    of the forearm (``ω·n`` and ``ω·e_b`` nonzero: the planes' coupling ``(ω × e_b)·(ω × n)`` acts)."""
    zero = '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/>'
    a = " ".join(str(x) for x in TILTED_AXIS)
    return (
        '<robot name="tilted"><link name="base"/>'
        f'<link name="upper"><inertial><mass value="0"/>{zero}</inertial></link>'
        f'<link name="fore"><inertial><mass value="1"/>{INERTIA}</inertial></link><link name="tool"/>'
        f'<joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/><axis xyz="0 0 1"/>{LIMIT}</joint>'
        f'<joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/><origin xyz="0.3 0 0"/>'
        f'<axis xyz="{a}"/>{LIMIT}</joint>'
        f'<joint name="wrist" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="{FA_LENGTH} 0 0"/></joint>'
        "</robot>"
    )


def _shape_expressions(shapes, xi):
    """Sympy expressions in ``xi`` of one-piece shapes (assumed modes)."""
    return [sum(sp.Rational(c.numerator, c.denominator) * xi**k for k, c in enumerate(f.pieces[0])) for f in shapes]


def _axis_rotation(axis, angle) -> sp.Matrix:
    """``exp(angle [a]×) = cos·I + sin·[a]× + (1 - cos)·a aᵀ`` for a numeric unit axis."""
    a = sp.Matrix(axis)
    cross = sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return sp.cos(angle) * sp.eye(3) + sp.sin(angle) * cross + (1 - sp.cos(angle)) * a * a.T


def beam_energies_by_integration(E, foreshortening: bool, boundary: str):
    """The moving forearm, derived here: ``X(s) = p_E + R_F((s + u) e_x + w e_b + v n)`` [m] in the base frame (pinned:
    ``R_F`` turned back about ``n`` by the root slope ``w'(0)``, the frame of the chord), ``Ẋ`` by the chain rule, and
    ``ω·e_x + φ̇``, for ``T = ½∫ρ|Ẋ|² ds + ½∫ρI_p(ω·e_x + φ̇)² ds`` and ``U_g = -g·∫ρX ds``: a numpy function of
    ``(s, coordinates, rates)``."""
    from flexred.models.link_shapes import shape_functions
    from flexred.models.link_torsion import torsion_functions

    q1, q2 = E.angles
    coords = {s.name: s for s in E.coordinates}
    delta = [coords["fore_e1"], coords["fore_e2"]]
    gamma = [coords["fore_v1"], coords["fore_v2"]]
    tau = [coords["fore_t1"], coords["fore_t2"]]
    s, t = sp.symbols("s t", real=True)
    xi = s / FA_LENGTH
    psi = _shape_expressions(shape_functions("modes", boundary, 2)[0], xi)
    psi_out = _shape_expressions(shape_functions("modes", "clamped", 2)[0], xi)
    chi = _shape_expressions(torsion_functions("modes", 2)[0], xi)
    w, v = sum(f * c for f, c in zip(psi, delta)), sum(f * c for f, c in zip(psi_out, gamma))
    phi = sum(f * c for f, c in zip(chi, tau))
    u = -sp.integrate((sp.diff(w, s) ** 2 + sp.diff(v, s) ** 2).subs(s, t), (t, 0, s)) / 2 if foreshortening else 0
    ex = sp.Matrix([1, 0, 0])
    eb = sp.Matrix(np.cross(TILTED_AXIS, [1.0, 0.0, 0.0]).tolist())
    n = ex.cross(eb)
    R1 = sp.Matrix([[sp.cos(q1), -sp.sin(q1), 0], [sp.sin(q1), sp.cos(q1), 0], [0, 0, 1]])
    R_F = R1 * _axis_rotation(TILTED_AXIS, q2)
    if boundary == "pinned":
        R_F = R_F * _axis_rotation(np.array(n, dtype=float).ravel(), -sp.diff(w, s).subs(s, 0))
    X = R1 * sp.Matrix([0.3, 0, 0]) + R_F * ((s + u) * ex + w * eb + v * n)
    pose = sp.lambdify([s] + list(E.coordinates), [X, R_F, phi], "numpy")

    def moving_beam(s_value, coordinates, rates):
        """``X``, ``Ẋ`` and ``ω·e_x + φ̇`` at ``s_value``: the rates by the complex step, ``Im f(q + i h q̇)/h``
        (exact to rounding for analytic ``f``)."""
        h = 1e-30
        X0, R0, _ = pose(s_value, *coordinates)
        Xc, Rc, phic = pose(s_value, *(np.asarray(coordinates) + 1j * h * np.asarray(rates)))
        X_dot, R_dot = np.imag(np.asarray(Xc, dtype=complex)) / h, np.imag(np.asarray(Rc, dtype=complex)) / h
        spin = (np.real(np.asarray(R0, dtype=complex)).T @ R_dot)[2, 1] + np.imag(phic) / h  # ω·e_x (vee of RᵀṘ) + φ̇
        return np.real(np.asarray(X0, dtype=complex)).ravel(), X_dot.ravel(), spin

    return moving_beam


def test_spatial_beam_energies_are_the_integrals_of_the_moving_beam():
    """At random states (angles, deflections, rates): without foreshortening, ``T`` is ``½∫ρ|Ẋ|²`` + the twist's and
    the tip mass's exactly (a pinned link: the planes' cross mass and the chord frame act); ``U_gravity`` is
    ``-g·(∫ρX ds + m X(L))`` exactly, and with foreshortening too (u enters linearly; a clamped link).
    The integrands are polynomials in ``s`` of degree <= 10: Gauss-Legendre with 8 points is exact."""
    g = np.array([0.0, -2.0, -9.81])
    rng = np.random.default_rng(7)
    nodes, weights = np.polynomial.legendre.leggauss(8)
    s_nodes, s_weights = FA_LENGTH * (nodes + 1) / 2, FA_LENGTH * weights / 2
    for foreshortening, boundary in ((False, "pinned"), (True, "clamped")):
        link = flexible_link(FA_LENGTH, EI, RHO, n_modes=2, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP,
                             tip_mass=FA_TIP_MASS, foreshortening=foreshortening, boundary=boundary)  # fmt: skip
        E = urdf_energies(tilted_elbow_urdf(), flexible={"fore": link}, gravity=g)
        moving_beam = beam_energies_by_integration(E, foreshortening, boundary)
        state = list(E.coordinates + E.velocities)
        for _ in range(2):
            values = dict(zip(state, rng.uniform(-0.8, 0.8, len(state))))
            values.update({c: 0.05 * values[c] for c in E.coordinates if c.name.startswith("fore_")})
            q, q_dot = [values[c] for c in E.coordinates], [values[c] for c in E.velocities]
            at = [moving_beam(x, q, q_dot) for x in list(s_nodes) + [FA_LENGTH]]
            Xs, Xds, spins = (np.array([np.ravel(p[k]) for p in at[:-1]]) for k in range(3))
            X_tip, Xd_tip = np.ravel(at[-1][0]), np.ravel(at[-1][1])
            T_ref = (RHO / 2 * s_weights @ np.sum(Xds**2, axis=1) + IP / 2 * s_weights @ spins.ravel() ** 2
                     + FA_TIP_MASS / 2 * Xd_tip @ Xd_tip)  # fmt: skip
            U_ref = -g @ (RHO * s_weights @ Xs + FA_TIP_MASS * X_tip)
            T, U = (float(e.xreplace(values)) for e in (E.T, E.U_gravity))
            if not foreshortening:
                assert T == pytest.approx(T_ref, rel=1e-12)
            assert U == pytest.approx(U_ref, rel=1e-12)


def test_weight_on_the_spatial_link_loads_both_planes_and_the_twist():
    """``∂U_gravity/∂(deflections)`` at zero deflection (the static load of the link's weight, its tip mass and the hand
    beyond the wrist on each coordinate), at random angles, against first-order kinematics written here: the tip moved
    by ``w(L) e_b + v(L) n`` and turned by ``θ = w'(L) n - v'(L) e_b + φ(L) e_x``; the hand's off-axis weight twists
    the link and bends it through the slopes."""
    from flexred.models.link_shapes import shape_functions
    from flexred.models.link_torsion import torsion_functions

    g = np.array([0.0, 0.0, -9.81])
    link = flexible_link(FA_LENGTH, EI, RHO, n_modes=2, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP,
                         tip_mass=FA_TIP_MASS)  # fmt: skip
    E = urdf_energies(spatial_arm_urdf(), flexible={"fore": link}, joints=["shoulder", "elbow"],
                      locked={"wrist": HAND_ANGLE}, gravity=g)  # fmt: skip
    deflections = [c for c in E.coordinates if c.name.startswith("fore_")]
    gradient = sp.lambdify(
        list(E.angles), [sp.diff(E.U_gravity, c).subs({d: 0 for d in deflections}) for c in deflections]
    )
    xi = sp.Symbol("xi")
    psi = _shape_expressions(shape_functions("modes", "clamped", 2)[0], xi)
    chi = _shape_expressions(torsion_functions("modes", 2)[0], xi)
    at_tip = lambda f: float(f.subs(xi, 1))  # noqa: E731
    slope = lambda f: float(sp.diff(f, xi).subs(xi, 1)) / FA_LENGTH  # noqa: E731
    mean = lambda f: FA_LENGTH * float(sp.integrate(f, (xi, 0, 1)))  # noqa: E731
    ex, eb, n = np.eye(3)[0], -np.eye(3)[2], np.eye(3)[1]  # e_b = y × x = -z, n = x × e_b = y (the elbow's axis)
    c_hand = (
        np.array([[1, 0, 0], [0, np.cos(HAND_ANGLE), -np.sin(HAND_ANGLE)], [0, np.sin(HAND_ANGLE), np.cos(HAND_ANGLE)]])
        @ HAND_COM
    )
    rng = np.random.default_rng(3)
    for angles in rng.uniform(-1.5, 1.5, (3, 2)):
        R_F = _rz(angles[0]) @ _ry(angles[1])
        g_local = R_F.T @ g  # gravity in the forearm's axes
        reference = []
        for field, shapes in (("e", psi), ("v", psi), ("t", chi)):
            for f in shapes:
                if field == "t":  # the hand's weight turned about e_x
                    dP, dtheta = np.zeros(3), at_tip(f) * ex
                else:
                    normal = eb if field == "e" else n
                    dP = at_tip(f) * normal
                    dtheta = slope(f) * (n if field == "e" else -eb)
                    dP_beam = RHO * mean(f) * normal
                dU = -g_local @ (FA_TIP_MASS * dP + HAND_MASS * (dP + np.cross(dtheta, c_hand)))
                if field != "t":
                    dU -= g_local @ dP_beam
                reference.append(dU)
        np.testing.assert_allclose(gradient(*angles), reference, rtol=1e-12, atol=1e-12 * np.abs(reference).max())


def test_urdf_link_length_of_the_ur5_upper_arm():
    """The UR5 of example-robot-data: the elbow sits at (0, -0.1197, 0.425) m from the shoulder lift joint (its
    URDF), so the upper arm is hypot(0.1197, 0.425) = 0.44153 m long; the forearm 0.39225 m (the wrist's z)."""
    from flexred.models.urdf import example_robot_urdf

    try:
        path = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    except FlexredValueError as exc:  # depends on the environment (the crosscheck extra)
        pytest.skip(f"example-robot-data not installed ({exc})")
    assert urdf_link_length(path, "upper_arm_link", tip="tool0") == pytest.approx(np.hypot(0.1197, 0.425), rel=1e-15)
    assert urdf_link_length(path, "forearm_link", tip="tool0") == pytest.approx(0.39225, rel=1e-15)


def test_cli_flexible_takes_the_spatial_fields(tmp_path, capsys):
    """``--flexible LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]]``: 4 or 6 fields (an empty one left out) give
    the shorthand with the spatial keys; 5 fields, or GJ without IP, exit 2 naming the form or the argument."""
    from flexred.reduction.cli import build_parser, main
    from flexred.reduction.cli.arm_option import urdf_options

    path = tmp_path / "spatial.urdf"
    path.write_text(spatial_arm_urdf(), encoding="utf-8")

    def options(value):
        return urdf_options(build_parser().parse_args(["sweep", "--model", str(path), "--flexible", value]))

    assert options("fore=40,1.5,2")["flexible"] == {"fore": (40.0, 1.5, 2)}
    assert options("fore=40,1.5,2,25")["flexible"] == {"fore": {"EI": 40.0, "mass_per_length": 1.5, "n_modes": 2,
                                                                "EI_out": 25.0}}  # fmt: skip
    assert options("fore=40,1.5,2,,30,2e-3")["flexible"]["fore"] == {
        "EI": 40.0, "mass_per_length": 1.5, "n_modes": 2, "GJ": 30.0, "polar_inertia_per_length": 2e-3}  # fmt: skip
    out = str(tmp_path / "out.nc")
    assert main(["sweep", "--model", str(path), "--flexible", "fore=40,1.5,2,25,30", "--out", out]) == 2
    assert "must have the form LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]]" in capsys.readouterr().err
    bad = ["sweep", "--model", str(path), "--flexible", "fore=40,1.5,2,25,30,", "--angle", "elbow=0:90:3", "--out", out]
    assert main(bad) == 2
    assert "flexible link 'fore': give both GJ [N m²] and polar_inertia_per_length" in capsys.readouterr().err
    assert not (tmp_path / "out.nc").exists()


def test_units_of_slopes_and_twists_are_radians():
    """Nodal slopes and twists are angles: ``urdf_units`` said "m" for every link coordinate (the slopes of Hermite
    elements included) before."""
    from flexred.models.urdf import urdf_units

    link = flexible_link(None, EI, RHO, n_elements=1, EI_out=EI_OUT, GJ=GJ, polar_inertia_per_length=IP)
    E = urdf_energies(spatial_arm_urdf(), flexible={"fore": link}, joints=["elbow"])
    assert urdf_units(E)["coordinates"] == {"elbow": "rad", "fore_w1": "m", "fore_s1": "rad", "fore_vw1": "m",
                                            "fore_vs1": "rad", "fore_t1": "rad"}  # fmt: skip
