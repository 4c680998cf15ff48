"""Saved arms (issue 15, item 4): ``ArmModel.save`` / ``ArmModel.load`` round-trip exactly, damaged
files are refused, and ``--model FILE.nc`` gives the CLI the same arm as ``--model FILE.py:NAME``."""

from __future__ import annotations

import json
from pathlib import Path

import netCDF4
import numpy as np
import pytest
import sympy as sp

from flexred.models.arm import ArmModel
from flexred.models.arm.examples import (
    ELASTIC_TWO_LINK_DEFAULTS,
    elastic_two_link,
    elastic_two_link_energies,
    elastic_two_link_matrices,
)
from flexred.models.arm.io import content_digest
from flexred.errors import FlexredValueError
from flexred.models.srepr_text import expression_from_srepr

CONFIGS_RAD = ([0.0, 0.0], [0.3, 1.1], [2.0, -1.0], [-0.7, 2.9])
DAMPINGS = {"undamped": None, "rayleigh": {"rayleigh": (0.5, 1e-3)}, "modal": {"modal": (0.02, 0.05)}}


def _sensor_arm():
    """From energies with position, velocity and acceleration sensors and units per output."""
    T, U, qs, qds, P, (tip_x, tip_y) = elastic_two_link_energies()
    q1, q2, d1, d2 = qs
    return ArmModel.from_energies(
        T, U, coordinates=qs, velocities=qds, angles=[q1, q2], inputs={"tau1": {q1: 1, d1: 1}, "tau2": {q2: 1, d2: 1}},
        outputs={"tip_x": tip_x}, velocity_outputs={"tip_vy": tip_y}, acceleration_outputs={"tip_ax": tip_x},
        parameters={P[n]: v for n, v in ELASTIC_TWO_LINK_DEFAULTS.items()},
        units={"outputs": {"tip_x": "m", "tip_vy": "m/s", "tip_ax": "m/s^2"}, "inputs": "N m"}, name="sensors",
        description="three sensor kinds",
    )  # fmt: skip


def _symbolic_matrix_arm():
    """From sympy matrices in an angle and parameters without defaults, with a damping matrix D(θ)."""
    th = sp.Symbol("th", real=True)
    m, k, c = sp.symbols("m k c", positive=True)
    M = sp.Matrix([[m * (2 + sp.cos(th)), m / 3, 0], [m / 3, m, 0], [0, 0, m / 2]])
    K = sp.Matrix([[0, 0, 0], [0, k, 0], [0, 0, 3 * k]])
    D = sp.Matrix([[c * sp.Float(0.1), 0, 0], [0, c * (1 + sp.sin(th) ** 2), 0], [0, 0, c]])
    C = sp.Matrix([[sp.cos(th), sp.Rational(1, 7), 1]])
    return ArmModel.from_matrices(M, K, [[1.0], [0.0], [0.5]], C, angles=[th], D=D, parameters=[m, k, c], name="symbolic",
                                  coordinates=("th", "v", "w"), units={"outputs": "m", "parameters": {"m": "kg"}})  # fmt: skip


ARMS = {
    "energies": lambda: elastic_two_link(),
    "affine_terms": lambda: elastic_two_link_matrices(),
    "sensors": _sensor_arm,
    "symbolic_matrices": _symbolic_matrix_arm,
}
PARAMS = {"symbolic_matrices": {"m": 2.0, "k": 30.0, "c": 0.4}}


def _assert_identical(original: ArmModel, loaded: ArmModel, params=None) -> None:
    assert loaded.source_hash == original.source_hash and loaded == original
    for attr in ("name", "description", "coordinates", "inputs", "outputs", "angles", "parameters", "units", "damping",
                 "angle_names", "parameter_names", "positive_parameters", "used_angles"):  # fmt: skip
        assert getattr(loaded, attr) == getattr(original, attr), attr
    assert loaded.default_parameters() == original.default_parameters()
    assert loaded.B.dtype == np.float64 and np.array_equal(loaded.B, original.B) and not loaded.B.flags.writeable
    assert loaded.matrices().keys() == original.matrices().keys()
    for label, X in original.matrices().items():
        Y = loaded.matrices()[label]
        assert Y.digest() == X.digest() and Y.shape == X.shape
        assert (Y.symbolic is None) == (X.symbolic is None) and (
            X.symbolic is None or sp.srepr(Y.symbolic) == sp.srepr(X.symbolic)
        )
        assert [sp.srepr(f) for f, _ in Y.terms] == [sp.srepr(f) for f, _ in X.terms]
        assert all(np.array_equal(a, b) and b.dtype == np.float64 for (_, a), (_, b) in zip(X.terms, Y.terms))
    n_angles = len(original.angles)
    theta = np.array([c[:n_angles] for c in CONFIGS_RAD])
    for key, value in original.evaluate(theta, params).items():
        assert np.array_equal(loaded.evaluate(theta, params)[key], value), key  # bit for bit
    for th in theta:
        a, b = original.second_order(theta_rad=th, params=params), loaded.second_order(theta_rad=th, params=params)
        for attr in ("M", "K", "B", "C", "C_velocity", "C_acceleration", "damping"):
            x, y = getattr(a, attr, None), getattr(b, attr, None)
            assert (x is None and y is None) or np.array_equal(x, y), attr
        assert (a.coordinates, a.inputs, a.outputs) == (b.coordinates, b.inputs, b.outputs)


# --- exact round trip ----------------------------------------------------------------------------
@pytest.mark.parametrize("damping", list(DAMPINGS), ids=list(DAMPINGS))
@pytest.mark.parametrize("kind", list(ARMS), ids=list(ARMS))
def test_round_trip_is_exact_for_every_route_damping_and_sensor(kind, damping, tmp_path):
    original = ARMS[kind]()
    if DAMPINGS[damping] is not None:
        original = original.with_damping(DAMPINGS[damping])
    path = original.save(tmp_path / "arm.nc")
    assert path == tmp_path / "arm.nc" and sorted(p.name for p in tmp_path.iterdir()) == ["arm.nc"]  # no temporary left
    loaded = ArmModel.load(path)
    _assert_identical(original, loaded, PARAMS.get(kind))
    if kind == "sensors":
        assert loaded.second_order(theta_deg=[10.0, 40.0]).output_kinds == ("position", "velocity", "acceleration")
    if damping != "undamped":
        assert loaded.damping.kind == damping


def test_a_loaded_arm_hits_the_codegen_cache_of_the_original(tmp_path, monkeypatch):
    from flexred.codegen import load_arm

    original = elastic_two_link_matrices("saved_cache_check")
    loaded = ArmModel.load(original.save(tmp_path / "arm.nc"))
    a = load_arm(original, backend="casadi", compile=False)
    b = load_arm(loaded, backend="casadi", compile=False)
    theta = np.radians([[10.0, 0.0], [-30.0, 75.0]])
    for x, y in zip(a.M_K_batch(theta), b.M_K_batch(theta)):
        assert np.array_equal(x, y)
    assert getattr(a, "source_hash", original.source_hash) == getattr(b, "source_hash", loaded.source_hash)


def test_saving_again_replaces_the_arm_file_but_never_another_file(tmp_path):
    arm = elastic_two_link_matrices()
    path = arm.save(tmp_path / "arm.nc")
    damped = arm.with_damping({"modal": 0.03})
    damped.save(path)  # an arm file flexred wrote: replaced
    assert ArmModel.load(path).damping == damped.damping
    user = tmp_path / "data.nc"
    user.write_bytes(b"the user's own file")
    with pytest.raises(FlexredValueError, match="exists and is not a saved arm"):
        arm.save(user)
    assert user.read_bytes() == b"the user's own file"
    import xarray as xr

    other = tmp_path / "sweep.nc"
    xr.Dataset({"x": ("a", [1.0, 2.0])}).to_netcdf(other)
    before = other.read_bytes()
    with pytest.raises(FlexredValueError, match="exists and is not a saved arm"):
        arm.save(other)
    assert other.read_bytes() == before
    with pytest.raises(FlexredValueError, match="must end in '.nc'"):
        arm.save(tmp_path / "arm.pkl")
    with pytest.raises(FlexredValueError, match="does not exist"):
        arm.save(tmp_path / "no_such_dir" / "arm.nc")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.nc", "data.nc", "sweep.nc"]


# --- damaged files are refused -------------------------------------------------------------------
@pytest.fixture()
def saved(tmp_path):
    arm = _sensor_arm().with_damping({"rayleigh": (0.5, 1e-3)})
    return arm, arm.save(tmp_path / "arm.nc")


def _flip(path: Path, position: int) -> None:
    data = bytearray(path.read_bytes())
    data[position] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_flipped_byte_in_the_document_or_the_arrays_is_refused(saved, tmp_path):
    arm, path = saved
    raw = path.read_bytes()
    positions = {
        "document": raw.index(b'"coordinates"') + 3,
        "B": raw.index(np.ascontiguousarray(arm.B, "<f8").tobytes()) + 7,
    }
    for what, position in positions.items():
        copy = tmp_path / f"flipped_{what}.nc"
        copy.write_bytes(raw)
        _flip(copy, position)
        with pytest.raises(FlexredValueError, match=r"saved arm '.*flipped_.*\.nc': content digest mismatch"):
            ArmModel.load(copy)


def test_a_flipped_byte_anywhere_is_refused_or_changes_nothing(saved, tmp_path):
    arm, path = saved
    raw = path.read_bytes()
    copy = tmp_path / "copy.nc"
    refused = 0
    for position in np.linspace(0, len(raw) - 1, 41).astype(int):
        copy.write_bytes(raw)
        _flip(copy, int(position))
        try:
            loaded = ArmModel.load(copy)
        except FlexredValueError as exc:
            assert str(copy) in str(exc)
            refused += 1
        else:  # a byte HDF5 does not read (padding, free space): the arm is the same (the hash covers every part)
            assert loaded.source_hash == arm.source_hash
    assert refused > 0


@pytest.mark.parametrize("keep", [0.5, 0.9, 0.999])
def test_a_truncated_file_is_refused(saved, keep):
    _, path = saved
    raw = path.read_bytes()
    path.write_bytes(raw[: int(len(raw) * keep)])
    with pytest.raises(FlexredValueError, match="cannot be read .*damaged or truncated|content digest mismatch"):
        ArmModel.load(path)


def test_an_edited_value_is_refused(saved):
    _, path = saved
    with netCDF4.Dataset(path, "a") as ds:
        ds.variables["B"][0, 0] = 2.0
    with pytest.raises(FlexredValueError, match="content digest mismatch"):
        ArmModel.load(path)


def test_an_edited_name_in_the_document_is_refused(saved):
    _, path = saved
    with netCDF4.Dataset(path, "a") as ds:
        text = str(ds.variables["arm_document"][...])
        ds.variables["arm_document"][...] = text.replace('"tip_vy"', '"tip_vz"')
    with pytest.raises(FlexredValueError, match="content digest mismatch"):
        ArmModel.load(path)


def test_a_wrong_format_version_is_refused(saved):
    _, path = saved
    with netCDF4.Dataset(path) as ds:
        assert ds.format_version == 1  # an arm without gravity: the version 1 layout, readable by older flexred
    with netCDF4.Dataset(path, "a") as ds:
        ds.format_version = np.int32(2)  # a version this flexred reads, but the digest covers the version
    with pytest.raises(FlexredValueError, match="content digest mismatch"):
        ArmModel.load(path)
    with netCDF4.Dataset(path, "a") as ds:
        ds.format_version = np.int32(3)
    with pytest.raises(FlexredValueError, match=r"arm\.nc': format version 3; this flexred reads versions 1, 2"):
        ArmModel.load(path)


def test_files_that_are_not_arm_files_say_so(tmp_path):
    text = tmp_path / "notes.nc"
    text.write_text("not a NetCDF file")
    with pytest.raises(FlexredValueError, match=r"notes\.nc': not a flexred arm file \(not a NetCDF-4 file\)"):
        ArmModel.load(text)
    import xarray as xr

    other = tmp_path / "sweep.nc"
    xr.Dataset({"x": ("a", [1.0])}, attrs={"title": "a sweep"}).to_netcdf(other)
    with pytest.raises(FlexredValueError, match=r"sweep\.nc': a NetCDF file but not a flexred arm file"):
        ArmModel.load(other)
    with pytest.raises(FlexredValueError, match=r"missing\.nc': the file does not exist"):
        ArmModel.load(tmp_path / "missing.nc")


def _rewrite_document(path: Path, edit) -> None:
    """Edit the JSON document and store a correct digest for it (a deliberate, consistent edit)."""
    with netCDF4.Dataset(path, "a") as ds:
        ds.set_auto_mask(False)
        doc = edit(json.loads(str(ds.variables["arm_document"][...])))
        text = json.dumps(doc, sort_keys=True, ensure_ascii=True)
        ds.variables["arm_document"][...] = text
        arrays = {n: np.array(v[...], dtype="<f8") for n, v in ds.variables.items() if n != "arm_document"}
        ds.content_sha256 = content_digest(text, arrays, int(ds.format_version))


def test_loading_runs_no_code_even_from_a_file_with_a_valid_digest(saved, tmp_path):
    _, path = saved
    marker = tmp_path / "executed"
    payload = f"__import__('pathlib').Path({str(marker)!r}).write_text('x')"

    def inject(doc):
        doc["matrices"]["C"]["symbolic"] = payload
        return doc

    _rewrite_document(path, inject)
    with pytest.raises(FlexredValueError, match="unsupported construct"):
        ArmModel.load(path)
    assert not marker.exists()
    with pytest.raises(FlexredValueError, match="'__import__' is not a sympy class"):
        expression_from_srepr("__import__('os')")
    for text in ("sin('x')", "Symbol('x').subs(Symbol('x'), Integer(1))", "Integer(1) + Integer(2)"):
        with pytest.raises(FlexredValueError):
            expression_from_srepr(text)


def test_a_consistent_edit_that_changes_the_arm_fails_the_hash_check(saved):
    _, path = saved

    def rename(doc):
        doc["description"] = "edited"
        return doc

    _rewrite_document(path, rename)
    assert ArmModel.load(path).description == "edited"  # the description is not part of the hash

    def retune(doc):
        doc["damping"]["alpha"] = (0.25).hex()
        return doc

    _rewrite_document(path, retune)
    with pytest.raises(FlexredValueError, match="the rebuilt arm has source hash .* the file records"):
        ArmModel.load(path)


# --- the CLI ---------------------------------------------------------------------------------------
ARM_FILE = """
from flexred.models.arm.examples import elastic_two_link
arm = elastic_two_link().with_damping({"modal": 0.02})
"""


def test_cli_sweep_with_a_saved_arm_gives_the_same_dataset_as_the_python_file(tmp_path, capsys):
    import xarray as xr

    from flexred.reduction.cli import main

    source = tmp_path / "my_arm.py"
    source.write_text(ARM_FILE)
    elastic_two_link().with_damping({"modal": 0.02}).save(tmp_path / "my_arm.nc")
    common = ["--angle", "q2=0:90:3", "--angle", "q1=15", "--order", "4", "--shift", "5", "--horizon", "0.5",
              "--param", "k2=500", "--no-plot", "--quiet"]  # fmt: skip
    assert main(["sweep", "--model", f"{source}:arm", *common, "--out", str(tmp_path / "py.nc")]) == 0
    assert main(["sweep", "--model", str(tmp_path / "my_arm.nc"), *common, "--out", str(tmp_path / "nc.nc")]) == 0
    with xr.open_dataset(tmp_path / "py.nc") as a, xr.open_dataset(tmp_path / "nc.nc") as b:
        assert set(a.variables) == set(b.variables) and a.sizes == b.sizes
        for name in a.variables:
            assert np.array_equal(a[name].values, b[name].values, equal_nan=a[name].dtype.kind == "f"), name
        volatile = {"elapsed_seconds", "content_sha256"}
        assert set(a.attrs) == set(b.attrs)
        for key in set(a.attrs) - volatile:
            x, y = a.attrs[key], b.attrs[key]
            assert np.array_equal(x, y, equal_nan=True) if np.asarray(x).dtype.kind == "f" else np.array_equal(x, y), (
                key
            )
        assert a.attrs["fingerprint"] == b.attrs["fingerprint"]  # the same sweep: resumable from either
    capsys.readouterr()
    damaged = tmp_path / "damaged.nc"
    damaged.write_bytes((tmp_path / "my_arm.nc").read_bytes()[:2000])
    assert main(["sweep", "--model", str(damaged), "--angle", "q2=0:90:3", "--no-plot", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "damaged.nc" in err and "Traceback" not in err


def test_srepr_text_docstring_example_runs():
    import doctest

    import flexred.models.srepr_text as module

    result = doctest.testmod(module)
    assert result.failed == 0 and result.attempted > 0


def test_cli_compare_with_a_saved_arm_prints_the_same_table_as_the_python_file(tmp_path, capsys, monkeypatch):
    from flexred.reduction.cli import main

    monkeypatch.chdir(tmp_path)  # compare writes its figure into the working directory

    source = tmp_path / "my_arm.py"
    source.write_text(ARM_FILE)
    elastic_two_link().with_damping({"modal": 0.02}).save(tmp_path / "my_arm.nc")
    common = [
        "--angle",
        "q2=60",
        "--shift",
        "5",
        "--horizons",
        "0.2,2",
        "--orders",
        "4",
        "--methods",
        "structure_bt",
        "--no-bound",
    ]
    outputs = []
    for model in (f"{source}:arm", str(tmp_path / "my_arm.nc")):
        assert main(["compare", "--model", model, *common]) == 0
        outputs.append([line for line in capsys.readouterr().out.splitlines() if not line.startswith("time:")])
    assert outputs[0] == outputs[1] and any("elastic_two_link" in line for line in outputs[0])
