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
# # Controllers certified over the whole angle box, without a servo
#
# The report's radial arm is marginally stable (rigid-body poles at 0, undamped flexible modes).
# This notebook designs H∞ loop-shaping controllers (McFarlane–Glover) on *reduced* models and
# proves that they stabilize the *full* model, in two steps (docs/robust.md):
#
# 1. **at each grid angle**, Vinnicombe's ν-gap theorem: the controller's margin on the reduced
#    shaped plant exceeds the ν-gap between the full and the reduced shaped plant;
# 2. **between grid angles**, the box certificate: interval enclosures of the affine form
#    $M(\theta) = \sum_k f_k(\theta) M_k$ bound how much the plant changes over a cell, and the
#    small-gain theorem proves the closed loop stable for every frozen $\theta$ in it.
#
# Short box here ($\theta_3 \in [60°, 120°]$, three controllers) so that the suite runs it quickly;
# docs/robust.md reports the whole $[0°, 180°]$.

# %%
import matplotlib.pyplot as plt
import numpy as np
from control import series

from flexred.codegen.affine import affine_decomposition
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.models.second_order import SecondOrderModel
from flexred.reduction.box_certificate import certify_box
from flexred.reduction.loopshape import diagonal_weight, loop_shaping_design, roll_off, shaped_plant
from flexred.reduction.reductors.methods import METHODS
from flexred.reduction.robust_certificate import certify_configuration

# the radial model's affine form in theta3 (theta2 fixed at 60 deg), light Rayleigh damping D = 0.002 K
import dataclasses

affine = affine_decomposition("radial", ("theta3",), DEFAULT_NORMALIZED, fixed={"theta2": np.radians(60.0)})
affine = dataclasses.replace(affine, D=0.002 * affine.K)
grid = np.array([60.0, 90.0, 120.0])


def full_model(theta3_deg):
    theta = np.radians([[theta3_deg]])
    M, K, D = (x[0] for x in affine.evaluate(theta))
    return SecondOrderModel(M, K, affine.B, affine.C_at(theta)[0], damping=D, inputs=affine.inputs,
                            outputs=affine.outputs).to_statespace()


# %% [markdown]
# ## Designs and the ν-gap certificate at the grid angles
#
# A second-order roll-off at 10 rad/s on each torque, the shaped plant (8 + 4 states) truncated to
# 10 states by balanced truncation of its normalized coprime factors (`ncf_bt`, no shift needed),
# the central controller at $\gamma = 1.1\,\gamma_{\min}$.

# %%
controllers, rows = [], []
for theta3 in grid:
    G = full_model(theta3)
    W1 = {u: roll_off(10.0) for u in G.input_labels}
    Gs = shaped_plant(G, W1)
    reduced = METHODS["ncf_bt"](Gs, Gs.nstates - 2, 0.0)
    design = loop_shaping_design(reduced.reduced, gamma_factor=1.1)
    certificate = certify_configuration(Gs, reduced.reduced, design.shaped_controller)
    controllers.append(series(design.shaped_controller, diagonal_weight(W1, G.input_labels, "W1")))  # K = W1 K_inf
    rows.append((theta3, design.margin, certificate.nu_gap, reduced.gap_bound, certificate.certified))
    print(f"theta3 = {theta3:5.1f} deg: b = {design.margin:.3f}, nu-gap = {certificate.nu_gap:.3f} "
          f"(a-priori bound {reduced.gap_bound:.3f}), certified: {certificate.certified}")

# %% [markdown]
# ## Between the grid angles: the box certificate

# %%
box = certify_box(affine, controllers, angle="theta3", grid_deg=grid, box_deg=(45.0, 135.0), max_depth=7)
print(box.statement)
print(f"{len(box.cells)} cells after bisection")

# %%
fig, (ax_cells, ax_grid) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
for cell in box.cells:
    lo, hi = np.degrees([cell.lower, cell.upper])
    ax_cells.bar((lo + hi) / 2, cell.small_gain, width=hi - lo, color="C2" if cell.certified else "C3",
                 edgecolor="none")
ax_cells.axhline(1.0, color="k", lw=0.8)
ax_cells.set_ylabel("small-gain product\n(< 1: proven)")
ax_cells.set_title(f"certified fraction of the box: {box.certified_fraction:.0%}")
table = np.array([r[:4] for r in rows])
ax_grid.plot(table[:, 0], table[:, 1], "o-", label="margin b(G_s,r, K)")
ax_grid.plot(table[:, 0], table[:, 2], "s-", label="nu-gap(G_s, G_s,r)")
ax_grid.plot(table[:, 0], table[:, 3], "^--", label="a-priori NCF bound")
ax_grid.set_xlabel("theta3 [deg]")
ax_grid.legend()
fig
