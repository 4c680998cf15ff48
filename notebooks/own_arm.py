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
# # Your own arm
#
# A planar two-link arm with elastic joints (one flexible mode per link), in SI units, with a
# tip-position sensor, from its energies and from its matrices; then the same pipeline as the
# report's manipulator: generated code, a sweep over a joint angle, reduction. See
# `docs/own-arm.md`.

# %%
import numpy as np
import sympy as sp

from flexred import ArmModel

q1, q2, d1, d2 = sp.symbols("q1 q2 d1 d2", real=True)  # link angles, joint deflections [rad]
q1d, q2d, d1d, d2d = sp.symbols("q1_dot q2_dot d1_dot d2_dot", real=True)
l1, l2, m1, m2, J1, J2, k1, k2 = sp.symbols("l1 l2 m1 m2 J1 J2 k1 k2", positive=True)
qs, qds = [q1, q2, d1, d2], [q1d, q2d, d1d, d2d]

# point masses at the link tips, rotor inertias J (reflected through the gears) on q + d
p1 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)])
p2 = p1 + sp.Matrix([l2 * sp.cos(q1 + q2), l2 * sp.sin(q1 + q2)])
v1, v2 = (p.jacobian(qs) * sp.Matrix(qds) for p in (p1, p2))
T = (m1 * (v1.T * v1)[0] + m2 * (v2.T * v2)[0] + J1 * (q1d + d1d) ** 2 + J2 * (q2d + d2d) ** 2) / 2
U = (k1 * d1**2 + k2 * d2**2) / 2

arm = ArmModel.from_energies(
    T, U, coordinates=qs, velocities=qds, angles=[q1, q2],
    inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},  # motor torques act on q + d
    outputs={"tip_x": p2[0], "tip_y": p2[1]},
    parameters={l1: 0.5, l2: 0.5, m1: 2.0, m2: 1.0, J1: 0.2, J2: 0.1, k1: 800.0, k2: 400.0},
    units={"time": "s", "inputs": "N m", "outputs": "m"}, name="notebook_two_link",
)
print(arm.coordinates, arm.inputs, arm.outputs)
arm.M.symbolic

# %% [markdown]
# The same arm from matrices in affine form, $M(q_2) = M_0 + \cos q_2\, M_1$ (numbers at the
# default parameters), agrees with the energies:

# %%
a, b = 0.5**2 * (2.0 + 1.0) + 1.0 * 0.5**2, 1.0 * 0.5 * 0.5
c = 1.0 * 0.5**2
M0 = np.array([[a + 0.2, c, 0.2, 0], [c, c + 0.1, 0, 0.1], [0.2, 0, 0.2, 0], [0, 0.1, 0, 0.1]])
M1 = np.array([[2 * b, b, 0, 0], [b, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]])
C = sp.Matrix([sp.Matrix([p2]).jacobian([q1, q2]).subs({l1: 0.5, l2: 0.5}).row_join(sp.zeros(2, 2))])
affine = ArmModel.from_matrices(
    [(1, M0), (sp.cos(q2), M1)], np.diag([0, 0, 800.0, 400.0]), [[1, 0], [0, 1], [1, 0], [0, 1]], C,
    angles=[q1, q2], coordinates=arm.coordinates, inputs=arm.inputs, outputs=arm.outputs,
    units={"time": "s", "inputs": "N m", "outputs": "m"}, name="notebook_two_link_affine",
)
for theta in ([0, 0], [30, 60], [90, 150]):
    x, y = (m.second_order(theta_deg=theta) for m in (arm, affine))
    print(theta, "deg: max |ΔM| =", np.abs(x.M - y.M).max(), " |ΔC| =", np.abs(x.C - y.C).max(),
          " frequencies [rad/s]:", x.natural_frequencies().round(2))

# %% [markdown]
# A sweep over the elbow angle (degrees), and the reduction of one configuration:

# %%
# %matplotlib inline
from matplotlib.figure import Figure

from flexred.reduction.reductors.methods import get_method
from flexred.reduction.algorithms.metrics import step_error
from flexred.reduction.sweep import sweep

ds = sweep(arm, grid={"q2": "0:180:13"}, order=6, shift=5.0, horizon=0.5, progress=False)
print(ds.attrs["time_unit"], ds.attrs["output_units"], list(ds.output.values))

full = arm.second_order(theta_deg={"q1": 0.0, "q2": 60.0})
for method in ("shifted_bt", "structure_bt"):
    red = get_method(method)(full, 6, 5.0).reduced
    print(method, "step error on [0, 0.5] s [m/(N m)]:", f"{step_error(full, red, horizon=0.5).max_abs_error:.3g}")

fig = Figure(figsize=(6, 3.5), layout="constrained")
ax = fig.subplots()
ds.frequencies.isel(mode=[2, 3]).plot.line(x="q2", ax=ax)
ax.set_ylabel("natural frequency [rad/s]")
fig
