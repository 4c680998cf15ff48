"""Validity of the linear models along slews of the nonlinear plant (issue 11 item 2).

Run from the repository root::

    python benchmarks/slews.py                       # figure docs/figures/slews.png, table on stdout
    python benchmarks/slews.py --durations 80 20 5 --output /tmp/slews.png

θ3 is slewed from 30° to 120° (θ2 = 60°, θ1 = 0) along a quintic rigid trajectory with the
rigid arm's computed torque, in slew times from slow to fast, then rings out for 20 time units.
Time is the report's normalized time ``τ = ω t`` (default parameters, ``m3 = ℓ3 = Kb3 = 1``).
Printed: the error of the tip deflection ``v̄_y3`` of the full linear model frozen at the start
and of the local linear models along the path, relative to the nonlinear plant's largest tip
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
    args = parser.parse_args(argv)

    from flexred.codegen.compiler import find_c_compiler
    from flexred.models.nonlinear import nonlinear_plant
    from flexred.models.nonlinear_slews import plot_slew_validity, slew_validity

    plant = nonlinear_plant(compile=find_c_compiler() is not None and not args.no_compile)
    start = time.perf_counter()
    validity = slew_validity(plant, durations=args.durations)
    print(f"θ3 30° -> 120°, θ2 = 60°; {len(args.durations)} slews in {time.perf_counter() - start:.1f} s")
    print(validity.table())
    ex = min(range(len(args.durations)), key=lambda i: abs(args.durations[i] - 20.0))
    plot_slew_validity(validity, args.output, example=ex)
    print(f"figure: {args.output}")


if __name__ == "__main__":
    main()
