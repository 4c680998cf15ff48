"""``flexred sweep``: reduce a manipulator model over a grid of joint angles (the main job).

With no arguments it sweeps the report's radial model (Example 2) over a default grid,
``theta2 = 0:90:10``, ``theta3 = 0:180:37`` degrees, with the structure-preserving method
``structure_bt`` at order 6 (the largest it accepts) and shift 0.2, and writes
``flexred-sweep/radial.nc`` and ``flexred-sweep/radial.png`` (a few seconds).

Examples
--------
``flexred sweep --model radial --theta2 0:90:19 --theta3 0:180:37 --order 6 --shift 0.2 --out radial.nc``
``flexred sweep --method shifted_bt --order 7`` (the report's method)
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flexred.errors import FlexredValueError, SweepFailed

DEFAULT_DIR = "flexred-sweep"


def _parameter_assignments(items: list[str] | None) -> dict[str, float]:
    values: dict[str, float] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise FlexredValueError(f"--param {item!r} must have the form NAME=VALUE")
        if name.strip() in values:
            raise FlexredValueError(f"--param: {name.strip()!r} is given twice")
        try:
            values[name.strip()] = float(text)
        except ValueError:
            raise FlexredValueError(f"--param {item!r}: VALUE must be a number, got {text!r}") from None
        if not math.isfinite(values[name.strip()]):
            raise FlexredValueError(f"--param {item!r}: VALUE is non-finite; a finite number is required")
    return values


def _model_choice(names):
    def check(value: str) -> str:
        if value in names:  # a built-in model: the arms' modules (sympy) are not imported
            return value
        from flexred.reduction.cli.arm_option import is_arm_reference

        if is_arm_reference(value):
            return value
        raise argparse.ArgumentTypeError(
            f"invalid choice: {value!r} (choose from {', '.join(names)}, FILE.py:NAME or FILE.nc)"
        )

    return check


def _add_model_and_grid_arguments(parser, model_names) -> None:
    """``--model`` (one of ``model_names`` or a file), the URDF options and the angle grid (``--angle``, ``--theta1..3``)."""
    parser.add_argument(
        "--model",
        default="radial",
        type=_model_choice(model_names),
        metavar="{" + ",".join(model_names) + "}, FILE.py:NAME, FILE.nc or FILE.urdf",
        help="model to sweep (default: radial), the arm NAME defined in the Python file FILE.py, an arm saved by ArmModel.save (FILE.nc; docs/own-arm.md), or a URDF robot (FILE.urdf with --flexible; docs/urdf.md)",
    )
    from flexred.reduction.cli.arm_option import add_urdf_arguments

    add_urdf_arguments(parser)  # --flexible, --urdf-tip, --urdf-joints for --model FILE.urdf
    parser.add_argument(
        "--angle",
        action="append",
        metavar="NAME=START:STOP:COUNT",
        help="grid of any angle of the model [deg] (repeatable; --theta2, --theta3 are shorthands for the built-in models); "
        "for an arm, NAME=ANGLE fixes an angle",
    )
    parser.add_argument(
        "--theta1", type=float, default=0.0, help="fixed base angle [deg] (default 0; no model depends on it)"
    )
    parser.add_argument(
        "--theta2", default="0:90:10", metavar="START:STOP:COUNT", help="θ2 grid [deg] (default 0:90:10)"
    )
    parser.add_argument(
        "--theta3", default="0:180:37", metavar="START:STOP:COUNT", help="θ3 grid [deg] (default 0:180:37)"
    )


def _add_output_and_executor_arguments(parser, executor_choices, default_chunk_size) -> None:
    """The output files (``--out``, ``--plot``), the executor options and ``--quiet``."""
    parser.add_argument("--out", default=None, help=f"output NetCDF file (default {DEFAULT_DIR}/<model>.nc)")
    parser.add_argument("--plot", default=None, help="summary PNG (default: next to --out, same name .png)")
    parser.add_argument("--no-plot", action="store_true", help="do not write the summary PNG")
    parser.add_argument(
        "--executor", default="auto", choices=executor_choices, help="auto (default), serial, processes, dask"
    )
    parser.add_argument(
        "--scheduler", default=None, metavar="ADDRESS", help="dask scheduler address (implies --executor dask)"
    )
    parser.add_argument(
        "--workers", type=int, default=None, help="worker processes for --executor processes (default: cores)"
    )
    parser.add_argument("--chunk-size", type=int, default=default_chunk_size, help=argparse.SUPPRESS)
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS
    from flexred.reduction.sweep.api import DEFAULT_CHUNK_SIZE, DEFAULT_METHOD, EXECUTOR_CHOICES, MODEL_NAMES

    parser = subparsers.add_parser(
        "sweep",
        help=SUBCOMMANDS["sweep"][1],
        description=(
            "Evaluate M(θ), K(θ) of a manipulator model over a grid of joint angles, reduce every "
            "configuration by the structure-preserving method structure_bt (or --method, e.g. the report's "
            "shifted_bt), and write an xarray/NetCDF "
            "dataset. Angles are in degrees, START:STOP:COUNT. An interrupted sweep resumes when "
            "started again with the same command. See docs/sweep.md."
        ),
        epilog="example: flexred sweep --model radial --theta2 0:90:19 --theta3 0:180:37 --order 6 --shift 0.2 --out radial.nc",
    )
    _add_model_and_grid_arguments(parser, MODEL_NAMES)
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--order",
        type=int,
        default=None,
        help="reduced order (default: the largest the method accepts: states - 1, or states - 2 for the second-order methods)",
    )
    group.add_argument("--tol", type=float, default=None, help="smallest order with bound 2·Σ truncated σ <= TOL")
    parser.add_argument("--shift", type=float, default=0.2, help="shift a > 0 [1/time unit of the model] (default 0.2)")
    parser.add_argument("--method", default=DEFAULT_METHOD,
                        help=f"reduction method of flexred.reduction.reductors.methods (default {DEFAULT_METHOD}, structure "
                             "preserving; the report's method: shifted_bt)")  # fmt: skip
    parser.add_argument("--dc-correction", action="store_true",
                        help="structure_bt, rigid_modal, rigid_shifted_bt: add the feedthrough D that restores the DC "
                             "gain of the flexible part (default off: the reduced model stays strictly proper)")  # fmt: skip
    parser.add_argument(
        "--param", action="append", metavar="NAME=VALUE", help="override a model parameter (repeatable)"
    )
    parser.add_argument(
        "--horizon",
        type=float,
        default=5.0,
        help="step-response horizon [time unit of the model] of step_error (default 5)",
    )
    parser.add_argument(
        "--no-step-error", action="store_true", help="skip the step responses (step_error = NaN; faster)"
    )
    parser.add_argument("--n-time", type=int, default=501, help="samples on [0, horizon] (default 501)")
    parser.add_argument(
        "--certificate",
        action="store_true",
        help="also compute the certified step-error bound per configuration (slower)",
    )
    _add_output_and_executor_arguments(parser, EXECUTOR_CHOICES, DEFAULT_CHUNK_SIZE)
    from flexred.reduction.cli.damping_option import add_damping_options

    add_damping_options(parser)
    parser.set_defaults(handler=run)
    return parser


def _parameters(model_name: str, overrides: dict[str, float]):
    if not overrides:
        return None
    from flexred import codegen
    from flexred.codegen.evaluate import as_mapping

    model = codegen.load(model_name)
    defaults = model.default_parameters()
    mapping = as_mapping(defaults)
    if mapping is None:
        mapping = {name: getattr(defaults, name) for name in model.parameter_names}
    unknown = sorted(set(overrides) - set(model.parameter_names))
    if unknown:
        raise FlexredValueError(
            f"--param names {unknown} are not parameters of the {model_name} model; known: {', '.join(model.parameter_names)}"
        )
    values = {name: float(mapping[name]) for name in model.parameter_names}
    values.update(overrides)
    return values


def written_by_flexred(path: Path) -> bool:
    """Whether ``path`` is a file flexred wrote (recorded with its SHA-256 beside it,
    :func:`flexred.output.written_by_flexred`): only such a summary figure is replaced."""
    from flexred.output import written_by_flexred as recorded

    return recorded(path)


def _plot_path(args: argparse.Namespace, out: Path) -> Path | None:
    """The summary figure's path, checked before any work: a PNG, never the dataset, never a file
    this command did not write, in a directory that can hold it."""
    from flexred.output import check_record, check_writable_directory

    if args.no_plot:
        return None
    plot = Path(args.plot) if args.plot else out.with_suffix(".png")
    if plot.suffix.lower() != ".png":
        raise FlexredValueError(
            f"--plot {str(plot)!r}: the summary figure is a PNG; give a path ending in .png, or --no-plot"
        )
    if plot.is_dir():
        raise FlexredValueError(f"--plot {str(plot)!r} is a directory; give a file name ending in .png, or --no-plot")
    if plot.resolve() == out.resolve():
        raise FlexredValueError(
            f"the summary figure {str(plot)!r} would replace the dataset --out {str(out)!r}; give --out a name ending in "
            ".nc, or --plot OTHER.png, or --no-plot"
        )
    if plot.exists() and not written_by_flexred(plot):
        raise FlexredValueError(
            f"{str(plot)!r} exists and was not written by flexred sweep; it is left untouched: give --plot OTHER.png or "
            "--no-plot, or move the file away"
        )
    check_writable_directory(plot.parent if str(plot.parent) else Path("."), f"the summary figure {str(plot)!r}")
    check_record(plot.parent if str(plot.parent) else Path("."), "--plot")
    return plot


def _write_plot(ds, plot: Path) -> Path:
    """The summary figure into ``plot`` atomically, recorded as written by flexred."""
    from flexred.output import save_figure
    from flexred.reduction.sweep.summary import summary_figure

    return save_figure(summary_figure(ds), plot, dpi=110, record=True)


def _check_existing_output(out: Path) -> None:
    """Refuse, before any work, an ``--out`` that exists and is not a flexred sweep file (one line,
    in the language of the command line)."""
    from flexred.reduction.sweep.store import read_fingerprint

    if out.exists() and read_fingerprint(out) is None:
        raise FlexredValueError(
            f"--out {str(out)!r} exists and is not a flexred sweep file (a sweep writes a NetCDF file, e.g. --out "
            f"{out.with_suffix('.nc').name}); it is left untouched: give another --out, or move the file away"
        )


def _on_signal(partial: Path, bar: bool):
    """A handler for SIGINT and SIGTERM: one line saying how to resume, then exit at once
    (128 + signal number) — whatever the process is doing (workers die with it, temporary files
    are cleaned by the next run, finished chunks stay)."""
    import os
    import signal

    def handler(signum, frame):  # noqa: ARG001 - signal handler signature
        name = signal.Signals(signum).name
        text = (f"flexred sweep: interrupted ({name}); the finished chunks are kept in {partial}{os.sep}: run the same "
                "command again to resume")  # fmt: skip
        os.write(2, (("\n" if bar else "") + text + "\n").encode())
        os._exit(128 + signum)

    return handler


def _arm_sweep_arguments(args, overrides):
    """``(arm, grid, fixed, params)`` of ``--model FILE.py:NAME`` (or ``FILE.nc``) with ``--angle`` and ``--param``."""
    from flexred.reduction.cli.arm_option import load_arm_reference, parse_angles, urdf_options
    from flexred.reduction.sweep.spec import parse_axis

    arm = load_arm_reference(args.model, urdf_options(args))
    angles = parse_angles(args.angle)
    unknown = [n for n in angles if n not in arm.angle_names]
    if unknown:
        raise FlexredValueError(
            f"--angle names {unknown}, which are not angles of the arm {arm.name!r}; allowed: {list(arm.angle_names)}"
        )
    grid = {n: v for n, v in angles.items() if parse_axis(v, n).degrees.size > 1 or ":" in v}
    fixed = {n: float(v) for n, v in angles.items() if n not in grid}
    if not grid:
        raise FlexredValueError(
            f"--model {args.model}: give at least one --angle NAME=START:STOP:COUNT (angles: {list(arm.angle_names)})"
        )
    unknown = sorted(set(overrides) - set(arm.parameter_names))
    if unknown:
        raise FlexredValueError(
            f"--param names {unknown} are not parameters of the arm {arm.name!r}; known: {', '.join(arm.parameter_names)}"
        )
    return arm, grid, fixed, (overrides or None)


def _damped_builtin(args, model, grid, fixed, params):
    """``--modal-damping`` / ``--rayleigh``: the built-in model as the report's ArmModel with that damping,
    swept over the same grid (the arm path records the damping in the dataset's attributes)."""
    from flexred.reduction.cli.damping_option import damped_report_arm, damping_option

    damping = damping_option(args, model if isinstance(model, str) else f"{args.model} (an arm)")
    if damping is None:
        return model, grid, fixed, params
    arm = damped_report_arm(model, damping)
    overrides = _parameter_assignments(args.param)
    return arm, {"theta2": args.theta2, "theta3": args.theta3}, {"theta1": args.theta1}, (overrides or None)


def _check_angle_options(args: argparse.Namespace) -> None:
    """``--theta1``, ``--theta2``, ``--theta3`` checked in the command line's terms (finite degrees,
    well-formed grids) before any work; ``--angle`` is checked by :func:`parse_angles`."""
    from flexred.reduction.cli._options import angle_degrees
    from flexred.reduction.sweep.spec import parse_axis

    angle_degrees(args.theta1, "--theta1")
    for option in ("theta2", "theta3"):
        parse_axis(getattr(args, option), f"--{option}")


def _check_numeric_options(args: argparse.Namespace) -> None:
    """The numeric options in the command line's terms, before any work (the sweep's own checks
    name its Python arguments: ``n_time``, ``max_workers``)."""
    from flexred.reduction.cli._options import integer_at_least, positive_number

    if args.order is not None:
        integer_at_least(args.order, "--order", 1, "a reduced order")
    if args.tol is not None:
        positive_number(args.tol, "--tol", "a bound tolerance")
    positive_number(args.shift, "--shift", "a shift [1/time unit]")
    if not args.no_step_error:
        positive_number(args.horizon, "--horizon", "a step-response horizon")
    integer_at_least(args.n_time, "--n-time", 2, "a number of samples")
    if args.workers is not None:
        integer_at_least(args.workers, "--workers", 1, "a number of worker processes")
    integer_at_least(args.chunk_size, "--chunk-size", 1, "a chunk size")


def run(args: argparse.Namespace) -> int:
    import signal
    import threading

    from flexred.reduction.sweep.api import MODEL_NAMES, summary_lines, sweep
    from flexred.reduction.sweep.output import check_output_path
    from flexred.reduction.sweep.store import partial_dir_for

    overrides = _parameter_assignments(args.param)
    _check_angle_options(args)
    _check_numeric_options(args)
    # the arms' modules (models.arm.io imports sympy, 0.3 s) only for an arm or --angle
    if args.model not in MODEL_NAMES or args.angle:
        from flexred.reduction.cli.arm_option import is_arm_reference, parse_angles
    if args.model not in MODEL_NAMES and is_arm_reference(args.model):
        model, grid, fixed, params = _arm_sweep_arguments(args, overrides)
        name = model.name
    else:
        angles = parse_angles(args.angle) if args.angle else {}
        unknown = [n for n in angles if n not in ("theta2", "theta3")]
        if unknown:
            raise FlexredValueError(
                f"--angle names {unknown}; the {args.model} model's grid angles are theta2, theta3 (--theta1 fixes theta1)"
            )
        args.theta2 = angles.get("theta2", args.theta2)
        args.theta3 = angles.get("theta3", args.theta3)
        model, grid, fixed, params, name = args.model, None, None, _parameters(args.model, overrides), args.model
    model, grid, fixed, params = _damped_builtin(args, model, grid, fixed, params)
    out = Path(args.out) if args.out else Path(DEFAULT_DIR) / f"{name}.nc"
    check_output_path(out)
    _check_existing_output(out)
    plot = _plot_path(args, out)
    existed = out.is_file()
    previous = {}
    if threading.current_thread() is threading.main_thread():
        handler = _on_signal(partial_dir_for(out), bar=not args.quiet)
        previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        ds = _sweep(sweep, args, out, model, params, grid, fixed)
        total, failed = int(ds.status.size), int((ds.status.values != 0).sum())
        if failed == total:
            raise SweepFailed(
                f"every configuration failed ({failed} of {total}; {ds.attrs.get('status_meanings', '')}): "
                f"{ds.attrs.get('first_failure') or 'no reason recorded'}; the dataset is in {out}"
            )
        if plot is not None:
            _write_plot(ds, plot)
        if not args.quiet:
            if existed:
                print(f"{out} already holds this sweep (same fingerprint, content checked); nothing recomputed")
            for line in summary_lines(ds):
                print(line)
            if failed:
                print(f"first failure: {ds.attrs.get('first_failure', '')}")
            print(f"dataset: {out}" + (f"\nsummary figure: {plot}" if plot else ""))
        sys.stdout.flush()
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
    return 0


def _sweep(sweep, args: argparse.Namespace, out: Path, model, params, grid=None, fixed=None):
    return sweep(
        model,
        grid=grid,
        fixed=fixed,
        theta2=args.theta2,
        theta3=args.theta3,
        theta1=args.theta1,
        order=args.order,
        tol=args.tol,
        shift=args.shift,
        params=params,
        method=args.method,
        horizon=None if args.no_step_error else args.horizon,
        n_time=args.n_time,
        certificate=args.certificate,
        dc_correction=args.dc_correction,
        out=out,
        executor=args.executor,
        scheduler=args.scheduler,
        max_workers=args.workers,
        chunk_size=args.chunk_size,
        progress=not args.quiet,
    )
