"""Saved gravity arms (issue 18, "saving a gravity arm is refused"): ``ArmModel.save`` / ``load`` keep the
gravity vector and the static equilibrium ``e*(θ)``, ``τ*(θ)`` exactly, so the loaded arm's matrices,
equilibria, sweeps and ``flexred lpv --model saved.nc`` are those of the original; damage is refused."""

from __future__ import annotations

import json
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import sympy as sp

from flexred.errors import FlexredValueError
from flexred.models.arm import ArmModel
from flexred.models.arm.io import content_digest
from flexred.models.gravity_examples import gravity_two_link
from flexred.models.gravity_views import equilibria, static_equilibrium

#: hanging (q1 = -90°), tilted and folded configurations (second_order needs K >= 0: the open loop below
#: horizontal); the matrices and the equilibrium are also compared above horizontal (evaluate, equilibria)
HANGING_DEG = ([-90.0, 0.0], [-60.0, 20.0], [-120.0, -15.0])
ANY_DEG = HANGING_DEG + ([30.0, -45.0], [120.0, 75.0])


@pytest.fixture(scope="module", params=[False, True], ids=["polynomial", "foreshortening"])
def saved(request, tmp_path_factory):
    """A gravity arm with a damping matrix D (Rayleigh) and its saved file; with foreshortening e*(θ) is rational."""
    arm = gravity_two_link(n_modes=1, foreshortening=request.param).with_damping({"rayleigh": (0.3, 2e-3)})
    path = arm.save(tmp_path_factory.mktemp("saved") / "gravity_arm.nc")
    return arm, path


def test_round_trip_is_bit_identical_with_the_equilibrium(saved):
    arm, path = saved
    loaded = ArmModel.load(path)
    assert loaded.source_hash == arm.source_hash and loaded.name == arm.name and loaded.damping == arm.damping
    a, b = arm.equilibrium, loaded.equilibrium
    assert b.gravity == a.gravity and b.gravity.vector == (0.0, -9.80665, 0.0)
    assert (b.deflections, b.inputs, b.polynomial) == (a.deflections, a.inputs, a.polynomial)
    assert sp.srepr(b.deflection) == sp.srepr(a.deflection) and sp.srepr(b.holding_torque) == sp.srepr(a.holding_torque)
    theta = np.radians(ANY_DEG)
    for key, value in arm.evaluate(theta).items():
        assert np.array_equal(loaded.evaluate(theta)[key], value), key
    e_a, tau_a = equilibria(arm, theta)
    e_b, tau_b = equilibria(loaded, theta)
    assert np.array_equal(e_a, e_b) and np.array_equal(tau_a, tau_b) and np.abs(tau_a).min() > 0
    for q in HANGING_DEG:
        x, y = arm.second_order(theta_deg=q), loaded.second_order(theta_deg=q)
        for attr in ("M", "K", "damping", "B", "C"):
            assert np.array_equal(getattr(x, attr), getattr(y, attr)), (q, attr)
        ex, ey = static_equilibrium(arm, theta_deg=q), static_equilibrium(loaded, theta_deg=q)
        assert ex.deflections == ey.deflections and ex.holding_torques == ey.holding_torques
    with netCDF4.Dataset(path) as ds:
        assert ds.format_version == 2 and ds.gravity.tolist() == [0.0, -9.80665, 0.0]


@pytest.mark.parametrize("saved", [False], ids=["polynomial"], indirect=True)  # one is enough (suite time)
def test_a_sweep_of_the_loaded_arm_is_the_sweep_of_the_original(saved, tmp_path, monkeypatch):
    from flexred.codegen import load_arm
    from flexred.reduction.sweep import sweep

    arm, path = saved
    options = dict(grid={"q1": "-90:-60:2", "q2": "15"}, order=2, shift=1.0, method="shifted_bt", horizon=0.3)
    a = sweep(load_arm(arm, backend="numpy"), progress=False, **options)
    monkeypatch.setenv("FLEXRED_CACHE_DIR", str(tmp_path / "fresh_cache"))  # the loaded arm's code made anew
    b = sweep(load_arm(ArmModel.load(path), backend="numpy"), progress=False, **options)
    assert {"holding_torque", "static_deflection"} <= set(a.data_vars) and set(a.variables) == set(b.variables)
    for name in a.variables:
        assert np.array_equal(a[name].values, b[name].values, equal_nan=a[name].dtype.kind in "fc"), name
    assert a.attrs.get("gravity_vector") is not None
    for key in set(a.attrs) - {"elapsed_seconds"}:
        x, y = np.asarray(a.attrs[key]), np.asarray(b.attrs[key])
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), key


# --- damaged files -------------------------------------------------------------------------------------
def _copy(path: Path, tmp_path: Path, name: str) -> Path:
    copy = tmp_path / name
    copy.write_bytes(path.read_bytes())
    return copy


def test_a_flipped_byte_in_the_equilibrium_is_refused(saved, tmp_path):
    _, path = saved
    copy = _copy(path, tmp_path, "flipped.nc")
    data = bytearray(copy.read_bytes())
    data[data.index(b'"holding_torque"') + 30] ^= 0x01  # inside the srepr text of tau*
    copy.write_bytes(bytes(data))
    with pytest.raises(FlexredValueError, match=r"saved arm '.*flipped\.nc': content digest mismatch"):
        ArmModel.load(copy)


@pytest.mark.parametrize("edit", ["moon", "removed"])
def test_a_changed_gravity_attribute_is_refused(saved, tmp_path, edit):
    _, path = saved
    copy = _copy(path, tmp_path, f"{edit}.nc")
    with netCDF4.Dataset(copy, "a") as ds:
        if edit == "moon":
            ds.gravity = np.array([0.0, -1.62, 0.0])
        else:
            ds.delncattr("gravity")
    with pytest.raises(FlexredValueError, match=rf"{edit}\.nc': the attribute gravity = .* differs from the arm's"):
        ArmModel.load(copy)


def _rewrite(path: Path, edit, version=None) -> None:
    """Edit the JSON document (and the version) and store a correct digest: a deliberate, consistent edit."""
    with netCDF4.Dataset(path, "a") as ds:
        ds.set_auto_mask(False)
        text = json.dumps(edit(json.loads(str(ds.variables["arm_document"][...]))), sort_keys=True, ensure_ascii=True)
        ds.variables["arm_document"][...] = text
        if version is not None:
            ds.format_version = np.int32(version)
        arrays = {n: np.array(v[...], dtype="<f8") for n, v in ds.variables.items() if n != "arm_document"}
        ds.content_sha256 = content_digest(text, arrays, int(ds.format_version))


def test_consistent_edits_of_the_equilibrium_are_refused(saved, tmp_path):
    _, path = saved

    def moon(doc):
        doc["equilibrium"]["gravity"][1] = (-1.62).hex()
        return doc

    copy = _copy(path, tmp_path, "moon_doc.nc")
    _rewrite(copy, moon)
    with netCDF4.Dataset(copy, "a") as ds:
        ds.gravity = np.array([0.0, -1.62, 0.0])
    with pytest.raises(FlexredValueError, match="the rebuilt arm has source hash .* the file records"):
        ArmModel.load(copy)

    def other_inputs(doc):
        doc["equilibrium"]["inputs"] = ["u1", "u2"]
        return doc

    copy = _copy(path, tmp_path, "inputs.nc")
    _rewrite(copy, other_inputs)
    with pytest.raises(FlexredValueError, match=r"equilibrium.inputs = \['u1', 'u2'\] are not the arm's inputs"):
        ArmModel.load(copy)
    copy = _copy(path, tmp_path, "version1.nc")
    _rewrite(copy, lambda doc: doc, version=1)
    with pytest.raises(FlexredValueError, match="a version 1 file with an equilibrium entry"):
        ArmModel.load(copy)


# --- the CLI ---------------------------------------------------------------------------------------------
def test_cli_lpv_on_a_saved_gravity_arm(tmp_path, capsys):
    from flexred.reduction.cli import main
    from flexred.reduction.parametric.export import load_export

    arm = gravity_two_link(n_modes=1)
    path = arm.save(tmp_path / "gravity_arm.nc")
    out = tmp_path / "lpv"
    args = ["lpv", "--model", str(path), "--order", "4", "--angle", "q1=-90:-60:3", "--shift", "5",
            "--n-validation", "4", "--horizon", "0.5", "--quiet", "--out", str(out)]  # fmt: skip
    assert main(args) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["linearized_about"].startswith("deviations from the static equilibrium under gravity")
    f = load_export(out / "rom_equilibrium.casadi")
    for q1 in (-87.0, -66.0):
        _, e, tau = (np.array(v, dtype=float).ravel() for v in f(np.radians([q1])))
        eq = static_equilibrium(arm, theta_deg=[q1, 0.0])
        np.testing.assert_allclose(e, list(eq.deflections.values()), rtol=1e-12)
        np.testing.assert_allclose(tau, list(eq.holding_torques.values()), rtol=1e-12)
    capsys.readouterr()
    damaged = tmp_path / "damaged.nc"
    with netCDF4.Dataset(_copy(path, tmp_path, "damaged.nc"), "a") as ds:
        ds.gravity = np.array([0.0, 0.0, -9.81])
    assert main(["lpv", "--model", str(damaged), *args[3:-1], str(tmp_path / "bad")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "damaged.nc" in err and "attribute gravity" in err
    assert not (tmp_path / "bad" / "report.json").exists()
