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
# # The configuration sweep
#
# The linear models of the Self-Mobile Space Manipulator, $M(\theta)\,q'' + K(\theta)\,q = B\,u$,
# $y = C\,q$, change with the joint angles. `flexred.reduction.sweep` evaluates $M$ and $K$ over a grid
# of angles in one batched call, reduces every configuration by shifted balanced truncation
# (section 3 of the report) and returns an xarray Dataset. This notebook runs a small sweep of
# the report's radial model (Example 2: inputs τ2, τ3; outputs the four coordinates) and plots
#
# 1. the first flexible frequencies over (θ2, θ3),
# 2. the decay of the shifted Hankel singular values across configurations,
# 3. step responses of the full and the reduced model at one configuration,
# 4. the reduction error over the grid.
#
# See `docs/sweep.md` for the variables.

# %%
import matplotlib.pyplot as plt
import numpy as np

from flexred.reduction.sweep import sweep

SHIFT, ORDER = 0.2, 7
ds = sweep("radial", theta2="0:90:4", theta3="0:180:37", order=ORDER, shift=SHIFT, method="shifted_bt", progress=False)
print(ds.attrs["model"], dict(ds.sizes))
print("parameters:", ds.attrs["parameters_json"])

# %% [markdown]
# ## 1. Flexible frequencies
#
# The radial model has two rigid-body modes (the joints θ2 and θ3 are free) and two flexible
# ones. Its mass matrix depends on θ3 only, so the maps are constant along θ2.

# %%
n_rigid = int(ds.n_rigid.max())
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), constrained_layout=True)
for ax, mode in zip(axes, (n_rigid, n_rigid + 1)):
    mesh = ax.pcolormesh(ds.theta3, ds.theta2, ds.frequencies.isel(mode=mode), shading="auto")
    fig.colorbar(mesh, ax=ax, label="rad per unit of τ = ωt")
    ax.set(xlabel="θ3 [deg]", ylabel="θ2 [deg]", title=f"flexible frequency {mode - n_rigid + 1}")
assert np.allclose(ds.frequencies, ds.frequencies.isel(theta2=0), rtol=1e-9)  # independent of θ2

# %% [markdown]
# ## 2. Hankel singular values of the shifted model
#
# One line per configuration (θ2 = 0, coloured by θ3). Truncating to order 7 drops the last
# singular value; the bound on the error on the line Re s = shift is twice its value.

# %%
fig, ax = plt.subplots(figsize=(6, 4))
colors = plt.cm.viridis(np.linspace(0, 1, ds.sizes["theta3"]))
for color, theta3 in zip(colors, ds.theta3.values):
    ax.semilogy(ds.hsv_index, ds.hsv.sel(theta2=0, theta3=theta3), color=color, marker=".")
ax.axvline(ORDER + 0.5, color="k", ls="--", lw=0.8)
ax.set(xlabel="index", ylabel="σ", title="shifted Hankel singular values (colour: θ3 from 0° to 180°)")

# %% [markdown]
# ## 3. Step responses at θ2 = θ3 = 60° (the configuration of Example 2)

# %%
import json

import control

from flexred import codegen
from flexred.reduction.metrics import sampled_step_response

model = codegen.load("radial")
params = json.loads(ds.attrs["parameters_json"])  # the parameter values the sweep used
full = model.second_order(np.deg2rad([0.0, 60.0, 60.0]), params).to_statespace()
point = ds.sel(theta2=60.0, theta3=60.0)
r = int(point.order)
reduced = control.ss(point.A_r.values[:r, :r], point.B_r.values[:r], point.C_r.values[:, :r], point.D_r.values)
times = np.linspace(0.0, float(ds.attrs["horizon"]), 501)
y_full, y_red = sampled_step_response(full, times), sampled_step_response(reduced, times)
fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True, constrained_layout=True)
for j, name in enumerate(ds.input.values):
    for i, ax in zip((0, 2), axes[:, j]):  # outputs θ2 and θ3
        ax.plot(times, y_full[:, i, j], label="full (8 states)")
        ax.plot(times, y_red[:, i, j], "--", label=f"reduced ({r} states)")
        ax.set(title=f"{ds.output.values[i]} for a unit step of {name}", xlabel="normalized time τ = ωt")
axes[0, 0].legend()
print("step error (relative) at 60°/60°:", float(point.step_error_rel), "| right-half-plane poles:", int(point.n_rhp_poles))
assert np.isclose(np.abs(y_full - y_red).max(), float(point.step_error), rtol=1e-6)

# %% [markdown]
# ## 4. Reduction error over the grid
#
# Left: the a-priori bound (H∞ on Re s = shift); right: the relative step-response error on the
# horizon. Shifted balanced truncation does not keep the poles on the imaginary axis: the
# reduced models have poles in the right half plane (counted in `n_rhp_poles`).

# %%
fig, axes = plt.subplots(1, 3, figsize=(15, 3.8), constrained_layout=True)
for ax, var, title in zip(
    axes, ("bound", "step_error_rel", "n_rhp_poles"), ("bound (H∞ on Re s = a)", "relative step error", "right-half-plane poles")
):
    mesh = ax.pcolormesh(ds.theta3, ds.theta2, ds[var], shading="auto")
    fig.colorbar(mesh, ax=ax)
    ax.set(xlabel="θ3 [deg]", ylabel="θ2 [deg]", title=title)
