"""Which output files flexred wrote, so that it replaces only those (private).

A command that writes to a fixed or user-given path (``flexred reproduce --outdir/--json``,
``flexred compare --csv/--png``) must never replace a file it did not write. After writing, it
records the file's name and SHA-256 in ``.flexred-written.json`` beside it
(:func:`record_written`); before any work, :func:`check_may_replace` refuses an existing file that
is not recorded there with the same content (a user's file, or one edited since flexred wrote it).
The record is advisory bookkeeping, not security: it detects mistakes, not tampering.
"""

from __future__ import annotations

import json
from pathlib import Path

from flexred._files import atomic_write_text, sha256_file
from flexred.models.errors import FlexredValueError

__all__ = ["RECORD_NAME", "check_may_replace", "record_written", "written_by_flexred"]

#: the record of written files, one per directory
RECORD_NAME = ".flexred-written.json"


def _record(directory: Path) -> dict[str, str]:
    try:
        data = json.loads((directory / RECORD_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    files = data.get("files") if isinstance(data, dict) else None
    return {str(k): str(v) for k, v in files.items()} if isinstance(files, dict) else {}


def written_by_flexred(path) -> bool:
    """Whether ``path`` is recorded beside it as written by flexred, with its current content."""
    path = Path(path)
    if not path.is_file():
        return False
    expected = _record(path.parent if str(path.parent) else Path(".")).get(path.name)
    return expected is not None and expected == sha256_file(path)


def check_may_replace(path, option: str) -> Path:
    """Refuse (bad input, before any work) an existing ``path`` that flexred did not write.

    Raises
    ------
    FlexredValueError
        ``path`` exists and is not a file this command family wrote (or it changed since).
    """
    path = Path(path)
    if path.exists() and not written_by_flexred(path):
        raise FlexredValueError(
            f"{option} {str(path)!r} exists and was not written by flexred (or was changed since); it is left "
            "untouched: give another path, or move the file away"
        )
    return path


def record_written(path) -> None:
    """Record ``path`` (just written) in the record beside it, atomically."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    files = _record(directory)
    files[path.name] = sha256_file(path)
    atomic_write_text(directory / RECORD_NAME, json.dumps({"written_by": "flexred", "files": files}, indent=1, sort_keys=True))
