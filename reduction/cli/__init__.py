"""The ``flexred`` console command.

Each subcommand lives in its own module of this package and exposes two functions:

``register(subparsers) -> argparse.ArgumentParser``
    adds the subcommand's parser (with its help text and arguments) and sets
    ``set_defaults(handler=run)``;
``run(args) -> int``
    does the job and returns the process exit status.

Subcommand modules are imported only when needed, so ``flexred --help`` is fast and a
broken optional piece cannot take the whole command down.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from flexred.errors import FlexredError

#: subcommand name -> (module, one-line summary); order is the order shown by --help
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "sweep": ("flexred.reduction.cli.sweep", "reduce the manipulator model over a grid of joint angles (main job)"),
    "reproduce": (
        "flexred.reduction.cli.reproduce",
        "reproduce the report's Examples 1 and 2 (tables, models, figures)",
    ),
    "compare": ("flexred.reduction.cli.compare", "compare reduction methods order by order on the report's examples"),
    "closedloop": (
        "flexred.reduction.cli.closedloop",
        "close controllers designed on reduced models around the full model over a grid",
    ),
    "regen": (
        "flexred.reduction.cli.regen",
        "regenerate equations and compiled M(θ), K(θ) from the energy expressions",
    ),
    "lpv": (
        "flexred.reduction.cli.lpv",
        "one parametric reduced model over a box of angles, exported for MPC (casadi)",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    """Return the top-level argument parser with every subcommand registered."""
    parser = argparse.ArgumentParser(
        prog="flexred",
        description=(
            "Model and reduce flexible robot manipulators: derive configuration-dependent "
            "M(θ), K(θ) from energies, and build small, accurate linear models per configuration "
            "by (shifted) balanced truncation and structure-preserving reduction."
        ),
        epilog="Run 'flexred COMMAND --help' for the options of one command.",
    )
    from importlib.metadata import PackageNotFoundError, version

    try:
        pkg_version = version("flexred")
    except PackageNotFoundError:  # running from a source tree that is not installed
        pkg_version = "unknown"
    parser.add_argument("--version", action="version", version=f"flexred {pkg_version}")
    subparsers = parser.add_subparsers(title="commands", dest="command", metavar="COMMAND")
    for name, (module_name, summary) in SUBCOMMANDS.items():
        module = importlib.import_module(module_name)
        sub = module.register(subparsers)
        if sub.description is None:
            sub.description = summary
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``flexred`` console command; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "handler", None) is None:
        parser.print_help()
        return 2
    from flexred.output import noting_interrupts

    try:
        with noting_interrupts():
            if any(
                getattr(args, name, None)
                for name in ("flexible", "urdf_tip", "urdf_joints", "urdf_gravity", "no_foreshortening")
            ):
                from flexred.reduction.cli.arm_option import urdf_options

                urdf_options(args)  # before any work: malformed, or given without --model FILE.urdf
            return int(args.handler(args) or 0)
    except BrokenPipeError:  # the reader went away (``flexred ... | head``): stop quietly
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_FAILED
    except (FlexredError, OSError) as exc:
        status = exit_status(exc)
        print(f"flexred {args.command}: error: {one_line(exc)}", file=sys.stderr)
        return status
    except KeyboardInterrupt:
        print(f"flexred {args.command}: interrupted", file=sys.stderr)
        return 130


#: exit status of bad input (the command line or its files) and of work that failed
EXIT_BAD_INPUT = 2
EXIT_FAILED = 1


def exit_status(exc: BaseException) -> int:
    """The exit status for an error: 2 for bad input (FlexredValueError, FlexredTypeError), 1 for
    failed work (OSError: a file that cannot be written, a full disk; other FlexredErrors)."""
    if isinstance(exc, FlexredError) and isinstance(exc, (ValueError, TypeError)):
        return EXIT_BAD_INPUT
    return EXIT_FAILED


def one_line(exc: BaseException) -> str:
    """The message of an error on one line (an OSError says what and where)."""
    if isinstance(exc, OSError) and not isinstance(exc, FlexredError) and exc.strerror:
        where = f": {exc.filename}" if exc.filename else ""
        text = f"{exc.strerror}{where}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
