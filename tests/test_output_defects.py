"""Issue 14, items 2, 3.2, 3.3 and 4.5: every command writes through the one output layer.

Each test failed on 77c4fc3 (before :mod:`flexred.output`); where the defect is about processes or
signals, the test drives real ``python -m flexred`` processes (killed in the teardown, whatever
happens).
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flexred import output
from flexred.errors import FlexredError, FlexredValueError
from flexred.reduction.cli import main

from _child_signals import terminal_sigint
from _sweep_double import load_generated

LPV = ["lpv", "--model", "radial", "--order", "6", "--angle", "theta3=0:180:7", "--n-validation", "6", "--quiet"]
EXPORT = (
    "rom_matrices.casadi",
    "rom_dynamics.casadi",
    "rom_discrete.casadi",
    "manifest.json",
    "coefficients.nc",
    "coefficients.mat",
    "report.json",
    "errors.png",
)


@pytest.fixture()
def processes():
    started: list[subprocess.Popen] = []
    yield started
    for proc in started:
        if proc.poll() is None:
            proc.kill()
        proc.wait(timeout=30)


def _start(argv, processes, env=None) -> subprocess.Popen:
    full = dict(os.environ)
    full.pop(output.WRITE_DELAY_ENV, None)
    full.update(env or {})
    proc = subprocess.Popen(
        [sys.executable, "-m", "flexred", *argv],
        env=full,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=terminal_sigint,
    )
    processes.append(proc)
    return proc


def _wait_for(condition, proc, timeout=300.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            raise AssertionError(f"the process ended first (status {proc.returncode}): {proc.stderr.read()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.02)


@pytest.fixture(scope="module")
def export_dir(tmp_path_factory):
    """One ``flexred lpv`` export, written into a directory that already held a user's
    ``coefficients.nc.tmp`` and ``rom_matrices.casadi.tmp`` (defect 2.1)."""
    out = tmp_path_factory.mktemp("export") / "radial"
    out.mkdir()
    for name in ("coefficients.nc.tmp", "rom_matrices.casadi.tmp", "manifest.json.tmp"):
        (out / name).write_text(f"the user's {name}")
    assert main(LPV + ["--out", str(out)]) == 0
    return out


def _copy(export_dir: Path, tmp_path: Path) -> Path:
    target = tmp_path / "copy"
    shutil.copytree(export_dir, target)
    return target


# ------------------------------------------------------------------ 2.1 unique temporary names


def test_lpv_keeps_the_users_files_named_like_a_fixed_temporary(export_dir):
    for name in ("coefficients.nc.tmp", "rom_matrices.casadi.tmp", "manifest.json.tmp"):
        assert (export_dir / name).read_text() == f"the user's {name}"
    assert all(output.written_by_flexred(export_dir / name) for name in EXPORT)
    assert not [p.name for p in export_dir.iterdir() if output._TMP_RE.match(p.name)]  # no temporary left


def test_closedloop_keeps_the_users_nc_tmp(tmp_path, capsys):
    json_path = tmp_path / "d" / "cl.json"
    json_path.parent.mkdir()
    mine = json_path.with_name("cl.nc.tmp")
    mine.write_text("the user's notes")
    assert main(["closedloop", "--angle", "theta3=60:60:1", "--no-slew", "--json", str(json_path)]) == 0
    assert mine.read_text() == "the user's notes"
    for path in (json_path, json_path.with_suffix(".nc"), json_path.with_suffix(".png")):
        assert output.written_by_flexred(path), path


# ------------------------------------------------------------------ 2.2 one lpv at a time per directory


@pytest.mark.slow
def test_a_second_lpv_into_the_same_directory_is_refused_and_the_export_stays_whole(tmp_path, processes):
    from flexred.reduction.parametric.export import load_export

    out = tmp_path / "radial"
    first = _start(LPV + ["--out", str(out)], processes, {output.WRITE_DELAY_ENV: "1"})
    _wait_for(lambda: out.is_dir() and any(out.iterdir()), first)  # its lock (before: its first file)
    second = _start(LPV + ["--out", str(out)], processes)
    assert second.wait(timeout=300) == 1
    err = second.stderr.read()
    assert err.startswith("flexred lpv: error: another flexred lpv is writing into") and f"pid {first.pid}" in err, err
    assert len(err.strip().splitlines()) == 1
    assert first.wait(timeout=600) == 0, first.stderr.read()
    for name in ("rom_matrices", "rom_dynamics", "rom_discrete"):
        load_export(out / f"{name}.casadi")  # consistent with manifest.json and coefficients.nc


# ------------------------------------------------------------------ 2.3 SIGINT during the lpv export


@pytest.mark.slow
def test_an_interrupted_lpv_export_leaves_recorded_files_and_the_rerun_finishes(tmp_path, processes):
    from flexred.reduction.parametric.export import load_export

    out = tmp_path / "radial"
    proc = _start(LPV + ["--out", str(out)], processes, {output.WRITE_DELAY_ENV: "2"})
    # the first file of the export in place (coefficients.nc; before: rom_matrices.casadi), the next
    # one being written
    _wait_for(lambda: out.is_dir() and any(p.suffix in (".nc", ".casadi") for p in out.iterdir()), proc)
    proc.send_signal(signal.SIGINT)
    status = proc.wait(timeout=60)
    err = proc.stderr.read()
    assert status == 130, (status, err, sorted(p.name for p in out.iterdir()))
    assert "interrupted" in err
    left = sorted(p.name for p in out.iterdir())
    assert not [n for n in left if ".tmp" in n], left  # temporaries removed
    assert "manifest.json" not in left  # written last: an interrupted export has none
    for name in left:
        if name in EXPORT:
            assert output.written_by_flexred(out / name), name  # recorded as soon as written
    rerun = subprocess.run(
        [sys.executable, "-m", "flexred", *LPV, "--out", str(out)], capture_output=True, text=True, timeout=600
    )
    assert rerun.returncode == 0, rerun.stderr
    load_export(out / "rom_discrete.casadi")


# ------------------------------------------------------------------ 2.5 read-only --out, before any work


def test_lpv_refuses_a_read_only_directory_before_any_work(tmp_path, capsys, monkeypatch):
    import tempfile

    import flexred.reduction.parametric as parametric

    target = tmp_path / "ro"
    target.mkdir()
    real_mkstemp = tempfile.mkstemp

    def read_only(*args, dir=None, **kwargs):  # a read-only mount, as root sees it
        if dir is not None and Path(dir) == target:
            raise OSError(errno.EROFS, "Read-only file system", str(target))
        return real_mkstemp(*args, dir=dir, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", read_only)

    def no_work(*args, **kwargs):
        raise AssertionError("the build started")

    monkeypatch.setattr(parametric, "build_parametric", no_work)
    status = main(LPV + ["--out", str(target)])
    err = capsys.readouterr().err
    assert status == 2 and err.startswith("flexred lpv: error: --out ") and "read-only file system" in err, err
    assert len(err.strip().splitlines()) == 1 and list(target.iterdir()) == []


# ------------------------------------------------------------------ 2.6 the lpv size estimate


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--angle", "theta3=0:180:100000000"], "100,000,000 grid candidates needs about"),
        (["--model", "fe_arm", "--elements", "100000000", "--angle", "theta2=0:90:5"], "n = 400,000,002 coordinates"),
    ],
)
def test_lpv_refuses_a_build_too_large_for_the_memory_at_once(extra, message, tmp_path, capsys):
    argv = ["lpv", "--model", "radial", "--order", "6", "--quiet", "--out", str(tmp_path / "x")]
    if "--model" in extra:
        argv = ["lpv", "--order", "6", "--quiet", "--out", str(tmp_path / "x")]
    start = time.perf_counter()
    status = main(argv + extra)
    elapsed = time.perf_counter() - start
    err = capsys.readouterr().err
    assert status == 2 and message in err and "of memory (available:" in err, err
    assert len(err.strip().splitlines()) == 1
    assert elapsed < 30  # refused at once (before: killed by the OOM killer after 52-188 s)
    assert not (tmp_path / "x").exists()


def test_the_lpv_estimate_knows_the_sizes_of_the_models():
    from flexred.models.manipulator import condense
    from flexred.reduction.parametric.resources import GENERATED_COORDINATES, model_size

    assert GENERATED_COORDINATES == {
        "tangential": len(condense.TANGENTIAL_COORDINATES),
        "radial": len(condense.RADIAL_COORDINATES),
        "coupled": len(condense.COUPLED_COORDINATES),
        "full13": 13,
    }
    assert model_size("fe_arm", 10)[0] == 42


def test_the_lpv_estimate_grows_with_the_grid_and_the_model():
    from flexred.reduction.parametric.resources import estimate_lpv_memory

    small = estimate_lpv_memory("radial", 10, 19, 200, 6)
    assert small < 2**30  # the everyday build is far below any machine's memory
    assert estimate_lpv_memory("radial", 10, 19_000, 200, 6) > 10 * (small - estimate_lpv_memory("radial", 10, 0, 0, 6))
    assert estimate_lpv_memory("fe_arm", 100_000_000, 5, 0, 6) > 1e18  # dense n x n terms with n = 4e8


# ------------------------------------------------------------------ 2.7 a full disk at the sweep's final write


def test_a_full_disk_at_the_final_write_is_one_line_and_the_resume_credits_the_stored_chunks(
    tmp_path, capsys, monkeypatch
):
    import flexred.reduction.sweep.netcdf as netcdf_module
    from flexred.reduction.sweep import plan as sweep_plan
    from flexred.reduction.sweep.store import partial_dir_for

    load_generated("radial")
    out = tmp_path / "r.nc"
    argv = [
        "sweep",
        "--quiet",
        "--theta2",
        "0",
        "--theta3",
        "0:180:3",
        "--chunk-size",
        "1",
        "--no-plot",
        "--out",
        str(out),
    ]

    def hdf_error(self, start, arrays):  # what netCDF4 raises when HDF5 meets ENOSPC
        raise RuntimeError("NetCDF: HDF error")

    monkeypatch.setattr(netcdf_module.SweepFileWriter, "write", hdf_error)
    real_usage = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real_usage(path)._replace(free=4096))
    monkeypatch.setattr(sweep_plan, "check_resources", lambda *args, **kwargs: None)  # the first run gets there
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 1 and err.strip() == (
        f"flexred sweep: error: cannot write {str(out)!r}: No space left on device (NetCDF: HDF error)"
    ), err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".tmp" in p.name]
    stored = sum(p.stat().st_size for p in partial_dir_for(out).glob("chunk_*.npz"))
    assert len(list(partial_dir_for(out).glob("chunk_*.npz"))) == 3
    monkeypatch.undo()

    # some space freed: less than the whole grid's estimate (chunks and final file), which a fresh
    # sweep is refused with (next test), but the stored chunks need no new space
    model = load_generated("radial")
    n, m, p = len(model.coordinates), len(model.inputs), len(model.outputs)
    _, disk = sweep_plan.estimate_resources(3, n, m, p, 2 * n, True)
    free = disk - 1
    assert stored > 0
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real_usage(path)._replace(free=free))
    assert main(argv) == 0, capsys.readouterr().err
    assert out.exists() and not partial_dir_for(out).exists()


def test_the_disk_estimate_of_a_fresh_sweep_is_unchanged(tmp_path, monkeypatch, capsys):
    load_generated("radial")
    from flexred.reduction.sweep import plan as sweep_plan

    model = load_generated("radial")
    n, m, p = len(model.coordinates), len(model.inputs), len(model.outputs)
    _, disk = sweep_plan.estimate_resources(3, n, m, p, 2 * n, True)
    real_usage = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real_usage(path)._replace(free=disk - 1))
    status = main(
        ["sweep", "--quiet", "--theta2", "0", "--theta3", "0:180:3", "--no-plot", "--out", str(tmp_path / "r.nc")]
    )
    assert status == 2 and "too large for the disk" in capsys.readouterr().err


# ------------------------------------------------------------------ 2.8 a failing closedloop writes nothing


def test_a_failing_closedloop_writes_nothing(tmp_path, capsys, monkeypatch):
    import flexred.reduction.control.slew as control_slew

    def failing_slew(*args, **kwargs):
        raise FlexredError("the nonlinear slew failed (CV_RHSFUNC_FAIL)")

    monkeypatch.setattr(control_slew, "slew_for_grid", failing_slew)
    json_path = tmp_path / "X.json"
    status = main(["closedloop", "--angle", "theta3=0:180:3", "--json", str(json_path)])
    assert status == 1 and "the nonlinear slew failed" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # before: X.nc was left behind


# ------------------------------------------------------------------ 2.9 a user's .flexred-written.json


@pytest.mark.parametrize("command", ["compare", "reproduce", "closedloop"])
def test_a_users_file_named_like_the_record_is_never_overwritten(command, tmp_path, capsys, monkeypatch):
    from flexred.reduction.studies import compare

    record = tmp_path / output.RECORD_NAME
    record.write_text("my own notes, not flexred's")

    def no_work(*args, **kwargs):
        raise AssertionError("work started")

    monkeypatch.setattr(compare, "run_comparison", no_work)
    argv = {
        "compare": ["compare", "--csv", str(tmp_path / "r.csv"), "--no-png", "--quiet"],
        "reproduce": ["reproduce", "example1", "--outdir", str(tmp_path), "--json", str(tmp_path / "r.json")],
        "closedloop": ["closedloop", "--angle", "theta3=60:60:1", "--no-slew", "--json", str(tmp_path / "cl.json")],
    }[command]
    status = main(argv)
    err = capsys.readouterr().err
    assert status == 2 and "is not a record written by flexred" in err and len(err.strip().splitlines()) == 1, err
    assert record.read_text() == "my own notes, not flexred's"
    assert sorted(p.name for p in tmp_path.iterdir()) == [output.RECORD_NAME]


def test_record_written_refuses_a_foreign_record_and_leaves_it(tmp_path):
    (tmp_path / output.RECORD_NAME).write_text("{}")
    path = tmp_path / "a.json"
    path.write_text("1")
    with pytest.raises(output.OutputError, match="is not a record written by flexred"):
        output.record_written(path)
    assert (tmp_path / output.RECORD_NAME).read_text() == "{}"


def test_a_damaged_record_trusts_nothing_and_is_not_replaced(tmp_path):
    path = tmp_path / "a.csv"
    output.atomic_write_text(path, "x", record=True)
    record = tmp_path / output.RECORD_NAME
    data = json.loads(record.read_text())
    data["files"]["b.csv"] = "0" * 64  # edited by hand: its digest no longer matches
    record.write_text(json.dumps(data))
    assert not output.written_by_flexred(path)
    with pytest.raises(FlexredValueError, match="exists and was not written by flexred"):
        output.check_may_replace(path, "--csv")
    with pytest.raises(FlexredValueError, match="is not a record written by flexred"):
        output.check_may_replace(tmp_path / "new.csv", "--csv")  # would rewrite the damaged record


# ------------------------------------------------------------------ 3.2 the lpv manifest protects itself


@pytest.mark.parametrize(
    "edit",
    [
        lambda m: m["box"].update(lower=[-2 * np.pi], upper=[2 * np.pi]),  # the box widened to ±2π
        lambda m: m.update(sample_time=0.05),
        lambda m: m.update(order=8),
        lambda m: m["sha256"].update({"extra.casadi": "0" * 64}),
    ],
)
def test_a_hand_edited_manifest_is_refused_by_every_loader(edit, export_dir, tmp_path):
    from flexred.reduction.parametric import ParametricROM
    from flexred.reduction.parametric.export import load_export

    out = _copy(export_dir, tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    edit(manifest)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    for loader, name in (
        (load_export, "rom_matrices.casadi"),
        (load_export, "rom_discrete.casadi"),
        (ParametricROM.load, "coefficients.nc"),
        (ParametricROM.load, "coefficients.mat"),
    ):
        with pytest.raises(FlexredValueError, match="manifest.json' was changed since flexred lpv wrote it"):
            loader(out / name)


def test_a_recomputed_digest_is_still_cross_checked_against_the_coefficients(export_dir, tmp_path):
    from flexred.reduction.parametric import ParametricROM
    from flexred.reduction.parametric.export import load_export
    from flexred.reduction.parametric.manifest import manifest_digest

    out = _copy(export_dir, tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["box"]["upper"] = [2 * np.pi]
    manifest["manifest_sha256"] = manifest_digest(manifest)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    with pytest.raises(FlexredValueError, match=r"does not describe coefficients.nc beside it \(box differ\)"):
        load_export(out / "rom_matrices.casadi")
    with pytest.raises(FlexredValueError, match=r"does not describe coefficients.nc beside it \(box differ\)"):
        ParametricROM.load(out / "coefficients.nc")


def test_the_manifest_checksum_is_checked_against_coefficients_nc(export_dir, tmp_path):
    from flexred.reduction.parametric.export import load_export
    from flexred.reduction.parametric.manifest import manifest_digest

    out = _copy(export_dir, tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["rom_checksum"] = "f" * 64
    manifest["manifest_sha256"] = manifest_digest(manifest)
    (out / "manifest.json").write_text(json.dumps(manifest, indent=2))
    with pytest.raises(FlexredValueError, match=r"\(rom_checksum differ\)"):
        load_export(out / "rom_matrices.casadi")


def test_the_untouched_export_loads(export_dir):
    from flexred.reduction.parametric import ParametricROM
    from flexred.reduction.parametric.export import load_export

    for name in ("rom_matrices", "rom_dynamics", "rom_discrete"):
        assert load_export(export_dir / f"{name}.casadi").name() == name
    assert ParametricROM.load(export_dir / "coefficients.mat").order == 6


# ------------------------------------------------------------------ 3.3 a flipped byte in coefficients.mat


def test_a_flipped_byte_in_coefficients_mat_is_the_documented_error(export_dir, tmp_path):
    from flexred.reduction.parametric import ParametricROM

    raw = bytearray((export_dir / "coefficients.mat").read_bytes())
    refused = 0
    for position in range(200, len(raw), max(1, (len(raw) - 200) // 40)):  # inside the compressed blocks
        damaged = bytearray(raw)
        damaged[position] ^= 0x5A
        path = tmp_path / f"c{position}.mat"  # alone, without the manifest: the file's own checks
        path.write_bytes(bytes(damaged))
        try:
            ParametricROM.load(path)
        except FlexredValueError:
            refused += 1
    assert refused >= 35  # every damaged file refused with FlexredValueError (zlib.error before)


# ------------------------------------------------------------------ 4.5 the sweep's refusal in CLI language


def test_sweep_out_on_a_foreign_file_is_refused_in_the_language_of_the_command_line(tmp_path, capsys):
    photo = tmp_path / "data.png"
    photo.write_bytes(b"\x89PNG not a sweep")
    status = main(["sweep", "--quiet", "--theta2", "0", "--theta3", "0:180:3", "--no-plot", "--out", str(photo)])
    err = capsys.readouterr().err
    assert status == 2 and err.strip() == (
        f"flexred sweep: error: --out {str(photo)!r} exists and is not a flexred sweep file (a sweep writes a NetCDF "
        "file, e.g. --out data.nc); it is left untouched: give another --out, or move the file away"
    ), err
    partial = tmp_path / "x.nc.partial"
    partial.mkdir()
    (partial / "manifest.json").write_text(json.dumps({"something": "else"}))
    status = main(
        ["sweep", "--quiet", "--theta2", "0", "--theta3", "0:180:3", "--no-plot", "--out", str(tmp_path / "x.nc")]
    )
    err = capsys.readouterr().err
    assert status == 2 and "None" not in err and ": ?" not in err and "is not a flexred sweep manifest" in err, err
    assert photo.read_bytes() == b"\x89PNG not a sweep"


def test_closedloop_writes_only_while_it_holds_the_lock_of_its_json(tmp_path, capsys):
    json_path = tmp_path / "cl.json"
    argv = ["closedloop", "--angle", "theta3=60:60:1", "--no-slew", "--json", str(json_path)]
    with output.OutputLock(json_path):  # another closedloop writing the same outputs
        status = main(argv)
    err = capsys.readouterr().err
    assert status == 1 and "another flexred closedloop is writing" in err and f"pid {os.getpid()}" in err, err
    assert not json_path.exists() and not json_path.with_suffix(".nc").exists()
    assert main(argv) == 0


def test_the_lock_owner_temporary_of_a_killed_holder_is_removed_by_the_next_holder(tmp_path):
    """A holder killed while it wrote ``<lock>.owner`` left its temporary for good (the sweep's
    clean-up matches the output's temporaries only; seen in test_kills_at_random_moments_lose_nothing).
    The next holder removes the temporaries of ended writers, and leaves a live writer's alone."""
    out = tmp_path / "random.nc"
    owner = output.lock_path_for(out).with_name(output.lock_path_for(out).name + ".owner")
    child = "import sys; from flexred import output; print(output.temporary_path(sys.argv[1]))"
    dead = Path(
        subprocess.run(
            [sys.executable, "-c", child, str(owner)], capture_output=True, text=True, check=True
        ).stdout.strip()
    )  # its writer has ended
    live = output.temporary_path(owner)  # this process: alive
    assert dead.exists() and live.exists()
    with output.OutputLock(out):
        assert not dead.exists() and live.exists()
    live.unlink()
