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
# # A slew under MPC built on a reduced model
#
# A point-to-point slew of the report's radial model (joint 3 by 90°, to θ = (0°, 60°, 90°)) under a
# casadi MPC (QP solver osqp, shipped with casadi; qpOASES works too), torque bound |u| ≤ 2, sample
# time 0.05 s, horizon 30, joint encoders θ2, θ3 measured. Three MPCs, each with the same weights
# and its own Kalman filter, built on
#
# 1. the reduced model (the report's shifted balanced truncation, 8 → 7 states),
# 2. the rigid-body model alone (4 states, flexible modes dropped),
# 3. the full model (reference).
#
# **Plant:** the full *linear* model at the target configuration, sampled exactly (zero-order hold).
# The nonlinear plant (issue 11, items 1–2) is not in this installation yet, so the slew is the
# linear model's response to the initial offset of −90° in θ3. Set `DURATION` longer for a longer slew
# (the test suite runs it short).

# %%
import os
import sys

# this notebook's own twin, notebooks/control.py, would shadow python-control ("import control")
# for a kernel started in notebooks/: take that directory off the import path
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != os.path.abspath(".")]

import matplotlib.pyplot as plt
import numpy as np

from flexred import codegen
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.reduction.control import LQGWeights, close_loop, design_mpc
from flexred.reduction.control.grid import reduce_for_control
from flexred.reduction.control.slew import linear_slew

DURATION = 6.0   # [s]
model = codegen.load("radial").second_order(np.radians([0.0, 60.0, 90.0]), DEFAULT_NORMALIZED)
full = model.to_statespace()
weights = LQGWeights()
designs = {
    "reduced (shifted_bt, 7 states)": reduce_for_control(model, "shifted_bt", 7, 0.2, weights),
    "rigid body (4 states)": reduce_for_control(model, "rigid_modal", 4, 0.2, weights),
    "full (8 states)": full,
}
slews, radii = {}, {}
for name, design_model in designs.items():
    mpc = design_mpc(design_model, weights, dt=0.05, horizon=30, u_max=2.0, solver="osqp")
    radii[name] = close_loop(full, mpc.linear_controller()).spectral_radius
    slews[name] = linear_slew(full, mpc, {"theta3": -np.pi / 2}, DURATION)
for name, slew in slews.items():
    print(f"{name:32s} spectral radius (unconstrained law on the full model) {radii[name]:.4f}; "
          f"max |tip deflection 3| {slew.max_abs('vbar_y3'):.3g}, after 4 s {slew.max_abs('vbar_y3', 4.0):.3g}")

# %% [markdown]
# Tip vibration (deviation of the tip-deflection coordinate of link 3) and joint angle:

# %%
fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True, constrained_layout=True)
for name, slew in slews.items():
    axes[0].plot(slew.time, np.degrees(slew.outputs["theta3"]), label=name)
    axes[1].plot(slew.time, slew.outputs["vbar_y3"], label=name)
    axes[2].step(slew.time, slew.torques["taubar3"], where="post", label=name)
axes[0].set_ylabel("θ3 - target [deg]")
axes[1].set_ylabel("tip deflection v̄_y3")
axes[1].set_ylim(-3, 3)
axes[2].set_ylabel("torque τ̄3")
axes[2].set_xlabel("t [s]")
axes[0].legend()
plt.show()

# %% [markdown]
# What this shows (numbers printed above): on this undamped plant the MPC built on the rigid-body
# model destabilises the flexible modes at once; the one built on the 7-state model slews, but its
# unconstrained law leaves the full loop with a spectral radius just above 1 (a slowly growing
# vibration), as the issue measured; only the full-model MPC damps the vibration. See
# docs/control.md for the grid over θ3 and the margins.
