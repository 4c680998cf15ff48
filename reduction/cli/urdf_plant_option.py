"""The nonlinear plant of ``--model FILE.urdf`` for the slew of ``flexred closedloop`` (no ``--plant`` needed)."""

from __future__ import annotations

from flexred.errors import FlexredValueError


def urdf_shortcut_plant(args, arm):
    """:func:`flexred.models.urdf_plant.urdf_plant` of the URDF, flexible links, joints and gravity of the
    command line (``--flexible``, ``--urdf-tip``, ``--urdf-joints``, ``--urdf-gravity``), with the arm's damping.

    Raises
    ------
    FlexredValueError
        What ``from_urdf`` raises, prefixed with the option.
    """
    from flexred.models.urdf_plant import urdf_plant
    from flexred.reduction.cli.arm_option import urdf_options

    options = urdf_options(args)
    damping = None if arm is None else arm.damping
    if damping is not None:
        damping = (
            {"rayleigh": (damping.alpha, damping.beta)} if damping.kind == "rayleigh" else {"modal": damping.ratios}
        )
    flexible = {  # the plant is the robot: foreshortening kept (--no-foreshortening is for the linear model)
        link: (spec["EI"], spec["mass_per_length"], spec["n_modes"]) if isinstance(spec, dict) else spec
        for link, spec in options["flexible"].items()
    }
    try:
        return urdf_plant(
            args.model,
            flexible=flexible,
            tip=options["tip"],
            joints=options["joints"],
            gravity=options["gravity"],
            outputs=tuple(arm.outputs) if arm is not None else ("tip_x", "tip_y", "tip_z"),
            damping=damping,
        )
    except (FlexredValueError, ImportError) as exc:
        raise FlexredValueError(f"--model {args.model!r} (its nonlinear plant for the slew): {exc}") from None
