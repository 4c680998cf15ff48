"""Interrupts and signals (issue 8, item 2), on real ``flexred sweep`` processes.

* Ctrl-C (SIGINT) while chunks are computed and while the final NetCDF file is written ends the
  process within 2 s with exit status 130 and one line saying how to resume (before: a 20-30 line
  traceback, and a hang on an xarray lock during the final write in 3 of 4 trials); the same
  command then finishes the sweep.
* SIGTERM or SIGKILL to the parent alone of an ``--executor processes`` sweep leaves no worker
  alive (before: both workers survived with ppid 1).

Every process started here is killed in the teardown, whatever happens.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from flexred.reduction.sweep import CHUNK_DELAY_ENV
from flexred.reduction.sweep.netcdf import WRITE_DELAY_ENV
from flexred.reduction.sweep.store import open_sweep, partial_dir_for

from _sweep_double import load_generated
from _child_signals import terminal_sigint

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc to find the worker processes")

ARGS = ["--model", "radial", "--theta2", "0:90:2", "--theta3", "0:180:19", "--method", "shifted_bt", "--order", "7",
        "--chunk-size", "4", "--quiet", "--no-plot"]  # fmt: skip  # 38 configurations, 10 chunks


@pytest.fixture()
def processes():
    """Popen objects and extra pids to kill at the end of the test."""
    started: list = []
    yield started
    for item in started:
        pid = item.pid if hasattr(item, "pid") else item
        try:
            os.kill(pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        if hasattr(item, "wait"):
            item.wait(timeout=10)


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted sweep, in this process (the same numbers as the command, tested in test_cli_sweep)."""
    from flexred.reduction.sweep import sweep

    return sweep(load_generated("radial"), theta2="0:90:2", theta3="0:180:19", method="shifted_bt", order=7,
                 chunk_size=4, progress=False, executor="serial")  # fmt: skip


def _command(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "flexred.reduction.cli", "sweep", *ARGS, *extra, "--out", str(out)]


def _start(out: Path, processes: list, env: dict, *extra: str) -> subprocess.Popen:
    full = dict(os.environ)
    full.pop(CHUNK_DELAY_ENV, None)
    full.pop(WRITE_DELAY_ENV, None)
    full.update(env)
    proc = subprocess.Popen(
        _command(out, *extra), env=full, stdout=subprocess.PIPE, stderr=subprocess.PIPE, preexec_fn=terminal_sigint
    )
    processes.append(proc)
    return proc


def _wait_for(condition, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if proc.poll() is not None:
            raise AssertionError(f"the sweep ended first (status {proc.returncode}): {proc.stderr.read().decode()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out waiting for the sweep")
        time.sleep(0.01)


def _interrupt(proc: subprocess.Popen, sig=signal.SIGINT) -> tuple[int, str, float]:
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=10)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the sweep did not end within 10 s of {sig.name}: it hangs") from None
    return proc.returncode, err.decode(), time.monotonic() - sent


def _assert_one_resume_line(status: int, err: str, seconds: float) -> None:
    assert status == 130, err
    assert seconds < 2.0, seconds
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and "run the same command again to resume" in lines[0], err


def _finish(out: Path, reference) -> None:
    """The same command again finishes the sweep, with the numbers of an uninterrupted run."""
    done = subprocess.run(_command(out), capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    resumed = open_sweep(out)
    for var in reference.data_vars:
        assert np.array_equal(resumed[var].values, reference[var].values, equal_nan=True), var
    assert not partial_dir_for(out).exists() and not list(out.parent.glob(".*.tmp"))


def test_ctrl_c_while_chunks_are_computed(tmp_path, processes):
    out = tmp_path / "r.nc"
    proc = _start(out, processes, {CHUNK_DELAY_ENV: "0.3"})
    _wait_for(lambda: len(list(partial_dir_for(out).glob("chunk_*.npz"))) >= 2, proc)
    _assert_one_resume_line(*_interrupt(proc))
    assert len(list(partial_dir_for(out).glob("chunk_*.npz"))) >= 2  # kept for the resume


def test_ctrl_c_during_the_final_write(tmp_path, processes, reference, wait=0.3):
    out = tmp_path / "r.nc"
    proc = _start(out, processes, {WRITE_DELAY_ENV: "0.4"})  # 10 chunks x 0.4 s into the final file
    _wait_for(lambda: any(tmp_path.glob(".r.nc.*.tmp")), proc)
    time.sleep(wait)
    assert proc.poll() is None
    _assert_one_resume_line(*_interrupt(proc))
    assert not out.exists()
    _finish(out, reference)


def _children(pid: int) -> list[int]:
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except (OSError, IndexError):
                continue
            if int(fields[1]) == pid:
                found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"  # a zombie has ended


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_signal_to_the_parent_alone_leaves_no_worker_alive(tmp_path, processes, sig):
    out = tmp_path / "r.nc"
    proc = _start(out, processes, {CHUNK_DELAY_ENV: "0.5"}, "--executor", "processes", "--workers", "2")
    workers: list[int] = []

    def started():
        workers[:] = [pid for pid in _children(proc.pid) if _alive(pid)]
        return len(workers) >= 2 and any(partial_dir_for(out).glob("chunk_*.npz"))

    _wait_for(started, proc)
    processes.extend(workers)
    os.kill(proc.pid, sig)  # the parent alone, not its process group
    proc.wait(timeout=10)
    deadline = time.monotonic() + 5.0
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [pid for pid in workers if _alive(pid)], "workers outlived their parent"
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM and "Traceback" not in proc.stderr.read().decode()
