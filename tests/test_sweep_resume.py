"""Nothing lost: a sweep killed with SIGKILL resumes, and ends with the numbers of an uninterrupted run.

The killed sweeps are real processes (``subprocess``). ``FLEXRED_SWEEP_CHUNK_DELAY`` makes the
sweep sleep after each stored chunk, so the test can kill it deterministically after some chunk
files exist (it polls for them) but before all do.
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

from flexred.models.errors import SweepMismatchError
from flexred.reduction.sweep import CHUNK_DELAY_ENV, sweep
from flexred.reduction.sweep.store import ChunkStore, open_sweep, partial_dir_for

from _sweep_double import RadialDouble, load_generated

TESTS = Path(__file__).resolve().parent
GRID = dict(theta2="0:90:4", theta3="0:180:25", order=6, shift=0.3, method="shifted_bt")  # 100 configurations
CHUNK = 8  # -> 13 chunks

SCRIPT = f"""
import sys
sys.path.insert(0, {str(TESTS)!r})
from _sweep_double import RadialDouble, load_generated
from flexred.reduction.sweep import sweep
sweep(RadialDouble(), theta2={GRID["theta2"]!r}, theta3={GRID["theta3"]!r}, order={GRID["order"]},
      shift={GRID["shift"]}, method={GRID["method"]!r}, out=sys.argv[1], chunk_size={CHUNK}, executor="serial", progress=False)
"""


#: the same sweep through the command line, on the generated radial model
CLI = ["-m", "flexred.reduction.cli", "sweep", "--model", "radial", "--theta2", GRID["theta2"], "--theta3", GRID["theta3"],
       "--order", str(GRID["order"]), "--shift", str(GRID["shift"]), "--method", GRID["method"], "--chunk-size", str(CHUNK), "--executor", "serial",
       "--quiet", "--no-plot", "--out"]  # fmt: skip


def _start(out: Path, delay: float | None, runner: str = "script") -> subprocess.Popen:
    env = dict(os.environ)
    env.pop(CHUNK_DELAY_ENV, None)
    if delay is not None:
        env[CHUNK_DELAY_ENV] = str(delay)
    args = ["-c", SCRIPT, str(out)] if runner == "script" else [*CLI, str(out)]
    return subprocess.Popen([sys.executable, *args], env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def _kill_after_chunks(out: Path, at_least: int, timeout: float = 60.0, runner: str = "script") -> int:
    """Run the sweep (slowed down) until ``at_least`` chunk files exist, then SIGKILL it."""
    store = ChunkStore(partial_dir_for(out))
    proc = _start(out, delay=0.25, runner=runner)
    deadline = time.monotonic() + timeout
    try:
        while len(store.done_chunks()) < at_least:
            if proc.poll() is not None:
                raise AssertionError(f"sweep ended before it could be killed: {proc.stderr.read().decode()}")
            if time.monotonic() > deadline:
                raise AssertionError("no chunk files appeared in time")
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    return len(store.done_chunks())


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "ref.nc"
    return sweep(RadialDouble(), out=out, chunk_size=CHUNK, progress=False, executor="serial", **GRID)


@pytest.fixture(scope="module")
def cli_reference(tmp_path_factory):
    load_generated("radial")  # skips only when no C compiler exists; any other failure fails
    out = tmp_path_factory.mktemp("cliref") / "ref.nc"
    proc = _start(out, delay=None, runner="cli")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err.decode()
    return open_sweep(out)


@pytest.mark.parametrize("runner", ["script", "cli"])
def test_killed_sweep_resumes_to_the_uninterrupted_result(tmp_path, runner, request):
    """Kill twice with SIGKILL, start the same command a third time: every configuration once, same numbers."""
    reference = request.getfixturevalue("reference" if runner == "script" else "cli_reference")
    out = tmp_path / "run.nc"
    n_chunks = -(-100 // CHUNK)
    first = _kill_after_chunks(out, at_least=3, runner=runner)
    assert not out.exists() and 3 <= first < n_chunks
    second = _kill_after_chunks(out, at_least=first + 2, runner=runner)  # the resumed run goes on from there...
    assert not out.exists() and first + 2 <= second < n_chunks
    finish = _start(out, delay=None, runner=runner)  # ...and a third run completes it
    _, err = finish.communicate(timeout=120)
    assert finish.returncode == 0, err.decode()
    assert not partial_dir_for(out).exists()
    resumed = open_sweep(out)
    assert resumed.attrs["fingerprint"] == reference.attrs["fingerprint"]
    assert "elapsed_seconds" in resumed.attrs
    assert resumed.sizes == reference.sizes
    for var in reference.data_vars:  # the same numbers, bit for bit
        assert np.array_equal(resumed[var].values, reference[var].values, equal_nan=True), var
    assert np.array_equal(resumed.theta3.values, reference.theta3.values)
    assert list(tmp_path.glob(".*.tmp")) == []  # no temporary files left behind


def test_finished_sweep_is_reported_done_without_work(tmp_path):
    out = tmp_path / "done.nc"
    first = sweep(RadialDouble(), out=out, chunk_size=CHUNK, progress=False, executor="serial", **GRID)
    mtime = out.stat().st_mtime_ns
    again = sweep(RadialDouble(), out=out, chunk_size=CHUNK, progress=False, executor="serial", **GRID)
    assert out.stat().st_mtime_ns == mtime
    assert np.array_equal(first.A_r.values, again.A_r.values, equal_nan=True)


@pytest.mark.parametrize(
    "change",
    [
        {"order": 5},
        {"shift": 0.25},
        {"theta3": "0:180:26"},
        {"params": {"j2": 1.0, "j3": 0.5, "m": 1.0, "l": 1.0, "k": 1.1}},
    ],
)
def test_output_of_a_different_sweep_is_refused(tmp_path, change):
    out = tmp_path / "other.nc"
    sweep(RadialDouble(), out=out, progress=False, executor="serial", **GRID)
    kwargs = dict(GRID, **change)
    with pytest.raises(SweepMismatchError, match="belongs to a different sweep"):
        sweep(RadialDouble(), out=out, progress=False, executor="serial", **kwargs)


def test_partial_results_of_a_different_sweep_are_refused(tmp_path):
    out = tmp_path / "p.nc"
    _kill_after_chunks(out, at_least=1)
    with pytest.raises(SweepMismatchError, match="partial-results directory .* belongs to a different sweep"):
        sweep(RadialDouble(), out=out, progress=False, executor="serial", **dict(GRID, order=5))


def test_a_file_that_is_not_a_sweep_is_refused(tmp_path):
    out = tmp_path / "notes.nc"
    out.write_text("not a sweep")
    with pytest.raises(SweepMismatchError, match="is not a flexred sweep file"):
        sweep(RadialDouble(), out=out, progress=False, **GRID)


def test_kills_at_random_moments_lose_nothing(tmp_path, reference):
    """SIGKILL at seeded random moments (start-up, evaluation, chunk writes, the final merge), then
    the same command until it finishes and once more: the numbers of the uninterrupted run, nothing
    left behind (a kill just after the final replace leaves ``<out>.partial`` until the next run)."""
    rng = np.random.default_rng(2026)
    out = tmp_path / "random.nc"
    kills = 0
    for _ in range(8):
        if out.exists():
            break
        proc = _start(out, delay=0.05)  # 13 chunks x 0.05 s after the ~1 s start-up
        try:
            proc.wait(timeout=float(rng.uniform(0.2, 2.0)))
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGKILL)
            proc.wait()
            kills += 1
        else:
            assert proc.returncode == 0, proc.stderr.read().decode()
    assert kills >= 1
    # the same command once more, also when the output exists: a kill between the final file's replace
    # and the clean-up leaves <out>.partial, which the next run of the command removes
    finish = _start(out, delay=None)
    _, err = finish.communicate(timeout=120)
    assert finish.returncode == 0, err.decode()
    assert not partial_dir_for(out).exists() and list(tmp_path.glob(".*.tmp")) == []
    resumed = open_sweep(out)
    for var in reference.data_vars:
        assert np.array_equal(resumed[var].values, reference[var].values, equal_nan=True), var
