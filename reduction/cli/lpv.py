"""``flexred lpv``: one parametric reduced model over a box of joint angles, exported for MPC.

``--model`` is a built-in name or your own arm, ``FILE.py:NAME`` or ``FILE.nc``
(:mod:`flexred.reduction.cli.arm_option`), with ``--angle NAME=START:STOP:COUNT`` in the arm's
own angle names (``--angle NAME=DEG`` or ``--fix NAME=DEG`` fixes another angle) and its
damping: Rayleigh exactly, modal damping by an affine fit whose error is measured and reported,
refused above ``--damping-fit-tol`` (:mod:`flexred.codegen.affine_arm`).

Writes into ``--out DIR``: ``rom_matrices.casadi``, ``rom_dynamics.casadi``,
``rom_discrete.casadi`` (sample time ``--sample-time``), ``rom_projection.casadi`` and
``rom_lift.casadi`` (full state to reduced and back), for a gravity-loaded arm ``rom_equilibrium.casadi``
(``e*(θ)``, ``τ*(θ)``) and ``rom_deviation.casadi`` (a plant state onto the reduced deviation state), ``manifest.json`` (hashes of the files,
signal names and units, the projection with the full model's coordinate names), ``coefficients.nc`` (NetCDF) and ``coefficients.mat`` (MATLAB), ``report.json`` (order,
method, errors, build time) and ``errors.png``, all through :mod:`flexred.output`: checked before
any work (a read-only or unwritable DIR, and a build too large for the memory, are refused at
once), one ``flexred lpv`` at a time per DIR (a lock), every file written atomically under a unique
temporary name and recorded with its SHA-256 in ``DIR/.flexred-written.json`` as soon as it is in
place, ``manifest.json`` last. A file that exists in DIR and was not written by flexred is never
overwritten; rerunning after an interrupt needs no option.

Examples
--------
``flexred lpv --model radial --order 6 --angle theta3=0:180:19 --out radial-lpv``
``flexred lpv --model coupled --tol 0.5 --angle theta2=0:90:7 --angle theta3=0:180:13 --out coupled-lpv``
``flexred lpv --model my_arm.py:arm --order 6 --angle q2=0:90:7 --angle q1=0 --shift 5 --horizon 0.5 --out arm-lpv``
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from flexred.errors import FlexredValueError

MODELS = ("radial", "tangential", "coupled", "fe_arm")
OUTPUTS = (
    "rom_matrices.casadi",
    "rom_dynamics.casadi",
    "rom_discrete.casadi",
    "rom_projection.casadi",
    "rom_lift.casadi",
    "rom_equilibrium.casadi",
    "rom_deviation.casadi",
    "manifest.json",
    "coefficients.nc",
    "coefficients.mat",
    "report.json",
    "errors.png",
)


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "lpv",
        help=SUBCOMMANDS["lpv"][1],
        description=(
            "Build one reduced model valid over a box of joint angles (consistent coordinates, matrices "
            "smooth closed-form functions of θ), validate it at random held-out configurations beside "
            "local reductions and element-wise interpolation, and export it as casadi Functions, NetCDF "
            "and MATLAB coefficients. Angles in degrees. See docs/lpv.md."
        ),
        epilog="example: flexred lpv --model radial --order 6 --angle theta3=0:180:19 --out radial-lpv",
    )
    from flexred.reduction.cli.arm_option import model_choice

    parser.add_argument(
        "--model",
        default="radial",
        type=model_choice(MODELS),
        metavar="{" + ",".join(MODELS) + "}, FILE.py:NAME, FILE.nc or FILE.urdf",
        help="built-in model (default radial), the arm NAME defined in FILE.py, or an arm saved by "
        "ArmModel.save (FILE.nc; docs/own-arm.md)",
    )
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--order", type=int, help="first-order states 2r (even, >= 2 x rigid modes)")
    group.add_argument("--tol", type=float, help="smallest order whose held-out relative H∞ error is <= TOL")
    from flexred.reduction.cli.arm_option import add_urdf_arguments

    add_urdf_arguments(parser)  # --flexible, --urdf-tip, --urdf-joints for --model FILE.urdf
    parser.add_argument(
        "--angle",
        action="append",
        required=True,
        metavar="NAME=START:STOP:COUNT",
        help="an angle of the box [deg] and its grid of candidate samples (repeat per angle); "
        "for an arm, in its own angle names, and NAME=DEG fixes an angle",
    )
    _add_model_fit_arguments(parser)
    parser.add_argument(
        "--method",
        default="global",
        choices=("global", "aligned"),
        help="global basis on the affine decomposition (default, exportable) or aligned local bases "
        "interpolated on the matrix manifolds (validated only, not exportable)",
    )
    parser.add_argument(
        "--shift", type=float, default=0.2, help="shift a of the bases and of the error measure (default 0.2)"
    )
    parser.add_argument("--sample-time", type=float, default=0.1, help="sample time of rom_discrete (default 0.1)")
    parser.add_argument("--n-validation", type=int, default=200, help="random validation configurations (default 200)")
    parser.add_argument("--horizon", type=float, default=40.0, help="horizon of the relative step error (default 40)")
    parser.add_argument("--out", default="flexred-lpv", help="output directory (default flexred-lpv)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    from flexred.reduction.cli.damping_option import add_damping_options

    add_damping_options(parser)
    parser.set_defaults(handler=run)
    return parser


def _add_model_fit_arguments(parser: argparse.ArgumentParser) -> None:
    """The model's own settings: finite elements, fixed angles, and the tolerances of its damping and gravity fits."""
    from flexred.codegen.affine_arm import DAMPING_FIT_RTOL

    parser.add_argument(
        "--elements",
        type=int,
        default=10,
        help="fe_arm only: finite elements per link (n = 2 + 4 N coordinates; default 10)",
    )
    parser.add_argument(
        "--fix",
        "--fixed",
        dest="fix",
        action="append",
        metavar="NAME=DEG",
        help="value of another angle of the model (default 0)",
    )
    parser.add_argument(
        "--damping-fit-tol",
        type=float,
        default=DAMPING_FIT_RTOL,
        help="an arm with modal damping: largest accepted relative error max ||D_fit - D|| / ||D|| of "
        f"its affine fit over the box (default {DAMPING_FIT_RTOL:g}; docs/lpv.md)",
    )
    from flexred.reduction.parametric.gravity import GRAVITY_FIT_RTOL

    parser.add_argument(
        "--gravity-fit-tol",
        type=float,
        default=GRAVITY_FIT_RTOL,
        help="a gravity-loaded arm: largest accepted relative error of the affine fits of M, K, C (when its "
        f"equilibrium is rational in sin/cos) and of e*, tau* over the box (default {GRAVITY_FIT_RTOL:g}; docs/lpv.md)",
    )


def _check_outputs(directory: Path) -> None:
    """Refuse, before any work, outputs in ``directory`` that flexred did not write (or that
    changed since), and a ``.flexred-written.json`` there that is not flexred's record."""
    from flexred.output import check_record, written_by_flexred

    check_record(directory, "--out")
    foreign = [n for n in OUTPUTS if (directory / n).exists() and not written_by_flexred(directory / n)]
    if foreign:
        raise FlexredValueError(
            f"--out {str(directory)!r}: {foreign} exist and were not written by flexred lpv (or were changed "
            "since); refusing to overwrite them. Choose another --out or remove them."
        )


def _may_write(path: Path) -> bool:
    from flexred.output import written_by_flexred

    return not Path(path).exists() or written_by_flexred(path)


def _fixed(items, box_names=()) -> dict[str, float]:
    """``--fix NAME=DEG`` (repeatable) -> ``{name: radians}``: each angle finite, given once, not in the box."""
    import numpy as np

    from flexred.reduction.cli._options import angle_degrees

    out = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise FlexredValueError(f"--fix {item!r} must have the form NAME=DEG")
        if name in out:
            raise FlexredValueError(f"--fix: the angle {name!r} is given twice")
        if name in box_names:
            raise FlexredValueError(f"--fix {item!r}: {name} is an angle of the box (--angle); fix only other angles")
        out[name] = float(np.radians(angle_degrees(text.strip(), f"--fix {name}")))
    return out


def _check_options(args: argparse.Namespace) -> None:
    """The numeric options, before any work (the export's sample time used to be checked after the build)."""
    from flexred.reduction.cli._options import integer_at_least, positive_number

    if args.order is not None:
        integer_at_least(args.order, "--order", 2, "a number of first-order states")
    if args.tol is not None:
        positive_number(args.tol, "--tol", "a relative error tolerance")
    integer_at_least(args.elements, "--elements", 1, "a number of finite elements per link")
    positive_number(args.shift, "--shift", "a shift")
    positive_number(args.sample_time, "--sample-time", "a sample time")
    integer_at_least(args.n_validation, "--n-validation", 1, "a number of validation configurations")
    positive_number(args.horizon, "--horizon", "a horizon")
    positive_number(args.damping_fit_tol, "--damping-fit-tol", "a relative error")
    positive_number(args.gravity_fit_tol, "--gravity-fit-tol", "a relative error")


def _arm_box(args: argparse.Namespace):
    """``(arm, spec {name: (start, stop, count)} [deg], fixed {name: rad})`` of ``--model FILE.py:NAME|FILE.nc``."""
    import numpy as np

    from flexred.reduction.cli.arm_option import load_arm_reference, parse_angles, urdf_options
    from flexred.reduction.sweep.spec import parse_axis

    angles = parse_angles(args.angle)
    arm = load_arm_reference(args.model, urdf_options(args))
    unknown = [n for n in angles if n not in arm.angle_names]
    if unknown:
        raise FlexredValueError(
            f"--angle names {unknown} are not angles of the arm {arm.name!r}; allowed: {list(arm.angle_names)}"
        )
    spec = {}
    for name, value in angles.items():
        if ":" in value:
            deg = parse_axis(value, f"--angle {name}").degrees
            spec[name] = (float(deg[0]), float(deg[-1]), int(deg.size))
    if not spec:
        raise FlexredValueError(
            f"--model {args.model}: give at least one --angle NAME=START:STOP:COUNT (angles of the "
            f"arm {arm.name!r}: {list(arm.angle_names)})"
        )
    fixed = {n: float(np.radians(float(v))) for n, v in angles.items() if n not in spec}
    for name, value in _fixed(args.fix, tuple(spec)).items():
        if name not in arm.angle_names:
            raise FlexredValueError(
                f"--fix {name}: not an angle of the arm {arm.name!r}; allowed: {list(arm.angle_names)}"
            )
        if name in fixed:
            raise FlexredValueError(f"--fix {name}: the angle is fixed by --angle {name}= already")
        fixed[name] = value
    return arm, spec, fixed


def run(args: argparse.Namespace) -> int:
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.parametric import AngleBox, build_parametric, parse_angle_spec
    from flexred.reduction.parametric.build import model_for_box
    from flexred.reduction.parametric.figure import plot_errors

    from flexred.output import OutputLock, atomic_write_json, check_output_dir, remove_stale_temporaries
    from flexred.reduction.parametric.resources import check_lpv_resources

    from flexred.reduction.cli.arm_option import is_arm_reference

    from flexred.reduction.cli.damping_option import damped_report_arm, damping_option

    t0 = time.perf_counter()
    _check_options(args)
    damping = damping_option(args, f"{args.model} (an arm)" if is_arm_reference(args.model) else args.model)
    if is_arm_reference(args.model):
        arm, spec, fixed = _arm_box(args)
        name, size = arm.name, arm
    else:
        spec = parse_angle_spec(args.angle)
        fixed = _fixed(args.fix, tuple(spec))
        arm, name, size = None, args.model, args.model
        if damping is not None:  # the built-in model as the report's ArmModel with that damping
            arm = damped_report_arm(args.model, damping)
    out = check_output_dir(args.out, "--out")  # read-only, a file, /proc: refused before any work
    check_lpv_resources(size, args.elements, {k: v[2] for k, v in spec.items()}, args.n_validation, args.order)
    out.mkdir(parents=True, exist_ok=True)
    with OutputLock(
        out, busy="another flexred lpv is writing into", advice="wait for it to finish, or choose another --out"
    ):
        _check_outputs(out)
        for name in OUTPUTS:
            remove_stale_temporaries(out / name)  # of writers that were killed
        box = AngleBox.from_degrees(spec)
        if arm is not None:
            model = model_for_box(
                arm, box, fixed=fixed, damping_fit_tol=args.damping_fit_tol, gravity_fit_tol=args.gravity_fit_tol
            )
        else:
            params = {"n_elements": args.elements} if args.model == "fe_arm" else DEFAULT_NORMALIZED
            model = model_for_box(args.model, box, params, fixed=fixed)
        log = None if args.quiet else print
        built = build_parametric(
            model,
            box,
            order=args.order,
            tol=args.tol,
            shift=args.shift,
            method=args.method,
            n_validation=args.n_validation,
            horizon=args.horizon,
            progress=log,
        )
        rom, report = built.rom, built.report
        summary = _summary(args, report, rom, spec, damping, arm, fixed)
        summary.update(_exports(args, rom, box, out))
        summary["total_time_s"] = time.perf_counter() - t0
        atomic_write_json(out / "report.json", summary, record=True, indent=2)
        plot_errors(
            report, out / "errors.png", title=f"{name}: order {report.order}, method {report.method}", record=True
        )
    if not args.quiet:
        _print_result(args, report, rom, summary, out)
    return 0


def _summary(args, report, rom, spec, damping, arm, fixed) -> dict:
    """The report's summary with what the command line adds: the model, the box, the damping option, the arm."""
    from flexred.reduction.cli.damping_option import damping_record

    summary = report.summary()
    summary.update({"model": args.model, "angles_deg": {k: list(v) for k, v in spec.items()}})
    if damping is not None:
        summary["damping_option"] = damping_record(damping)
    if arm is not None:
        import numpy as np

        summary.update(
            {
                "arm": {"name": arm.name, "source_hash": arm.source_hash, "n": arm.n},
                "fixed_deg": {k: float(np.degrees(v)) for k, v in fixed.items()},
            }
        )
    if getattr(rom, "equilibrium", None) is not None:
        summary["linearized_about"] = rom.equilibrium.description()
    return summary


def _exports(args, rom, box, out) -> dict:
    """Write the global model's casadi, NetCDF and MATLAB files (the manifest last); their entries of the summary."""
    from flexred.reduction.parametric.export import discrete_error, export_casadi, load_export

    summary = {}
    if args.method == "global":
        # every file is written atomically and recorded at once; the manifest goes last (an
        # interrupted run leaves no manifest, never one that does not match the files)
        exp = export_casadi(
            rom, out, sample_time=args.sample_time, overwrite_ok=_may_write, record=True, coefficients=True
        )
        theta = box.random(20, 99)
        summary["discrete"] = {
            "sample_time": args.sample_time,
            "method": "Taylor degree 10, scaling and squaring",
            "squarings": exp.squarings,
            "max_rel_error_vs_expm_zoh": discrete_error(
                rom, load_export(exp.files["rom_discrete"]), args.sample_time, theta
            ),
        }
    else:
        summary["export"] = "none: the aligned/interpolated model is a lookup table, not closed form"
    return summary


def _print_result(args, report, rom, summary, out) -> None:
    """The closing lines on standard output: the order, the errors, the equilibrium, the files written."""
    print(
        f"order {report.order} ({args.method}): max validation error {summary['max_validation_error']:.3g} "
        f"(local {summary['max_local_error']:.3g}, element-wise {summary['max_elementwise_error']:.3g}), "
        f"build {summary['build_time_s']:.2f} s"
    )
    if getattr(rom, "equilibrium", None) is not None:
        print(f"the model is of the {rom.equilibrium.description()} (rom_equilibrium: e*, tau*)")
    print(f"wrote {out}/: " + ", ".join(n for n in OUTPUTS if (out / n).exists()))
