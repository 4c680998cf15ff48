"""The output layer (:mod:`flexred.output`) is the only code of the package that writes files.

An AST scan of every module of the package: no ``open(..., "w"/"a"/"x"/...)``, ``os.open`` with a
write flag, ``Path.write_text``/``write_bytes``, ``to_netcdf``, ``savefig``, ``savemat``,
``casadi.Function.save``, ``netCDF4.Dataset(..., "w"/"a")``, ``os.replace``/``os.rename``,
``shutil.move``/``copy*``, ``np.save``/``savetxt``/``tofile``, ``to_csv`` (a ``.save()`` call with
the layer's ``record=`` keyword is flexred's own saver, e.g. ``ParametricROM.save``, and
``os.open(os.devnull, ...)`` is no file). Allowed: the output layer
itself and the code cache (``codegen/cache.py``, ``codegen/compiler.py``), which keeps its own module.
Then the layer's own guarantees, unit by unit.
"""

from __future__ import annotations

import ast
import errno
import json
import os
import time
from pathlib import Path

import pytest

import flexred
from flexred import output
from flexred.errors import FlexredValueError

ROOT = Path(__file__).resolve().parents[1]
PACKAGE_DIRS = ("src/flexred", "models", "codegen", "reduction")
ALLOWED = {"src/flexred/output.py", "codegen/cache.py", "codegen/compiler.py"}

_WRITE_METHODS = {
    "write_text",
    "write_bytes",
    "to_netcdf",
    "savefig",
    "savemat",
    "tofile",
    "to_csv",
    "savetxt",
    "to_zarr",
    "to_hdf",
    "dump_netcdf",
}
_MODULE_CALLS = {
    ("os", "replace"),
    ("os", "rename"),
    ("os", "renames"),
    ("shutil", "move"),
    ("shutil", "copy"),
    ("shutil", "copy2"),
    ("shutil", "copyfile"),
    ("shutil", "copytree"),
    ("np", "save"),
    ("numpy", "save"),
    ("np", "savez"),
    ("np", "savez_compressed"),
    ("pathlib", "replace"),
}


def _string(node) -> str | None:
    return node.value if isinstance(node, ast.Constant) and isinstance(node.value, str) else None


def _writes(tree: ast.AST) -> list[tuple[int, str]]:
    """``(line, what)`` of every call in ``tree`` that writes or moves a file."""
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        name = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else ""
        owner = func.value.id if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) else ""
        if name == "open" and owner in ("", "io", "builtins", "gzip", "bz2", "lzma"):
            mode = _string(node.args[1]) if len(node.args) > 1 else None
            for kw in node.keywords:
                if kw.arg == "mode":
                    mode = _string(kw.value)
            if mode is not None and set(mode) & set("wax+"):
                found.append((node.lineno, f"open(..., {mode!r})"))
        elif name == "open" and owner == "os" and not (node.args and ast.unparse(node.args[0]) == "os.devnull"):
            flags = ast.unparse(node.args[1]) if len(node.args) > 1 else ""
            if any(f in flags for f in ("O_WRONLY", "O_RDWR", "O_CREAT", "O_APPEND", "O_TRUNC")):
                found.append((node.lineno, f"os.open(..., {flags})"))
        elif name == "fdopen":
            mode = _string(node.args[1]) if len(node.args) > 1 else None
            if mode is not None and set(mode) & set("wax+"):
                found.append((node.lineno, f"os.fdopen(..., {mode!r})"))
        elif name == "Dataset":  # netCDF4.Dataset(path, mode)
            mode = _string(node.args[1]) if len(node.args) > 1 else None
            for kw in node.keywords:
                if kw.arg == "mode":
                    mode = _string(kw.value)
            if mode is not None and mode != "r":
                found.append((node.lineno, f"netCDF4.Dataset(..., {mode!r})"))
        elif name in _WRITE_METHODS:
            found.append((node.lineno, f".{name}()"))
        elif name == "save" and not any(kw.arg == "record" for kw in node.keywords):
            # casadi Function.save, PIL Image.save, ...; flexred's own savers (ParametricROM.save) write
            # through the layer and take its ``record=`` keyword
            found.append((node.lineno, ".save()"))
        elif (owner, name) in _MODULE_CALLS or (name in ("replace", "rename") and owner == "os"):
            found.append((node.lineno, f"{owner}.{name}()"))
        elif (
            name in ("replace", "rename")
            and isinstance(func, ast.Attribute)
            and node.args
            and not node.keywords
            and len(node.args) == 1
        ):  # Path.replace(target) / Path.rename(target); str.replace has 2 args
            found.append((node.lineno, f".{name}(target)"))
        elif name in ("mkstemp", "NamedTemporaryFile"):
            found.append((node.lineno, f"tempfile.{name}()"))
    return found


def _modules():
    for top in PACKAGE_DIRS:
        for path in sorted((ROOT / top).rglob("*.py")):
            yield path.relative_to(ROOT).as_posix(), path


def test_the_scan_finds_every_kind_of_write():
    """The scan itself: each writing call of the list is found (so the next test can fail)."""
    source = "\n".join(
        [
            "open(p, 'w')",
            "open(p, mode='ab')",
            "open(p, 'x')",
            "os.open(p, os.O_WRONLY | os.O_CREAT)",
            "Path(p).write_text('a')",
            "p.write_bytes(b'')",
            "ds.to_netcdf(p)",
            "fig.savefig(p)",
            "scipy.io.savemat(p, d)",
            "f.save(str(p))",
            "netCDF4.Dataset(p, 'w')",
            "netCDF4.Dataset(p, mode='a')",
            "os.replace(a, b)",
            "os.rename(a, b)",
            "shutil.move(a, b)",
            "tmp.replace(path)",
            "np.save(p, a)",
            "tempfile.mkstemp(dir=d)",
        ]
    )
    assert len(_writes(ast.parse(source))) == 18
    harmless = "open(p)\nopen(p, 'rb')\nnetCDF4.Dataset(p, 'r')\ns.replace('a', 'b')\ndataclasses.replace(x, a=1)\n"
    assert _writes(ast.parse(harmless)) == []


def test_no_module_but_the_output_layer_writes_files():
    offenders = []
    for relative, path in _modules():
        if relative in ALLOWED:
            continue
        for line, what in _writes(ast.parse(path.read_text(encoding="utf-8"), filename=relative)):
            offenders.append(f"{relative}:{line}: {what}")
    assert offenders == [], "write through flexred.output instead:\n" + "\n".join(offenders)


def test_the_package_is_where_the_scan_looks():
    assert Path(flexred.__file__).resolve().parent == ROOT / "src" / "flexred"
    assert (ROOT / "src/flexred/output.py").is_file()


# -------------------------------------------------------------------------------------------
# the layer's guarantees


def test_temporary_names_are_unique_and_never_replace_a_file(tmp_path):
    target = tmp_path / "a.nc"
    user = tmp_path / "a.nc.tmp"
    user.write_text("mine")
    names = {output.temporary_path(target) for _ in range(50)}
    assert len(names) == 50 and all(n.parent == tmp_path and n.name.startswith(".a.nc.") for n in names)
    output.atomic_write_text(target, "x")
    assert user.read_text() == "mine" and target.read_text() == "x"
    for n in names:
        n.unlink()


def test_an_interrupted_writer_leaves_nothing(tmp_path):
    target = tmp_path / "r.json"
    target.write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with output.atomic_path(target) as tmp:
            tmp.write_text("half")  # noqa: the layer's own temporary
            raise KeyboardInterrupt
    assert target.read_text() == "old" and sorted(p.name for p in tmp_path.iterdir()) == ["r.json"]


def test_a_full_disk_is_one_line_naming_the_file(tmp_path, monkeypatch):
    target = tmp_path / "r.png"
    real_replace = os.replace

    def full(src, dst):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "replace", full)
    with pytest.raises(output.OutputError) as info:
        output.atomic_write_bytes(target, b"data")
    monkeypatch.setattr(os, "replace", real_replace)
    assert str(info.value) == f"cannot write {str(target)!r}: No space left on device"
    assert list(tmp_path.iterdir()) == []


def test_stale_temporaries_of_ended_writers_are_removed_and_nothing_else(tmp_path):
    target = tmp_path / "x.nc"
    host = output._host()
    dead = tmp_path / f".x.nc.{host}.999999999.t0123abcd.tmp"
    alive = tmp_path / f".x.nc.{host}.{os.getpid()}.t0123abcd.tmp"
    other_host = tmp_path / ".x.nc.elsewhere.999999999.t0123abcd.tmp"
    user = tmp_path / ".x.nc.mine.tmp"
    for p in (dead, alive, other_host, user):
        p.write_text("")
    assert output.remove_stale_temporaries(target) == 1
    assert not dead.exists() and alive.exists() and other_host.exists() and user.exists()


def test_the_record_is_the_one_mark_of_ownership(tmp_path):
    mine = tmp_path / "a.csv"
    output.atomic_write_text(mine, "1\n", record=True)
    assert output.written_by_flexred(mine)
    record = json.loads((tmp_path / output.RECORD_NAME).read_text())
    assert record["files"] == {"a.csv": output.sha256_file(mine)} and len(record["sha256"]) == 64
    mine.write_text("2\n")  # edited by the user since
    assert not output.written_by_flexred(mine)
    with pytest.raises(FlexredValueError, match="exists and was not written by flexred"):
        output.check_may_replace(mine, "--csv")


@pytest.fixture
def python_sigint_handler():
    """Python's own SIGINT handler during a test that signals this process, as in a terminal (a suite
    started as a background job has SIGINT ignored: the signal would never arrive)."""
    import signal

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_an_interrupt_between_the_replace_and_the_record_waits_for_the_record(tmp_path, python_sigint_handler):
    """SIGINT inside the critical section (replace + record) is handled after it."""
    import signal

    path = tmp_path / "a.txt"
    path.write_text("new")
    reached = []
    with pytest.raises(KeyboardInterrupt):
        with output._signals_deferred():
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)  # the handler has run: it only noted the signal
            output.record_written(path)
            reached.append(True)
    assert reached == [True] and output.written_by_flexred(path)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_ctrl_c_that_python_swallowed_is_honoured_at_the_next_commit(tmp_path, python_sigint_handler):
    """Python raises KeyboardInterrupt in whatever runs when SIGINT arrives; in a weakref callback of
    the import system (seen: an interrupted lpv export went on to write its manifest and exit 0) it
    is "ignored". Under the commands' handler the interrupt is noted, and the next commit raises it."""
    import signal

    from flexred import output

    target = tmp_path / "late.txt"
    with output.noting_interrupts():
        assert signal.getsignal(signal.SIGINT) is output.interrupt_handler
        try:  # what an "Exception ignored in: ..." callback does with the interrupt
            os.kill(os.getpid(), signal.SIGINT)
            for _ in range(1000):
                time.sleep(0.001)
        except KeyboardInterrupt:
            pass
        assert output.interrupt_noted()
        with pytest.raises(KeyboardInterrupt):
            output.atomic_write_text(target, "written after the Ctrl-C")
    assert not target.exists() and not list(tmp_path.iterdir())  # nothing written, no temporary left
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler and not output.interrupt_noted()
