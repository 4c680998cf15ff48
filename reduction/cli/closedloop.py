"""``flexred closedloop``: controllers designed on reduced models, closed around the full model."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

from flexred.models.errors import FlexredValueError

MARK = "flexred closedloop"


def register(subparsers) -> argparse.ArgumentParser:
    from flexred.reduction.cli import SUBCOMMANDS

    parser = subparsers.add_parser(
        "closedloop",
        help=SUBCOMMANDS["closedloop"][1],
        description=(
            "At every configuration of a grid of one joint angle, reduce the full model, design a controller "
            "(LQG, discrete LQG, MPC or H-infinity loop shaping) on the reduced model and the optimal (d)LQG on the "
            "full model (the cost reference), close both around the full model, certify the design (nu-gap per "
            "configuration, stability for every frozen angle of the box), and write a JSON summary, a NetCDF file "
            "with the controllers, design models and certificates, and a PNG. See docs/control.md, docs/robust.md."
        ),
        epilog="example: flexred closedloop --model radial --method shifted_bt --order 7 --design lqg "
        "--angle theta3=0:180:181 --json out/closedloop.json",
    )
    parser.add_argument(
        "--model",
        default="radial",
        help="built-in model (default radial), your own arm FILE.py:NAME, a saved arm FILE.nc, or a URDF robot FILE.urdf",
    )
    from flexred.reduction.cli.arm_option import add_urdf_arguments

    add_urdf_arguments(parser)  # --flexible, --urdf-tip, --urdf-joints for --model FILE.urdf
    parser.add_argument(
        "--method",
        default=None,
        help="reduction method (default shifted_bt; ncf_bt with --design loopshape, which needs it)",
    )
    parser.add_argument("--order", type=int, default=7, help="reduced order (default 7)")
    parser.add_argument(
        "--orders",
        default=None,
        metavar="N,N,...",
        help="further reduced orders checked for stability at every configuration (the JSON's stable_orders)",
    )
    parser.add_argument(
        "--shift", type=float, default=0.2, help="reduction shift a [1/s] (default 0.2; lqg_bt uses --alpha)"
    )
    _add_design_arguments(parser)
    _add_feedback_arguments(parser)
    _add_grid_and_slew_arguments(parser)
    from flexred.reduction.cli.damping_option import add_damping_options

    add_damping_options(parser)
    parser.add_argument(
        "--json", required=True, metavar="PATH", help="JSON summary; the NetCDF and PNG are written beside it"
    )
    parser.add_argument(
        "--overwrite", action="store_true", help="replace outputs that an earlier flexred closedloop wrote"
    )
    parser.set_defaults(handler=run)
    return parser


def _add_design_arguments(parser: argparse.ArgumentParser) -> None:
    """The controller design and its margins: --design, loop-shaping weights, dlqg/MPC sampling, --alpha."""
    parser.add_argument(
        "--design",
        default="lqg",
        choices=("lqg", "dlqg", "mpc", "loopshape"),
        help="controller design (default lqg; loopshape: McFarlane-Glover H-infinity loop shaping on the "
        "ncf_bt-reduced shaped plant, see docs/robust.md)",
    )
    parser.add_argument(
        "--roll-off",
        type=float,
        default=8.0,
        metavar="W_B",
        help="loopshape: roll-off frequency of the weight on every torque [rad/time unit] (default 8)",
    )
    parser.add_argument(
        "--roll-off-order", type=int, default=2, choices=(1, 2), help="loopshape: roll-off order (default 2)"
    )
    parser.add_argument(
        "--shaping-gain",
        default="1.5",
        metavar="G | NAME=G,...",
        help="loopshape: gain of the torque weights, one for all or per torque name (default 1.5)",
    )
    parser.add_argument(
        "--gamma-factor",
        type=float,
        default=1.1,
        help="loopshape: gamma / gamma_min of the central controller, > 1 (default 1.1)",
    )
    parser.add_argument(
        "--box-depth", type=int, default=5, help="bisections of a grid cell in the box certificate (default 5)"
    )
    parser.add_argument("--dt", type=float, default=0.05, help="sample time [s] of dlqg and mpc (default 0.05)")
    parser.add_argument("--horizon", type=int, default=30, help="MPC horizon [samples] (default 30)")
    parser.add_argument("--u-max", type=float, default=2.0, help="MPC torque bound (default 2)")
    parser.add_argument(
        "--alpha", type=float, default=0.0, help="margin: prescribed degree of stability [1/s] (default 0)"
    )


def _add_feedback_arguments(parser: argparse.ArgumentParser) -> None:
    """The collocated servo, the sensors and the cost weights."""
    parser.add_argument(
        "--servo",
        default=None,
        metavar="KP,KD",
        help="close the collocated joint servo u = v - KP q_j - KD q_j' first (the margin; e.g. 1,3; default none)",
    )
    parser.add_argument(
        "--servo-joints",
        default=None,
        metavar="NAME,...",
        help="the joints the servo closes, by the model's coordinate names (default: every input)",
    )
    parser.add_argument(
        "--servo-rate-noise",
        default=None,
        metavar="N",
        help="noise intensity on the servo's rate measurement (default: the design's measurement noise)",
    )
    parser.add_argument(
        "--sensors",
        default=None,
        metavar="NAME,...",
        help="measured outputs, comma separated (default theta2,theta3; an arm: its outputs named like its angles)",
    )
    parser.add_argument(
        "--output-weights",
        default=None,
        metavar="NAME=W,...",
        help="weights of outputs in the cost (default: the built-in weights; an arm: 1 on every position output)",
    )


def _add_grid_and_slew_arguments(parser: argparse.ArgumentParser) -> None:
    """The swept angle, the fixed angles and the nonlinear slew."""
    parser.add_argument(
        "--angle",
        action="append",
        default=None,
        metavar="NAME=START:STOP:COUNT",
        help="swept angle [deg], in the model's angle names (once; default theta3=0:180:19 for the built-in models)",
    )
    parser.add_argument(
        "--fixed",
        default=None,
        metavar="T1,T2,T3 | NAME=DEG,...",
        help="angles not swept [deg]: one per angle, or NAME=DEG pairs (default 0,60,60; an arm: 0)",
    )
    parser.add_argument(
        "--plant",
        default=None,
        metavar="FILE.py:NAME",
        help="the nonlinear plant of your arm for the slew (a NonlinearPlant, or a function returning one)",
    )
    parser.add_argument(
        "--slew",
        default=None,
        metavar="START:TARGET",
        help="slew of the nonlinear plant along the swept angle [deg] (default: a 90-degree slew inside the grid, e.g. 30:120 for theta3=0:180)",
    )
    parser.add_argument(
        "--slew-ramp", type=float, default=10.0, help="duration of the minimum-jerk reference [s] (default 10)"
    )
    parser.add_argument("--slew-duration", type=float, default=25.0, help="simulated time [s] (default 25)")
    parser.add_argument("--no-slew", action="store_true", help="skip the nonlinear slew")


def _check_outputs(paths, overwrite: bool) -> None:
    """Refuse, before any work, an output that exists and was not written by flexred (recorded in
    ``.flexred-written.json`` with its SHA-256), or, without ``--overwrite``, one that was."""
    from flexred.output import check_output_file, check_record, written_by_flexred

    for path in paths:
        check_output_file(path, "--json")
        if path.exists():
            ours = written_by_flexred(path)
            if not (ours and overwrite):
                why = (
                    "pass --overwrite to replace it"
                    if ours
                    else "it was not written by flexred closedloop, or was changed since"
                )
                raise FlexredValueError(f"{path} exists; not overwritten ({why})")
    check_record(paths[0].parent if str(paths[0].parent) else Path("."), "--json")


DEFAULT_ANGLE = "theta3=0:180:19"
BUILTIN_ANGLES = ("theta1", "theta2", "theta3")


@dataclass(frozen=True)
class _Options:
    """The checked options of one ``flexred closedloop`` run, in the model's terms."""

    model: object  # a built-in name or an ArmModel
    angle_names: tuple[str, ...]
    axis: str
    values: str
    fixed: list[float]
    servo: object
    weights: object
    orders: tuple[int, ...]
    plant: object = None  # the arm's NonlinearPlant for the slew
    shaping: object = None  # loopshape: ShapingWeights
    damping: object = None  # a built-in model's Damping (--modal-damping, --rayleigh)

    @property
    def is_arm(self) -> bool:
        return not isinstance(self.model, str)

    @property
    def box(self) -> dict:
        """The angle box [deg] a slew must stay in: the radial model's for the built-in models, none for an arm."""
        from flexred.reduction.control.slew import RADIAL_ANGLE_BOX

        return {} if self.is_arm else dict(RADIAL_ANGLE_BOX)


def _checked_options(args: argparse.Namespace) -> _Options:
    """Every option checked before any work, in the command line's terms.

    Raises
    ------
    FlexredValueError
        A repeated ``--angle``, a malformed or non-finite angle, grid, ``--fixed`` or ``--slew``;
        an angle, sensor, output or servo joint the model does not have (the message lists the
        allowed names); ``--dt`` (used by every design: the slew runs the controller sampled at
        it), ``--u-max``, ``--slew-duration`` not finite and > 0; ``--order``, ``--orders``,
        ``--horizon`` < 1; ``--alpha``, ``--slew-ramp`` negative or not finite; ``--shift`` not
        finite and > 0; a bad ``--servo``; an arm's slew without ``--plant``; ``--modal-damping``
        with ``--rayleigh``, either negative or not finite, or given for an arm.
    """
    from flexred.reduction.cli._options import integer_at_least, nonnegative_number, one_option, positive_number
    from flexred.reduction.cli.arm_option import is_arm_reference, load_arm_reference, parse_angles, urdf_options

    model = load_arm_reference(args.model, urdf_options(args)) if is_arm_reference(args.model) else args.model
    names = BUILTIN_ANGLES if isinstance(model, str) else model.angle_names
    angle = one_option(args.angle, "--angle", DEFAULT_ANGLE if isinstance(model, str) else None)
    if angle is None:
        raise FlexredValueError(
            f"--angle is required for --model {args.model}: NAME=START:STOP:COUNT with NAME one of {', '.join(names)}"
        )
    if "=" not in angle:
        raise FlexredValueError(f"--angle must be NAME=START:STOP:COUNT, got {angle!r}")
    ((axis, values),) = parse_angles([angle]).items()  # the grid checked: form, finite, increasing
    if axis not in names:
        raise FlexredValueError(f"--angle {angle!r}: the swept angle must be one of {', '.join(names)}")
    fixed = _fixed(args.fixed, names, isinstance(model, str))
    positive_number(args.dt, "--dt", "a sample time [s]")
    integer_at_least(args.order, "--order", 1, "a reduced order")
    orders = (
        ()
        if args.orders is None
        else tuple(integer_at_least(p.strip(), "--orders", 1, "a reduced order") for p in str(args.orders).split(","))
    )
    integer_at_least(args.horizon, "--horizon", 1, "an MPC horizon [samples]")
    positive_number(args.u_max, "--u-max", "a torque bound")
    positive_number(args.shift, "--shift", "a shift [1/s]")
    nonnegative_number(args.alpha, "--alpha", "a margin [1/s]")
    nonnegative_number(args.slew_ramp, "--slew-ramp", "a ramp duration [s]")
    positive_number(args.slew_duration, "--slew-duration", "a simulated time [s]")
    from flexred.reduction.cli.damping_option import damping_option

    damping = damping_option(args, args.model if isinstance(model, str) else f"{args.model} (an arm)")
    weights = _weights(args, model)
    servo = _servo(args, model)
    integer_at_least(args.box_depth, "--box-depth", 0, "a number of bisections")
    shaping = _shaping(args, model) if args.design == "loopshape" else None
    options = _Options(
        model, tuple(names), axis, values, fixed, servo, weights, orders, damping=damping, shaping=shaping
    )
    if not args.no_slew:
        _check_slew(args.slew, axis, values, options.box)
        if options.is_arm:
            options = dataclasses.replace(options, plant=_plant(args, model))
    return options


def _shaping(args, model):
    """``ShapingWeights`` of ``--roll-off``, ``--roll-off-order``, ``--shaping-gain``, ``--gamma-factor`` (loopshape)."""
    from flexred.reduction.cli._options import positive_number
    from flexred.reduction.control.loopshape_grid import ShapingWeights

    if args.method != "ncf_bt":
        raise FlexredValueError(f"--design loopshape reduces the shaped plant by ncf_bt; got --method {args.method}")
    bandwidth = positive_number(args.roll_off, "--roll-off", "a roll-off frequency [rad/time unit]")
    factor = positive_number(args.gamma_factor, "--gamma-factor", "gamma / gamma_min")
    if factor <= 1:
        raise FlexredValueError(
            f"--gamma-factor {args.gamma_factor!r} must be > 1 (the central controller needs gamma > gamma_min)"
        )
    text, gains, gain = str(args.shaping_gain), {}, 1.5
    torques = _model_inputs(model)
    what = "a weight gain (a zero or negative weight makes the loop-shaping problem ill-posed)"
    if "=" in text:
        for item in text.split(","):
            name, sep, value = (part.strip() for part in item.partition("="))
            if not sep or name not in torques:
                raise FlexredValueError(
                    f"--shaping-gain {text!r}: {item.strip()!r} must be NAME=G with NAME one of {', '.join(torques)}"
                )
            gains[name] = positive_number(value, f"--shaping-gain {name}", what)
    else:
        gain = positive_number(text, "--shaping-gain", what)
    return ShapingWeights(bandwidth, gain, gains, args.roll_off_order, factor)


def _model_inputs(model) -> tuple[str, ...]:
    if not isinstance(model, str):
        return tuple(model.inputs)
    from flexred import codegen

    return tuple(codegen.load(model).inputs)


def _fixed(text, names, builtin: bool) -> list[float]:
    """``--fixed``: one angle per model angle (``0,60,60``) or ``NAME=DEG`` pairs; default 0,60,60 / zeros."""
    from flexred.reduction.cli._options import angle_degrees, angle_list

    if text is None:
        return [0.0, 60.0, 60.0] if builtin else [0.0] * len(names)
    if "=" not in text:
        return angle_list(text, "--fixed", len(names), list(names))
    fixed = [0.0, 60.0, 60.0] if builtin else [0.0] * len(names)
    for item in text.split(","):
        name, sep, value = (part.strip() for part in item.partition("="))
        if not sep or name not in names:
            raise FlexredValueError(
                f"--fixed {text!r}: {item.strip()!r} must be NAME=DEG with NAME one of {', '.join(names)}"
            )
        fixed[list(names).index(name)] = angle_degrees(value, f"--fixed {name}")
    return fixed


def _model_outputs(model) -> tuple[str, ...]:
    if not isinstance(model, str):
        return tuple(model.outputs)
    from flexred import codegen

    return tuple(codegen.load(model).outputs)


def _weights(args, model):
    """``LQGWeights`` from ``--sensors``, ``--output-weights``, ``--alpha``, the names checked against the model's outputs."""
    from flexred.reduction.cli._options import nonnegative_number
    from flexred.reduction.control.design import LQGWeights
    from flexred.reduction.control.grid import default_weights

    base = LQGWeights() if isinstance(model, str) else None
    outputs = _model_outputs(model)
    if args.sensors is not None:
        sensors = tuple(s.strip() for s in args.sensors.split(",") if s.strip())
        if not sensors:
            raise FlexredValueError(f"--sensors {args.sensors!r} names no output; give e.g. {','.join(outputs[:2])}")
    elif base is not None:
        sensors = base.sensors
    else:
        try:
            sensors = default_weights(model).sensors
        except FlexredValueError:
            raise FlexredValueError(
                f"--sensors is required for --model {args.model}: outputs of the arm: {', '.join(outputs)}"
            ) from None
    for name in sensors:
        if name not in outputs:
            raise FlexredValueError(
                f"--sensors {args.sensors!r}: {name!r} is not an output of the model; allowed: {', '.join(outputs)}"
            )
    if args.output_weights is not None:
        output_weights = {}
        for item in args.output_weights.split(","):
            name, sep, value = (part.strip() for part in item.partition("="))
            if not sep or name not in outputs:
                raise FlexredValueError(
                    f"--output-weights {args.output_weights!r}: {item.strip()!r} must be NAME=W with NAME one of {', '.join(outputs)}"
                )
            output_weights[name] = nonnegative_number(value, f"--output-weights {name}", "a weight")
    elif base is not None:
        output_weights = base.output_weights
    else:
        output_weights = {name: 1.0 for name in outputs[: model.C.shape[0]]}
    return LQGWeights(sensors=sensors, output_weights=output_weights, alpha=args.alpha)


def _servo(args, model):
    """``JointServo`` from ``--servo``, ``--servo-joints``, ``--servo-rate-noise`` (joints checked against the model)."""
    import numpy as np

    from flexred.reduction.cli._options import nonnegative_number, positive_number
    from flexred.reduction.control.design import JointServo

    if args.servo is None:
        for option, value in (("--servo-joints", args.servo_joints), ("--servo-rate-noise", args.servo_rate_noise)):
            if value is not None:
                raise FlexredValueError(f"{option} {value!r} is given without --servo KP,KD")
        return None
    parts = args.servo.split(",")
    if len(parts) != 2:
        raise FlexredValueError(f"--servo must be KP,KD (two numbers), got {args.servo!r}")
    kp = nonnegative_number(parts[0], "--servo KP", "a gain")
    kd = positive_number(parts[1], "--servo KD", "a rate gain (the rate loop damps the flexible modes)")
    joints = None
    if args.servo_joints is not None:
        from flexred.reduction.control.grid import grid_model

        joints = tuple(j.strip() for j in args.servo_joints.split(",") if j.strip())
        source = grid_model(model, None)
        sample = source.at(np.array(source.default_fixed_deg))  # the coordinates and B of the model
        B = np.asarray(sample.B)
        allowed = [c for i, c in enumerate(sample.coordinates) if np.any(B[i] != 0)]
        bad = [j for j in joints if j not in allowed]
        if bad or not joints:
            raise FlexredValueError(
                f"--servo-joints {args.servo_joints!r}: {bad[0] if bad else ''!r} is not a joint an input acts on; allowed: {', '.join(allowed)}"
            )
    noise = (
        None
        if args.servo_rate_noise is None
        else nonnegative_number(args.servo_rate_noise, "--servo-rate-noise", "a noise intensity")
    )
    return JointServo(kp, kd, joints, noise)


def _plant(args, model=None):
    """The arm's nonlinear plant (``--plant FILE.py:NAME``), required for its slew (a ``--model FILE.urdf``: by
    default the URDF's own, :func:`flexred.models.urdf_plant.urdf_plant`)."""
    from flexred.models.nonlinear import NonlinearPlant
    from flexred.reduction.cli.arm_option import URDF_SUFFIX, load_python_object

    if args.plant is None and str(args.model).endswith(URDF_SUFFIX):
        from flexred.reduction.cli.urdf_plant_option import urdf_shortcut_plant

        return urdf_shortcut_plant(args, model)
    if args.plant is None:
        raise FlexredValueError(
            f"the nonlinear slew of --model {args.model} needs the arm's nonlinear plant: give --plant FILE.py:NAME "
            "(e.g. nonlinear_plant_from_arm_energies(...) with the arm's damping), or --no-slew"
        )
    return load_python_object(args.plant, "--plant", NonlinearPlant, "NonlinearPlant")


def _check_slew(slew: str | None, axis: str, values: str, box: dict) -> None:
    """``--slew START:TARGET`` (or the default 90-degree slew) inside the grid and the model's angle box."""
    from flexred.reduction.cli._options import angle_degrees
    from flexred.reduction.sweep.spec import parse_axis

    grid = parse_axis(values, f"--angle {axis}").degrees
    lo, hi = float(grid.min()), float(grid.max())
    box_lo, box_hi = box.get(axis, (-math.inf, math.inf))
    allowed = (max(lo, box_lo), min(hi, box_hi))
    if slew is None:
        if hi - lo < 90:
            raise FlexredValueError(
                f"the grid {axis}={lo:g}..{hi:g} deg is shorter than a 90-degree slew; give --slew START:TARGET"
            )
        start = lo + (hi - lo - 90) / 2
        points, what = (start, start + 90), f"the default slew {start:g}:{start + 90:g} (the middle of the grid)"
    else:
        parts = slew.split(":")
        if len(parts) != 2:
            raise FlexredValueError(f"--slew must be START:TARGET [deg], got {slew!r}")
        points = tuple(angle_degrees(text, f"--slew {label}") for label, text in zip(("START", "TARGET"), parts))
        what = f"--slew {slew}"
    if not all(allowed[0] - 1e-9 <= v <= allowed[1] + 1e-9 for v in points):
        raise FlexredValueError(
            f"{what} [deg] leaves {allowed[0]:g}..{allowed[1]:g} deg, where {axis} must stay (the grid --angle and "
            f"the model's angle box {box_lo:g}..{box_hi:g} deg, where the controllers are checked); give --slew "
            "START:TARGET inside it, or --no-slew"
        )


def _finite(x):
    return float(x) if math.isfinite(x) else None


def _text(x) -> str:
    return "not computed" if x is None else format(x, ".3g")


def _certificates(grid, options: _Options, depth: int):
    """The per-configuration and box certificates of the grid (:mod:`flexred.reduction.control.certify_grid`)."""
    from flexred.reduction.control.certify_grid import grid_certificates
    from flexred.reduction.control.design import servoed
    from flexred.reduction.control.grid import grid_model

    source = grid_model(options.model, None, options.damping)
    full = [source.at(c.angles_deg) for c in grid.configurations]
    if grid.servo is not None:
        full = [servoed(m, grid.servo) for m in full]
    index = options.angle_names.index(options.axis)
    fixed = {name: float(options.fixed[i]) for i, name in enumerate(options.angle_names) if i != index}
    return grid_certificates(grid, options.model, fixed, full, max_depth=depth)


def _certificate_variables(grid, certificates):
    """The function that adds the damping, the certificates (per configuration) and the shaping to the NetCDF."""
    import numpy as np

    from flexred.reduction.cli.damping_option import damping_record, damping_text

    def amend(ds) -> None:
        ds.attrs["damping"] = damping_text(grid.damping)
        ds.attrs["damping_json"] = json.dumps(damping_record(grid.damping))
        ds["stability_margin"] = (("configuration",), certificates.stability_margin)
        ds["nu_gap"] = (("configuration",), certificates.nu_gap)
        ds["nu_gap_frequency"] = (("configuration",), certificates.nu_gap_frequency)
        ds["nu_gap_certified"] = (("configuration",), certificates.certified.astype("i1"))
        ds["stability_margin"].attrs["description"] = f"b(G_r, K) {certificates.on}"
        ds["nu_gap"].attrs["description"] = "delta_nu(G, G_r) of the same pair (Vinnicombe's nu-gap)"
        ds["nu_gap_frequency"].attrs["units"] = "rad per time unit of the model"
        if grid.design == "loopshape":
            ds["ncf_gap_bound"] = (("configuration",), np.array([c.gap_bound for c in grid.configurations]))
            ds.attrs["shaping"] = json.dumps(grid.shaping.as_dict())
        ds.attrs["certificate"] = json.dumps(certificates.summary())

    return amend


def _write_outputs(
    args, grid, slew, slew_summary, json_path: Path, nc_path: Path, png_path: Path, certificates
) -> dict:
    """Write the NetCDF, the PNG and then the JSON summary (each atomically, recorded as flexred's)."""
    from flexred.output import atomic_write_json, record_written
    from flexred.reduction.cli.damping_option import damping_record
    from flexred.reduction.control.figure import plot_closed_loop
    from flexred.reduction.control.store import write_controllers

    write_controllers(
        grid,
        nc_path,
        overwrite=True,
        written_by=MARK,
        record=True,  # the outputs checked before
        amend=_certificate_variables(grid, certificates),
    )
    plot_closed_loop(grid, png_path, slew, software=MARK)
    record_written(png_path)
    summary = grid.summary()
    summary.update(
        {
            "written_by": MARK,
            "controllers": nc_path.name,
            "figure": png_path.name,
            "nonlinear_slew": slew_summary,
            "damping": damping_record(grid.damping),
            "certificate": certificates.summary(),
            "certified_fraction": certificates.summary()["certified_fraction"],
            "min_stability_margin": certificates.summary()["min_stability_margin"],
            "max_nu_gap": certificates.summary()["max_nu_gap"],
            "certified_without_servo": (
                grid.servo is None and certificates.box is not None and certificates.box.certified_fraction == 1.0
            ),
            "cost_reference": (
                "the optimal design for the cost on the full model: the LQG with the same weights and no "
                "margin (alpha = 0)"
                if grid.dt is None
                else f"the discrete LQG with the same weights, no margin, at the same sample time dt = {grid.dt:g}"
            ),
            "cost": {
                "max": _finite(max(c.loop.cost for c in grid.configurations)),
                "optimal_full_max": _finite(max(c.full_loop.cost for c in grid.configurations)),
                "counted": "every torque the motors apply (the servo's included) and the noises of the model",
            },
        }
    )
    if grid.design == "loopshape":
        summary["shaping"] = grid.shaping.as_dict()
        summary["ncf_gap_bound_max"] = float(max(c.gap_bound for c in grid.configurations))

    atomic_write_json(json_path, summary, record=True, indent=2, allow_nan=False, default=lambda o: None)
    return summary


def run(args: argparse.Namespace) -> int:
    from flexred.reduction.control.grid import closed_loop_grid

    json_path = Path(args.json)
    nc_path = json_path.with_suffix(".nc")
    png_path = json_path.with_suffix(".png")
    if (
        args.method is None
    ):  # loop shaping reduces the shaped plant by ncf_bt, every other design by the report's method
        args.method = "ncf_bt" if args.design == "loopshape" else "shifted_bt"
    options = _checked_options(args)
    _check_outputs((json_path, nc_path, png_path), args.overwrite)
    grid = closed_loop_grid(
        options.model,
        options.axis,
        options.values,
        options.fixed,
        args.method,
        args.order,
        args.shift,
        args.design,
        options.weights,
        None if args.design in ("lqg", "loopshape") else args.dt,
        args.horizon,
        args.u_max,
        servo=options.servo,
        orders=options.orders,
        damping=options.damping,
        shaping=options.shaping,
    )
    certificates = _certificates(grid, options, args.box_depth)
    slew, slew_summary = (None, {"stable": None, "max_tip_deflection": None, "note": "not run (--no-slew)"})
    if not args.no_slew:
        from flexred.reduction.control.slew import slew_for_grid

        slew, slew_summary = slew_for_grid(
            grid,
            model=options.model,
            plant=options.plant,
            angle_names=options.angle_names,
            axis=options.axis,
            fixed=options.fixed,
            box=options.box,
            is_arm=options.is_arm,
            slew=args.slew,
            design=args.design,
            dt=args.dt,
            horizon=args.horizon,
            u_max=args.u_max,
            shift=args.shift,
            duration=args.slew_duration,
            ramp=args.slew_ramp,
        )
    # every result is computed: only now is anything written (a failure above writes nothing), by
    # one closedloop at a time per --json (a lock), the outputs checked again under the lock
    from flexred.output import OutputLock

    json_path.parent.mkdir(parents=True, exist_ok=True)
    lock = OutputLock(
        json_path, busy="another flexred closedloop is writing", advice="wait for it, or give another --json"
    )
    with lock:
        _check_outputs((json_path, nc_path, png_path), args.overwrite)
        summary = _write_outputs(args, grid, slew, slew_summary, json_path, nc_path, png_path, certificates)
    key = "max_real_part" if grid.dt is None else "max_spectral_radius"
    ratio = summary["cost_ratio_max"]
    print(
        f"{grid.design} on {grid.method} order {grid.order}: stable at {summary['stable_fraction']:.1%} of "
        f"{len(grid.configurations)} configurations, {key} {summary[key]:.4g}, cost ratio max "
        f"{'inf' if ratio is None else format(ratio, '.4g')}; nonlinear slew "
        f"{'not run' if slew is None else ('stable' if slew.stable else 'NOT settled') + f', max tip deflection {slew.max_tip_deflection:.3g}'}"
        f"; box certified {'not computed' if summary['certified_fraction'] is None else format(summary['certified_fraction'], '.1%')}"
        f" (min b {_text(summary['min_stability_margin'])}, max nu-gap {_text(summary['max_nu_gap'])})"
        f"; wrote {json_path}, {nc_path}, {png_path}"
    )
    return 0
