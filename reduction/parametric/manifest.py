"""The ``manifest.json`` of an lpv export: its digest, reading it checked, matching it to the coefficients.

Shared by :mod:`~flexred.reduction.parametric.export` (which writes and loads exports) and
:mod:`~flexred.reduction.parametric.rom` (whose ``load`` checks the manifest that lists a
coefficient file); it imports neither, so the two do not import each other.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

from flexred.models.errors import FlexredValueError
from flexred.output import sha256_file

__all__ = [
    "EXPORT_FORMAT",
    "MANIFEST",
    "COEFFICIENT_FILES",
    "manifest_digest",
    "read_manifest",
    "check_rom_against_manifest",
    "check_listed_file",
]

#: Format tag of ``manifest.json``.
EXPORT_FORMAT = "flexred.lpv-casadi/1"
MANIFEST = "manifest.json"
#: the coefficient files that :func:`export_casadi` writes with ``coefficients=True``
COEFFICIENT_FILES = ("coefficients.nc", "coefficients.mat")
DIGEST_KEY = "manifest_sha256"


def manifest_digest(manifest: dict) -> str:
    """SHA-256 over the manifest's content (canonical JSON, every key but ``manifest_sha256``)."""
    body = {k: v for k, v in manifest.items() if k != DIGEST_KEY}
    return hashlib.sha256(json.dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def read_manifest(directory, what: str) -> dict:
    """``manifest.json`` of an export in ``directory``, checked against its own digest.

    Parameters
    ----------
    directory : path
    what : str
        How the message names the file being loaded (``"path = 'x/rom_matrices.casadi'"``).

    Raises
    ------
    FlexredValueError
        No readable manifest, another format, or a manifest changed since it was written (its
        ``manifest_sha256`` does not match its content: hand-edited or damaged).
    """
    mpath = Path(directory) / MANIFEST
    try:
        manifest = json.loads(mpath.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise FlexredValueError(
            f"{what}: no readable manifest.json beside it ({exc}); not a flexred lpv export"
        ) from exc
    if (
        not isinstance(manifest, dict)
        or manifest.get("format") != EXPORT_FORMAT
        or not isinstance(manifest.get("sha256"), dict)
    ):
        found = manifest.get("format") if isinstance(manifest, dict) else None
        raise FlexredValueError(
            f"{what}: {str(mpath)!r} is not a flexred lpv manifest (format {found!r}; expected "
            f"{EXPORT_FORMAT!r}): a foreign file"
        )
    if manifest.get(DIGEST_KEY) != manifest_digest(manifest):
        raise FlexredValueError(
            f"{what}: {str(mpath)!r} was changed since flexred lpv wrote it (its manifest_sha256 does not match its "
            "content: hand-edited or damaged); the export is refused: run flexred lpv again"
        )
    return manifest


def check_rom_against_manifest(rom, manifest: dict, what: str) -> None:
    """Refuse a manifest that does not describe ``rom`` (its ``rom_checksum``, box, order, angles).

    Raises
    ------
    FlexredValueError
    """
    described = {
        "rom_checksum": rom.checksum(),
        "box": rom.box.to_dict(),
        "order": rom.order,
        "angle_names": list(rom.angle_names),
    }
    wrong = [key for key, value in described.items() if json.loads(json.dumps(value)) != manifest.get(key)]
    if wrong:
        raise FlexredValueError(
            f"{what}: manifest.json does not describe coefficients.nc beside it ({', '.join(wrong)} differ): the files "
            "do not belong together (edited or mixed from two exports); run flexred lpv again"
        )


def check_listed_file(path: Path, manifest: dict, what: str) -> None:
    if path.name not in manifest["sha256"]:
        raise FlexredValueError(f"{what} is not listed in the flexred lpv manifest beside it: a foreign file")
    if sha256_file(path) != manifest["sha256"][path.name]:
        raise FlexredValueError(
            f"{what} differs from the file flexred lpv wrote: its sha256 differs from manifest.json "
            "(damaged or altered)"
        )
