"""The nonlinear plant (issue 11 item 1): linearization at rest, energy, failures, bad input.

Reference values are independent computations: the linear models of :mod:`flexred.codegen` (sympy
Hessians of T and U, static condensation done symbolically) against the plant's automatic
differentiation of the reduced energies.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexred import codegen
from flexred.models.errors import DimensionError, FlexredTypeError, FlexredValueError, IntegrationError, NonFiniteError
from flexred.models.manipulator.condense import COUPLED_COORDINATES
from flexred.models.manipulator.parameters import (
    DEFAULT_NORMALIZED,
    normalize,
    physical_from_normalized,
)
from flexred.models.nonlinear import NonlinearPlant, nonlinear_plant, nonlinear_plant_from_energies

#: Physical parameters with non-unit scales, so that the normalization is exercised too.
PHYSICAL = physical_from_normalized(DEFAULT_NORMALIZED, m3=2.0, l3=0.7, Kb3=3.0, Kt3=1.3)


@pytest.fixture(scope="module")
def plant() -> NonlinearPlant:
    return nonlinear_plant(PHYSICAL)


@pytest.fixture(scope="module")
def configurations() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.uniform(-np.pi, np.pi, size=(24, 3))


def _rel(a, b) -> float:
    return float(np.abs(a - b).max() / np.abs(b).max())


def test_linearization_equals_the_condensed_models(plant, configurations):
    """M, K of the plant at rest = m3 ℓ3² M̄, Kb3 ℓ3² K̄ of the coupled/radial/tangential models."""
    assert plant.coordinates == COUPLED_COORDINATES
    p = PHYSICAL.as_dict()
    norm = normalize(PHYSICAL)
    coupled = codegen.load("coupled", "casadi", compile=False)
    Mc, Kc = coupled.M_K_batch(configurations, norm)
    index = {n: i for i, n in enumerate(plant.coordinates)}
    blocks = {}
    for name in ("radial", "tangential"):
        model = codegen.load(name, "casadi", compile=False)
        blocks[name] = (model, [index[c] for c in model.coordinates], model.M_K_batch(configurations, norm))
    worst = 0.0
    for k, theta in enumerate(configurations):
        M, K = plant.linearize(theta)
        Mref, Kref = p["m3"] * p["l3"] ** 2 * Mc[k], p["Kb3"] * p["l3"] ** 2 * Kc[k]
        worst = max(worst, _rel(M, Mref), _rel(K, Kref))
        for model, idx, (Mb, Kb) in blocks.values():
            worst = max(worst, _rel(M[np.ix_(idx, idx)], p["m3"] * p["l3"] ** 2 * Mb[k]))
            worst = max(worst, _rel(K[np.ix_(idx, idx)], p["Kb3"] * p["l3"] ** 2 * Kb[k]))
    assert worst < 1e-9, worst


def _adapted_change_numeric(theta3: float, l3: float) -> np.ndarray:
    """S(θ) of condense.default_coordinate_change, written out: q = S [a; c] at rest."""
    from flexred.models.manipulator.energies import COORDINATE_NAMES
    from flexred.models.manipulator.condense import CONDENSED_COORDINATES

    cols = list(COUPLED_COORDINATES) + list(CONDENSED_COORDINATES)
    S = np.zeros((13, 13))
    row = {n: i for i, n in enumerate(COORDINATE_NAMES)}
    col = {n: j for j, n in enumerate(cols)}
    for n in ("theta1", "theta2", "theta3"):
        S[row[n], col[n]] = 1.0
    for n in CONDENSED_COORDINATES:
        S[row[n], col[n]] = 1.0
    S[row["v_y2"], col["vbar_y2"]] = l3
    S[row["v_z2"], col["vbar_z2"]] = l3
    S[row["v_y3"], col["vbar_y3"]] = l3
    S[row["v_y3"], col["phi_z2"]] = -l3
    S[row["v_z3"], col["vbar_z3"]] = l3
    S[row["v_z3"], col["phi_x2"]] = -l3 * np.sin(theta3)
    S[row["v_z3"], col["phi_y2"]] = l3 * np.cos(theta3)
    return S


def test_linearization_equals_full13_condensed_numerically(plant, configurations):
    """Against codegen's full13 M(θ), K(θ), transformed by S(θ) and condensed numerically."""
    full = codegen.load("full13", "casadi", compile=False)
    M13, K13 = full.M_K_batch(configurations, PHYSICAL)
    n_a = len(COUPLED_COORDINATES)
    worst = 0.0
    for k, theta in enumerate(configurations):
        S = _adapted_change_numeric(theta[2], PHYSICAL["l3"])
        Mt, Kt = S.T @ M13[k] @ S, S.T @ K13[k] @ S
        assert np.abs(Mt[:, n_a:]).max() < 1e-12 * np.abs(Mt).max()  # the tip rotations are massless at rest
        Kred = Kt[:n_a, :n_a] - Kt[:n_a, n_a:] @ np.linalg.solve(Kt[n_a:, n_a:], Kt[n_a:, :n_a])
        M, K = plant.linearize(theta)
        worst = max(worst, _rel(M, Mt[:n_a, :n_a]), _rel(K, Kred))
        H = plant.algebraic_jacobian(plant.rest_state(theta)[: plant.n])
        assert np.linalg.cond(H) < 1e6  # the algebraic Jacobian ∂²U/∂c² is nonsingular
    assert worst < 1e-9, worst


def test_literal_mass_matrix_changes_rank():
    """Why the literal 13-coordinate equations are not an index-1 DAE: rank 7 at rest, 8 deflected."""
    import casadi

    from flexred.codegen.generate import sympy_to_casadi
    from flexred.models.manipulator.energies import default_energies

    e = default_energies()
    q, v, p = casadi.SX.sym("q", 13), casadi.SX.sym("v", 13), casadi.SX.sym("p", 11)
    syms = list(e.coordinates) + list(e.velocities) + list(e.parameters)
    sx = [q[i] for i in range(13)] + [v[i] for i in range(13)] + [p[i] for i in range(11)]
    (T,) = sympy_to_casadi([e.T], syms, sx)
    fM = casadi.Function("M", [q, p], [casadi.hessian(T, v)[0]])
    rest = np.r_[0.3, 0.5, np.zeros(5), 1.0, np.zeros(5)]
    deflected = rest + 1e-2 * np.r_[0, 0, 1, -1, 1, 1, -1, 0, 1, 1, 0, 0, 0]
    ranks = []
    for x in (rest, deflected):
        s = np.linalg.svd(np.array(fM(x, PHYSICAL.values)), compute_uv=False)
        ranks.append(int((s > 1e-12 * s[0]).sum()))
    assert ranks == [7, 8]


def test_free_motion_conserves_energy(plant):
    x0 = plant.rest_state(np.radians([10.0, 60.0, 60.0]))
    x0[plant.n + plant.coordinates.index("theta1")] = 0.2
    x0[plant.n + plant.coordinates.index("theta3")] = 0.3
    x0[plant.coordinates.index("vbar_y3")] = 0.01
    x0[plant.coordinates.index("vbar_z3")] = 0.005
    t = np.linspace(0.0, 10.0, 21)
    drifts = {}
    for rtol in (1e-8, 1e-10):
        ds = plant.simulate(t, np.zeros(3), x0=x0, rtol=rtol, atol=1e-2 * rtol)
        E = (ds.kinetic_energy + ds.potential_energy).values
        drifts[rtol] = float(np.abs(E - E[0]).max() / E[0])
        assert drifts[rtol] < 1e3 * rtol, drifts
    assert drifts[1e-10] < drifts[1e-8]


def test_rest_stays_at_rest_and_constant_torque_turns_the_joint(plant):
    t = np.linspace(0.0, 2.0, 5)
    theta0 = np.radians([5.0, 60.0, 60.0])
    ds = plant.simulate(t, np.zeros((5, 3)), theta0)
    assert np.abs(ds.position.values - plant.rest_state(theta0)[: plant.n]).max() < 1e-14
    ds = plant.simulate(t, np.array([0.0, 0.0, 0.01]), theta0)
    assert ds.theta3.values[-1] > theta0[2]
    assert ds.theta3.attrs["units"] == "rad" and ds.x3.attrs["units"] == "m"
    assert set(ds.coordinate.values) == set(COUPLED_COORDINATES)


def test_tip_position_at_rest_matches_the_kinematics(plant):
    theta = np.radians([20.0, 30.0, 45.0])
    y = plant.output(plant.rest_state(theta))
    l2, l3 = PHYSICAL["l2"], PHYSICAL["l3"]
    lx = l2 * np.cos(theta[1]) + l3 * np.cos(theta[1] + theta[2])  # the report's lever arm
    assert np.hypot(y["x3"], y["y3"]) == pytest.approx(lx, rel=1e-12)
    assert np.arctan2(y["y3"], y["x3"]) == pytest.approx(theta[0], rel=1e-12)


def test_huge_torques_raise_with_time_and_state(plant):
    t = np.linspace(0.0, 1.0, 6)
    with pytest.raises(IntegrationError, match="t = 0 s") as info:
        plant.simulate(t, np.array([0.0, 1e9, 1e9]), np.radians([0.0, 60.0, 60.0]))
    assert info.value.time == 0.0 and info.value.state.shape == (2 * plant.n,)


def test_controller_in_the_loop_matches_the_table(plant):
    t = np.linspace(0.0, 1.0, 6)
    theta0 = np.radians([0.0, 60.0, 60.0])
    table = np.array([[0.0, 0.0, 0.01 * k] for k in range(6)])
    tol = dict(rtol=1e-11, atol=1e-13)
    a = plant.simulate(t, table, theta0, **tol)
    b = plant.simulate(t, lambda tk, x: np.array([0.0, 0.0, 0.01 * round(tk / 0.2)]), theta0, **tol)
    assert np.abs(a.position.values - b.position.values).max() < 1e-8


@pytest.mark.parametrize(
    "t, u, error",
    [
        (np.array([0.0, 1.0, 1.0]), np.zeros(3), FlexredValueError),  # dt = 0
        (np.array([0.0, 1.0, 0.5]), np.zeros(3), FlexredValueError),  # dt < 0
        (np.array([0.0, np.nan, 2.0]), np.zeros(3), NonFiniteError),
        (np.array([0.0]), np.zeros(3), DimensionError),
        (np.linspace(0, 1, 3), np.zeros(2), DimensionError),
        (np.linspace(0, 1, 3), np.zeros((3, 2)), DimensionError),
        (np.linspace(0, 1, 3), np.zeros((5, 3)), DimensionError),
        (np.linspace(0, 1, 3), np.full(3, np.nan), NonFiniteError),
        (np.linspace(0, 1, 3), "torque", FlexredTypeError),
    ],
)
def test_bad_input_is_rejected(plant, t, u, error):
    with pytest.raises(error):
        plant.simulate(t, u, np.zeros(3))


def test_bad_initial_state_and_tolerances(plant):
    t = np.linspace(0, 1, 3)
    with pytest.raises(DimensionError):
        plant.simulate(t, np.zeros(3), np.zeros(2))
    with pytest.raises(FlexredValueError, match="exactly one"):
        plant.simulate(t, np.zeros(3))
    with pytest.raises(FlexredValueError, match="rtol"):
        plant.simulate(t, np.zeros(3), np.zeros(3), rtol=0.0)
    with pytest.raises(FlexredTypeError):
        nonlinear_plant("default")


def test_generic_energies_pendulum_on_a_massless_spring():
    """A two-link toy through the generic entry: a massless joint solved from dU/dc = 0."""
    import sympy as sp

    th, phi, thd, phid = sp.symbols("th phi th_dot phi_dot", real=True)
    J, k1, k2, tau = sp.symbols("J k1 k2 tau", positive=True)
    # the inertia sits on th; phi is a massless node between two springs (series stiffness)
    T = J * thd**2 / 2
    U = k1 * phi**2 / 2 + k2 * (th - phi) ** 2 / 2
    plant = nonlinear_plant_from_energies(
        T,
        U,
        (th, phi),
        (thd, phid),
        (J, k1, k2),
        [2.0, 3.0, 6.0],
        (tau,),
        (tau, 0),
        angles=("th",),
        condensed=(phi,),
    )
    M, K = plant.linearize([0.0])
    assert M[0, 0] == pytest.approx(2.0) and K[0, 0] == pytest.approx(3.0 * 6.0 / 9.0)  # k1 k2/(k1 + k2)
    w = np.sqrt(K[0, 0] / M[0, 0])
    t = np.linspace(0.0, 3.0, 31)
    ds = plant.simulate(t, np.zeros(1), x0=[0.1, 0.0], rtol=1e-10, atol=1e-12)
    assert np.abs(ds.position.values[:, 0] - 0.1 * np.cos(w * t)).max() < 1e-8
    assert ds.phi.values == pytest.approx(ds.th.values * 6.0 / 9.0, rel=1e-12)
    with pytest.raises(FlexredValueError, match="not positive definite"):
        nonlinear_plant_from_energies(T, U, (th, phi), (thd, phid), (J, k1, k2), [2.0, 3.0, 6.0], (tau,),
                                      (tau, 0), angles=("th",))  # fmt: skip


def test_arm_energies_entry_linearizes_to_the_arm_model():
    """The ArmModel.from_energies conventions: the plant's linearization is the ArmModel's M, K."""
    import sympy as sp

    from flexred.models.arm import ArmModel
    from flexred.models.nonlinear import nonlinear_plant_from_arm_energies

    th, w, phi = sp.symbols("th w phi", real=True)
    thd, wd, phid = sp.symbols("th_dot w_dot phi_dot", real=True)
    J, m, L, k, kt = sp.symbols("J m L k kt", positive=True)
    # a hub with a massless beam carrying a tip mass m at (L, w) in the rotating frame; phi: massless tip slope
    x, y = L * sp.cos(th) - w * sp.sin(th), L * sp.sin(th) + w * sp.cos(th)
    T = (
        J * thd**2 / 2
        + m * (sp.diff(x, th) * thd + sp.diff(x, w) * wd) ** 2 / 2
        + m * (sp.diff(y, th) * thd + sp.diff(y, w) * wd) ** 2 / 2
    )
    U = 2 * k * (3 * w**2 - 3 * L * w * phi + L**2 * phi**2) + kt * phi**2 / 2
    values = {J: 0.5, m: 1.0, L: 1.2, k: 2.0, kt: 0.7}
    spec = dict(coordinates=[th, w, phi], angles=[th], inputs={"tau": th}, parameters=values)
    arm = ArmModel.from_energies(T, U, **spec)
    plant = nonlinear_plant_from_arm_energies(T, U, **spec)
    assert plant.condensed == ("phi",) and plant.coordinates == arm.coordinates
    for angle in (0.0, 0.7, 2.0):
        ref = arm.second_order(theta_rad=[angle])
        M, K = plant.linearize([angle])
        assert _rel(M, ref.M) < 1e-12 and _rel(K, ref.K) < 1e-12
    ds = plant.simulate(np.linspace(0.0, 2.0, 11), np.array([0.1]), [0.0])
    assert ds.th.values[-1] > 0.0
