"""Peak memory of big sweeps (issue 8, item 4): ``flexred sweep`` as a child process, peak RSS.

Each sweep runs as ``flexred sweep ... --no-plot --quiet`` in a child of a small wrapper process,
which reports ``resource.getrusage(RUSAGE_CHILDREN).ru_maxrss`` after the child ends: the peak
resident set of the largest process of the sweep (with ``--executor processes`` the workers are
separate processes, reported the same way). The baseline measured in the same run is a tiny
sweep (1 x 2 configurations) of the same model: interpreter, numpy, xarray, casadi and the model.

Targets: a 1,000 x 1,000 radial sweep (10^6 configurations) and a 300 x 300 coupled sweep each
with peak RSS <= 1.5 GB.

Usage::

    python benchmarks/sweep_memory.py                 # both targets (a few minutes)
    python benchmarks/sweep_memory.py --quick         # 200 x 200 and 60 x 60 (seconds)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

WRAPPER = """
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
done = subprocess.run(sys.argv[1:], capture_output=True, text=True)
print(json.dumps({"status": done.returncode, "seconds": time.perf_counter() - t0,
                  "max_rss_kib": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss,
                  "stderr": done.stderr[-2000:]}))
"""


def measure(model: str, theta2: str, theta3: str, out: Path, extra: list[str]) -> dict:
    command = [sys.executable, "-m", "flexred.reduction.cli", "sweep", "--model", model, "--theta2", theta2,
               "--theta3", theta3, "--no-plot", "--quiet", "--out", str(out), *extra]  # fmt: skip
    result = subprocess.run([sys.executable, "-c", WRAPPER, *command], capture_output=True, text=True, check=True)
    info = json.loads(result.stdout)
    if info["status"] != 0:
        raise SystemExit(f"sweep failed ({info['status']}): {info['stderr']}")
    info["file_mib"] = out.stat().st_size / 2**20
    return info


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller grids (a smoke run)")
    parser.add_argument("--executor", default="auto", help="executor of the big sweeps (default auto)")
    parser.add_argument("--method", default="shifted_bt", help="method (default shifted_bt: the batched kernel)")
    args = parser.parse_args()
    cases = [("radial", "0:90:1000", "0:180:1000"), ("coupled", "0:90:300", "0:180:300")]
    if args.quick:
        cases = [("radial", "0:90:200", "0:180:200"), ("coupled", "0:90:60", "0:180:60")]
    extra = ["--method", args.method, "--executor", args.executor]
    print(f"{'sweep':<28} {'configs':>9} {'peak RSS':>10} {'baseline':>9} {'ratio':>6} {'time':>8} {'file':>9}")
    with tempfile.TemporaryDirectory() as tmp:
        for model, theta2, theta3 in cases:
            base = measure(model, "0", "0:180:2", Path(tmp) / f"{model}-base.nc", extra)
            started = time.perf_counter()
            big = measure(model, theta2, theta3, Path(tmp) / f"{model}.nc", extra)
            n = int(theta2.split(":")[2]) * int(theta3.split(":")[2])
            mib = big["max_rss_kib"] / 1024
            print(f"{model + ' ' + theta2 + ' x ' + theta3:<28} {n:>9,} {mib:>7.0f} MiB {base['max_rss_kib'] / 1024:>5.0f} MiB "
                  f"{big['max_rss_kib'] / base['max_rss_kib']:>5.1f}x {time.perf_counter() - started:>6.1f} s "
                  f"{big['file_mib']:>5.0f} MiB  {'<= 1.5 GB: met' if mib * 2**20 <= 1.5e9 else '> 1.5 GB: NOT met'}")  # fmt: skip


if __name__ == "__main__":
    main()
