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
# # A URDF robot with one flexible link
#
# The UR5 of `example-robot-data` (the `crosscheck` extra; nothing downloaded), its upper arm
# made a flexible aluminium tube, the shoulder-lift and elbow joints free, the others locked at 0;
# swept over the two free joints on a short grid and reduced. See `docs/urdf.md`. The link's own
# URDF inertia (8.4 kg on the UR5, its motors included) is replaced by the tube's (1.3 kg).
#
# **Gravity is off** here, so the plain sweep applies. With `from_urdf(..., gravity=(0, 0, -9.81))`
# the arm is linearized about its static equilibrium, whose open loop is unstable wherever a link is
# held above horizontal: sweep it servoed or with `shifted_bt` beyond its unstable pole (docs/own-arm.md).
#
# Without `example-robot-data` (the suite's `test` extra does not install it: about 400 MB of
# meshes) the notebook takes a planar two-link URDF written below instead, and says so.

# %%
import numpy as np
from matplotlib.figure import Figure

from flexred import ArmModel
from flexred.errors import FlexredValueError
from flexred.models.urdf import example_robot_urdf

# an aluminium tube, 80 mm outside, 4 mm wall: EI = E π (D⁴ - d⁴) / 64, mass per length ρ π (D² - d²) / 4
E_alu, rho_alu, D, d = 70e9, 2700.0, 0.080, 0.072
tube = {"EI": E_alu * np.pi * (D**4 - d**4) / 64, "mass_per_length": rho_alu * np.pi * (D**2 - d**2) / 4, "n_modes": 2}

PLANAR = """<robot name="planar_two_link">
  <link name="base"/>
  <link name="upper_arm_link"/>
  <link name="forearm_link"><inertial><origin xyz="0.2 0 0"/><mass value="2.3"/>
    <inertia ixx="0.004" iyy="0.05" izz="0.05" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="tool0"/>
  <joint name="shoulder_lift_joint" type="revolute"><parent link="base"/><child link="upper_arm_link"/>
    <axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="150" velocity="3"/></joint>
  <joint name="elbow_joint" type="revolute"><parent link="upper_arm_link"/><child link="forearm_link"/>
    <origin xyz="0.425 0 0"/><axis xyz="0 0 1"/><limit lower="-3.1" upper="3.1" effort="150" velocity="3"/></joint>
  <joint name="tool" type="fixed"><parent link="forearm_link"/><child link="tool0"/><origin xyz="0.39 0 0"/></joint>
</robot>"""

try:
    urdf = example_robot_urdf("ur_description/urdf/ur5_robot.urdf")
    print("UR5 from example-robot-data:", urdf.split("site-packages/")[-1])
except FlexredValueError as exc:
    urdf = PLANAR
    print(f"{exc}: the planar two-link URDF instead")

arm = ArmModel.from_urdf(urdf, tip="tool0", joints=["shoulder_lift_joint", "elbow_joint"],
                         flexible={"upper_arm_link": tube}, damping={"modal": 0.02})
print(arm.description)
print("coordinates:", arm.coordinates, "\ninputs:", arm.inputs, "\noutputs:", arm.outputs)

# %% [markdown]
# One configuration: the flexible link's lowest natural frequencies, and the reduced model.

# %%
import scipy.linalg as sl

from flexred.reduction.reductors.methods import get_method
from flexred.reduction.algorithms.metrics import step_error

model = arm.second_order(theta_deg={"shoulder_lift_joint": -45.0, "elbow_joint": 60.0})
w = np.sqrt(np.clip(sl.eigh(model.K, model.M, eigvals_only=True), 0, None))
print("natural frequencies [rad/s]:", np.round(w, 1))
reduced = get_method("structure_bt")(model, 4, 1.0).reduced
print("structure_bt, order 4: step error on [0, 0.2] s [m/(N m)]:",
      f"{step_error(model.to_statespace(), reduced, horizon=0.2).max_abs_error:.3g}")

# %% [markdown]
# The sweep over the two free joints (a short grid: 3 x 3 configurations), structure-preserving: the
# rigid modes stay at 0 and the flexible poles on the jω axis, whatever the tube's stiffness. (The
# report's shifted_bt would need a shift beyond 1e-8 ||A||: about 150 rad/s for the planar two-link
# arm, whose free-joint flexible modes are at 8.8e3 and 3.9e4 rad/s.)

# %%
from flexred.reduction.sweep import sweep

ds = sweep(arm, grid={"elbow_joint": "0:120:3", "shoulder_lift_joint": "-90:0:3"}, order=4,
           method="structure_bt", horizon=0.2, progress=False)
print("status:", ds.status.values.ravel().tolist())
ds.step_error.to_dataframe().unstack()

# %%
fig = Figure(figsize=(9, 3.5), layout="constrained")
ax1, ax2 = fig.subplots(1, 2)
ds.step_error.plot(x="elbow_joint", ax=ax1)
ax1.set_title("step error of the order-4 model [m/(N m)]")
first = ds.frequencies.isel(mode=2)  # the two rigid modes first
first.plot.line(x="elbow_joint", ax=ax2)
ax2.set_ylabel("first flexible frequency [rad/s]")
fig

# %% [markdown]
# ## A parametric model over the elbow, exported to casadi
#
# One reduced model for the whole elbow range (shoulder at -45°), smooth in the angle and validated
# between its samples, exported as casadi Functions for an MPC (`rom_matrices`, `rom_dynamics` and, at a
# sample time, the discrete model; the manifest names every state, input and output with its unit and the
# projection's full-model coordinates). Under gravity the same two calls export the model of the
# deviations from the static equilibrium with `rom_equilibrium(θ)` = `(q*, e*, τ*)` (docs/lpv.md, *Gravity*).

# %%
import json
import tempfile
from pathlib import Path

from flexred.reduction.parametric import AngleBox, build_parametric, export_casadi

SHIFT_LPV = 200.0  # [1/s]: beyond 1e-8 ||A|| (about 150 1/s on the planar arm), as the shifted reduction needs

build = build_parametric(arm, AngleBox.from_degrees({"elbow_joint": (30.0, 120.0, 4)}), order=6,
                         shift=SHIFT_LPV, fixed={"shoulder_lift_joint": np.radians(-45.0)}, progress=False)
print(f"order {build.report.order}, validated at {build.report.theta.shape[0]} angles: relative H-infinity error "
      f"at most {build.report.parametric.max():.2e} (on Re s = {SHIFT_LPV:g} 1/s)")
with tempfile.TemporaryDirectory() as out:
    exported = export_casadi(build.rom, Path(out) / "urdf-lpv", sample_time=1e-3)
    manifest = json.loads((Path(out) / "urdf-lpv" / "manifest.json").read_text())
print("exported states:", manifest["states"][:4], "...; inputs:", manifest["inputs"])

# %% [markdown]
# ## A closed loop on the robot
#
# An LQG designed at each configuration of a short grid of the elbow (30° to 120°, shoulder at -45°)
# on the order-6 structure-preserving model (the two rigid modes and the first flexible one), measuring
# the tip position, closed around the full linear model: its stability and its cost against the optimal
# LQG on the full model (docs/control.md). The grid leaves out the stretched-out elbow (0°): there the
# planar arm's tip does not see one combination of the joint motions (a kinematic singularity), and no
# observer of the tip alone exists. Under gravity
# (`from_urdf(..., gravity=...)`) the same call designs on the deviations from the static equilibrium and
# its slew feeds the holding torques forward (docs/control.md, *Gravity-loaded arms*).

# %%
from flexred.reduction.control.design import LQGWeights
from flexred.reduction.control.grid import closed_loop_grid

probe = arm.second_order(theta_deg={"shoulder_lift_joint": -45.0, "elbow_joint": 60.0})
sensors = tuple(name for name, row in zip(arm.outputs, np.asarray(probe.C)) if np.abs(row).max() > 1e-9)
weights = LQGWeights(sensors=sensors, output_weights={name: 100.0 for name in sensors})
ORDER, METHOD, SHIFT = 6, "structure_bt", 20.0
loops = closed_loop_grid(arm, axis="elbow_joint", values="30:120:4", fixed={"shoulder_lift_joint": -45.0},
                         method=METHOD, order=ORDER, shift=SHIFT, weights=weights)
print(f"sensors {sensors}: stable at {loops.stable_fraction:.0%} of {len(loops.configurations)} configurations, "
      f"largest closed-loop real part {loops.max_real_part:.3g} 1/s, cost ratio max {loops.cost_ratio_max:.6g}")

# %%
elbow = loops.angles_deg[:, loops.angle_names.index("elbow_joint")]
fig = Figure(figsize=(9, 3.5), layout="constrained")
ax1, ax2 = fig.subplots(1, 2)
ax1.plot(elbow, [c.loop.max_real_part for c in loops.configurations], "o-", label="designed on the order-6 model")
ax1.plot(elbow, [c.full_loop.max_real_part for c in loops.configurations], "x--", label="optimal LQG on the full model")
ax1.set_xlabel("elbow_joint [deg]")
ax1.set_ylabel("largest closed-loop real part [1/s]")
ax1.legend()
ax2.plot(elbow, [c.cost_ratio for c in loops.configurations], "o-")
ax2.set_xlabel("elbow_joint [deg]")
ax2.set_ylabel("cost / optimal cost")
fig
