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
import sys
from pathlib import Path

from flexred.models.errors import FlexredValueError

DEFAULT_DIR = "flexred-sweep"


def _parameter_assignments(items: list[str] | None) -> dict[str, float]:
    values: dict[str, float] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name:
            raise FlexredValueError(f"--param {item!r} must have the form NAME=VALUE")
        try:
            values[name.strip()] = float(text)
        except ValueError:
            raise FlexredValueError(f"--param {item!r}: VALUE must be a number, got {text!r}") from None
    return values


def _model_choice(names):
    def check(value: str) -> str:
        from flexred.reduction.cli.arm_option import is_arm_reference

        if value in names or is_arm_reference(value):
            return value
        raise argparse.ArgumentTypeError(f"invalid choice: {value!r} (choose from {', '.join(names)}, or FILE.py:NAME)")

    return check


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS
    from flexred.reduction.sweep import DEFAULT_CHUNK_SIZE, DEFAULT_METHOD, EXECUTOR_CHOICES, MODEL_NAMES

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
    parser.add_argument("--model", default="radial", type=_model_choice(MODEL_NAMES), metavar="{" + ",".join(MODEL_NAMES) + "} or FILE.py:NAME",
                        help="model to sweep (default: radial), or the arm NAME defined in the Python file FILE.py (docs/own-arm.md)")
    parser.add_argument("--angle", action="append", metavar="NAME=START:STOP:COUNT",
                        help="grid of any angle of the model [deg] (repeatable; --theta2, --theta3 are shorthands for the built-in models); "
                             "for an arm, NAME=ANGLE fixes an angle")
    parser.add_argument("--theta1", type=float, default=0.0, help="fixed base angle [deg] (default 0; no model depends on it)")
    parser.add_argument("--theta2", default="0:90:10", metavar="START:STOP:COUNT", help="θ2 grid [deg] (default 0:90:10)")
    parser.add_argument("--theta3", default="0:180:37", metavar="START:STOP:COUNT", help="θ3 grid [deg] (default 0:180:37)")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--order", type=int, default=None, help="reduced order (default: the largest the method accepts: states - 1, or states - 2 for the second-order methods)")
    group.add_argument("--tol", type=float, default=None, help="smallest order with bound 2·Σ truncated σ <= TOL")
    parser.add_argument("--shift", type=float, default=0.2, help="shift a > 0 [1/time unit of the model] (default 0.2)")
    parser.add_argument("--method", default=DEFAULT_METHOD,
                        help=f"reduction method of flexred.reduction.methods (default {DEFAULT_METHOD}, structure "
                             "preserving; the report's method: shifted_bt)")  # fmt: skip
    parser.add_argument("--dc-correction", action="store_true",
                        help="structure_bt, rigid_modal, rigid_shifted_bt: add the feedthrough D that restores the DC "
                             "gain of the flexible part (default off: the reduced model stays strictly proper)")  # fmt: skip
    parser.add_argument("--param", action="append", metavar="NAME=VALUE", help="override a model parameter (repeatable)")
    parser.add_argument("--horizon", type=float, default=5.0, help="step-response horizon [time unit of the model] of step_error (default 5)")
    parser.add_argument("--no-step-error", action="store_true", help="skip the step responses (step_error = NaN; faster)")
    parser.add_argument("--n-time", type=int, default=501, help="samples on [0, horizon] (default 501)")
    parser.add_argument("--certificate", action="store_true", help="also compute the certified step-error bound per configuration (slower)")
    parser.add_argument("--out", default=None, help=f"output NetCDF file (default {DEFAULT_DIR}/<model>.nc)")
    parser.add_argument("--plot", default=None, help="summary PNG (default: next to --out, same name .png)")
    parser.add_argument("--no-plot", action="store_true", help="do not write the summary PNG")
    parser.add_argument("--executor", default="auto", choices=EXECUTOR_CHOICES, help="auto (default), serial, processes, dask")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS", help="dask scheduler address (implies --executor dask)")
    parser.add_argument("--workers", type=int, default=None, help="worker processes for --executor processes (default: cores)")
    parser.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK_SIZE, help=argparse.SUPPRESS)
    parser.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    parser.set_defaults(handler=run)
    return parser


def _parameters(model_name: str, overrides: dict[str, float]):
    if not overrides:
        return None
    from flexred import codegen
    from flexred.codegen.evaluate import _as_mapping
    from flexred.reduction.sweep import _default_parameters

    model = codegen.load(model_name)
    defaults = _default_parameters(model)
    mapping = _as_mapping(defaults)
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


def _arm_sweep_arguments(args, overrides):
    """``(arm, grid, fixed, params)`` of ``--model FILE.py:NAME`` with ``--angle`` and ``--param``."""
    from flexred.reduction.cli.arm_option import load_arm_reference, parse_angles
    from flexred.reduction.sweep_grid import parse_axis

    arm = load_arm_reference(args.model)
    angles = parse_angles(args.angle)
    unknown = [n for n in angles if n not in arm.angle_names]
    if unknown:
        raise FlexredValueError(f"--angle names {unknown}, which are not angles of the arm {arm.name!r}; allowed: {list(arm.angle_names)}")
    grid = {n: v for n, v in angles.items() if parse_axis(v, n).degrees.size > 1 or ":" in v}
    fixed = {n: float(v) for n, v in angles.items() if n not in grid}
    if not grid:
        raise FlexredValueError(f"--model {args.model}: give at least one --angle NAME=START:STOP:COUNT (angles: {list(arm.angle_names)})")
    unknown = sorted(set(overrides) - set(arm.parameter_names))
    if unknown:
        raise FlexredValueError(f"--param names {unknown} are not parameters of the arm {arm.name!r}; known: {', '.join(arm.parameter_names)}")
    return arm, grid, fixed, (overrides or None)


def run(args: argparse.Namespace) -> int:
    from flexred.reduction.cli.arm_option import is_arm_reference, parse_angles
    from flexred.reduction.sweep import plot_summary, summary_lines, sweep

    overrides = _parameter_assignments(args.param)
    grid = fixed = None
    if is_arm_reference(args.model):
        model, grid, fixed, params = _arm_sweep_arguments(args, overrides)
        default_out = Path(DEFAULT_DIR) / f"{model.name}.nc"
    else:
        model, params = args.model, _parameters(args.model, overrides)
        angles = parse_angles(args.angle)
        unknown = [n for n in angles if n not in ("theta2", "theta3")]
        if unknown:
            raise FlexredValueError(f"--angle names {unknown}; the {args.model} model's grid angles are theta2, theta3 (--theta1 fixes theta1)")
        args.theta2 = angles.get("theta2", args.theta2)
        args.theta3 = angles.get("theta3", args.theta3)
        default_out = Path(DEFAULT_DIR) / f"{args.model}.nc"
    out = Path(args.out) if args.out else default_out
    existed = out.is_file()
    ds = sweep(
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
    plot = None
    if not args.no_plot:
        plot = plot_summary(ds, Path(args.plot) if args.plot else out.with_suffix(".png"))
    if not args.quiet:
        if existed:
            print(f"{out} already holds this sweep (same fingerprint); nothing recomputed")
        for line in summary_lines(ds):
            print(line)
        print(f"dataset: {out}" + (f"\nsummary figure: {plot}" if plot else ""))
    sys.stdout.flush()
    return 0
