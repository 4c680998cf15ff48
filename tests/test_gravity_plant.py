"""The nonlinear plant under gravity with joint friction (issue 18, items 3, 4 and 6): it starts at the static
equilibrium (the holding torque the input offset); with viscous friction and structural damping its
linearization there has the damped linear model's poles; smoothed Coulomb friction makes a slew settle
stick-slip-like; friction parameters out of range are refused."""

import numpy as np
import pytest
import scipy.linalg

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.models.gravity_examples import GRAVITY_TWO_LINK_DEFAULTS, gravity_two_link, gravity_two_link_energies
from flexred.models.gravity_views import open_loop, static_equilibrium
from flexred.models.nonlinear import nonlinear_plant_from_arm_energies
from flexred.models.plant_gravity import JointFriction, friction_damping, plant_state_jacobian

G = (0.0, -9.80665, 0.0)
RAYLEIGH = {"rayleigh": (0.0, 2e-3)}


def plant(friction, damping=RAYLEIGH):
    T, U, qs, qds, P, outs = gravity_two_link_energies(1, False)
    return nonlinear_plant_from_arm_energies(
        T, U, coordinates=qs, velocities=qds, angles=qs[:2], inputs={"tau1": qs[0], "tau2": qs[1]},
        parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()}, outputs=outs, damping=damping,
        gravity=G, friction=friction, compile=False)  # fmt: skip


def test_plant_linearized_at_the_equilibrium_has_the_damped_linear_models_poles():
    friction = {"tau1": JointFriction(viscous=0.2), "tau2": JointFriction(viscous=0.1)}
    p = plant(friction)
    arm = gravity_two_link(n_modes=1).with_damping(RAYLEIGH)
    for deg in ([-90.0, 0.0], [-45.0, 30.0], [0.0, 0.0]):
        x, u = p.equilibrium(np.radians(deg))
        eq = static_equilibrium(arm, theta_deg=deg)
        # Newton on the plant's casadi gradient against the arm's exact symbolic e*, τ*
        np.testing.assert_allclose(x[2], eq.deflections["e1"], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(u, list(eq.holding_torques.values()), rtol=1e-10, atol=1e-12)
        assert np.abs(p.ode(x, u)).max() < 1e-9  # the start is at rest
        A, _ = plant_state_jacobian(p, x, u)
        mats, _ = open_loop(arm, theta_deg=deg)
        D = mats["D"] + friction_damping(friction, arm.B, arm.inputs)
        n = mats["M"].shape[0]
        A_lin = np.block(
            [[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(mats["M"], mats["K"]), -np.linalg.solve(mats["M"], D)]]
        )
        w, vl, vr = scipy.linalg.eig(A_lin, left=True, right=True)
        # tolerance from the conditioning: |δλ_i| <= κ_i ||δA||, with δA the rounding of the two derivations
        kappa = np.abs(np.sum(vl.conj() * vr, axis=0)) ** -1 * np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
        tol = 1e3 * np.finfo(float).eps * np.linalg.norm(A_lin) * kappa.max()
        poles = np.linalg.eigvals(A)
        dist = [np.abs(poles - lam).min() for lam in w]
        assert max(dist) < tol, (deg, max(dist), tol)


@pytest.mark.slow
def test_coulomb_friction_settles_a_slew_stick_slip_like():
    th = np.radians([-90.0, 0.0])  # hanging
    t = np.linspace(0.0, 3.0, 301)
    final = {}
    for label, coulomb in (("viscous", 0.0), ("coulomb", 1.0)):
        p = plant(
            {
                "tau1": {"viscous": 0.05, "coulomb": coulomb, "velocity_scale": 0.01},
                "tau2": {"viscous": 0.05, "coulomb": coulomb / 2, "velocity_scale": 0.01},
            }
        )
        x, u0 = p.equilibrium(th)
        u = np.tile(u0, (t.size, 1))
        u[t < 0.3, 0] += 6.0  # a torque pulse on joint 1 swings the arm out, then the holding torque only
        ds = p.simulate(t, u, theta0_rad=th)
        final[label] = (ds["position"].values[:, 0] - th[0], ds["velocity"].values[:, 0])
    q, v = final["viscous"]
    assert np.abs(v[t > 2.0]).max() > 0.5  # still swinging: the light viscous friction barely damps the pendulum
    q, v = final["coulomb"]
    late = t > 2.5
    assert np.abs(v[late]).max() < 0.01  # stuck: within the smoothing's velocity scale (creep, no swing)
    assert np.abs(q[late]).min() > np.radians(0.1)  # and stuck away from the equilibrium, as dry friction does
    assert np.abs(v[(t > 0.3) & (t < 1.5)]).max() > 0.5  # after slipping first


def test_bad_friction_and_gravity_input():
    for spec, match in (
        ({"tau1": {"viscous": -0.1}}, "viscous=-0.1"),
        ({"tau1": {"coulomb": float("nan")}}, "coulomb"),
        ({"tau1": {"coulomb": 1.0, "velocity_scale": 0.0}}, "velocity_scale=0.0 must be a finite number > 0"),
        ({"tau9": {"viscous": 0.1}}, "not an input"),
        ({"tau1": {"stiction": 1.0}}, "unknown keys"),
    ):
        with pytest.raises(FlexredValueError, match=match):
            plant(spec)
    with pytest.raises(FlexredTypeError, match="must be a JointFriction or a mapping"):
        plant({"tau1": 0.1})
    T, U, qs, qds, P, outs = gravity_two_link_energies(1, False)
    with pytest.raises(FlexredValueError, match="pass gravity="):
        nonlinear_plant_from_arm_energies(
            T,
            U,
            coordinates=qs,
            velocities=qds,
            angles=qs[:2],
            inputs={"tau1": qs[0], "tau2": qs[1]},
            parameters={P[k]: v for k, v in GRAVITY_TWO_LINK_DEFAULTS.items()},
        )


# nonlinear_slew takes gravity plants now (tests/test_gravity_closedloop.py: feedforward of the holding torque)
