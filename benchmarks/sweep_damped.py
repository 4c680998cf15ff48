"""Time per configuration of the sweep's general path (damped arm, velocity/acceleration outputs)
against the batched undamped modal kernel, same arm, grid and settings, measured in the same run.

    python benchmarks/sweep_damped.py [--count 200]
"""

from __future__ import annotations

import argparse
import time

from flexred.models.arm.examples import elastic_two_link_matrices
from flexred.reduction.sweep import sweep


def _time(arm, count, method, repeat=3):
    kw = dict(grid={"q2": f"0:180:{count}"}, order=6, shift=1.0, method=method, horizon=0.5, n_time=201,
              executor="serial", progress=False)  # fmt: skip
    sweep(arm, **kw)  # code generation, caches
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        sweep(arm, **kw)
        best = min(best, time.perf_counter() - t)
    return best / count


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--count", type=int, default=200)
    args = parser.parse_args()
    base = elastic_two_link_matrices()
    print(f"elastic two-link arm (n = 4, 8 states), order 6, n_time 201, {args.count} configurations, serial")
    print(f"{'method':<14}{'case':<28}{'ms/config':>10}{'ratio':>8}")
    for method in ("shifted_bt", "structure_bt"):
        t0 = _time(base, args.count, method)
        print(f"{method:<14}{'undamped (batched kernel)':<28}{1e3 * t0:>10.3f}{1.0:>8.1f}")
        for label, arm in (("rayleigh (general path)", base.with_damping({"rayleigh": (0.5, 1e-3)})),
                           ("modal 5% (general path)", base.with_damping({"modal": 0.05}))):  # fmt: skip
            t = _time(arm, args.count, method)
            print(f"{'':<14}{label:<28}{1e3 * t:>10.3f}{t / t0:>8.1f}")


if __name__ == "__main__":
    main()
