# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # A slew of the nonlinear manipulator under MPC built on a reduced model
#
# A point-to-point slew of joint 3 by 90° (θ3 from 30° to 120°, θ2 = 60°) of the **nonlinear plant**
# (`flexred.models.nonlinear.nonlinear_plant`, CVODES), under a casadi MPC (QP solver osqp, which
# casadi ships; qpOASES works too: `solver="qpoases"`), torque bound |v| ≤ 2, sample time 0.1 s,
# horizon 20, joint encoders θ2, θ3 measured, its own Kalman filter. The MPC is built on
#
# 1. a reduced model (the report's shifted balanced truncation, 8 → 6 states),
# 2. the rigid-body model alone (4 states: the flexibility ignored),
# 3. the full linear model (reference),
#
# each linearized at the target. The margins that make a design on a reduced model safe on this
# undamped plant (see docs/control.md): a collocated joint servo `u = v − kp (θ − θ_ref) − kd (θ̇ − θ̇_ref)`
# (continuous, inside the integration) damps every joint-coupled flexible mode, and the MPC
# weights have a prescribed degree of stability α = 0.3 1/s. The servo tracks a minimum-jerk
# reference; the MPC reads θ − θ_ref. Without the servo, MPCs on reduced or rigid-body models
# destabilise the full model (docs/control.md, first table).
#
# The test suite runs this notebook on a short horizon (`DURATION = 12` s); set 25 s to see the
# vibration settle completely.

# %%
# %matplotlib inline
import numpy as np
from matplotlib.figure import Figure

from flexred import codegen
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.models.nonlinear import nonlinear_plant
from flexred.reduction.control import LQGWeights, close_loop, design_mpc
from flexred.reduction.control.design import JointServo, rigid_body_model, servoed
from flexred.reduction.control.grid import reduce_for_control
from flexred.reduction.control.slew import nonlinear_slew

DURATION, RAMP, DT = 12.0, 6.0, 0.1        # [s] (normalized time of the report's model)
START, TARGET = [0.0, 60.0, 30.0], [0.0, 60.0, 120.0]   # θ1, θ2, θ3 [deg]
servo = JointServo(kp=1.0, kd=3.0)
weights = LQGWeights(alpha=0.3)
raw = codegen.load("radial").second_order(np.radians(TARGET), DEFAULT_NORMALIZED)
arm = servoed(raw, servo)                  # the full linear model with the joint servo closed
designs = {
    "reduced (shifted_bt, 6 states)": reduce_for_control(arm, "shifted_bt", 6, 0.2, weights),
    "rigid body (4 states)": servoed(rigid_body_model(raw), servo).to_statespace(),
    "full (8 states)": arm.to_statespace(),
}
plant = nonlinear_plant()

# %%
slews = {}
for name, design_model in designs.items():
    mpc = design_mpc(design_model, weights, dt=DT, horizon=20, u_max=2.0, solver="osqp")
    radius = close_loop(arm.to_statespace(), mpc.linear_controller()).spectral_radius
    slews[name] = slew = nonlinear_slew(plant, mpc, start_deg=START, target_deg=TARGET, duration=DURATION,
                                        ramp=RAMP, servo=servo)
    late = slew.time >= DURATION - 3.0
    print(f"{name:32s} linear loop on the full model: spectral radius {radius:.4f}; nonlinear slew: "
          f"max |tip deflection| {slew.max_tip_deflection:.3f} l3, over the last 3 s "
          f"{np.abs(slew.coordinates['vbar_y3'][late]).max():.3f} l3, max |torque| "
          f"{max(np.abs(u).max() for u in slew.torques.values()):.3f}")

# %% [markdown]
# Tip vibration of link 3 (the coordinate v̄_y3, in units of ℓ3), joint angle and the total joint-3
# torque (servo + MPC):

# %%
fig = Figure(figsize=(8, 8), layout="constrained")
axes = fig.subplots(3, 1, sharex=True)
for name, slew in slews.items():
    axes[0].plot(slew.time, np.degrees(slew.coordinates["theta3"]), label=name)
    axes[1].plot(slew.time, slew.coordinates["vbar_y3"], label=name)
    axes[2].step(slew.time[:-1], slew.torques["tau3"], where="post", label=name)
axes[0].set_ylabel("θ3 [deg]")
axes[1].set_ylabel("tip deflection v̄_y3 [ℓ3]")
axes[2].set_ylabel("torque τ3")
axes[2].set_xlabel("t [s]")
axes[0].legend()
fig

# %% [markdown]
# The MPC built on the 6-state model behaves like the one built on the full model (their
# deflections and torques nearly coincide); the one built on the rigid-body model leaves a
# larger vibration that decays only through the servo. `flexred closedloop` checks the same
# designs over a 1° grid of θ3 on the full linear model.
