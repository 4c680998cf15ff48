r"""Saved arms: an :class:`~flexred.models.arm.ArmModel` in one NetCDF-4 file, exactly, refused when damaged.

Used by :meth:`ArmModel.save <flexred.models.arm.ArmModel.save>` and
:meth:`ArmModel.load <flexred.models.arm.ArmModel.load>` (and ``--model FILE.nc`` of the CLI).

Layout (NetCDF-4, written with netCDF4):

* global attributes ``flexred_file = "flexred arm"``, ``format_version`` (1, or
  :data:`ARM_FILE_VERSION` for a gravity arm), ``content_sha256`` (the digest below), and, for
  reading, ``name``, ``source_hash`` and, for a gravity arm, ``gravity`` (the free-fall vector
  [m/s²]); these three must agree with the document;
* the string variable ``arm_document``: JSON with the names, units, damping, parameter defaults,
  the description, the arm's ``source_hash`` and, per matrix (``M``, ``K``, ``D``, ``C``,
  ``C_velocity``, ``C_acceleration``), its shape, its symbolic part and its affine coefficients
  as ``sympy.srepr`` text; floating-point numbers in JSON are written as ``float.hex`` (exact);
  version 2 adds, for an arm with gravity, the entry ``equilibrium``: the gravity vector, ``e*(θ)``
  and ``τ*(θ)`` as ``srepr`` text (:mod:`flexred.models.arm.saved_equilibrium`). Arms without
  gravity are written as version 1, unchanged, so an older flexred still reads them;
* float64 variables ``B`` (coordinate, input) and ``<matrix>_terms`` (term, row, column): the
  constant matrices of the affine terms, bit for bit.

``content_sha256`` is the SHA-256 of the format name, the version, the JSON text and every array
(name, shape, little-endian float64 bytes), recomputed on reading: a flipped byte, a truncated
file, an edited value or a wrong version is refused with a :class:`FlexredValueError` naming the
file. The expressions are rebuilt by :func:`flexred.models.srepr_text.expression_from_srepr`
(no ``eval``, no pickle) and must print back to the stored text; the rebuilt arm must have the
stored ``source_hash``. The digest detects damage, not tampering (anyone can recompute it).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from types import MappingProxyType

import numpy as np
import sympy as sp

from flexred.output import open_netcdf4_atomically
from flexred.models.arm.saved_equilibrium import equilibrium_entry, equilibrium_from_entry
from flexred.models.arm.spec import ArmUnits, Damping
from flexred.models.arm.terms import AffineMatrix
from flexred.errors import FlexredValueError
from flexred.models.srepr_text import expression_from_srepr

__all__ = [
    "ARM_FILE_KIND",
    "ARM_FILE_SUFFIX",
    "ARM_FILE_VERSION",
    "ARM_FILE_VERSIONS",
    "arm_content",
    "content_digest",
    "is_arm_file",
    "read_arm_fields",
    "write_arm_file",
]

#: value of the global attribute ``flexred_file`` of a saved arm
ARM_FILE_KIND = "flexred arm"
#: version of the layout (bump on any change of the document or the arrays); 2: the gravity equilibrium
ARM_FILE_VERSION = 2
#: the versions this flexred reads (1: arms without gravity, written as 1 still)
ARM_FILE_VERSIONS = (1, 2)
#: the file name suffix of saved arms (``--model FILE.nc``)
ARM_FILE_SUFFIX = ".nc"

_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
_MATRIX_LABELS = ("M", "K", "D", "C", "C_velocity", "C_acceleration")
#: global attributes written for reading (ncdump, is_arm_file users) that must agree with the document
_SHOWN_ATTRIBUTES = ("name", "source_hash", "gravity")


def _hex(value) -> str:
    return float(value).hex()


def _matrix_entry(X: AffineMatrix) -> dict:
    entry = {"shape": list(X.shape), "symbolic": None if X.symbolic is None else sp.srepr(X.symbolic),
             "coefficients": [sp.srepr(f) for f, _ in X.terms]}  # fmt: skip
    for text in ([entry["symbolic"]] if entry["symbolic"] else []) + entry["coefficients"]:
        expression_from_srepr(text)  # refuse now what could not be loaded later
    return entry


def arm_content(arm) -> tuple[dict, dict[str, np.ndarray]]:
    """The JSON document and the float64 arrays that :func:`write_arm_file` stores for ``arm``."""
    matrices = arm.matrices()
    arrays = {"B": np.ascontiguousarray(arm.B, dtype="<f8")}
    entries = {}
    for label, X in matrices.items():
        entries[label] = _matrix_entry(X)
        if X.terms:
            arrays[f"{label}_terms"] = np.ascontiguousarray(np.stack([Xk for _, Xk in X.terms]), dtype="<f8")
    defaults = arm.parameter_defaults
    damping = arm.damping
    document = {
        "name": arm.name, "description": arm.description, "source_hash": arm.source_hash,
        "angles": [sp.srepr(s) for s in arm.angles], "parameters": [sp.srepr(s) for s in arm.parameters],
        "parameter_defaults": None if defaults is None else {k: _hex(v) for k, v in defaults.items()},
        "coordinates": list(arm.coordinates), "inputs": list(arm.inputs), "outputs": list(arm.outputs),
        "units": arm.units.as_dict(), "matrices": entries,
        "damping": None if damping is None else {"kind": damping.kind, "alpha": _hex(damping.alpha),
                                                 "beta": _hex(damping.beta), "ratios": [_hex(z) for z in damping.ratios]},
    }  # fmt: skip
    if arm.equilibrium is not None:  # only then: the document of an arm without gravity is unchanged (version 1)
        document["equilibrium"] = equilibrium_entry(arm.equilibrium)
    return document, arrays


def content_digest(document_text: str, arrays: dict[str, np.ndarray], version: int = ARM_FILE_VERSION) -> str:
    """SHA-256 of the format, the ``version``, the JSON text and the arrays (name, shape, float64 bytes)."""
    h = hashlib.sha256(f"{ARM_FILE_KIND}\x00{version}\x00".encode() + document_text.encode("utf-8"))
    for name in sorted(arrays):
        array = np.ascontiguousarray(arrays[name], dtype="<f8")
        h.update(b"\x00" + name.encode() + repr(array.shape).encode() + array.tobytes())
    return h.hexdigest()


def is_arm_file(path) -> bool:
    """Whether ``path`` is a NetCDF file marked as a saved arm (its content is not checked)."""
    try:
        with open(path, "rb") as stream:
            if stream.read(len(_HDF5_SIGNATURE)) != _HDF5_SIGNATURE:
                return False
        import netCDF4

        with netCDF4.Dataset(path, "r") as ds:
            return getattr(ds, "flexred_file", None) == ARM_FILE_KIND
    except (OSError, RuntimeError, ValueError):
        return False


def _check_target(path: Path) -> None:
    if path.suffix != ARM_FILE_SUFFIX:
        raise FlexredValueError(
            f"save: path {str(path)!r} must end in {ARM_FILE_SUFFIX!r} (a saved arm is a NetCDF file)"
        )
    if not path.parent.is_dir() and str(path.parent):
        raise FlexredValueError(f"save: the directory {str(path.parent)!r} of {str(path)!r} does not exist")
    if path.exists() and not (path.is_file() and is_arm_file(path)):
        raise FlexredValueError(
            f"save: {str(path)!r} exists and is not a saved arm; flexred replaces only arm files it wrote "
            "(remove it or choose another path)"
        )


def write_arm_file(arm, path) -> Path:
    """Write ``arm`` to ``path`` (see the module docstring), through a temporary file and ``os.replace``.

    Raises
    ------
    FlexredValueError
        ``path`` does not end in ``.nc``, its directory does not exist, or it names an existing
        file that is not a saved arm (never overwritten); an expression that would not load back.
    """
    path = Path(os.fspath(path))
    _check_target(path)
    document, arrays = arm_content(arm)
    text = json.dumps(document, sort_keys=True, ensure_ascii=True)
    version = ARM_FILE_VERSION if arm.equilibrium is not None else 1
    digest = content_digest(text, arrays, version)
    extra = {} if arm.equilibrium is None else {"gravity": np.array(arm.equilibrium.gravity.vector, dtype="<f8")}

    # the output layer: unique temporary, atomic replace (a saved arm is recognised by its own marker
    # and digest, as a sweep dataset by its fingerprint, so it needs no entry in the record)
    with open_netcdf4_atomically(path, format="NETCDF4") as ds:
        ds.setncatts({"flexred_file": ARM_FILE_KIND, "format_version": np.int32(version),
                      "content_sha256": digest, "name": arm.name, "source_hash": arm.source_hash,
                      "title": f"flexred saved arm {arm.name}", **extra})  # fmt: skip
        ds.createVariable("arm_document", str, ())[...] = np.array(text, dtype=object)
        for name, array in arrays.items():
            dims = tuple(f"{name}_dim{k}" for k in range(array.ndim))
            for dim, size in zip(dims, array.shape):
                ds.createDimension(dim, size)
            ds.createVariable(name, "f8", dims)[...] = array
    return path


def _read_raw(path: Path) -> tuple[str, dict[str, np.ndarray], int, dict]:
    """The JSON text, the arrays, the format version and the attributes for reading of a saved arm, digest and
    version checked."""
    import netCDF4

    where = f"saved arm {str(path)!r}"
    if not path.is_file():
        raise FlexredValueError(f"{where}: the file does not exist")
    with open(path, "rb") as stream:
        if stream.read(len(_HDF5_SIGNATURE)) != _HDF5_SIGNATURE:
            raise FlexredValueError(
                f"{where}: not a flexred arm file (not a NetCDF-4 file); save arms with ArmModel.save"
            )
    try:
        with netCDF4.Dataset(path, "r") as ds:
            ds.set_auto_mask(False)
            kind = getattr(ds, "flexred_file", None)
            if kind != ARM_FILE_KIND:
                raise FlexredValueError(f"{where}: a NetCDF file but not a flexred arm file (flexred_file = {kind!r}, "
                                        f"not {ARM_FILE_KIND!r})")  # fmt: skip
            version = getattr(ds, "format_version", None)
            version = version.item() if isinstance(version, np.generic) else version
            if not isinstance(version, int) or version not in ARM_FILE_VERSIONS:
                raise FlexredValueError(f"{where}: format version {version!r}; this flexred reads versions "
                                        f"{', '.join(map(str, ARM_FILE_VERSIONS))} (re-save the arm from its source)")  # fmt: skip
            recorded = getattr(ds, "content_sha256", None)
            shown = {key: ds.getncattr(key) for key in _SHOWN_ATTRIBUTES if key in ds.ncattrs()}
            text = ds.variables["arm_document"][...]
            text = str(text.item() if isinstance(text, np.ndarray) else text)
            arrays = {
                name: np.array(var[...], dtype="<f8") for name, var in ds.variables.items() if name != "arm_document"
            }
    except FlexredValueError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise FlexredValueError(
            f"{where}: cannot be read ({type(exc).__name__}: {exc}); the file is damaged or truncated"
        ) from None
    actual = content_digest(text, arrays, version)
    if recorded != actual:
        raise FlexredValueError(f"{where}: content digest mismatch (recorded {str(recorded)[:16]}..., content "
                                f"{actual[:16]}...); the file was changed or damaged after flexred wrote it")  # fmt: skip
    return text, arrays, version, shown


def _check_shown_attributes(doc: dict, version: int, shown: dict) -> None:
    """The attributes for reading (``name``, ``source_hash``, ``gravity``) agree with the (digested) document."""
    entry = doc.get("equilibrium")
    if version == 1 and entry is not None:
        raise FlexredValueError("a version 1 file with an equilibrium entry (version 2 holds gravity arms)")
    expected = {"name": doc["name"], "source_hash": doc["source_hash"]}
    if entry is not None:
        expected["gravity"] = [float.fromhex(v) for v in entry["gravity"]]
    for key in _SHOWN_ATTRIBUTES:
        value = shown.get(key)
        value = np.asarray(value).tolist() if isinstance(value, np.ndarray) else value
        if value != expected.get(key):
            raise FlexredValueError(
                f"the attribute {key} = {value!r} differs from the arm's {expected.get(key)!r} in the document; "
                "the file was changed or damaged after flexred wrote it"
            )


def _symbol(text: str) -> sp.Symbol:
    value = expression_from_srepr(text)
    if not isinstance(value, sp.Symbol):
        raise FlexredValueError(f"{text!r} is not a symbol")
    return value


def _affine(label: str, entry: dict, arrays: dict) -> AffineMatrix:
    shape = tuple(int(v) for v in entry["shape"])
    symbolic = None if entry["symbolic"] is None else expression_from_srepr(entry["symbolic"])
    if symbolic is not None and not (isinstance(symbolic, sp.ImmutableMatrix) and symbolic.shape == shape):
        raise FlexredValueError(f"the symbolic part of {label} is not an immutable matrix of shape {shape}")
    coefficients = [expression_from_srepr(t) for t in entry["coefficients"]]
    stack = arrays.get(f"{label}_terms", np.zeros((0, *shape)))
    if stack.shape != (len(coefficients), *shape):
        raise FlexredValueError(
            f"{label}_terms has shape {stack.shape}; ({len(coefficients)}, {shape[0]}, {shape[1]}) expected"
        )
    terms = []
    for f, X in zip(coefficients, stack):
        X = np.array(X, dtype=float)
        X.setflags(write=False)
        terms.append((f, X))
    return AffineMatrix(shape, symbolic, tuple(terms))


def read_arm_fields(path) -> tuple[dict, str]:
    """The :class:`~flexred.models.arm.ArmModel` constructor arguments stored in ``path`` and the
    recorded ``source_hash`` (the caller builds the arm and compares its hash).

    Raises
    ------
    FlexredValueError
        No such file, not an arm file, a wrong format version, a digest mismatch (flipped byte,
        edited value), a damaged or truncated file, expressions that do not rebuild; each
        message names the file.
    """
    path = Path(os.fspath(path))
    where = f"saved arm {str(path)!r}"
    text, arrays, version, shown = _read_raw(path)
    try:
        doc = json.loads(text)
        _check_shown_attributes(doc, version, shown)
        B = np.array(arrays["B"], dtype=float)
        B.setflags(write=False)
        mats = {
            label: _affine(label, doc["matrices"][label], arrays)
            for label in _MATRIX_LABELS
            if label in doc["matrices"]
        }
        damping = doc["damping"]
        if damping is not None:
            damping = (Damping.rayleigh(float.fromhex(damping["alpha"]), float.fromhex(damping["beta"]))
                       if damping["kind"] == "rayleigh" else Damping.modal([float.fromhex(z) for z in damping["ratios"]]))  # fmt: skip
        defaults = doc["parameter_defaults"]
        units = doc["units"]
        entry = doc.get("equilibrium")
        equilibrium = None if entry is None else equilibrium_from_entry(entry, tuple(doc["inputs"]))
        fields = dict(
            name=doc["name"], M=mats["M"], K=mats["K"], D=mats.get("D"), B=B, C=mats["C"],
            angles=tuple(_symbol(t) for t in doc["angles"]),
            parameters=tuple(_symbol(t) for t in doc["parameters"]),
            parameter_defaults=None if defaults is None else MappingProxyType({k: float.fromhex(v) for k, v in defaults.items()}),
            coordinates=tuple(doc["coordinates"]), inputs=tuple(doc["inputs"]), outputs=tuple(doc["outputs"]),
            damping=damping, description=doc["description"],
            units=ArmUnits(time=units["time"], coordinates=tuple(units["coordinates"]), inputs=tuple(units["inputs"]),
                           outputs=tuple(units["outputs"]), parameters=units["parameters"]),
            C_velocity=mats.get("C_velocity"), C_acceleration=mats.get("C_acceleration"),
            equilibrium=equilibrium,
        )  # fmt: skip
        return fields, doc["source_hash"]
    except FlexredValueError as exc:
        raise FlexredValueError(f"{where}: {exc}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        raise FlexredValueError(f"{where}: not a valid arm document ({type(exc).__name__}: {exc})") from None
