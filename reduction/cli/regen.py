"""``flexred regen``: regenerate M(θ), K(θ) code from the energy expressions and say what changed.

For each model (``full13``, ``tangential``, ``radial``, ``coupled``): compute the hash of its
energies, compare it with the cache entry, and where the entry is missing, stale or corrupt
derive the model (:mod:`flexred.models.manipulator.symbolic`), generate the casadi and numpy code and
compile the C library (:mod:`flexred.codegen`). Prints one row per model with its status
(``new``/``changed``/``repaired``/``unchanged``/``rebuilt``), its hash (``old -> new`` when the
most recently used entry of the model was of another hash) and the time of each step.

The cache keeps one entry per hash, so entries of other variants (modified energies) stay;
``--prune`` deletes every entry of the listed models except the current one.

``--check`` only reports and exits with status 1 if any entry is not current.

sympy and codegen are imported only when the command runs (``reduction`` itself never
imports sympy).
"""

from __future__ import annotations

import argparse
import sys
import time

from flexred.errors import FlexredValueError

STEPS = ("hash", "derive", "casadi", "numpy", "compile", "verify")


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "regen",
        help=SUBCOMMANDS["regen"][1],
        description=(
            "Rebuild the generated M(θ), K(θ) functions (casadi SX, numpy, compiled C) of the manipulator "
            "models from their energy expressions, where the cache is missing, stale or corrupt, and say "
            "per model what changed and how long each step took."
        ),
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="only check: exit with status 1 if any cache entry is missing, stale or corrupt (writes nothing)",
    )
    parser.add_argument("--no-compile", action="store_true", help="do not build (or require) compiled C")
    parser.add_argument(
        "--cache-dir",
        metavar="DIR",
        default=None,
        help="cache directory (default: $FLEXRED_CACHE_DIR, else the user cache directory, e.g. ~/.cache/flexred)",
    )
    parser.add_argument(
        "--model",
        action="append",
        metavar="NAME",
        default=None,
        help="regenerate only this model (repeatable; default: all of full13, tangential, radial, coupled)",
    )
    parser.add_argument("--force", action="store_true", help="rebuild every artefact even if the cache is current")
    parser.add_argument(
        "--prune",
        action="store_true",
        help="afterwards delete the cache entries of other hashes (variants, older versions) of these models",
    )
    parser.set_defaults(handler=run)
    return parser


def _short(digest: str | None) -> str:
    return digest[:12] if digest else "-"


def _format_row(cells, widths) -> str:
    return "  ".join(str(c).ljust(w) for c, w in zip(cells, widths)).rstrip()


def run(args: argparse.Namespace) -> int:
    from flexred import codegen
    from flexred.codegen import cache
    from flexred.codegen.version import GENERATOR_VERSION

    names = args.model or list(codegen.MODEL_NAMES)
    if args.check and args.prune:
        raise FlexredValueError("--prune cannot be combined with --check (which writes nothing); give one of them")
    for name in names:
        if name not in codegen.MODEL_NAMES:
            raise FlexredValueError(f"--model {name!r} is not a model; allowed: {', '.join(codegen.MODEL_NAMES)}")
    from flexred.codegen.compiler import find_c_compiler

    root = cache.resolve_cache_dir(args.cache_dir)
    compiled = not args.no_compile
    problems = []
    if compiled and find_c_compiler() is None:
        compiled = False  # compiled C cannot be built here: neither build nor require it
        problems.append("compiled C unavailable: no C compiler found on PATH (looked for 'gcc' and 'cc')")
    print(f"cache {root} (generator {GENERATOR_VERSION}, casadi {cache.casadi.__version__})")
    header = ("model", "status", "source hash") + tuple(f"{s} [s]" for s in STEPS) + ("total [s]",)
    rows = []
    stale = []
    pruned = []
    start_all = time.perf_counter()
    for name in names:
        timings: dict[str, float] = {}
        start = time.perf_counter()
        current = codegen.source_hash(name, root, write=not args.check)
        timings["hash"] = time.perf_counter() - start
        previous = cache.read_latest(name, root)
        previous_hash = previous.source_hash if previous else None
        start = time.perf_counter()
        status = cache.entry_status(name, current, root, compiled=compiled)
        timings["verify"] = time.perf_counter() - start
        if args.check:
            if status != "unchanged":
                stale.append(name)
        elif status != "unchanged" or args.force:
            start = time.perf_counter()
            model = codegen.symbolic_model(name)
            timings["derive"] = time.perf_counter() - start
            if model.source_hash != current:  # a wrong memo of the hash: correct it, report the truth
                cache.remember_source_hash(name, model.source_hash, root)
                current = model.source_hash
            report = cache.ensure_entry(model, root, compile=compiled, force=args.force)
            for step in ("casadi", "numpy", "compile"):
                if step in report.timings:
                    timings[step] = report.timings[step]
            timings["verify"] += report.timings.get("verify", 0.0)
            status = report.status
            if report.compile_error:
                problems.append(f"{name}: compiled C unavailable: {report.compile_error}")
        else:
            cache.record_latest(name, current, root)  # a variant's entry was current: it is the latest now
        if args.prune:
            removed = cache.prune_entries(name, root, keep=(cache.cache_key(current),))
            if removed:
                pruned.append(f"pruned {name}: {len(removed)} other entr{'y' if len(removed) == 1 else 'ies'}")
        if previous_hash is None and status != "unchanged":
            hash_cell = f"-> {_short(current)}"
        elif previous_hash not in (None, current):
            hash_cell = f"{_short(previous_hash)} -> {_short(current)}"
        else:
            hash_cell = _short(current)
        cells = [name, status, hash_cell] + [f"{timings[s]:.3f}" if s in timings else "-" for s in STEPS]
        cells.append(f"{sum(timings.values()):.3f}")
        rows.append(cells)
    widths = [max(len(str(r[i])) for r in rows + [list(header)]) for i in range(len(header))]
    print(_format_row(header, widths))
    for cells in rows:
        print(_format_row(cells, widths))
    print(f"total {time.perf_counter() - start_all:.3f} s")
    for line in pruned:
        print(line)
    for problem in problems:
        print(f"flexred regen: warning: {problem}", file=sys.stderr)
    if args.check and stale:
        print(f"flexred regen: stale cache entries: {', '.join(stale)} (run 'flexred regen')", file=sys.stderr)
        return 1
    return 0
