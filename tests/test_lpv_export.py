"""casadi export of a parametric reduced model: casadi alone, SX, agreement, discretization, bad files."""

import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from flexred.codegen.affine import affine_decomposition
from flexred.models.errors import FlexredValueError
from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
from flexred.reduction.parametric import AngleBox, build_parametric
from flexred.reduction.parametric.export import discrete_error, export_casadi, load_export


@pytest.fixture(scope="module")
def rom():
    model = affine_decomposition("tangential", ["theta2", "theta3"], DEFAULT_NORMALIZED)
    box = AngleBox.from_degrees({"theta2": (0, 90, 3), "theta3": (0, 180, 4)})
    return build_parametric(model, box, order=4, n_check=6, n_validation=4, step_errors=False).rom


@pytest.fixture(scope="module")
def exported(rom, tmp_path_factory):
    return export_casadi(rom, tmp_path_factory.mktemp("export"), sample_time=0.2)


def test_loads_with_casadi_alone_and_matches(rom, exported, tmp_path):
    """A subprocess that imports only casadi and numpy evaluates the Functions; they agree to 1e-12."""
    theta = rom.box.random(7, seed=4)
    np.save(tmp_path / "theta.npy", theta)
    script = textwrap.dedent(f"""
        import sys, numpy as np, casadi as ca
        f = ca.Function.load({str(exported.files["rom_matrices"])!r})
        g = ca.Function.load({str(exported.files["rom_dynamics"])!r})
        assert f.is_a("SXFunction") and f.expand().is_a("SXFunction")
        theta = np.load({str(tmp_path / "theta.npy")!r})
        out = [np.array([np.array(f(t)[i]) for t in theta]) for i in range(4)]
        x = np.arange(f.size1_out(0), dtype=float); u = np.ones(f.size2_out(1))
        xdot, y = (np.array(v).ravel() for v in g(x, u, theta[0]))
        np.savez({str(tmp_path / "out.npz")!r}, A=out[0], B=out[1], C=out[2], D=out[3], xdot=xdot, y=y)
        bad = [m for m in sys.modules if m.startswith("flexred")]
        assert not bad, bad
    """)
    subprocess.run([sys.executable, "-c", script], check=True, timeout=120)
    out = np.load(tmp_path / "out.npz")
    A, B, C, D = rom.state_matrices(theta)
    for name, ref in (("A", A), ("B", B), ("C", C), ("D", D)):
        assert np.abs(out[name] - ref).max() <= 1e-12 * max(np.abs(ref).max(), 1.0), name
    x = np.arange(A.shape[1], dtype=float)
    np.testing.assert_allclose(out["xdot"], A[0] @ x + B[0] @ np.ones(B.shape[2]), rtol=1e-12, atol=1e-12)


def test_discrete_variant_close_to_exact_zoh(rom, exported):
    f = load_export(exported.files["rom_discrete"])
    err = discrete_error(rom, f, 0.2, rom.box.random(10, seed=9))
    assert err < 1e-10


def test_damaged_and_foreign_files(exported, tmp_path):
    import casadi as ca

    path = exported.files["rom_matrices"]
    assert load_export(path).name() == "rom_matrices"
    damaged = tmp_path / "rom_matrices.casadi"
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    damaged.write_bytes(bytes(raw))
    (tmp_path / "manifest.json").write_text(exported.manifest.read_text())
    with pytest.raises(FlexredValueError, match="its sha256 differs from manifest.json"):
        load_export(damaged)
    other = tmp_path / "other"
    other.mkdir()
    x = ca.SX.sym("x")
    ca.Function("something", [x], [x]).save(str(other / "something.casadi"))
    with pytest.raises(FlexredValueError, match="not a flexred lpv export|foreign"):
        load_export(other / "something.casadi")
    manifest = json.loads(exported.manifest.read_text())
    for name in ("coefficients.nc", "coefficients.mat"):  # (not copied into other/)
        manifest["sha256"].pop(name)
    manifest["sha256"]["something.casadi"] = (
        __import__("hashlib").sha256((other / "something.casadi").read_bytes()).hexdigest()
    )
    (other / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(FlexredValueError, match="was changed since flexred lpv wrote it"):
        load_export(other / "something.casadi")  # the hand edit is refused by the manifest's digest
    from flexred.reduction.parametric.manifest import manifest_digest

    manifest["manifest_sha256"] = manifest_digest(manifest)  # a deliberate forgery recomputes it
    (other / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(FlexredValueError, match="holds casadi Function 'something'"):
        load_export(other / "something.casadi")


def test_export_writes_the_coefficient_files_by_default(rom, exported):
    """docs/lpv.md lists coefficients.nc / .mat in every export: export_casadi writes them unless told not to."""
    from flexred.reduction.parametric import ParametricROM

    manifest = json.loads(exported.manifest.read_text())
    assert {"coefficients.nc", "coefficients.mat"} <= set(manifest["sha256"])
    assert ParametricROM.load(exported.directory / "coefficients.nc").checksum() == rom.checksum()
    rows = manifest["signals"]["projection"]["rows"]
    assert [r["name"] for r in rows] == list(rom.full_coordinates) == ["theta1", "vbar_z2", "vbar_z3"]
    assert np.array_equal(np.array(manifest["signals"]["projection"]["V"]), rom.projection)


def test_coefficients_of_an_older_format_are_refused_as_such(rom, tmp_path):
    """A coefficient file of format /2 (before the names, units and velocity outputs) is named as
    written by another version, not as damaged."""
    import xarray as xr

    from flexred.reduction.parametric import ParametricROM

    ds = rom.to_dataset()
    ds.attrs["format"] = "flexred.ParametricROM/2"
    ds.to_netcdf(tmp_path / "old.nc", engine="netcdf4")
    with pytest.raises(
        FlexredValueError, match=r"written by another version of flexred \(format 'flexred.ParametricROM/2'"
    ):
        ParametricROM.load(tmp_path / "old.nc")
