"""Compare the outputs of two runs of the same commands, file by file: bit-identical or how far apart.

For a change that should not move any number (a refactoring, a move of modules), run the same
``flexred sweep`` / ``lpv`` / ``closedloop`` commands before and after into two directories and::

    python benchmarks/compare_outputs.py BEFORE_DIR AFTER_DIR

Every NetCDF file (``*.nc``) is compared variable by variable and attribute by attribute
(xarray, arrays compared bitwise, NaN equal to NaN; attributes holding JSON as JSON), every JSON
file value by value, ``.mat`` files variable by variable, casadi files byte by byte. Keys that
record the wall time or the package version (``VOLATILE``) are skipped; everything else,
checksums included, is compared. Prints one line per file (``identical`` or the differences, with the largest relative
difference of each numeric quantity) and exits 1 when anything differs.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

#: keys (JSON) and attributes (NetCDF) that differ between runs by nature: wall times and the version
VOLATILE = frozenset({"elapsed_seconds", "build_time_s", "total_time_s", "flexred_version", "package_version"})
#: checksums over content that includes a VOLATILE value (the sweep's content_sha256 covers its attributes,
#: the lpv checksums its info with build_time_s): skipped, the content itself is compared
DERIVED = frozenset({"content_sha256", "checksum", "rom_checksum", "manifest_sha256", "sha256"})


def _volatile(key: str) -> bool:
    return key in VOLATILE or key in DERIVED


def _json_or_none(value):
    if isinstance(value, str) and value[:1] in "[{":
        try:
            return json.loads(value)
        except ValueError:
            return None
    return None


def _array_difference(a: np.ndarray, b: np.ndarray) -> str | None:
    if a.shape != b.shape or a.dtype != b.dtype:
        return f"shape/dtype {a.shape} {a.dtype} vs {b.shape} {b.dtype}"
    if a.dtype.kind in "fc":
        same = (a == b) | (np.isnan(a) & np.isnan(b))
        if same.all():
            return None
        diff = np.abs(a - b)[~same]
        scale = np.maximum(np.abs(a), np.abs(b))[~same]
        with np.errstate(divide="ignore", invalid="ignore"):
            rel = np.nanmax(np.where(scale > 0, diff / scale, np.inf))
        return f"{(~same).sum()} of {a.size} values differ, max abs {np.nanmax(diff):.3g}, max rel {rel:.3g}"
    return None if np.array_equal(a, b) else "values differ"


def compare_netcdf(before: Path, after: Path) -> list[str]:
    import xarray as xr

    out = []
    with xr.open_dataset(before, decode_times=False) as a, xr.open_dataset(after, decode_times=False) as b:
        for name in sorted(set(a.variables) | set(b.variables)):
            if name not in a.variables or name not in b.variables:
                out.append(f"{name}: only in {'after' if name in b.variables else 'before'}")
                continue
            diff = _array_difference(np.asarray(a[name].values), np.asarray(b[name].values))
            if diff:
                out.append(f"{name}: {diff}")
        for key in sorted(set(a.attrs) | set(b.attrs)):
            if _volatile(key):
                continue
            ja, jb = _json_or_none(a.attrs.get(key)), _json_or_none(b.attrs.get(key))
            if ja is not None and jb is not None:
                out += [f"attribute {key}{line}" for line in compare_json(ja, jb)]
            elif str(a.attrs.get(key)) != str(b.attrs.get(key)):
                out.append(f"attribute {key}: {str(a.attrs.get(key))[:80]!r} vs {str(b.attrs.get(key))[:80]!r}")
    return out


def compare_mat(before: Path, after: Path) -> list[str]:
    from scipy.io import loadmat

    a, b = (loadmat(p) for p in (before, after))
    out = []
    for name in sorted(k for k in set(a) | set(b) if not k.startswith("__")):
        if name not in a or name not in b:
            out.append(f"{name}: only in {'after' if name in b else 'before'}")
        elif a[name].dtype.kind in "fc" or a[name].dtype.kind in "iu":
            diff = _array_difference(np.asarray(a[name]), np.asarray(b[name]))
            if diff:
                out.append(f"{name}: {diff}")
        elif name in DERIVED:
            continue
        else:
            sa, sb = (str(np.asarray(x).ravel()[0]) if np.asarray(x).size == 1 else str(x) for x in (a[name], b[name]))
            ja, jb = _json_or_none(sa), _json_or_none(sb)
            if ja is not None and jb is not None:
                out += [f"{name}{line}" for line in compare_json(ja, jb)]
            elif sa != sb:
                out.append(f"{name}: differs")
    return out


def compare_json(a, b, where: str = "") -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for key in sorted(set(a) | set(b)):
            if _volatile(str(key)):
                continue
            if key not in a or key not in b:
                out.append(f"{where}/{key}: only in {'after' if key in b else 'before'}")
            else:
                out += compare_json(a[key], b[key], f"{where}/{key}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} vs {len(b)} entries"]
        return [line for x, y in zip(a, b) for line in compare_json(x, y, where + "[]")]
    if isinstance(a, str) and isinstance(b, str) and _json_or_none(a) is not None and _json_or_none(b) is not None:
        return compare_json(_json_or_none(a), _json_or_none(b), where)
    if isinstance(a, float) and isinstance(b, float):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return []
        return [f"{where}: {a!r} vs {b!r} (rel {abs(a - b) / max(abs(a), abs(b)):.3g})"]
    return [] if a == b else [f"{where}: {str(a)[:60]!r} vs {str(b)[:60]!r}"]


def main(argv=None) -> int:
    before, after = (Path(p) for p in (argv or sys.argv[1:]))
    differs = False
    for path in sorted(before.rglob("*")):
        if path.suffix not in (".nc", ".json", ".casadi", ".mat") or path.name.startswith("."):
            continue
        other = after / path.relative_to(before)
        if not other.exists():
            print(f"{path.relative_to(before)}: missing after")
            differs = True
            continue
        if path.suffix == ".nc":
            lines = compare_netcdf(path, other)
        elif path.suffix == ".mat":
            lines = compare_mat(path, other)
        elif path.suffix == ".casadi":  # casadi's serialization: the same Function gives the same bytes
            lines = [] if path.read_bytes() == other.read_bytes() else ["bytes differ"]
        else:
            lines = compare_json(json.loads(path.read_text()), json.loads(other.read_text()))
        differs |= bool(lines)
        print(f"{path.relative_to(before)}: " + ("identical" if not lines else "DIFFERS"))
        for line in lines[:20]:
            print(f"    {line}")
    return 1 if differs else 0


if __name__ == "__main__":
    sys.exit(main())
