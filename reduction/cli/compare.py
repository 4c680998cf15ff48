"""``flexred compare``: every reduction method at every order on the report's examples.

Prints a table per case (Example 1, Example 2, the configuration sweep's worst case) with the
short- and long-horizon step-response errors, right-half-plane poles, whether the rigid-body
poles are kept and the certified long-horizon bound, then whether the issue-4 target is met
per report model; writes, with ``--csv``, a CSV and then a PNG (error against order). See
``docs/compare.md``.

The output paths are checked before any work (bad input: exit status 2); the files are written
before the table is printed, so ``flexred compare --csv r.csv | head`` still writes them, and a
closed pipe ends the printing quietly. Progress goes to stderr (tqdm), off with ``--quiet``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

from flexred.errors import FlexredValueError
from flexred.output import check_may_replace, check_output_file, record_written, write_failed


def _names(text: str, allowed, what: str) -> list[str]:
    names = [t.strip() for t in text.split(",") if t.strip()]
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise FlexredValueError(f"--{what}: got {text!r}; allowed: comma-separated names from {', '.join(allowed)}")
    return names


def _orders(text: str) -> list[int]:
    orders: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = (int(x) for x in part.split("-", 1))
                orders += list(range(lo, hi + 1))
            elif part:
                orders.append(int(part))
    except ValueError:
        raise FlexredValueError(f"--orders: got {text!r}; allowed: e.g. '1-9' or '2,4,7' (positive integers)") from None
    if not orders or min(orders) < 1:
        raise FlexredValueError(f"--orders: got {text!r}; allowed: positive integers, e.g. '1-9' or '2,4,7'")
    return sorted(set(orders))


def _add_arm_arguments(parser) -> None:
    """``--model`` (an own arm instead of the report's examples), the URDF options, ``--angle``, ``--shift`` and
    ``--horizons``."""
    parser.add_argument(
        "--model",
        default=None,
        metavar="FILE.py:NAME|FILE.nc|FILE.urdf",
        help="compare on the arm NAME defined in FILE.py, or saved in FILE.nc, instead of the report's examples (docs/own-arm.md)",
    )
    from flexred.reduction.cli.arm_option import add_urdf_arguments

    add_urdf_arguments(parser)  # --flexible, --urdf-tip, --urdf-joints for --model FILE.urdf
    parser.add_argument(
        "--angle", action="append", metavar="NAME=DEG", help="the arm's configuration [deg] (repeatable; others 0)"
    )
    parser.add_argument("--shift", type=float, default=None, help="shift a > 0 for --model [1/time unit of the arm]")
    parser.add_argument(
        "--horizons", default=None, metavar="SHORT,LONG", help="step horizons for --model [time unit of the arm]"
    )


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.studies import compare
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "compare",
        help=SUBCOMMANDS["compare"][1],
        description=(
            "Compare the report's shifted balanced truncation, its printed models, python-control's balred "
            "and flexred's structure-preserving methods order by order on Example 1, Example 2 and the "
            "worst configuration of the radial sweep."
        ),
    )
    parser.add_argument(
        "--examples",
        default="example1,example2,sweep",
        help="comma-separated cases: example1, example2, sweep (default: all)",
    )
    parser.add_argument("--orders", default=None, help="orders to run, e.g. '1-9' or '2,4' (default: 1 .. n-1)")
    parser.add_argument(
        "--methods",
        default=None,
        help="comma-separated methods (default: shifted_bt, printed, balred and every flexred method; "
        "lqg_bt on request)",
    )
    parser.add_argument("--csv", metavar="PATH", default=None, help="also write the rows as CSV to PATH")
    parser.add_argument(
        "--png",
        metavar="PATH",
        default="flexred_compare.png",
        help="figure: error against order per method (default: %(default)s)",
    )
    parser.add_argument("--no-png", action="store_true", help="do not draw the figure")
    parser.add_argument("--quiet", action="store_true", help="no progress bar on stderr")
    parser.add_argument("--no-bound", action="store_true", help="skip the certified bounds (faster)")
    parser.add_argument(
        "--gap",
        action="store_true",
        help="also measure the nu-gap between the full and every reduced model (slower: 0.5-5 s per row); "
        "ncf_bt's a-priori gap bound is always shown",
    )
    parser.add_argument(
        "--certified-shift",
        action="store_true",
        help="also run the report's method at the shift minimizing the certified long-horizon bound "
        "(method shifted_bt_cert; slower)",
    )
    parser.add_argument(
        "--own-grid",
        action="store_true",
        help="find the sweep case's worst configuration with a loop over the grid (shifted_bt and "
        "exact step samples per configuration) instead of reduction.sweep (a cross-check; slower)",
    )
    parser.add_argument(
        "--sweep-theta2",
        default=compare.SWEEP_THETA2,
        metavar="START:STOP:COUNT",
        help="θ2 grid [deg] searched for the sweep case (default %(default)s)",
    )
    parser.add_argument(
        "--sweep-theta3",
        default=compare.SWEEP_THETA3,
        metavar="START:STOP:COUNT",
        help="θ3 grid [deg] searched for the sweep case (default %(default)s)",
    )
    _add_arm_arguments(parser)
    parser.set_defaults(handler=run)
    return parser


def _print_quietly_on_broken_pipe(lines) -> None:
    """Print ``lines``; if the reader closed the pipe (``| head``), stop without a traceback."""
    try:
        for line in lines:
            print(line)
        sys.stdout.flush()
    except BrokenPipeError:
        # Python flushes stdout again at exit; point it at /dev/null so that flush cannot fail
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)


def _arm_comparison(args, methods, orders):
    from flexred.reduction.studies import compare
    from flexred.reduction.cli.arm_option import load_arm_reference, parse_angles, urdf_options

    arm = load_arm_reference(args.model, urdf_options(args))
    angles = parse_angles(args.angle)
    unknown = [n for n in angles if n not in arm.angle_names]
    if unknown:
        raise FlexredValueError(
            f"--angle names {unknown}, which are not angles of the arm {arm.name!r}; allowed: {list(arm.angle_names)}"
        )
    try:
        theta = {n: float(angles.get(n, 0.0)) for n in arm.angle_names}
    except ValueError:
        raise FlexredValueError(f"--angle values must be single angles [deg] for compare, got {angles}") from None
    if args.shift is None or args.horizons is None:
        raise FlexredValueError("--model needs --shift A and --horizons SHORT,LONG (in the arm's time unit)")
    try:
        horizons = tuple(float(x) for x in args.horizons.split(","))
    except ValueError:
        horizons = ()
    if len(horizons) != 2 or not all(h > 0 for h in horizons):
        raise FlexredValueError(f"--horizons {args.horizons!r} must be SHORT,LONG with two positive numbers")
    if not args.shift > 0:
        raise FlexredValueError(f"--shift {args.shift!r} must be > 0")
    case = compare.arm_case(arm, theta_deg=theta, shift=args.shift, horizons=horizons)
    methods = tuple(m for m in methods if m != "printed")
    case_orders = None if orders is None else [r for r in orders if 1 <= r < case.n_states]
    return [case], compare.compare_case(
        case, methods=methods, orders=case_orders, with_bound=not args.no_bound, with_gap=args.gap
    )


def run(args: argparse.Namespace) -> int:
    from flexred.reduction.studies import compare

    start = time.perf_counter()
    examples = _names(args.examples, compare.CASE_NAMES, "examples")
    methods = (
        compare.DEFAULT_METHODS
        if args.methods is None
        else tuple(_names(args.methods, compare.KNOWN_METHODS, "methods"))
    )
    if args.certified_shift and compare.CERTIFIED_SHIFT_METHOD not in methods:
        methods = (*methods, compare.CERTIFIED_SHIFT_METHOD)
    orders = None if args.orders is None else _orders(args.orders)
    png = None if args.no_png or not args.png else check_may_replace(check_output_file(args.png, "--png"), "--png")
    csv_path = None if args.csv is None else check_may_replace(check_output_file(args.csv, "--csv"), "--csv")
    if args.model is not None:
        cases, rows = _arm_comparison(args, methods, orders)
    else:
        cases, rows = compare.run_comparison(
            examples,
            methods=methods,
            orders=orders,
            with_bound=not args.no_bound,
            with_gap=args.gap,
            use_sweep_module=not args.own_grid,
            sweep_theta2=args.sweep_theta2,
            sweep_theta3=args.sweep_theta3,
            progress=not args.quiet,
        )
    written = []
    for option, path, write in (("--csv", csv_path, compare.write_csv), ("--png", png, compare.plot_comparison)):
        if path is None:
            continue
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            if option == "--csv":
                write(rows, path)
            else:
                write(cases, rows, path)
            record_written(path)
        except OSError as exc:
            print(write_failed("compare", option, path, exc), file=sys.stderr)
            return 1
        written.append(f"{'csv' if option == '--csv' else 'figure'}: {path}")
    _print_quietly_on_broken_pipe(
        [
            compare.format_table(cases, rows),
            compare.format_targets(compare.target_lines(rows)),
            *written,
            f"time: {time.perf_counter() - start:.1f} s",
        ]
    )
    return 0
