"""``flexred sweep`` on the command line: the default main job, options, and clear errors."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexred.reduction.cli import main

from _sweep_double import load_generated


@pytest.fixture(scope="module")
def radial_model():
    """The generated radial model; the test is skipped only when no C compiler exists (any other failure fails)."""
    return load_generated("radial")


needs_radial = pytest.mark.usefixtures("radial_model")


def _cli(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "flexred.reduction.cli", "sweep", *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.mark.parametrize(
    "args, message",
    [
        (["--theta2", "0:90:0"], "COUNT must be >= 1"),
        (["--theta3", "180:0:5"], "STOP (0.0) must not be smaller than START (180.0)"),
        (["--theta2", "nan:1:2"], "must be finite"),
        (["--theta2="], "theta2 is empty"),
        (["--theta3", "0:180:-1"], "COUNT must be >= 1, got -1"),
        (["--order", "8"], "order = 8 must satisfy 1 <= order < 8 (the number of states of the radial model)"),
        (["--tol", "0"], "--tol 0.0 is not allowed; a bound tolerance > 0 is required"),
        (["--shift", "0"], "--shift 0.0 is not allowed"),
        (["--shift", "-0.5"], "--shift -0.5 is not allowed"),
        (["--executor", "dask"], "needs scheduler"),
        (["--method", "nope"], "unknown reduction method 'nope'"),
        (["--param", "oops"], "NAME=VALUE"),
        # extreme settings, refused up front with the allowed range (before: an SVD traceback, a pole
        # at +4456 with NaN step errors and status 0, NaN with status 0)
        (["--shift", "1e-300"], "shift = 1e-300 is outside the range 1e-06 <= shift <= 1000"),
        (["--shift", "1e300"], "shift = 1e+300 is outside the range 1e-06 <= shift <= 1000"),
        (["--shift", "1e4"], "shift = 10000 is outside the range"),
        (["--horizon", "1e6"], "horizon = 1e+06 is above the largest horizon the sweep accepts, 10000"),
        # the grid estimated before any work (before: an attempt to allocate 27.6 GiB)
        (["--theta2", "0:90:100000000"], "need about 1.02e+03 GiB of memory"),
        (["--dc-correction", "--method", "shifted_bt"], "dc_correction=True applies to the methods"),
    ],
)
def test_bad_input_is_a_clear_error_with_status_2(args, message, capsys, tmp_path):
    status = main(["sweep", *args, "--out", str(tmp_path / "x.nc"), "--quiet"])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("flexred sweep: error: ") and message in err
    assert not (tmp_path / "x.nc").exists() and not (tmp_path / "x.nc.partial").exists()


def test_unknown_model_is_rejected_by_the_parser(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--model", "radiall"])
    assert exc.value.code == 2
    assert "invalid choice: 'radiall'" in capsys.readouterr().err


def test_help_documents_the_options(capsys):
    with pytest.raises(SystemExit):
        main(["sweep", "--help"])
    out = capsys.readouterr().out
    for option in (
        "--model",
        "--theta2",
        "--theta3",
        "--order",
        "--tol",
        "--shift",
        "--method",
        "--out",
        "--scheduler",
        "--quiet",
    ):
        assert option in out


@needs_radial
def test_no_arguments_runs_the_default_sweep_into_flexred_sweep(tmp_path):
    result = _cli(cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    out = tmp_path / "flexred-sweep" / "radial.nc"
    assert out.is_file() and (tmp_path / "flexred-sweep" / "radial.png").is_file()
    from flexred.reduction.sweep.store import open_sweep

    ds = open_sweep(out)
    assert ds.attrs["model"] == "radial" and ds.attrs["shift"] == 0.2
    # the default method is the structure-preserving one, at the largest order it accepts, no DC correction
    assert ds.attrs["method"] == "structure_bt" and ds.attrs["order_requested"] == 6 and ds.attrs["dc_correction"] == 0
    assert (ds.status.values == 0).all() and (ds.n_rhp_poles.values == 0).all()
    assert np.all(ds.D_r.values == 0.0)  # strictly proper, as the plant
    assert ds.sizes["theta2"] == 10 and ds.sizes["theta3"] == 37
    assert "configurations" in result.stdout


@needs_radial
def test_brief_example_and_mismatch_refusal(tmp_path):
    args = [
        "--model",
        "radial",
        "--theta2",
        "0:90:4",
        "--theta3",
        "0:180:7",
        "--method",
        "shifted_bt",
        "--order",
        "7",
        "--shift",
        "0.2",
        "--out",
        "r.nc",
        "--quiet",
    ]
    first = _cli(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    again = _cli(*args, cwd=tmp_path)  # the same sweep: done
    assert again.returncode == 0, again.stderr
    other = _cli(*[a if a != "7" else "6" for a in args], cwd=tmp_path)  # --order 6 into the same file
    assert other.returncode == 2
    assert "flexred sweep: error:" in other.stderr and "belongs to a different sweep" in other.stderr
    from flexred.reduction.sweep.store import open_sweep

    ds = open_sweep(tmp_path / "r.nc")
    assert ds.attrs["order_requested"] == 7


@needs_radial
def test_radial_results_do_not_depend_on_theta2():
    from flexred.reduction.sweep import sweep

    ds = sweep("radial", theta2="0:90:4", theta3="0:180:7", order=7, shift=0.2, method="shifted_bt", progress=False)
    for var in ("hsv", "bound", "step_error", "poles_full"):
        values = ds[var].values
        ref = np.broadcast_to(values[:1], values.shape)
        assert np.allclose(values, ref, rtol=1e-9, atol=1e-12 * np.nanmax(np.abs(values))), var
    assert not np.allclose(ds.hsv.values[0, 0], ds.hsv.values[0, 3])  # but they do depend on θ3


@needs_radial
@pytest.mark.parametrize(
    "param, message",
    [
        # a negative inertia makes M indefinite; codegen refuses non-positive physical parameters even
        # before M is built, the sweep's own check (tests/test_sweep.py, test double) comes after it
        ("j3=-2", "j3"),
        ("zz=1", "are not parameters of the radial model"),
        ("k=nan", "non-finite"),
    ],
)
def test_bad_parameter_values_are_rejected_before_work(param, message, capsys, tmp_path):
    status = main(
        ["sweep", "--param", param, "--theta2", "0", "--theta3", "0:180:3", "--out", str(tmp_path / "p.nc"), "--quiet"]
    )
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("flexred sweep: error: ") and message in err, err
    if param.startswith("j3"):  # either refusal names the value and what is allowed
        assert param.split("=")[1] in err and ("> 0" in err or "not positive definite" in err), err
    assert not (tmp_path / "p.nc").exists() and not (tmp_path / "p.nc.partial").exists()


@needs_radial
@pytest.mark.parametrize("tol", ["10", "1.0"])
def test_tol_picks_the_smallest_order_whose_bound_meets_it(tol, tmp_path, capsys):
    """``--tol``: per configuration the smallest order with 2 Σ_{k>r} σ_k ≤ TOL (the full order 2n,
    bound 0, where none smaller does: then the "reduced" model is the full one, step error ~ 0)."""
    from flexred.reduction.sweep.store import open_sweep

    out = tmp_path / "tol.nc"
    assert main(["sweep", "--theta2", "0", "--theta3", "0:180:7", "--tol", tol, "--shift", "0.2", "--method", "shifted_bt", "--out", str(out),
                 "--quiet"]) == 0, capsys.readouterr().err  # fmt: skip
    assert out.with_suffix(".png").is_file()  # the summary's log maps skip the zero bounds of the full order
    ds = open_sweep(out)
    tol = float(tol)
    assert ds.attrs["tol"] == tol and ds.attrs["order_requested"] == -1 and (ds.status.values == 0).all()
    hsv, orders = ds.hsv.values[0], ds.order.values[0]
    assert len(set(orders.tolist())) > 1  # the order really varies over θ3 on this grid
    for k, r in enumerate(orders):
        tails = [2 * hsv[k, q:].sum() for q in range(1, 9)]  # bound at orders 1..8
        assert r == 1 + next(q for q, b in enumerate(tails) if b <= tol)
        assert ds.bound.values[0, k] == pytest.approx(tails[r - 1], rel=1e-12, abs=0)
        assert np.isfinite(ds.A_r.values[0, k, :r, :r]).all() and np.isnan(ds.A_r.values[0, k, r:]).all()
        if r == 8:
            assert ds.bound.values[0, k] == 0.0 and ds.step_error_rel.values[0, k] < 1e-9


@needs_radial
def test_progress_bar_on_a_long_sweep_and_quiet_silences_everything(tmp_path):
    """A sweep longer than a second shows a tqdm bar on stderr; ``--quiet`` prints nothing at all."""
    import os

    from flexred.reduction.sweep import CHUNK_DELAY_ENV

    args = ["--theta2", "0:90:2", "--theta3", "0:180:8", "--chunk-size", "2", "--executor", "serial", "--no-plot"]
    env = dict(os.environ, **{CHUNK_DELAY_ENV: "0.2"})  # 8 chunks x 0.2 s: about 1.6 s

    def run(*extra, out):
        return subprocess.run([sys.executable, "-m", "flexred.reduction.cli", "sweep", *args, *extra, "--out", out], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300, env=env)  # fmt: skip

    loud = run(out="loud.nc")
    assert loud.returncode == 0, loud.stderr
    assert "flexred sweep radial" in loud.stderr and "16/16" in loud.stderr and "config" in loud.stderr
    assert "configurations" in loud.stdout
    quiet = run("--quiet", out="quiet.nc")
    assert quiet.returncode == 0, quiet.stderr
    assert quiet.stdout == "" and quiet.stderr == ""
    assert (tmp_path / "quiet.nc").is_file()


# ------------------------------------------------------------------ nothing lost, clear errors (issue 8, items 1 and 3)


def _main(capsys, *args):
    status = main(["sweep", "--quiet", "--theta2", "0", "--theta3", "0:180:3", *args])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return status, err


@needs_radial
def test_the_figure_never_replaces_the_dataset(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, err = _main(capsys, "--out", "data.png")
    assert status == 2 and "would replace the dataset --out 'data.png'" in err
    assert not (tmp_path / "data.png").exists()


@needs_radial
def test_an_unrelated_png_beside_the_output_is_left_alone(tmp_path, capsys):
    photo = tmp_path / "r.png"
    photo.write_bytes(b"\x89PNG\r\n\x1a\n holiday photo")
    status, err = _main(capsys, "--out", str(tmp_path / "r.nc"))
    assert status == 2 and "exists and was not written by flexred sweep; it is left untouched" in err
    assert photo.read_bytes() == b"\x89PNG\r\n\x1a\n holiday photo" and not (tmp_path / "r.nc").exists()
    assert _main(capsys, "--out", str(tmp_path / "r.nc"), "--plot", str(tmp_path / "summary.png"))[0] == 0
    from flexred.reduction.cli.sweep import written_by_flexred

    assert written_by_flexred(tmp_path / "summary.png") and not written_by_flexred(photo)
    again = _main(capsys, "--out", str(tmp_path / "r.nc"), "--plot", str(tmp_path / "summary.png"))  # its own: replaced
    assert again[0] == 0, again[1]


@needs_radial
@pytest.mark.parametrize(
    "args, status, message",
    [
        (["--plot", "x.pdf"], 2, "the summary figure is a PNG"),
        (["--plot", "/proc/flexred-x.png"], 1, "cannot write the summary figure '/proc/flexred-x.png' in '/proc'"),
        (
            ["--no-plot", "--out", "/proc/flexred-x.nc"],
            1,
            "cannot write the sweep output '/proc/flexred-x.nc' in '/proc'",
        ),
        (["--no-plot", "--out", "afile/x.nc"], 1, "'afile' is a file, not a directory"),
        (["--plot", "afile/x.png"], 1, "'afile' is a file, not a directory"),
    ],
)
def test_unwritable_outputs_are_refused_before_any_work(args, status, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile").write_text("")
    got, err = _main(capsys, *[a if a.startswith(("/", "-", "afile")) else str(tmp_path / a) for a in args])
    assert got == status and err.startswith("flexred sweep: error: ") and message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not list(tmp_path.glob("*.nc*")) and not (tmp_path / "flexred-sweep" / "radial.nc").exists()


@needs_radial
def test_read_only_output_directory(tmp_path, capsys, monkeypatch):
    import errno
    import pathlib

    target = tmp_path / "ro"
    if os.geteuid() != 0:  # a real read-only directory (root may write it anyway)
        target.mkdir(mode=0o555)
    else:  # simulate the file system refusing, as a read-only mount does
        original = pathlib.Path.mkdir

        def mkdir(self, *args, **kwargs):
            if self == target:
                raise OSError(errno.EROFS, "Read-only file system", str(self))
            return original(self, *args, **kwargs)

        monkeypatch.setattr(pathlib.Path, "mkdir", mkdir)
    status, err = _main(capsys, "--out", str(target / "r.nc"))
    assert status == 1 and "cannot write" in err and ("read-only file system" in err or "permission denied" in err), err
    assert len(err.strip().splitlines()) == 1


@needs_radial
def test_disk_full_during_chunks_and_during_the_final_write(tmp_path, capsys, monkeypatch):
    import errno

    import flexred.reduction.sweep.netcdf as netcdf_module
    import flexred.reduction.sweep.store as store_module
    from flexred.reduction.sweep.store import partial_dir_for

    out = tmp_path / "r.nc"
    original = store_module._atomic_write_bytes

    def full(path, data):
        if path.name.startswith("chunk_00001"):
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        original(path, data)

    monkeypatch.setattr(store_module, "_atomic_write_bytes", full)
    status, err = _main(capsys, "--out", str(out), "--chunk-size", "1")
    assert (
        status == 1
        and err.strip() == f"flexred sweep: error: No space left on device: {partial_dir_for(out) / 'chunk_00001.npz'}"
    )
    monkeypatch.undo()

    def full_at_the_end(self, start, arrays):
        raise OSError(errno.ENOSPC, "No space left on device", str(self.tmp))

    monkeypatch.setattr(netcdf_module.SweepFileWriter, "write", full_at_the_end)
    status, err = _main(capsys, "--out", str(out), "--chunk-size", "1")
    assert status == 1 and "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert (
        not out.exists() and not list(tmp_path.glob(".*.tmp")) and len(list(partial_dir_for(out).glob("chunk_*"))) == 3
    )
    monkeypatch.undo()
    assert _main(capsys, "--out", str(out), "--chunk-size", "1", "--no-plot")[0] == 0  # space again: it finishes


@needs_radial
def test_a_sweep_whose_every_configuration_failed_exits_1(tmp_path, capsys):
    status, err = _main(capsys, "--method", "structure_bt", "--order", "5", "--out", str(tmp_path / "f.nc"))
    assert status == 1 and "every configuration failed (3 of 3" in err and "order must be even" in err, err
    assert not (tmp_path / "f.png").exists()


@needs_radial
def test_dc_correction_option_reaches_the_dataset(tmp_path, capsys):
    from flexred.reduction.sweep.store import open_sweep

    assert _main(capsys, "--dc-correction", "--out", str(tmp_path / "dc.nc"), "--no-plot")[0] == 0
    ds = open_sweep(tmp_path / "dc.nc")
    assert ds.attrs["method"] == "structure_bt" and ds.attrs["dc_correction"] == 1 and np.abs(ds.D_r.values).max() > 0
