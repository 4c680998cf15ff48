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
# 1. the sweep's summary figure (what `flexred sweep` writes as PNG),
# 2. the flexible frequencies over θ3,
# 3. the decay of the shifted Hankel singular values across configurations,
# 4. step responses of the full and the reduced model at one configuration,
# 5. the reduction error over θ3.
#
# The models run in normalized time τ = ωt, ω = √(Kb3/m3) (eqs. 11-12 of the report), so
# frequencies are in rad per unit of τ. The radial model depends on θ3 only (its mass matrix
# contains cos θ3, and nothing depends on θ2 without gravity; see `docs/sweep.md`), so every plot
# is a curve over θ3. The figures are matplotlib `Figure` objects (no pyplot state) returned as the
# last expression of their cell, so they show however the notebook is run. See `docs/sweep.md` for
# the variables.

# %%
# %matplotlib inline
import numpy as np
from matplotlib.figure import Figure

from flexred.reduction.sweep import sweep
from flexred.reduction.sweep.summary import dependent_angles, summary_figure

SHIFT, ORDER = 0.2, 7
ds = sweep("radial", theta2="0:90:4", theta3="0:180:37", method="shifted_bt", order=ORDER, shift=SHIFT, progress=False)
print(ds.attrs["model"], dict(ds.sizes), "| depends on:", dependent_angles(ds))
print("parameters:", ds.attrs["parameters_json"])

# %% [markdown]
# ## 1. The summary figure
#
# Its cost does not grow with the grid: bands instead of one line per configuration, curves or
# maps only over the angles the model depends on, and no panel for what was not computed.

# %%
summary_figure(ds)

# %% [markdown]
# ## 2. Flexible frequencies
#
# The radial model has two rigid-body modes (the joints θ2 and θ3 are free) and two flexible
# ones; the frequencies are the same for every θ2 (checked below), so one curve per mode over θ3.

# %%
n_rigid = int(ds.n_rigid.max())
assert np.allclose(ds.frequencies, ds.frequencies.isel(theta2=0), rtol=1e-9)  # independent of θ2
fig = Figure(figsize=(6, 3.8), layout="constrained")
ax = fig.subplots()
for mode in range(n_rigid, ds.sizes["mode"]):
    ax.plot(ds.theta3, ds.frequencies.isel(theta2=0, mode=mode), ".-", label=f"flexible mode {mode - n_rigid + 1}")
ax.set(xlabel="θ3 [deg]", ylabel="rad per unit of τ", title="flexible natural frequencies", xlim=(0, 180))
ax.legend()
fig

# %% [markdown]
# ## 3. Hankel singular values of the shifted model
#
# One line per θ3 (θ2 = 0; the other θ2 give the same lines), coloured by θ3. Truncating to
# order 7 drops the last singular value; the bound on the error on the line Re s = shift is twice
# its value.

# %%
from matplotlib import colormaps

fig = Figure(figsize=(6, 4), layout="constrained")
ax = fig.subplots()
colors = colormaps["viridis"](np.linspace(0, 1, ds.sizes["theta3"]))
for color, theta3 in zip(colors, ds.theta3.values):
    ax.semilogy(ds.hsv_index, ds.hsv.sel(theta2=0, theta3=theta3), color=color, marker=".")
ax.axvline(ORDER + 0.5, color="k", ls="--", lw=0.8)
ax.set(xlabel="index k", ylabel="σ_k", xlim=(1, ds.sizes["hsv_index"]),
       title="shifted Hankel singular values (colour: θ3 from 0° to 180°)")
fig

# %% [markdown]
# ## 4. Step responses at θ2 = θ3 = 60° (the configuration of Example 2)

# %%
import json

import control

from flexred import codegen
from flexred.reduction.algorithms.metrics import sampled_step_response

model = codegen.load("radial")
params = json.loads(ds.attrs["parameters_json"])  # the parameter values the sweep used
full = model.second_order(np.deg2rad([0.0, 60.0, 60.0]), params).to_statespace()
point = ds.sel(theta2=60.0, theta3=60.0)
r = int(point.order)
reduced = control.ss(point.A_r.values[:r, :r], point.B_r.values[:r], point.C_r.values[:, :r], point.D_r.values)
horizon = float(ds.attrs["horizon"])
times = np.linspace(0.0, horizon, 501)
y_full, y_red = sampled_step_response(full, times), sampled_step_response(reduced, times)
print("step error (relative) at 60°/60°:", float(point.step_error_rel), "| right-half-plane poles:", int(point.n_rhp_poles))
assert np.isclose(np.abs(y_full - y_red).max(), float(point.step_error), rtol=1e-6)
fig = Figure(figsize=(11, 6), layout="constrained")
axes = fig.subplots(2, 2, sharex=True)
for j, name in enumerate(ds.input.values):
    for i, ax in zip((0, 2), axes[:, j]):  # outputs θ2 and θ3
        ax.plot(times, y_full[:, i, j], label="full (8 states)")
        ax.plot(times, y_red[:, i, j], "--", label=f"reduced ({r} states)")
        ax.set(title=f"{ds.output.values[i]} for a unit step of {name}", xlim=(0, horizon))
for ax in axes[1]:
    ax.set_xlabel("normalized time τ = ωt")
axes[0, 0].legend()
fig

# %% [markdown]
# ## 5. Reduction error over θ3
#
# The a-priori bound (H∞ on Re s = shift) and the relative step-response error on the horizon.
# Shifted balanced truncation does not keep the poles on the imaginary axis: every reduced model of
# this sweep has right-half-plane poles (counted in `n_rhp_poles`, printed below rather than drawn,
# since it is the same at every configuration).

# %%
rhp = ds.n_rhp_poles.values
print(f"right-half-plane poles per reduced model: {rhp.min()} .. {rhp.max()} (all {rhp.size} configurations)")
fig = Figure(figsize=(11, 3.8), layout="constrained")
axes = fig.subplots(1, 2)
for ax, var, title in zip(
    axes, ("bound", "step_error_rel"),
    ("a-priori bound 2Σσ (H∞ on Re s = a)", f"relative step error, max over 0 ≤ τ ≤ {horizon:g}"),
):
    ax.semilogy(ds.theta3, ds[var].isel(theta2=0), ".-")
    ax.set(xlabel="θ3 [deg]", title=title, xlim=(0, 180))
fig
