"""The nonlinear plant's step budget, velocity-dependent forces and gravity (issue 14, items 4.6, 4.7)."""

from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from flexred.models.errors import FlexredValueError, IntegrationError
from flexred.models.nonlinear import (
    MAX_STEPS,
    nonlinear_plant_from_arm_energies,
    nonlinear_plant_from_energies,
    step_budget,
)


def _two_hubs(force=None, U_extra=0):
    """Two hubs, each with a stiff massless beam carrying a tip mass in its rotating frame
    (coordinates th1, th2, w1, w2; inputs tau1, tau2): a benign motion with fast ringing."""
    th1, th2, w1, w2 = sp.symbols("th1 th2 w1 w2", real=True)
    d = sp.symbols("th1_dot th2_dot w1_dot w2_dot", real=True)
    J, m, L, k, c = sp.symbols("J m L k c", positive=True)
    tau1, tau2 = sp.symbols("tau1 tau2", real=True)
    T = 0
    for th, w, thd, wd in ((th1, w1, d[0], d[2]), (th2, w2, d[1], d[3])):
        x, y = L * sp.cos(th) - w * sp.sin(th), L * sp.sin(th) + w * sp.cos(th)
        vx = sp.diff(x, th) * thd + sp.diff(x, w) * wd
        vy = sp.diff(y, th) * thd + sp.diff(y, w) * wd
        T += J * thd**2 / 2 + m * (vx**2 + vy**2) / 2
    U = k * (w1**2 + w2**2) / 2 + U_extra
    forces = force(tau1, tau2, d, c) if force else (tau1, tau2, 0, 0)
    return nonlinear_plant_from_energies(
        T,
        U,
        (th1, th2, w1, w2),
        d,
        (J, m, L, k, c),
        [0.5, 1.0, 1.0, 1e4, 0.3],
        (tau1, tau2),
        forces,
        angles=("th1", "th2"),
    )


@pytest.fixture(scope="module")
def plant():
    return _two_hubs()


X0 = [0.0, 0.0, 0.01, 0.0, 1.0, 0.0, 0.0, 0.0]  # hub 1 spinning at 1 rad/s, its beam deflected


def test_a_long_output_interval_gets_the_steps_it_needs(plant, capfd):
    """Issue 14 4.6: the 5,000-step cap made one 5-s interval fail (CV_TOO_MUCH_WORK) although
    the same free motion succeeds on 51 output points; the budget now scales with the interval."""
    settings = dict(x0=X0, rtol=1e-10, atol=1e-12)
    fine = plant.simulate(np.linspace(0.0, 5.0, 51), np.zeros(2), **settings)
    coarse = plant.simulate(np.array([0.0, 5.0]), np.zeros(2), **settings)
    assert np.abs(coarse.position.values[-1] - fine.position.values[-1]).max() < 1e-7  # both at rtol 1e-10
    assert capfd.readouterr().err == ""
    assert step_budget(5.0) > step_budget(0.1) >= MAX_STEPS


def test_an_exhausted_step_budget_says_so_without_torque_advice(plant, capfd):
    with pytest.raises(IntegrationError) as info:
        plant.simulate(np.array([0.0, 5.0]), np.zeros(2), x0=X0, rtol=1e-10, atol=1e-12, max_steps=MAX_STEPS)
    message = str(info.value)
    assert "step budget of 5000 steps" in message and "CV_TOO_MUCH_WORK" in message and "max_steps" in message
    assert "torque" not in message  # the input is zero
    assert capfd.readouterr().err == ""  # CVODES and casadi printed nothing


def test_max_steps_is_checked(plant):
    with pytest.raises(FlexredValueError, match="max_steps"):
        plant.simulate(np.array([0.0, 1.0]), np.zeros(2), x0=X0, max_steps=0)


def test_velocity_dependent_generalized_forces_are_supported():
    """Issue 14 4.7: a viscous joint torque ``tau1 - c th1_dot`` raised a raw casadi error ("qd free").
    Reference (by hand): at zero deflection each hub's mass matrix in (th, w) is
    ``[[J + m L², m L], [m L, m]]`` (the tip mass moves along w when the hub turns), whose inverse
    has ``1/J`` and ``-L/J`` in its first column, so ``th1'' = -c th1'/J``, ``w1'' = c L th1'/J``."""
    plant = _two_hubs(lambda t1, t2, d, c: (t1 - c * d[0], t2 - c * d[1], 0, 0))
    x = np.array([0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    xdot = plant.ode(x, np.zeros(2))
    J, m, L, c = 0.5, 1.0, 1.0, 0.3
    assert xdot[4] == pytest.approx(-c / J, rel=1e-12) and xdot[6] == pytest.approx(c * L / J, rel=1e-12)
    assert xdot[5] == 0.0 and xdot[7] == 0.0
    ds = plant.simulate(np.linspace(0.0, 2.0, 21), np.zeros(2), x0=x)
    rate = ds.velocity.values[:, 0]
    assert np.all(np.diff(rate) < 0) and rate[-1] > 0  # decays, never reverses
    T, _ = plant.energy(ds.position.values[-1].tolist() + ds.velocity.values[-1].tolist())
    assert T < 0.5 * (J + m * L**2) * 1.0**2  # energy dissipated


def _gravity_energies():
    th, w = sp.symbols("th w", real=True)
    thd, wd = sp.symbols("th_dot w_dot", real=True)
    g = sp.Symbol("g", positive=True)
    T = thd**2 / 2 + wd**2 / 2
    U = 2 * w**2 + g * sp.sin(th)
    return th, w, thd, wd, g, T, U


def test_gravity_is_refused_by_both_builders_with_the_same_error():
    """Issue 14 4.7: gravity in U was accepted silently by nonlinear_plant_from_energies (the start
    at rest is no equilibrium) and refused by nonlinear_plant_from_arm_energies. Both refuse an
    undeclared gravity and name the way to declare it (issue 18: ``gravity=``)."""
    th, w, thd, wd, g, T, U = _gravity_energies()
    tau = sp.Symbol("tau", real=True)
    with pytest.raises(FlexredValueError, match="nonzero gradient at rest") as generic:
        nonlinear_plant_from_energies(T, U, (th, w), (thd, wd), (g,), [9.81], (tau,), (tau, 0), angles=("th",))
    with pytest.raises(FlexredValueError, match="nonzero gradient at rest") as arm:
        nonlinear_plant_from_arm_energies(
            T, U, coordinates=[th, w], angles=[th], inputs={"tau": th}, parameters={g: 9.81}
        )
    for info in (generic, arm):  # since issue 18: gravity is declared (gravity=), not found in U by surprise
        assert "gravity_potential" in str(info.value) and "gravity=" in str(info.value), str(info.value)


def test_a_rest_state_that_is_no_equilibrium_is_refused_where_it_is_used():
    """``U = g (1 - cos th)``: at rest at th = 0 an equilibrium (the plant builds and linearizes
    there), at th = 0.3 not: linearize and a start at rest there are refused with the same error;
    an explicit x0 (the caller's choice) still simulates."""
    th, w, thd, wd, g, T, _ = _gravity_energies()
    tau = sp.Symbol("tau", real=True)
    U = 2 * w**2 + g * (1 - sp.cos(th))
    plant = nonlinear_plant_from_energies(T, U, (th, w), (thd, wd), (g,), [9.81], (tau,), (tau, 0), angles=("th",))
    assert plant.linearize([0.0])[1][0, 0] == pytest.approx(9.81)
    for call in (lambda: plant.linearize([0.3]), lambda: plant.simulate(np.linspace(0, 1, 3), np.zeros(1), [0.3])):
        with pytest.raises(FlexredValueError, match="nonzero gradient at rest") as info:
            call()
        assert "gravity" in str(info.value)
    ds = plant.simulate(np.linspace(0.0, 1.0, 3), np.zeros(1), x0=[0.3, 0.0, 0.0, 0.0])
    assert ds.th.values[-1] < 0.3  # it falls back towards th = 0


def test_a_potential_without_gravity_still_builds():
    th, w, thd, wd, g, T, _ = _gravity_energies()
    tau = sp.Symbol("tau", real=True)
    U = 2 * w**2 + g * w**2 * sp.cos(th) ** 2  # configuration-dependent stiffness, equilibrium at rest
    plant = nonlinear_plant_from_energies(T, U, (th, w), (thd, wd), (g,), [1.0], (tau,), (tau, 0), angles=("th",))
    assert plant.linearize([0.0])[1][1, 1] == pytest.approx(6.0)
