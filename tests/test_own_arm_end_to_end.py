"""Issue 9's done-when, end to end: a user-defined arm, from energies and from matrices, damped, in
SI units, with named sensors, goes through generation, sweep, reduction, certificate and compare,
from the CLI (``--model FILE.py:NAME``) and from Python.

The arm is the elastic-joint planar two-link arm of :mod:`flexred.models.arm.examples` (SI:
N m in, m and m/s out, s). Every stage is checked against an independent route: the generated
evaluator against the arm's own lambdified matrices, the sweep against the per-configuration
method, the certificate against the sampled step error.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flexred.codegen import load_arm
from flexred.models.arm.examples import elastic_two_link_matrices
from flexred.reduction.certificate import horizon_certificate
from flexred.reduction.cli import main
from flexred.reduction.algorithms.metrics import step_error
from flexred.reduction.reductors.methods import get_method
from flexred.reduction.sweep.store import open_sweep

ENERGIES_ARM = """
import sympy as sp
from flexred import ArmModel
from flexred.models.arm.examples import ELASTIC_TWO_LINK_DEFAULTS, elastic_two_link_energies

T, U, qs, qds, P, tip = elastic_two_link_energies()
q1, q2, d1, d2 = qs
arm = ArmModel.from_energies(
    T, U, coordinates=qs, velocities=qds, angles=[q1, q2],
    inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},
    outputs={"tip_x": tip[0], "tip_y": tip[1]}, velocity_outputs={"tip_vy": tip[1]},
    parameters={P[n]: v for n, v in ELASTIC_TWO_LINK_DEFAULTS.items()},
    damping={"modal": 0.02}, units={"time": "s", "inputs": "N m", "outputs": "m"}, name="e2e_energies")
"""

MATRICES_ARM = """
from flexred.models.arm.examples import elastic_two_link_matrices
arm = elastic_two_link_matrices("e2e_matrices").with_damping({"rayleigh": (0.5, 1e-3)})
"""

SHIFT, ORDER, HORIZON = 1.0, 6, 0.5


def _load(source: str):
    namespace: dict = {}
    exec(compile(source, "<arm>", "exec"), namespace)  # the same file the CLI loads
    return namespace["arm"]


@pytest.mark.parametrize("source", [ENERGIES_ARM, MATRICES_ARM], ids=["from_energies", "from_matrices"])
def test_damped_si_arm_with_named_sensors_through_every_stage(source, tmp_path):
    arm = _load(source)
    path = tmp_path / "my_arm.py"
    path.write_text(source, encoding="utf-8")

    # generation: the generated, cached evaluator equals the arm's own numeric model
    generated = load_arm(arm, backend="casadi", compile=False)
    theta = np.radians([[10.0, 0.0], [10.0, 60.0]])
    M, K = generated.M_K_batch(theta)
    for k, th in enumerate(theta):
        model = arm.second_order(theta_rad=th)
        np.testing.assert_allclose(M[k], model.M, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(K[k], model.K, rtol=1e-12, atol=1e-10)

    # one configuration in Python: names, units, damping, reduction and its certificate
    model = arm.second_order(theta_deg=[0.0, 60.0])
    full = model.to_statespace()
    assert list(full.input_labels) == list(arm.inputs) and list(full.output_labels) == list(arm.outputs)  # bare names
    assert "N m" in model.signal_units()["inputs"] and "m" in model.signal_units()["outputs"]
    assert np.abs(model.damping).max() > 0 and np.all(full.poles().real < 1e-9)
    result = get_method("structure_bt")(model, ORDER, SHIFT)
    assert np.all(result.reduced.poles().real <= 1e-9)
    err = step_error(full, result.reduced, horizon=HORIZON).max_abs_error
    cert = horizon_certificate(full, result.reduced, horizon=HORIZON).step_bound.max()
    assert err <= cert

    # the sweep from the CLI: the dataset carries the arm's names, units and damping
    out = tmp_path / "arm.nc"
    assert main(["sweep", "--model", f"{path}:arm", "--angle", "q2=0:90:3", "--order", str(ORDER), "--shift", str(SHIFT),
                 "--horizon", str(HORIZON), "--out", str(out), "--quiet"]) == 0  # fmt: skip
    ds = open_sweep(out)
    assert (ds.status == 0).all() and ds.attrs["damping_kind"] in ("modal", "rayleigh")
    assert list(ds.output.values)[: len(model.outputs)] == list(model.outputs)
    assert ds.attrs["time_unit"] == "s" and ds.attrs["shift_units"] == "1/s"
    assert "tau1: N m" in ds.attrs["input_units"] and "tip_x: m" in ds.attrs["output_units"]
    at45 = arm.second_order(theta_deg=[0.0, 45.0])
    expected = step_error(at45.to_statespace(), get_method("structure_bt")(at45, ORDER, SHIFT).reduced, horizon=HORIZON,
                          n_samples=int(ds.attrs["n_time"])).max_abs_error  # fmt: skip
    np.testing.assert_allclose(float(ds.sel(q2=45.0).step_error), expected, rtol=1e-6)

    # compare from the CLI on the same file
    table = tmp_path / "compare.csv"
    assert main(["compare", "--model", f"{path}:arm", "--angle", "q2=60", "--shift", str(SHIFT), "--orders", str(ORDER),
                 "--horizons", "0.5,2", "--csv", str(table), "--no-png", "--quiet"]) == 0  # fmt: skip
    rows = list(csv.DictReader(table.open(encoding="utf-8")))
    assert rows and {row["method"] for row in rows} >= {"structure_bt", "shifted_bt"}
