"""``flexred lpv``: one parametric reduced model over a box of joint angles, exported for MPC.

Writes into ``--out DIR``: ``rom_matrices.casadi``, ``rom_dynamics.casadi``,
``rom_discrete.casadi`` (sample time ``--sample-time``), ``manifest.json`` (hashes of the casadi
files), ``coefficients.nc`` (NetCDF) and ``coefficients.mat`` (MATLAB), ``report.json`` (order,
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
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from flexred.errors import FlexredValueError

MODELS = ("radial", "tangential", "coupled", "fe_arm")
OUTPUTS = ("rom_matrices.casadi", "rom_dynamics.casadi", "rom_discrete.casadi", "manifest.json", "coefficients.nc",
           "coefficients.mat", "report.json", "errors.png")


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "lpv", help=SUBCOMMANDS["lpv"][1],
        description=("Build one reduced model valid over a box of joint angles (consistent coordinates, matrices "
                     "smooth closed-form functions of θ), validate it at random held-out configurations beside "
                     "local reductions and element-wise interpolation, and export it as casadi Functions, NetCDF "
                     "and MATLAB coefficients. Angles in degrees. See docs/lpv.md."),
        epilog="example: flexred lpv --model radial --order 6 --angle theta3=0:180:19 --out radial-lpv",
    )
    parser.add_argument("--model", default="radial", choices=MODELS, help="manipulator model (default radial)")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--order", type=int, help="first-order states 2r (even, >= 2 x rigid modes)")
    group.add_argument("--tol", type=float, help="smallest order whose held-out relative H∞ error is <= TOL")
    parser.add_argument("--angle", action="append", required=True, metavar="NAME=START:STOP:COUNT",
                        help="an angle of the box [deg] and its grid of candidate samples (repeat per angle)")
    parser.add_argument("--elements", type=int, default=10,
                        help="fe_arm only: finite elements per link (n = 2 + 4 N coordinates; default 10)")
    parser.add_argument("--fix", action="append", metavar="NAME=DEG", help="value of another angle of the model (default 0)")
    parser.add_argument("--method", default="global", choices=("global", "aligned"),
                        help="global basis on the affine decomposition (default, exportable) or aligned local bases "
                             "interpolated on the matrix manifolds (validated only, not exportable)")
    parser.add_argument("--shift", type=float, default=0.2, help="shift a of the bases and of the error measure (default 0.2)")
    parser.add_argument("--sample-time", type=float, default=0.1, help="sample time of rom_discrete (default 0.1)")
    parser.add_argument("--n-validation", type=int, default=200, help="random validation configurations (default 200)")
    parser.add_argument("--horizon", type=float, default=40.0, help="horizon of the relative step error (default 40)")
    parser.add_argument("--out", default="flexred-lpv", help="output directory (default flexred-lpv)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(handler=run)
    return parser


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


def run(args: argparse.Namespace) -> int:
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.parametric import AngleBox, build_parametric, parse_angle_spec
    from flexred.reduction.parametric.build import model_for_box
    from flexred.reduction.parametric.export import discrete_error, export_casadi, load_export
    from flexred.reduction.parametric.figure import plot_errors

    from flexred.output import OutputLock, atomic_write_json, check_output_dir, remove_stale_temporaries
    from flexred.reduction.parametric.resources import check_lpv_resources

    t0 = time.perf_counter()
    spec = parse_angle_spec(args.angle)
    _check_options(args)
    fixed = _fixed(args.fix, tuple(spec))
    out = check_output_dir(args.out, "--out")  # read-only, a file, /proc: refused before any work
    check_lpv_resources(args.model, args.elements, {k: v[2] for k, v in spec.items()}, args.n_validation, args.order)
    out.mkdir(parents=True, exist_ok=True)
    with OutputLock(out, busy="another flexred lpv is writing into", advice="wait for it to finish, or choose another --out"):
        _check_outputs(out)
        for name in OUTPUTS:
            remove_stale_temporaries(out / name)  # of writers that were killed
        box = AngleBox.from_degrees(spec)
        params = {"n_elements": args.elements} if args.model == "fe_arm" else DEFAULT_NORMALIZED
        model = model_for_box(args.model, box, params, fixed=fixed)
        log = None if args.quiet else print
        built = build_parametric(model, box, order=args.order, tol=args.tol, shift=args.shift, method=args.method,
                                 n_validation=args.n_validation, horizon=args.horizon, progress=log)
        rom, report = built.rom, built.report
        summary = report.summary()
        summary.update({"model": args.model, "angles_deg": {k: list(v) for k, v in spec.items()}})
        if args.method == "global":
            # every file is written atomically and recorded at once; the manifest goes last (an
            # interrupted run leaves no manifest, never one that does not match the files)
            exp = export_casadi(rom, out, sample_time=args.sample_time, overwrite_ok=_may_write, record=True,
                                coefficients=True)
            theta = box.random(20, 99)
            summary["discrete"] = {"sample_time": args.sample_time, "method": "Taylor degree 10, scaling and squaring",
                                   "squarings": exp.squarings,
                                   "max_rel_error_vs_expm_zoh": discrete_error(rom, load_export(exp.files["rom_discrete"]),
                                                                               args.sample_time, theta)}
        else:
            summary["export"] = "none: the aligned/interpolated model is a lookup table, not closed form"
        summary["total_time_s"] = time.perf_counter() - t0
        atomic_write_json(out / "report.json", summary, record=True, indent=2)
        plot_errors(report, out / "errors.png", title=f"{args.model}: order {report.order}, method {report.method}",
                    record=True)
    if not args.quiet:
        print(f"order {report.order} ({args.method}): max validation error {summary['max_validation_error']:.3g} "
              f"(local {summary['max_local_error']:.3g}, element-wise {summary['max_elementwise_error']:.3g}), "
              f"build {summary['build_time_s']:.2f} s")
        print(f"wrote {out}/: " + ", ".join(n for n in OUTPUTS if (out / n).exists()))
    return 0
