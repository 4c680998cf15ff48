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
# # One reduced model for the whole workspace
#
# A sweep reduces every configuration on its own, each in its own coordinates, so the reduced
# matrices jump between neighbouring angles and cannot be interpolated. `flexred.reduction.parametric`
# builds **one** reduced model whose matrices are smooth closed-form functions of the angles:
# one global basis $V$ (from local second-order balanced bases at greedily chosen angles) projected
# onto the exact affine decomposition $M(\theta) = \sum_k f_k(\theta) M_k$, so
# $M_r(\theta) = \sum_k f_k(\theta)\, V^T M_k V$ (same for $K$). This notebook
#
# 1. builds it for the report's radial model over $\theta_3 \in [0°, 180°]$ and validates it at random
#    held-out angles beside local reductions and element-wise interpolation,
# 2. plots reduced matrix entries over $\theta_3$ beside the jumping ones of independent reductions,
# 3. exports the casadi Functions and uses the discrete-time one in a small MPC (a QP) along a motion.
#
# Normalized time (eqs. 11-12 of the report); see `docs/lpv.md`.

# %%
# %matplotlib inline
import tempfile
from pathlib import Path

import casadi as ca
import numpy as np
import scipy.linalg as sla
from matplotlib.figure import Figure

from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.reduction.parametric import AngleBox, build_parametric
from flexred.reduction.parametric.build import model_for_box
from flexred.reduction.parametric.export import export_casadi
from flexred.reduction.parametric.figure import plot_errors
from flexred.reduction.parametric.local import galerkin_state_matrices, local_basis

box = AngleBox.from_degrees({"theta3": (0.0, 180.0, 13)})
model = model_for_box("radial", box, DEFAULT_NORMALIZED)
built = build_parametric(model, box, order=6, n_check=16, n_validation=60, horizon=40.0)
rom, report = built.rom, built.report
{k: v for k, v in report.summary().items() if k.startswith("max") or k in ("order", "n_samples", "build_time_s")}

# %% [markdown]
# The parametric model is as accurate as local reductions of the same order at every validation
# angle (relative H∞ error on $\mathrm{Re}\, s = 0.2$, and the relative step error on $[0, 40]$),
# while element-wise interpolation of independent models fails between the grid points.

# %%
plot_errors(report, title="radial model, order 6")

# %% [markdown]
# ## Matrix entries over θ3
#
# Left: entries of $A(\theta) = [[0, I], [-M_r^{-1} K_r, 0]]$ and $B(\theta)$ of the parametric model
# (smooth). Right: the same entries of independent per-configuration reductions, each in its own
# balanced coordinates (signs and rigid-mode bases chosen anew at every angle).

# %%
theta = np.radians(np.linspace(0.0, 180.0, 91))[:, None]
A, B, _, _ = rom.state_matrices(theta)
local = [galerkin_state_matrices(model, t, local_basis(model, t, 3, 0.2).W) for t in theta]
A_loc = np.array([m[0] for m in local])
B_loc = np.array([m[1] for m in local])
fig = Figure(figsize=(11, 4), layout="constrained")
ax1, ax2 = fig.subplots(1, 2, sharey=True)
deg = np.degrees(theta[:, 0])
for (i, j) in ((3, 0), (4, 1), (5, 2)):
    ax1.plot(deg, A[:, i, j], label=f"A[{i},{j}]")
    ax2.plot(deg, A_loc[:, i, j], ".-", label=f"A[{i},{j}]")
for i in (3, 5):
    ax1.plot(deg, B[:, i, 0], "--", label=f"B[{i},0]")
    ax2.plot(deg, B_loc[:, i, 0], ".--", label=f"B[{i},0]")
ax1.set_title("parametric model (one set of coordinates)")
ax2.set_title("independent reductions (own coordinates each)")
for ax in (ax1, ax2):
    ax.set_xlabel("θ3 [deg]")
    ax.legend(fontsize=7)
fig

# %% [markdown]
# ## Export and a small MPC
#
# `export_casadi` writes `rom_matrices`, `rom_dynamics` and `rom_discrete` (sample time `h`;
# Taylor polynomial with scaling and squaring of the closed-form $A(\theta)$, within 1e-10 of
# the exact zero-order hold). Below they are loaded with casadi alone. Along a planned motion
# $\theta_3(t)$ from 30° to 150°, the linear time-varying MPC moves the joint coordinates
# ($\theta_2$, $\theta_3$ perturbations) to 0.05 with bounded torques and no residual vibration,
# a QP solved by `qrqp`, casadi's own active-set QP solver (the wheel also ships qpOASES, OSQP,
# HPIPM, DAQP, HiGHS, ProxQP: change the name in `opti.solver`). The plan is then applied to the *full* model,
# discretized exactly at the same angles.

# %%
out = Path(tempfile.mkdtemp())
h = 0.5
export_casadi(rom, out, sample_time=h)
discrete = ca.Function.load(str(out / "rom_discrete.casadi"))
steps = 40
path = np.radians(np.linspace(30.0, 150.0, steps))
Ad, Bd, Cd = [], [], []
for t in path:
    a, b, c, _ = discrete(t)
    Ad.append(np.array(a)), Bd.append(np.array(b)), Cd.append(np.array(c))

opti = ca.Opti("conic")
nx, nu = Ad[0].shape[0], Bd[0].shape[1]
X = opti.variable(nx, steps + 1)
U = opti.variable(nu, steps)
y_ref = np.array([0.05, 0.0, 0.05, 0.0])
cost = 0
opti.subject_to(X[:, 0] == 0)
for k in range(steps):
    opti.subject_to(X[:, k + 1] == Ad[k] @ X[:, k] + Bd[k] @ U[:, k])
    opti.subject_to(opti.bounded(-0.02, U[:, k], 0.02))
    e = Cd[k] @ X[:, k + 1] - y_ref
    cost += ca.sumsqr(e) + 1e-2 * ca.sumsqr(U[:, k])
opti.minimize(cost)
opti.solver("qrqp", {"print_iter": False, "print_header": False, "print_info": False, "print_time": False})
sol = opti.solve()
u_plan = np.atleast_2d(sol.value(U))

# the plan on the full model, exact ZOH at the same angles
M, K, D = model.evaluate(path[:, None])
y_full, y_rom, x = [], [], np.zeros(2 * model.n)
for k in range(steps):
    n = model.n
    Ac = np.block([[np.zeros((n, n)), np.eye(n)], [-np.linalg.solve(M[k], K[k]), np.zeros((n, n))]])
    Bc = np.vstack([np.zeros((n, nu)), np.linalg.solve(M[k], model.B)])
    Z = sla.expm(np.block([[Ac, Bc], [np.zeros((nu, 2 * n + nu))]]) * h)
    x = Z[:2 * n, :2 * n] @ x + Z[:2 * n, 2 * n:] @ u_plan[:, k]
    y_full.append(model.C_at(path[k:k + 1])[0] @ x[:n])
    y_rom.append(Cd[k] @ sol.value(X[:, k + 1]))
y_full, y_rom = np.array(y_full), np.array(y_rom)
fig = Figure(figsize=(11, 3.5), layout="constrained")
ax1, ax2 = fig.subplots(1, 2)
tt = h * np.arange(1, steps + 1)
for i, name in enumerate(model.outputs):
    ax1.plot(tt, y_full[:, i], label=f"{name} (full model)")
    ax1.plot(tt, y_rom[:, i], "k:", lw=1)
ax1.set_title("outputs: full model (lines), MPC prediction (dotted)")
ax1.set_xlabel("normalized time")
ax1.legend(fontsize=7)
ax2.step(tt, u_plan.T, where="post")
ax2.set_title("planned torques (bounded by ±0.02)")
ax2.set_xlabel("normalized time")
print(f"largest |prediction - full model| over the plan: {np.abs(y_rom - y_full).max():.3g} "
      f"(outputs up to {np.abs(y_full).max():.3g})")
fig
