"""The rigid URDF chain against Pinocchio (issue 19, item 3): the UR5 (6 joints) and the Panda (7 joints,
its fingers locked) from example-robot-data.

``M(q)`` is the Hessian of the sympy kinetic energy in the velocities (by polarization of the
lambdified ``T``, exact for a quadratic form: ``M_ii = 2T(e_i)``, ``M_ij = T(e_i + e_j) - T(e_i) -
T(e_j)``), ``g(q) = ∂U/∂q`` of the gravity potential, at 100 random configurations, against
``pinocchio.crba`` and ``pinocchio.computeGeneralizedGravity`` on the same file (gravity ``(0, 0,
-9.81)``, Pinocchio's default), to 1e-10 relative to the largest entry. Then the arm from
``ArmModel.from_urdf`` (two free joints, the others locked) against Pinocchio's reduced model.
Needs the ``crosscheck`` extra (``pin``, ``example-robot-data``; ~800 MB): skipped without it.
Nothing is downloaded: the URDF is a file of the installed package.
"""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

pin = pytest.importorskip("pinocchio", reason="Pinocchio not installed (pip install 'flexred[crosscheck]')")
pytest.importorskip("yourdfpy", reason="yourdfpy not installed (pip install 'flexred[urdf]')")

from flexred.errors import FlexredValueError  # noqa: E402
from flexred.models.urdf import example_robot_urdf, urdf_energies  # noqa: E402

try:
    UR5 = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
except FlexredValueError as exc:  # pragma: no cover - depends on the environment
    pytest.skip(f"example-robot-data not installed ({exc})", allow_module_level=True)

GRAVITY = (0.0, 0.0, -9.81)


def relative_error(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def mass_matrix_by_polarization(fT, q):
    """M(q) of the quadratic form T(q, q') from values of T, batched over configurations q (N, n)."""
    N, n = q.shape
    eye = np.eye(n)
    diag = np.stack([fT(q.T, np.tile(eye[i], (N, 1)).T) for i in range(n)], axis=-1)  # T(e_i), (N, n)
    M = np.empty((N, n, n))
    for i in range(n):
        M[:, i, i] = 2 * diag[:, i]
        for j in range(i + 1, n):
            M[:, i, j] = M[:, j, i] = fT(q.T, np.tile(eye[i] + eye[j], (N, 1)).T) - diag[:, i] - diag[:, j]
    return M


ROBOTS = {
    # the UR5 to its tool flange (fixed ee_link, tool0 lumped into wrist_3_link)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "tool0"),
    # the Panda to its flange: the hand is fixed to it, its two prismatic fingers hang off the
    # chain and are locked at 0 (lumped), as Pinocchio's buildReducedModel does
    "panda": ("panda_description/urdf/panda.urdf", "panda_link8"),
}


@pytest.mark.parametrize("robot", sorted(ROBOTS))
def test_rigid_mass_matrix_and_gravity_match_pinocchio(robot):
    relative, tip = ROBOTS[robot]
    path = example_robot_urdf(relative)
    E = urdf_energies(path, tip=tip, gravity=GRAVITY)
    fT = sp.lambdify([E.coordinates, E.velocities], E.T, cse=True)
    fg = sp.lambdify([E.coordinates], [sp.diff(E.U, s) for s in E.coordinates], cse=True)
    full = pin.buildModelFromUrdf(path)
    off_chain = [full.getJointId(n) for n in full.names[1:] if n not in {s.name for s in E.coordinates}]
    model = pin.buildReducedModel(full, off_chain, pin.neutral(full)) if off_chain else full
    data = model.createData()
    n = len(E.coordinates)
    assert n == {"ur5": 6, "panda": 7}[robot] and len(off_chain) == {"ur5": 0, "panda": 2}[robot]
    assert tuple(model.names)[1:] == tuple(s.name for s in E.coordinates)
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, (100, n))
    M = mass_matrix_by_polarization(fT, q)
    g = np.stack(
        [np.broadcast_to(np.asarray(x, dtype=float), (len(q),)) for x in fg(q.T)], axis=1
    )  # constant entries too
    errors_M, errors_g = [], []
    for k in range(len(q)):
        Mp = pin.crba(model, data, q[k])
        Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
        errors_M.append(relative_error(M[k], Mp))
        errors_g.append(relative_error(g[k], pin.computeGeneralizedGravity(model, data, q[k])))
    assert max(errors_M) < 1e-10, max(errors_M)
    assert max(errors_g) < 1e-10, max(errors_g)


def test_ur5_arm_from_urdf_matches_pinocchio_reduced_model():
    from flexred import ArmModel

    free, locked = ("shoulder_lift_joint", "elbow_joint"), {"wrist_1_joint": 0.4, "wrist_2_joint": -1.1}
    arm = ArmModel.from_urdf(UR5, tip="tool0", joints=free, locked=locked)
    model = pin.buildModelFromUrdf(UR5)
    q_lock = pin.neutral(model)
    for name, value in locked.items():
        q_lock[model.joints[model.getJointId(name)].idx_q] = value
    lock_ids = [model.getJointId(n) for n in model.names[1:] if n not in free]
    reduced = pin.buildReducedModel(model, lock_ids, q_lock)
    data = reduced.createData()
    theta = np.random.default_rng(3).uniform(-np.pi, np.pi, (20, 2))
    Ms = arm.evaluate(theta)["M"]
    for k in range(len(theta)):
        Mp = pin.crba(reduced, data, theta[k])
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        assert relative_error(Ms[k], Mp) < 1e-10
