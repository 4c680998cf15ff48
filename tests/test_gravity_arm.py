"""Gravity in arms from energies (issue 18, items 1 and 6): static equilibrium, holding torques, the
linearization about it, the open-loop and servoed views, bad input.

References (independent of flexred's derivation):
* a rigid pendulum by hand: ``K = m g l sin(-θ)`` about ``θ`` from the x axis, ``ω² = ±g/l``
  hanging / standing, holding torque ``m g l cos θ``;
* a cantilever under its own weight: tip deflection ``q L⁴/(8 EI)`` (Euler–Bernoulli), reached
  exactly by the three polynomial assumed modes (the exact deflection is a quartic), approached
  from below by one and two (Rayleigh–Ritz);
* the Hessian of the energies by central finite differences at the equilibrium (numpy, not sympy).
"""

import pickle

import numpy as np
import pytest
import sympy as sp

from flexred.errors import EquilibriumError, FlexredTypeError, FlexredValueError
from flexred.models.arm import ArmModel
from flexred.models.gravity import Gravity, gravity_potential, gravity_spec, newton_equilibrium
from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS, gravity_two_link, gravity_two_link_energies
from flexred.models.gravity_views import open_loop, servoed_arm, static_equilibrium

G = 9.80665


def pendulum(m=2.0, l=0.7):
    th, thd = sp.symbols("theta theta_dot", real=True)
    T = sp.Rational(1, 2) * m * l**2 * thd**2
    U = gravity_potential(m, (l * sp.cos(th), l * sp.sin(th)))
    return ArmModel.from_energies(
        T,
        U,
        coordinates=[th],
        velocities=[thd],
        angles=[th],
        inputs={"tau": th},
        parameters={},
        gravity=(0, -G, 0),
        name="pendulum",
    )


@pytest.mark.parametrize("deg, sign", [(-90.0, 1.0), (90.0, -1.0), (-30.0, 0.5), (150.0, -0.5)])
def test_rigid_pendulum_stiffness_and_holding_torque(deg, sign):
    m, l = 2.0, 0.7
    arm = pendulum(m, l)
    mats, stab = open_loop(arm, theta_deg=[deg])
    assert mats["K"][0, 0] / mats["M"][0, 0] == pytest.approx(sign * G / l, rel=1e-12)
    eq = static_equilibrium(arm, theta_deg=[deg])
    assert eq.holding_torques["tau"] == pytest.approx(m * G * l * np.cos(np.radians(deg)), rel=1e-12, abs=1e-12)
    if sign > 0:
        assert not stab.unstable and stab.n_negative_stiffness == 0
        assert np.abs(stab.poles.imag).max() == pytest.approx(np.sqrt(sign * G / l), rel=1e-12)
    else:
        assert stab.unstable and stab.n_negative_stiffness == 1
        assert stab.largest_real_part == pytest.approx(np.sqrt(-sign * G / l), rel=1e-12)


def cantilever(n_modes, rho, L, EI):
    """A uniform beam clamped to a hub at the origin (angle th from the x axis), w(x) = Σ e_i (x/L)^(i+1)."""
    th, thd, x = sp.symbols("th th_dot x", real=True)
    e = list(sp.symbols(f"e1:{n_modes + 1}", real=True))
    ed = [sp.Symbol(f"{s.name}_dot", real=True) for s in e]
    w = sum(ei * (x / L) ** (i + 2) for i, ei in enumerate(e))
    wd = sum(ei * (x / L) ** (i + 2) for i, ei in enumerate(ed))

    # velocity of the point x: along the link -w th', across x th' + w'
    def integral(f):  # ∫_0^L f dx of a polynomial in x
        return sp.Poly(sp.expand(f), x).integrate().as_expr().subs(x, L)

    T = integral(rho * ((w * thd) ** 2 + (x * thd + wd) ** 2) / 2)
    p = (x * sp.cos(th) - w * sp.sin(th), x * sp.sin(th) + w * sp.cos(th))
    U = integral(EI * sp.diff(w, x, 2) ** 2 / 2 + gravity_potential(rho, p))
    return ArmModel.from_energies(
        T,
        U,
        coordinates=[th, *e],
        velocities=[thd, *ed],
        angles=[th],
        inputs={"tau": th},
        parameters={},
        gravity=(0, -G, 0),
        name="cantilever",
    )


def test_cantilever_under_its_own_weight_converges_to_qL4_over_8EI():
    rho, L, EI = 0.75, 0.8, 20.0
    exact = rho * G * L**4 / (8 * EI)
    tips, coefficients = [], []
    for n_modes in (1, 2, 3):
        eq = static_equilibrium(cantilever(n_modes, rho, L, EI), theta_deg=[0.0])  # horizontal
        tips.append(-sum(eq.deflections.values()))  # w(L) = Σ e_i, downward
        coefficients.append(-np.array(list(eq.deflections.values())))
    assert tips[0] == pytest.approx(exact * 8 / 12, rel=1e-12)  # one mode x²: q L⁴/(12 EI), by hand
    # two modes (x², x³: one cubic Hermite element) give the exact tip value (nodal exactness), not the shape
    assert tips[1] == pytest.approx(exact, rel=1e-12)
    # three modes give the exact quartic w = q x² (6 L² - 4 L x + x²) / (24 EI) everywhere
    q = rho * G
    assert coefficients[2] == pytest.approx(q * L**4 / (24 * EI) * np.array([6.0, -4.0, 1.0]), rel=1e-12)
    assert not np.allclose(coefficients[1], coefficients[2][:2], rtol=1e-3)
    # the example arm's link 2 (no payload) is the same cantilever: one mode gives q L⁴/(12 EI) there too
    p = dict(GRAVITY_TWO_LINK_DEFAULTS, mp=0.0)
    eq = static_equilibrium(gravity_two_link(n_modes=1), theta_deg=[0.0, 0.0], params=p)
    q = p["m2"] / p["l2"] * G
    assert -eq.deflections["e1"] == pytest.approx(q * p["l2"] ** 4 / (12 * p["EI2"]), rel=1e-12)


def test_stiffness_is_the_finite_difference_hessian_at_the_equilibrium():
    T, U, qs, qds, P, _ = gravity_two_link_energies(n_modes=1, foreshortening=True)
    arm = gravity_two_link(n_modes=1, foreshortening=True)
    from flexred.models.gravity import GRAVITY_SYMBOLS

    subs = {P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()} | dict(zip(GRAVITY_SYMBOLS, (0.0, -G, 0.0)))
    U_num = sp.lambdify([qs], U.xreplace(subs), "numpy")
    for deg in ([0.0, 0.0], [30.0, 60.0], [90.0, 0.0], [-120.0, 45.0]):
        eq = static_equilibrium(arm, theta_deg=deg)
        x = np.array(np.radians(deg).tolist() + list(eq.deflections.values()))
        n, h = x.size, 1e-4
        H = np.zeros((n, n))
        for i in range(n):
            for j in range(n):
                ei, ej = np.eye(n)[i] * h, np.eye(n)[j] * h
                H[i, j] = (U_num(x + ei + ej) - U_num(x + ei - ej) - U_num(x - ei + ej) + U_num(x - ei - ej)) / (
                    4 * h * h
                )
        grad = np.array([(U_num(x + np.eye(n)[i] * h) - U_num(x - np.eye(n)[i] * h)) / (2 * h) for i in range(n)])
        K = arm.evaluate(np.radians([deg]))["K"][0]
        # central differences: error O(h²) * 4th derivatives ~ 1e-8 * |U|; rounding ~ eps |U| / h²
        tol = 1e-5 * np.abs(K).max()
        assert np.abs(H - K).max() < tol
        tau = np.array(list(eq.holding_torques.values()))
        assert np.abs(grad - arm.B @ tau).max() < 1e-6 * max(1.0, np.abs(grad).max())  # ∇U = B τ*


def test_foreshortening_gravity_stiffens_hanging_and_softens_standing():
    arm = gravity_two_link(n_modes=1, foreshortening=True)
    plain = gravity_two_link(n_modes=1, foreshortening=False)
    k = {}
    for deg in (-90.0, 90.0):  # link 2 hanging down / standing up (q2 = 0)
        k[deg] = arm.evaluate(np.radians([[deg, 0.0]]))["K"][0][2, 2]
    k0 = plain.evaluate(np.radians([[90.0, 0.0]]))["K"][0][2, 2]  # EI only, independent of the configuration
    assert k[-90.0] > k0 > k[90.0] > 0
    # axial load at the clamp integrates ρ g (l2 - x) + mp g: the geometric stiffness of mode x² by hand
    p = GRAVITY_TWO_LINK_DEFAULTS
    rho, l2 = p["m2"] / p["l2"], p["l2"]
    xs = sp.Symbol("x")
    kg = float(sp.integrate((rho * G * (l2 - xs) + p["mp"] * G) * (2 * xs / l2**2) ** 2, (xs, 0, l2)))
    assert k[-90.0] - k0 == pytest.approx(kg, rel=1e-10)
    assert k0 - k[90.0] == pytest.approx(kg, rel=1e-10)


def test_servo_makes_the_standing_arm_definite_and_stable():
    arm = gravity_two_link(n_modes=1)
    _, stab = open_loop(arm, theta_deg=[90.0, 0.0])
    assert stab.unstable and stab.n_negative_stiffness >= 1 and not stab.flexible_indefinite
    servo = servoed_arm(arm, kp=200.0, kd=5.0)
    _, s2 = open_loop(servo, theta_deg=[90.0, 0.0])
    assert s2.stiffness_definite and not s2.unstable
    model = servo.second_order(theta_deg=[90.0, 0.0])  # a SecondOrderModel: K >= 0
    assert model.n_rigid == 0
    with pytest.raises(FlexredValueError, match="kd"):
        servoed_arm(arm, kp=1.0, kd=0.0)


def test_gravity_arm_pickles_hashes_and_saves(tmp_path):
    arm = gravity_two_link(n_modes=1)
    again = pickle.loads(pickle.dumps(arm))
    assert again.equilibrium is not None and again.source_hash == arm.source_hash
    th, thd = sp.symbols("theta theta_dot", real=True)
    U = gravity_potential(1, (sp.cos(th), sp.sin(th)))
    earth, moon = (
        ArmModel.from_energies(
            thd**2 / 2, U, coordinates=[th], velocities=[thd], angles=[th], inputs={"tau": th}, parameters={}, gravity=g
        )
        for g in ((0, -G, 0), (0, -1.62, 0))
    )
    assert moon.source_hash != earth.source_hash
    loaded = ArmModel.load(moon.save(tmp_path / "moon.nc"))  # saved with its equilibrium (no deflections here)
    assert loaded.source_hash == moon.source_hash and loaded.equilibrium.gravity == moon.equilibrium.gravity


def test_bad_gravity_input():
    with pytest.raises(FlexredTypeError, match="scalar has no direction"):
        gravity_spec(9.81)
    with pytest.raises(FlexredValueError, match="unit vector"):
        Gravity.from_direction((0, -9.81, 0))
    with pytest.raises(FlexredValueError, match="contradicts"):
        Gravity.from_direction((0, -1, 0), -9.81)
    with pytest.raises(FlexredValueError, match="gravity=None"):
        gravity_spec((0, 0, 0))
    assert Gravity.from_direction((0, 0, -1), 9.81).vector == (0.0, 0.0, -9.81)
    th, thd = sp.symbols("theta theta_dot", real=True)
    T = thd**2 / 2
    with pytest.raises(FlexredValueError, match="no gravity term"):
        ArmModel.from_energies(
            T,
            0 * th,
            coordinates=[th],
            velocities=[thd],
            angles=[th],
            inputs={"tau": th},
            parameters={},
            gravity=(0, -G, 0),
        )
    with pytest.raises(FlexredValueError, match="pass gravity="):
        ArmModel.from_energies(
            T,
            gravity_potential(1, (sp.cos(th), sp.sin(th))),
            coordinates=[th],
            velocities=[thd],
            angles=[th],
            inputs={"tau": th},
            parameters={},
        )


def test_nonquadratic_potential_is_refused_and_solved_by_newton():
    # elastic joint written with the link angle q + d: gravity is not quadratic in the deflection d
    q, d, qd, dd = sp.symbols("q d q_dot d_dot", real=True)
    m, l, k = 1.0, 0.5, 50.0
    T = (qd**2 * 0.01 + m * l**2 * (qd + dd) ** 2) / 2
    U = k * d**2 / 2 + gravity_potential(m, (l * sp.cos(q + d), l * sp.sin(q + d)))
    with pytest.raises(FlexredValueError, match="newton_equilibrium"):
        ArmModel.from_energies(
            T,
            U,
            coordinates=[q, d],
            velocities=[qd, dd],
            angles=[q],
            inputs={"tau": q},
            parameters={},
            gravity=(0, -G, 0),
        )
    Un = U.xreplace({sp.Symbol("g_x", real=True): 0, sp.Symbol("g_y", real=True): -G, sp.Symbol("g_z", real=True): 0})
    grad = sp.lambdify([[q, d]], [sp.diff(Un, s) for s in (q, d)])
    hess = sp.lambdify([[q, d]], sp.hessian(Un, (q, d)).tolist())
    B = np.array([[1.0], [0.0]])
    x, tau = newton_equilibrium(grad, hess, {"q": 0.0}, np.zeros(1), B, [0])
    # k d = -m g l cos(q + d) with q = 0 (link horizontal, pulled down): independent check by fixed point
    dd_ref = 0.0
    for _ in range(200):
        dd_ref = -m * G * l * np.cos(dd_ref) / k
    assert x[1] == pytest.approx(dd_ref, rel=1e-10)
    assert tau[0] == pytest.approx(m * G * l * np.cos(x[1]), rel=1e-10)  # the joint holds the link's weight
    with pytest.raises(EquilibriumError, match="q=0.3"):
        newton_equilibrium(grad, hess, {"q": 0.3}, np.zeros(1), B, [0], max_iter=1)
