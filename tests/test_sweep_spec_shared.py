"""The built-in sweep's SweepSpec and an arm's ArmSweepSpec share GridSpecBase (issue 15, item 6).

The fingerprints identify stored sweeps and their partial results (resume, ``finished_output``), so
sharing the code must not change them: the values below were computed by the two separate classes
before they shared their fields (commit 81f24dc), for the same specifications.
"""

from __future__ import annotations

import dataclasses

import pytest

from flexred.reduction.sweep.arm import ArmSweepSpec
from flexred.reduction.sweep.spec import GridSpecBase, SweepSpec, parse_axis

COMMON = dict(
    model="m",
    model_source_hash="abc",
    coordinates=("q1", "e1"),
    inputs=("tau",),
    outputs=("y",),
    parameter_names=("k",),
    parameter_values=(2.5,),
    order=3,
    tol=None,
    shift=0.2,
    method="shifted_bt",
    horizon=5.0,
    n_time=101,
    certificate=True,
    dc_correction=False,
)


def _specs():
    builtin = SweepSpec(theta1=0.0, theta2=parse_axis("0:90:3", "theta2"), theta3=parse_axis("10", "theta3"), **COMMON)
    arm = ArmSweepSpec(angle_names=("q1", "q2"), axes=(parse_axis("0:180:4", "q2"),), fixed=(("q1", 5.0),), **COMMON)
    return builtin, arm


def test_fingerprints_and_descriptions_are_those_of_the_separate_classes():
    builtin, arm = _specs()
    assert builtin.fingerprint == "c7a79ce0523c53df6f70b9a3e6622686"
    assert arm.fingerprint == "2c3ce19cdfd333e69152fdfbe8239785"
    assert (
        builtin.describe()
        == "model m, 3x1 angles (theta2 0..90 deg, theta3 10..10 deg), shifted_bt, order 3, shift 0.2"
    )
    assert arm.describe() == "arm m, q2 0..180 deg (4), shifted_bt, order 3, shift 0.2"
    assert (builtin.n_states, builtin.r_max, builtin.n_configs, arm.n_configs) == (4, 3, 3, 4)


def test_both_specs_share_the_settings_and_differ_only_in_their_grid():
    builtin, arm = _specs()
    assert isinstance(builtin, GridSpecBase) and isinstance(arm, GridSpecBase)
    assert builtin.settings_json() == arm.settings_json()
    assert set(arm.as_json()) - set(builtin.as_json()) == {"kind", "angles", "grid", "fixed"}
    assert set(builtin.as_json()) - set(arm.as_json()) == {"theta1", "theta2", "theta3"}
    for spec in (builtin, arm):  # every setting is part of the fingerprint
        assert dataclasses.replace(spec, shift=0.3).fingerprint != spec.fingerprint
        assert dataclasses.replace(spec, dc_correction=True).fingerprint != spec.fingerprint
    with pytest.raises(TypeError):  # the shared fields are keyword-only: no positional mix-up
        SweepSpec(0.0, parse_axis("0", "theta2"), parse_axis("0", "theta3"), "m")
