"""Nothing lost (issue 8, item 1): the final file, chunk integrity, foreign files, one sweep per output.

Every test here failed on the code before this change (raw tracebacks, adopted and deleted
directories, silently merged altered chunks, a finished file trusted on its fingerprint alone).
"""

from __future__ import annotations

import errno
import os
import socket
import subprocess
import sys
import time

import netCDF4
import numpy as np
import pytest

import flexred.reduction.sweep.run as sweep_run
from flexred.models.errors import SweepMismatchError
from flexred.reduction.sweep import sweep
from flexred.reduction.sweep.output import OutputLock, SweepBusyError, lock_path_for
from flexred.reduction.sweep.store import ChunkStore, open_sweep, partial_dir_for, remove_stale_temporaries

from _sweep_double import RadialDouble

GRID = dict(theta2="0:90:3", theta3="0:180:7", order=6, shift=0.3, method="shifted_bt", chunk_size=4,
            progress=False, executor="serial")  # fmt: skip  # 21 configurations, 6 chunks
N_CHUNKS = 6


@pytest.fixture(scope="module")
def reference():
    return sweep(RadialDouble(), **GRID)


class Stop(Exception):
    """Stands for a killed process in the tests that stop a sweep half way."""


def _stop_after(monkeypatch, n_written: int):
    """Make the sweep stop (raise Stop) when it is about to store chunk number ``n_written + 1``."""
    original = ChunkStore.write_chunk
    count = {"n": 0}

    def write_chunk(self, chunk_id, arrays):
        if count["n"] == n_written:
            raise Stop()
        count["n"] += 1
        original(self, chunk_id, arrays)

    monkeypatch.setattr(ChunkStore, "write_chunk", write_chunk)


def _count_computed(monkeypatch) -> list[int]:
    computed: list[int] = []
    original = sweep_run.reduce_chunk

    def counting(task):
        computed.append(task.chunk_id)
        return original(task)

    monkeypatch.setattr(sweep_run, "reduce_chunk", counting)
    return computed


def _same_numbers(a, b):
    for var in b.data_vars:
        assert np.array_equal(a[var].values, b[var].values, equal_nan=True), var


# ------------------------------------------------------------------ the final file


def test_streamed_file_reads_back_as_the_in_memory_dataset(tmp_path, reference):
    back = sweep(RadialDouble(), out=tmp_path / "r.nc", **GRID)
    assert set(back.data_vars) == set(reference.data_vars) and set(back.coords) == set(reference.coords)
    for name in reference.variables:
        assert back[name].dtype == reference[name].dtype, name
        assert back[name].dims == reference[name].dims, name
        assert back[name].attrs == reference[name].attrs, name
    _same_numbers(back, reference)
    skip = {"elapsed_seconds", "content_sha256"}
    assert {k for k in back.attrs if k not in skip} == {k for k in reference.attrs if k not in skip}
    for key in reference.attrs:
        if key in skip:
            continue
        mine, theirs = back.attrs[key], reference.attrs[key]
        if isinstance(theirs, (str, list)):
            assert list(np.atleast_1d(mine)) == list(np.atleast_1d(theirs)), key
        else:
            assert np.array_equal(np.asarray(mine), np.asarray(theirs), equal_nan=True), key
    assert len(back.attrs["content_sha256"]) == 64


def test_a_finished_file_is_trusted_only_if_its_content_checks_out(tmp_path):
    out = tmp_path / "r.nc"
    sweep(RadialDouble(), out=out, **GRID)
    sweep(RadialDouble(), out=out, **GRID)  # intact: done, nothing recomputed
    with netCDF4.Dataset(out, "a") as nc:  # one value of `order` changed, fingerprint untouched
        nc.set_auto_mask(False)
        nc["order"][0, 0] = nc["order"][0, 0] + 1
    with pytest.raises(SweepMismatchError, match="content does not match its recorded content_sha256"):
        sweep(RadialDouble(), out=out, **GRID)
    with netCDF4.Dataset(out, "a") as nc:  # a file without a content digest (an older flexred, or edited)
        nc.delncattr("content_sha256")
    with pytest.raises(SweepMismatchError, match="records no content_sha256"):
        sweep(RadialDouble(), out=out, **GRID)


# ------------------------------------------------------------------ chunks


def test_resume_does_not_recompute_finished_chunks(tmp_path, monkeypatch, reference):
    out = tmp_path / "r.nc"
    _stop_after(monkeypatch, 3)
    with pytest.raises(Stop):
        sweep(RadialDouble(), out=out, **GRID)
    monkeypatch.undo()
    assert ChunkStore(partial_dir_for(out)).done_chunks() == {0, 1, 2}
    computed = _count_computed(monkeypatch)
    resumed = sweep(RadialDouble(), out=out, **GRID)
    assert sorted(computed) == [3, 4, 5]
    _same_numbers(resumed, reference)
    assert not partial_dir_for(out).exists()


def test_damaged_and_altered_chunks_are_reported_and_recomputed(tmp_path, monkeypatch, capsys, reference):
    out = tmp_path / "r.nc"
    _stop_after(monkeypatch, N_CHUNKS)  # every chunk stored, then stopped before the final file
    monkeypatch.setattr("flexred.reduction.sweep.api.write_output", lambda *a, **k: (_ for _ in ()).throw(Stop()))
    with pytest.raises(Stop):
        sweep(RadialDouble(), out=out, **GRID)
    monkeypatch.undo()
    store = ChunkStore(partial_dir_for(out))
    data = store.chunk_path(1).read_bytes()
    store.chunk_path(1).write_bytes(data[: len(data) // 2])  # truncated (was: BadZipFile traceback)
    with np.load(store.chunk_path(2)) as npz:  # re-saved with an altered value (was: merged silently)
        arrays = {name: npz[name] for name in npz.files}
    arrays["hsv"][0, 0] *= 1.5
    np.savez(store.chunk_path(2), **arrays)
    store.chunk_path(4).write_bytes(b"")  # empty (was: EOFError)
    capsys.readouterr()
    computed = _count_computed(monkeypatch)
    resumed = sweep(RadialDouble(), out=out, **GRID)
    assert sorted(computed) == [1, 2, 4]
    lines = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(lines) == 3 and all("computing it again" in line for line in lines), lines
    assert "chunk_00001.npz" in lines[0] and "damaged or altered" in lines[0]
    _same_numbers(resumed, reference)


def test_a_partial_directory_without_this_sweeps_manifest_is_refused_and_left_alone(tmp_path):
    out = tmp_path / "r.nc"
    mine = partial_dir_for(out)
    mine.mkdir()
    (mine / "thesis.tex").write_text("years of work")
    with pytest.raises(SweepMismatchError, match="holds no sweep manifest .* left untouched"):
        sweep(RadialDouble(), out=out, **GRID)
    assert (mine / "thesis.tex").read_text() == "years of work" and sorted(p.name for p in mine.iterdir()) == [
        "thesis.tex"
    ]
    (tmp_path / "f.nc.partial").write_text("a file")
    with pytest.raises(SweepMismatchError, match="is not a directory"):
        sweep(RadialDouble(), out=tmp_path / "f.nc", **GRID)


def test_clean_up_deletes_only_the_sweeps_own_files(tmp_path, monkeypatch):
    out = tmp_path / "r.nc"
    _stop_after(monkeypatch, 2)
    with pytest.raises(Stop):
        sweep(RadialDouble(), out=out, **GRID)
    monkeypatch.undo()
    (partial_dir_for(out) / "notes.txt").write_text("mine")
    sweep(RadialDouble(), out=out, **GRID)
    assert out.is_file()
    assert sorted(p.name for p in partial_dir_for(out).iterdir()) == ["notes.txt"]  # the rest removed, this kept


def test_temporary_files_of_live_processes_are_not_deleted(tmp_path):
    out = tmp_path / "r.nc"
    host = "".join(c if c.isalnum() or c in "_-" else "_" for c in socket.gethostname())
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".r.nc.{host}.{int(dead.stdout)}.tmp"
    live = tmp_path / f".r.nc.{host}.{os.getpid()}.tmp"
    other_host = tmp_path / f".r.nc.elsewhere.{int(dead.stdout)}.tmp"
    for path in (stale, live, other_host):
        path.write_bytes(b"x")
    assert remove_stale_temporaries(out) == 1
    assert not stale.exists() and live.exists() and other_host.exists()


# ------------------------------------------------------------------ one sweep per output


def test_a_second_sweep_on_the_same_output_is_refused_naming_the_first(tmp_path):
    out = tmp_path / "r.nc"
    with OutputLock(out):
        with pytest.raises(SweepBusyError, match=rf"another sweep is working on .*r\.nc.* \(pid {os.getpid()} on "):
            sweep(RadialDouble(), out=out, **GRID)
    assert not out.exists() and not partial_dir_for(out).exists()
    sweep(RadialDouble(), out=out, **GRID)  # released: the sweep runs
    assert out.is_file() and lock_path_for(out).name == ".r.nc.lock"


@pytest.mark.slow
def test_two_sweep_processes_on_one_output(tmp_path):
    """The earlier run keeps its files and finishes; the later one is refused with exit status 1."""
    from flexred.reduction.sweep import CHUNK_DELAY_ENV

    tests = os.path.dirname(__file__)
    script = (f"import sys; sys.path.insert(0, {tests!r})\nfrom _sweep_double import RadialDouble\n"
              "from flexred.reduction.sweep import sweep\n"
              f"sweep(RadialDouble(), out=sys.argv[1], **{GRID!r})\n")  # fmt: skip
    out = tmp_path / "r.nc"
    slow = dict(os.environ, **{CHUNK_DELAY_ENV: "1.0"})  # 6 chunks: the first run lasts > 6 s
    first = subprocess.Popen([sys.executable, "-c", script, str(out)], env=slow, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 60
        while not any(partial_dir_for(out).glob("chunk_*.npz")):
            assert first.poll() is None and time.monotonic() < deadline, first.stderr.read().decode()
            time.sleep(0.02)
        second = subprocess.run([sys.executable, "-c", script, str(out)], capture_output=True, text=True, timeout=60)
        assert second.returncode == 1 and f"pid {first.pid} on " in second.stderr and "started " in second.stderr
        _, err = first.communicate(timeout=60)
        assert first.returncode == 0, err.decode()
    finally:
        first.kill()
        first.wait()
    assert out.is_file() and not partial_dir_for(out).exists()


def test_disk_full_while_storing_chunks_keeps_the_finished_ones(tmp_path, monkeypatch):
    import flexred.reduction.sweep.store as store_module

    out = tmp_path / "r.nc"
    original = store_module._atomic_write_bytes
    calls = {"n": 0}

    def full(path, data):
        calls["n"] += 1
        if calls["n"] > 3:  # the manifest and two chunks fit
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        original(path, data)

    monkeypatch.setattr(store_module, "_atomic_write_bytes", full)
    with pytest.raises(OSError, match="No space left on device"):
        sweep(RadialDouble(), out=out, **GRID)
    monkeypatch.undo()
    assert ChunkStore(partial_dir_for(out)).done_chunks() == {0, 1} and not list(tmp_path.glob(".*.tmp"))
    sweep(RadialDouble(), out=out, **GRID)
    assert out.is_file()


# ------------------------------------------------------------------ memory (issue 8, item 4)


def test_memory_does_not_grow_with_the_results_of_every_configuration(tmp_path, monkeypatch):
    """tracemalloc peak of a sweep into a file at two grid sizes: the difference per added
    configuration is what the grid's M and K take with their checks (2 n² floats = 256 B for the
    4-coordinate double, and a few temporaries of that size while they are evaluated and checked)
    plus the angles: below the ~1.3 kB of results of one configuration, which are never all held
    (chunks stream to disk, the final file is written from a bounded buffer; before: results held
    several times over, about 6 kB per configuration)."""
    import tracemalloc

    import flexred.reduction.sweep.netcdf as netcdf_module

    monkeypatch.setattr(netcdf_module, "LOAD_LIMIT_BYTES", 0)  # the returned dataset stays on disk
    monkeypatch.setattr(netcdf_module, "WRITE_BUFFER_BYTES", 64 << 10)
    kw = dict(GRID, theta2="0:90:4", chunk_size=64)
    peaks = {}
    for n3 in (100, 1000):
        sweep(RadialDouble(), out=tmp_path / f"warm{n3}.nc", **dict(kw, theta3="0:180:3")).close()
        tracemalloc.start()
        ds = sweep(RadialDouble(), out=tmp_path / f"m{n3}.nc", **dict(kw, theta3=f"0:180:{n3}"))
        peaks[n3] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        ds.close()
    per_config = (peaks[1000] - peaks[100]) / (4 * 900)
    assert per_config < 1000, (peaks, per_config)
