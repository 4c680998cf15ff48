"""Validity of the linear models along slews of the nonlinear plant (issue 11 item 2).

Run from the repository root::

    python benchmarks/slews.py                       # figure docs/figures/slews.png, table on stdout
    python benchmarks/slews.py --durations 80 20 5 --output /tmp/slews.png

θ3 is slewed from 30° to 120° (θ2 = 60°, θ1 = 0) along a quintic rigid trajectory with the
rigid arm's computed torque, in slew times from slow to fast, then rings out for 20 time units.
Time is the report's normalized time ``τ = ω t`` (default parameters, ``m3 = ℓ3 = Kb3 = 1``).
Printed: the error of the tip deflection ``v̄_y3`` of the full linear model frozen at the start,
of the local linear models along the path and of the parametric reduced radial model of
``flexred.reduction.parametric`` (order 6, box θ3 in [0°, 180°]; scheduled like the local models), relative to the nonlinear plant's largest tip
deflection (see :func:`flexred.models.nonlinear_slews.slew_validity`). The plant's right-hand side
is compiled to C when a C compiler exists (``--no-compile`` to use the SX virtual machine).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--durations", type=float, nargs="+", default=[160.0, 80.0, 40.0, 20.0, 10.0, 5.0])
    parser.add_argument("--output", default=str(REPO / "docs" / "figures" / "slews.png"))
    parser.add_argument("--no-compile", action="store_true")
    parser.add_argument(
        "--no-parametric", action="store_true", help="skip the parametric model (building it takes ~30 s)"
    )
    parser.add_argument("--parametric-order", type=int, default=6, help="state order of the parametric radial model")
    args = parser.parse_args(argv)

    from flexred.codegen.compiler import find_c_compiler
    from flexred.models.nonlinear import nonlinear_plant
    from flexred.models.nonlinear_slews import plot_slew_validity, scheduled_from_parametric, slew_validity

    plant = nonlinear_plant(compile=find_c_compiler() is not None and not args.no_compile)
    extra = {}
    if not args.no_parametric:
        from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
        from flexred.reduction.parametric import AngleBox, build_parametric
        from flexred.reduction.parametric.build import model_for_box

        start = time.perf_counter()
        box = AngleBox.from_degrees({"theta3": (0.0, 180.0, 19)})
        built = build_parametric(model_for_box("radial", box, DEFAULT_NORMALIZED), box, order=args.parametric_order,
                                 step_errors=False)  # fmt: skip
        summary = built.report.summary()
        print(
            f"parametric radial model, order {args.parametric_order}, θ3 box 0:180:19, built in "
            f"{time.perf_counter() - start:.1f} s; max validation error (shifted H∞, relative) "
            f"{summary['max_validation_error']:.3g}"
        )
        extra[f"parametric{args.parametric_order}"] = scheduled_from_parametric(built.rom, plant, "vbar_y3")
    start = time.perf_counter()
    validity = slew_validity(plant, durations=args.durations, extra_models=extra)
    print(f"θ3 30° -> 120°, θ2 = 60°; {len(args.durations)} slews in {time.perf_counter() - start:.1f} s")
    print(validity.table())
    ex = min(range(len(args.durations)), key=lambda i: abs(args.durations[i] - 20.0))
    plot_slew_validity(validity, args.output, example=ex)
    print(f"figure: {args.output}")


if __name__ == "__main__":
    main()
