"""Saving and loading gravity-loaded arms: the time to build the arm from its sympy energies, to save it,
to load it, and the file size (in one process; the end-to-end CLI comparison is benchmarks/arm_save.py).

The arm is :func:`flexred.models.gravity_examples.gravity_two_link` (two links in a vertical plane,
link 2 flexible with ``n_modes`` assumed modes), without and with foreshortening (then ``e*(θ)`` and
``M``, ``K`` are rational in θ and are kept unexpanded: larger ``srepr`` text).

    python benchmarks/arm_save_gravity.py [--modes 1 2] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path


def _best(fn, repeat: int) -> tuple[float, object]:
    best, value = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - start)
    return best, value


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", type=int, nargs="+", default=[1, 2], help="assumed modes of link 2")
    parser.add_argument("--repeat", type=int, default=3, help="best of this many (save, load)")
    args = parser.parse_args(argv)

    from flexred.models.arm import ArmModel
    from flexred.models.gravity_examples import gravity_two_link

    print(f"{'modes':>5} {'foreshortening':>14} {'build s':>8} {'save s':>7} {'load s':>7} {'file kB':>8}")
    with tempfile.TemporaryDirectory() as tmp:
        for n_modes in args.modes:
            for foreshortening in (False, True):
                start = time.perf_counter()
                arm = gravity_two_link(n_modes=n_modes, foreshortening=foreshortening)
                build = time.perf_counter() - start
                path = Path(tmp) / f"gravity_{n_modes}_{int(foreshortening)}.nc"
                save, _ = _best(lambda: arm.save(path), args.repeat)
                load, loaded = _best(lambda: ArmModel.load(path), args.repeat)
                assert loaded.source_hash == arm.source_hash
                size = os.path.getsize(path) / 1000
                print(f"{n_modes:>5} {str(foreshortening):>14} {build:>8.2f} {save:>7.3f} {load:>7.3f} {size:>8.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
