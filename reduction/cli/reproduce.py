"""``flexred reproduce``: reproduce the report's Examples 1 and 2 (tables, models, figures).

Each example is a module ``flexred.reduction.studies.exampleN`` with ``reproduce(outdir) -> dict`` and
``format_text(result) -> str``. The modules are found at run time, so an example whose module is
not (yet) installed is reported as unavailable instead of breaking the command. The JSON keys are
documented in ``docs/reproduce.md``.

A module may also define ``reproduced(result) -> (bool, str)``: whether the computed numbers still
reproduce the report's printed ones, and a one-line summary. The command prints every comparison
and then exits with status 1 if any example no longer reproduces the print (for instance after an
edit of the energies), 0 if all do; bad ``--outdir`` / ``--json`` paths are refused before any
work (status 2), a failure while writing gives status 1.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import pkgutil
import re
import sys
from pathlib import Path
from typing import Any

from flexred.errors import FlexredError, FlexredValueError
from flexred.output import (
    atomic_write_text,
    check_may_replace,
    check_output_dir,
    check_output_file,
    record_written,
    write_failed,
)

#: Examples of the report; modules ``flexred.reduction.studies.<name>``.
KNOWN_EXAMPLES: tuple[str, ...] = ("example1", "example2")

DEFAULT_OUTDIR = "flexred-output"

_EXAMPLE_NAME = re.compile(r"^example\d+$")


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "reproduce",
        help=SUBCOMMANDS["reproduce"][1],
        description=(
            "Reproduce the examples of CMU-RI-TR-92-08: print the computed tables and reduced models "
            "beside the printed ones and write the figures. Without EXAMPLE, every available example runs."
        ),
    )
    parser.add_argument(
        "examples",
        nargs="*",
        metavar="EXAMPLE",
        help=f"which examples to run ({', '.join(KNOWN_EXAMPLES)}); default: all available",
    )
    parser.add_argument(
        "--outdir",
        type=Path,
        default=Path(DEFAULT_OUTDIR),
        help=f"directory for the figures (PNG), created if missing (default: {DEFAULT_OUTDIR}/)",
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="PATH",
        help='also write the numbers as JSON, {"example1": {...}, "example2": {...}} (written atomically)',
    )
    parser.set_defaults(handler=run)
    return parser


def known_examples() -> tuple[str, ...]:
    """The known example names plus any ``flexred.reduction.studies.exampleN`` module present, sorted."""
    import flexred.reduction.studies as package

    names = set(KNOWN_EXAMPLES)
    for info in pkgutil.iter_modules(package.__path__):
        if _EXAMPLE_NAME.match(info.name):
            names.add(info.name)
    return tuple(sorted(names, key=lambda name: int(name[len("example") :])))


def is_available(name: str) -> bool:
    """True if the module ``flexred.reduction.studies.<name>`` exists (it may still fail to import)."""
    return importlib.util.find_spec(f"flexred.reduction.studies.{name}") is not None


def load_example(name: str):
    """Import ``flexred.reduction.studies.<name>`` and check its interface.

    Raises
    ------
    FlexredValueError
        Unknown name, module missing, module failing to import, or without ``reproduce`` /
        ``format_text``.
    """
    names = known_examples()
    if name not in names:
        raise FlexredValueError(f"EXAMPLE must be one of {', '.join(names)}, got {name!r}")
    if not is_available(name):
        raise FlexredValueError(
            f"{name} is not available: module reduction/studies/{name}.py does not exist in this installation"
        )
    try:
        module = importlib.import_module(f"flexred.reduction.studies.{name}")
    except ImportError as exc:
        raise FlexredValueError(f"{name} is present but cannot be imported: {exc}") from exc
    for attribute in ("reproduce", "format_text"):
        if not callable(getattr(module, attribute, None)):
            raise FlexredValueError(f"flexred.reduction.studies.{name} has no function {attribute}()")
    return module


def _json_default(value: Any):
    import numpy as np

    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def write_json_atomically(path: Path, data: dict) -> None:
    """Write ``data`` as JSON to ``path`` via a temporary file in the same directory and ``os.replace``."""
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    atomic_write_text(path, json.dumps(data, indent=2, default=_json_default, allow_nan=False) + "\n")


def run(args: argparse.Namespace) -> int:
    requested = list(dict.fromkeys(args.examples))  # keep order, drop repeats
    explicit = bool(requested)
    if not explicit:
        requested = list(known_examples())
    names = known_examples()
    for name in requested:
        if name not in names:
            raise FlexredValueError(f"EXAMPLE must be one of {', '.join(names)}, got {name!r}")

    outdir = check_output_dir(args.outdir, "--outdir")
    if args.json is not None:
        check_may_replace(check_output_file(args.json, "--json"), "--json")
    figures = {}
    for name in requested:  # the figures each example will write, checked before any work
        if is_available(name):
            figure = getattr(load_example(name), "FIGURE_NAME", None)
            if figure is not None:
                figures[name] = check_may_replace(outdir / figure, "--outdir")

    results: dict[str, dict] = {}
    not_reproduced: list[str] = []
    status = 0
    for name in requested:
        if not explicit and not is_available(name):
            print(f"== {name}: not available (module reduction/studies/{name}.py does not exist); skipped ==\n")
            continue
        try:
            module = load_example(name)
        except FlexredError as exc:
            if explicit:
                raise
            print(f"flexred reproduce: error: {exc}", file=sys.stderr)
            status = 1
            continue
        try:
            result = module.reproduce(outdir)
        except FlexredError as exc:
            if explicit:
                raise
            print(f"flexred reproduce: error: {name}: {exc}", file=sys.stderr)
            status = 1
            continue
        except OSError as exc:  # e.g. the disk filled up while the figure was written
            print(write_failed("reproduce", "--outdir", outdir, exc), file=sys.stderr)
            return 1
        results[name] = result
        if name in figures and figures[name].exists():
            record_written(figures[name])
        print(f"== {name} ==")
        print(module.format_text(result))
        verdict = getattr(module, "reproduced", None)
        if callable(verdict):
            ok, summary = verdict(result)
            print(f"{name}: {'reproduces' if ok else 'does NOT reproduce'} the report's printed numbers ({summary})")
            if not ok:
                not_reproduced.append(f"{name} ({summary})")
        print()
    if not results:
        raise FlexredValueError("no example could be run")
    if args.json is not None:
        try:
            write_json_atomically(args.json, results)
            record_written(args.json)
        except OSError as exc:
            print(write_failed("reproduce", "--json", args.json, exc), file=sys.stderr)
            return 1
        print(f"JSON written to {args.json}")
    if not_reproduced:
        print(
            "flexred reproduce: error: the computed numbers no longer reproduce the report's printed ones: "
            + "; ".join(not_reproduced),
            file=sys.stderr,
        )
        return 1
    return status
