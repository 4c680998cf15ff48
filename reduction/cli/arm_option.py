"""``--model FILE.py:NAME`` / ``--model FILE.nc`` / ``--model FILE.urdf`` and ``--angle NAME=...`` of the
``flexred`` subcommands (user-defined arms).

``FILE.py`` is a Python file that defines the arm: ``NAME`` is an
:class:`~flexred.models.arm.ArmModel`, or a function without arguments returning one (the file
is run on every call). ``FILE.nc`` is an arm saved by :meth:`ArmModel.save
<flexred.models.arm.ArmModel.save>`: read, digest checked, without running anything.
``FILE.urdf`` is a URDF robot (:meth:`ArmModel.from_urdf <flexred.models.arm.ArmModel.from_urdf>`),
with ``--flexible LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]]`` (repeatable), ``--urdf-tip LINK`` and
``--urdf-joints J1,J2`` (the free joints; the others are locked at 0).
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from pathlib import Path

from flexred.errors import FlexredTypeError, FlexredValueError

__all__ = [
    "add_urdf_arguments",
    "is_arm_reference",
    "load_arm_reference",
    "load_python_object",
    "parse_angles",
    "model_choice",
    "urdf_options",
]

#: ``--model FILE.urdf``: a URDF robot description
URDF_SUFFIX = ".urdf"


def model_choice(names):
    """An argparse ``type`` for ``--model``: one of the built-in ``names``, ``FILE.py:NAME`` or ``FILE.nc``."""
    import argparse

    def check(value: str) -> str:
        if value in names or is_arm_reference(value):
            return value
        raise argparse.ArgumentTypeError(
            f"invalid choice: {value!r} (choose from {', '.join(names)}, FILE.py:NAME, FILE.nc or FILE.urdf)"
        )

    return check


def is_arm_reference(text: str) -> bool:
    """Whether a ``--model`` value names a file (``FILE.py:NAME``, a saved arm ``FILE.nc``, a ``FILE.urdf``) rather than a built-in model."""
    if not isinstance(text, str):
        return False
    from flexred.models.arm.io import (
        ARM_FILE_SUFFIX,
    )  # (not at import: it loads sympy, which a plain sweep never needs)

    return (
        text.endswith(ARM_FILE_SUFFIX)
        or text.endswith(URDF_SUFFIX)
        or (":" in text and text.rsplit(":", 1)[0].endswith(".py"))
    )


def add_urdf_arguments(parser) -> None:
    """``--flexible``, ``--urdf-tip``, ``--urdf-joints``: how ``--model FILE.urdf`` makes its arm."""
    parser.add_argument(
        "--flexible",
        action="append",
        default=None,
        metavar="LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]]",
        help="with --model FILE.urdf: make LINK a flexible beam (EI [N m^2], mass per length [kg/m], "
        "number of assumed modes; optionally the out-of-plane EI [N m^2], the torsion GJ [N m^2] and "
        "polar inertia per length [kg m], an empty field left out); repeatable",
    )
    parser.add_argument(
        "--urdf-tip", default=None, metavar="LINK", help="with --model FILE.urdf: the last link of the chain"
    )
    parser.add_argument(
        "--urdf-joints",
        default=None,
        metavar="J1,J2,...",
        help="with --model FILE.urdf: the free joints (default all; the others are locked at 0)",
    )
    parser.add_argument(
        "--urdf-gravity",
        default=None,
        metavar="GX,GY,GZ",
        help="with --model FILE.urdf: the free-fall vector in the base frame [m/s^2], e.g. 0,0,-9.81 (default none)",
    )
    parser.add_argument(
        "--no-foreshortening",
        action="store_true",
        help="with --model FILE.urdf: the flexible links' deflection linear in their modes (no geometric stiffening); "
        "under --urdf-gravity the linear model needs it (with foreshortening e*(theta) has no exact form), the "
        "nonlinear plant of the closedloop slew keeps it",
    )


def urdf_options(args) -> dict:
    """``{"flexible": {link: (EI, mass_per_length, n_modes)}, "tip": ..., "joints": ...}`` from the parsed options.

    Raises
    ------
    FlexredValueError
        A ``--flexible`` that is not ``LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]]`` (numbers; an integer count)
        or names a link twice; any of the options without ``--model FILE.urdf``.
    """
    flexible_items = getattr(args, "flexible", None) or []
    tip, joints = getattr(args, "urdf_tip", None), getattr(args, "urdf_joints", None)
    gravity_text = getattr(args, "urdf_gravity", None)
    linear = bool(getattr(args, "no_foreshortening", False))
    if (flexible_items or tip or joints or gravity_text or linear) and not str(getattr(args, "model", "")).endswith(
        URDF_SUFFIX
    ):
        raise FlexredValueError(
            f"--flexible, --urdf-tip, --urdf-joints, --urdf-gravity and --no-foreshortening apply to --model FILE{URDF_SUFFIX} only "
            f"(got --model {getattr(args, 'model', None)!r})"
        )
    flexible = {}
    for item in flexible_items:
        link, sep, values = item.partition("=")
        parts = values.split(",")
        link = link.strip()
        try:
            if not sep or not link or len(parts) not in (3, 4, 6):
                raise ValueError
            spec = (float(parts[0]), float(parts[1]), int(parts[2]))
            if len(parts) > 3:  # the spatial fields EI_OUT[,GJ,IP]; an empty one is left out
                keys = ("EI_out", "GJ", "polar_inertia_per_length")
                spatial = {key: float(x) for key, x in zip(keys, parts[3:]) if x.strip()}
                spec = dict(zip(("EI", "mass_per_length", "n_modes"), spec), **spatial)
        except ValueError:
            raise FlexredValueError(
                f"--flexible {item!r} must have the form LINK=EI,MASS_PER_LENGTH,N_MODES[,EI_OUT[,GJ,IP]] "
                "(e.g. upper_arm_link=2e4,3.0,2 or upper_arm_link=2e4,3.0,2,1.5e4,1.2e4,4e-4)"
            ) from None
        if link in flexible:
            raise FlexredValueError(f"--flexible: the link {link!r} is given twice")
        flexible[link] = (
            spec
            if not linear
            else {"EI": spec[0], "mass_per_length": spec[1], "n_modes": spec[2], "foreshortening": False}
        )
    names = None if joints is None else tuple(j.strip() for j in joints.split(",") if j.strip())
    return {"flexible": flexible, "tip": tip, "joints": names, "gravity": _urdf_gravity(gravity_text)}


def _urdf_gravity(text):
    """``--urdf-gravity GX,GY,GZ`` [m/s²] as a tuple (None when not given), checked here, before any work, as
    ``from_urdf(gravity=)`` checks it (:func:`flexred.models.gravity.gravity_spec`)."""
    if text is None:
        return None
    parts = str(text).split(",")
    try:
        if len(parts) != 3:
            raise ValueError
        values = tuple(float(p) for p in parts)
    except ValueError:
        raise FlexredValueError(
            f"--urdf-gravity {text!r} must be three numbers GX,GY,GZ [m/s^2], the free-fall acceleration in the base "
            "frame (e.g. --urdf-gravity=0,0,-9.81 for a URDF whose z axis points up)"
        ) from None
    from flexred.models.gravity import gravity_spec

    gravity_spec(values)  # zero, NaN: refused here, before any work
    return values


def load_arm_reference(text: str, urdf: dict | None = None):
    """The arm ``NAME`` defined in ``FILE.py`` (``--model FILE.py:NAME``), saved in ``FILE.nc``, or made
    from ``FILE.urdf`` with the options ``urdf`` (:func:`urdf_options`).

    Raises
    ------
    FlexredValueError
        Malformed text, no such file, no such name, the file fails to run; a ``.nc`` file that
        is not a saved arm or is damaged (see :meth:`ArmModel.load <flexred.models.arm.ArmModel.load>`).
    FlexredTypeError
        ``NAME`` is not an ArmModel (nor a function returning one).
    """
    from flexred.models.arm.model import ArmModel
    from flexred.models.arm.io import ARM_FILE_SUFFIX

    if isinstance(text, str) and text.endswith(ARM_FILE_SUFFIX):
        try:
            return ArmModel.load(text)
        except (FlexredValueError, ImportError) as exc:
            raise FlexredValueError(f"--model {text!r}: {exc}") from None
    if isinstance(text, str) and text.endswith(URDF_SUFFIX):
        options = urdf or {}
        try:
            return ArmModel.from_urdf(
                text,
                flexible=options.get("flexible"),
                tip=options.get("tip"),
                joints=options.get("joints"),
                gravity=options.get("gravity"),
            )
        except (FlexredValueError, ImportError) as exc:
            raise FlexredValueError(f"--model {text!r}: {exc}") from None

    return load_python_object(
        text,
        "--model",
        ArmModel,
        "ArmModel",
        advice="FILE.py:NAME (a Python file and the name of the arm in it) or FILE.nc (a saved arm)",
    )


def load_python_object(text: str, option: str, cls: type, what: str, advice: str | None = None):
    """The object ``NAME`` of type ``cls`` defined in ``FILE.py`` (``option FILE.py:NAME``), or returned by
    the function ``NAME`` (called without arguments). The file is run as a module.

    Raises
    ------
    FlexredValueError
        Malformed text, no such file, no such name, the file fails to run.
    FlexredTypeError
        ``NAME`` is not a ``cls`` (nor a function returning one).
    """
    path_text, sep, name = str(text).rpartition(":")
    if not sep or not path_text.endswith(".py") or not name.isidentifier():
        raise FlexredValueError(
            f"{option} {text!r} must be {advice or f'FILE.py:NAME (a Python file and the name of the {what} in it)'}"
        )
    path = Path(path_text)
    if not path.is_file():
        raise FlexredValueError(f"{option} {text!r}: the file {str(path)!r} does not exist")
    # one run per file content in a process (--model and --plant may name the same file)
    digest = hashlib.sha256(str(path.resolve()).encode() + b"\x00" + path.read_bytes()).hexdigest()[:20]
    module_name = f"_flexred_user_arm_{digest}"
    module = sys.modules.get(module_name)
    if module is None:
        spec = importlib.util.spec_from_file_location(module_name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module  # dataclasses and pickling look the module up
        try:
            spec.loader.exec_module(module)
        except Exception as exc:  # noqa: BLE001 - any error of the user's file, reported with its type
            del sys.modules[module_name]
            raise FlexredValueError(
                f"{option} {text!r}: running {str(path)!r} failed: {type(exc).__name__}: {exc}"
            ) from exc
    if not hasattr(module, name):
        names = [k for k, v in vars(module).items() if isinstance(v, cls)]
        raise FlexredValueError(f"{option} {text!r}: {str(path)!r} defines no {name!r}; {what}s defined there: {names}")
    value = getattr(module, name)
    if callable(value) and not isinstance(value, cls):
        value = value()
    if not isinstance(value, cls):
        raise FlexredTypeError(
            f"{option} {text!r}: {name!r} is a {type(value).__name__}, not {'an' if what[0] in 'AEIOU' else 'a'} {what} "
            "(nor a function returning one)"
        )
    return value


def parse_angles(items: list[str] | None, option: str = "--angle") -> dict[str, str]:
    """``["q2=0:90:10", ...]`` -> ``{"q2": "0:90:10"}``.

    Each value is checked at once, in the command line's terms: a grid ``START:STOP:COUNT``
    (:func:`flexred.reduction.sweep.spec.parse_axis`) or one angle, in degrees, finite (the
    names are checked later, with the model).

    Raises
    ------
    FlexredValueError
        Not ``NAME=VALUE``, a name given twice, a malformed grid, NaN or infinity (the message
        names ``option`` and the angle).
    """
    from flexred.reduction.cli._options import angle_degrees
    from flexred.reduction.sweep.spec import parse_axis

    out: dict[str, str] = {}
    for item in items or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name or not value.strip():
            raise FlexredValueError(
                f"{option} {item!r} must have the form NAME=START:STOP:COUNT (degrees) or NAME=ANGLE"
            )
        if name in out:
            raise FlexredValueError(f"{option}: the angle {name!r} is given twice")
        value = value.strip()
        if ":" in value:
            parse_axis(value, f"{option} {name}")
        else:
            angle_degrees(value, f"{option} {name}")
        out[name] = value
    return out
