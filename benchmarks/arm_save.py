"""``flexred sweep --model arm.py:arm`` (the user's sympy file is run on every call) against
``--model arm.nc`` (the same arm saved by ``ArmModel.save``), end to end as subprocesses.

The arm is the one of issue 15: planar two-link, SI units, link 2 flexible with three assumed
modes (clamped-free polynomial shapes), 1 % modal damping, written with sympy energies.

    python benchmarks/arm_save.py [--repeat 3] [--count 5]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ARM_SOURCE = """
import sympy as sp
from flexred import ArmModel

q1, q2, e1, e2, e3 = sp.symbols("q1 q2 e1 e2 e3", real=True)
q1d, q2d, e1d, e2d, e3d = sp.symbols("q1_dot q2_dot e1_dot e2_dot e3_dot", real=True)
x = sp.Symbol("x", positive=True)
l1, l2, m1, rho, EI, Jh = sp.symbols("l1 l2 m1 rho EI Jh", positive=True)
qs, qds = [q1, q2, e1, e2, e3], [q1d, q2d, e1d, e2d, e3d]
shapes = [(x / l2) ** (i + 2) for i in range(3)]  # clamped at the elbow, free at the tip
w = sum(s * e for s, e in zip(shapes, (e1, e2, e3)))
a = q1 + q2
r = sp.Matrix([l1 * sp.cos(q1) + x * sp.cos(a) - w * sp.sin(a), l1 * sp.sin(q1) + x * sp.sin(a) + w * sp.cos(a)])
v = r.jacobian(qs) * sp.Matrix(qds)
T2 = sp.integrate(sp.expand(rho * (v.T * v)[0] / 2), (x, 0, l2))
p1 = sp.Matrix([l1 * sp.cos(q1), l1 * sp.sin(q1)])
v1 = p1.jacobian(qs) * sp.Matrix(qds)
T = T2 + m1 * (v1.T * v1)[0] / 2 + Jh * q1d**2 / 2
U = sp.integrate(EI * sp.diff(w, x, 2) ** 2 / 2, (x, 0, l2))
tip = r.subs(x, l2)
arm = ArmModel.from_energies(
    T, U, coordinates=qs, velocities=qds, angles=[q1, q2], inputs={"tau1": q1, "tau2": q2},
    outputs={"tip_x": tip[0], "tip_y": tip[1], "tip_defl": w.subs(x, l2)},
    parameters={l1: 0.5, l2: 0.5, m1: 2.0, rho: 1.5, EI: 20.0, Jh: 0.05},
    damping={"modal": 0.01}, units={"time": "s", "inputs": "N m", "outputs": "m", "coordinates": {"e1": "m", "e2": "m", "e3": "m"}},
    name="issue15_arm",
)
"""


def _run(model: str, workdir: Path, count: int) -> tuple[float, float]:
    """Wall-clock and CPU seconds (user + system) of one ``flexred sweep`` subprocess."""
    command = [sys.executable, "-m", "flexred", "sweep", "--model", model, "--angle", f"q2=0:90:{count}", "--order", "6",
               "--shift", "5", "--horizon", "0.5", "--no-plot", "--quiet", "--out", str(workdir / f"out-{time.time_ns()}.nc")]  # fmt: skip
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(command, cwd=workdir, check=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _load_time(reference: str, workdir: Path) -> float:
    """CPU seconds of ``load_arm_reference(reference)`` alone, in a fresh interpreter (imports excluded)."""
    code = ("import time; from flexred.reduction.cli.arm_option import load_arm_reference; import flexred.models.arm; "
            f"t = time.process_time(); load_arm_reference({reference!r}); print(time.process_time() - t)")  # fmt: skip
    return float(
        subprocess.run([sys.executable, "-c", code], cwd=workdir, check=True, capture_output=True, text=True).stdout
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--count", type=int, default=5, help="configurations of the sweep (q2 from 0 to 90 deg)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        workdir = Path(tmp)
        (workdir / "arm.py").write_text(ARM_SOURCE, encoding="utf-8")
        env_note = os.environ.get("FLEXRED_CACHE_DIR", "default cache")
        start = time.perf_counter()
        namespace: dict = {}
        exec(compile(ARM_SOURCE, "arm.py", "exec"), namespace)
        build = time.perf_counter() - start
        start = time.perf_counter()
        namespace["arm"].save(workdir / "arm.nc")
        save = time.perf_counter() - start
        print(
            f"arm {namespace['arm'].name}: n = {namespace['arm'].n}; building it from the energies {build:.2f} s, saving {save:.3f} s"
        )
        print(
            f"sweep of {args.count} configurations, order 6, best of {args.repeat} (after one warm-up each; cache: {env_note})"
        )
        print(f"  {'--model':<20}{'wall [s]':>10}{'CPU [s]':>10}{'loading the arm, CPU [s]':>27}")
        for model in ("arm.py:arm", "arm.nc"):
            _run(model, workdir, args.count)  # code generation and compilation into the cache
            runs = [_run(model, workdir, args.count) for _ in range(args.repeat)]
            load = min(_load_time(model, workdir) for _ in range(args.repeat))
            print(f"  {model:<20}{min(r[0] for r in runs):>10.2f}{min(r[1] for r in runs):>10.2f}{load:>27.3f}")


if __name__ == "__main__":
    main()
