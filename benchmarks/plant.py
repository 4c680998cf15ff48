"""Benchmark of the nonlinear plant (issue 11 item 1): build time and real-time factor.

Run from the repository root::

    python benchmarks/plant.py                 # default parameters, horizon 100
    python benchmarks/plant.py --horizon 50 --lagrange   # also time the sympy Lagrange baseline

Time is the report's **normalized time** ``τ = ω t`` (the default parameters have
``m3 = ℓ3 = Kb3 = 1``, so ``ω = 1`` and one time unit of the plant is one unit of ``τ``). The
real-time factor is simulated ``τ`` per wall-clock second; the ratio column compares each case
with the baseline measured in the same run: CVODES with its default BDF/Newton method on the same
grid. Cases:

* ``free``: free vibration from a deflected, moving state (zero torque table);
* ``slew``: the rigid computed-torque slew of θ3 from 30° to 120° in 20 τ, then 20 τ at rest;
* ``loop``: the same slew with the torque given by a Python callable at every sample (what a
  controller in the loop costs: one integrator call per sample).

Right-hand sides: ``casadi`` (the SX virtual machine, what the tests use) and ``C`` (compiled to
C, ``nonlinear_plant(compile=True)``, when a C compiler exists).

Sample time 0.1 τ, tolerances rtol 1e-8, atol 1e-10. Timings are the best of ``--repeat`` runs
(the machine is shared).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=100.0, help="free-vibration horizon [τ]")
    parser.add_argument("--dt", type=float, default=0.1, help="sample time [τ]")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--no-compile", action="store_true", help="skip the right-hand side compiled to C")
    parser.add_argument("--lagrange", action="store_true", help="also time the sympy Lagrange equations (about 20 s)")
    args = parser.parse_args(argv)

    code = ("import time; t=time.perf_counter(); from flexred.models.nonlinear import nonlinear_plant; "
            "p=nonlinear_plant(); print(time.perf_counter()-t)")
    build = float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout)
    print("== build (fresh process: imports, sympy -> casadi translation, automatic differentiation) ==")
    print(f"nonlinear_plant(): {build:.2f} s")
    if args.lagrange:
        code = ("import time; t=time.perf_counter(); from flexred.models.manipulator.lagrange import lagrange_equations; "
                "from flexred.models.manipulator.energies import default_energies; lagrange_equations(default_energies()); "
                "print(time.perf_counter()-t)")
        lag = float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout)
        print(f"sympy Lagrange equations (baseline, not used): {lag:.2f} s  (ratio {build / lag:.3f})")
    print()

    from flexred.models.nonlinear import nonlinear_plant
    from flexred.models.nonlinear_slews import rigid_slew_torques

    plants = {"casadi": nonlinear_plant()}
    from flexred.codegen.compiler import find_c_compiler

    if find_c_compiler() is not None and not args.no_compile:
        start_jit = time.perf_counter()
        plants["C"] = nonlinear_plant(compile=True)
        print(f"nonlinear_plant(compile=True): {time.perf_counter() - start_jit:.2f} s more (gcc -O2)")
        print()
    plant = plants["casadi"]
    n = plant.n
    x0 = plant.rest_state(np.radians([10.0, 60.0, 60.0]))
    x0[n + plant.coordinates.index("theta1")] = 0.2
    x0[n + plant.coordinates.index("theta3")] = 0.3
    x0[plant.coordinates.index("vbar_y3")] = 0.01
    t_free = np.arange(0.0, args.horizon + args.dt / 2, args.dt)
    start, stop = np.radians([0.0, 60.0, 30.0]), np.radians([0.0, 60.0, 120.0])
    t_slew = np.arange(0.0, 40.0 + args.dt / 2, args.dt)
    U = rigid_slew_torques(plant, 0.5 * (t_slew[1:] + t_slew[:-1]), start, stop, 20.0)
    table = {round(v, 9): U[k] for k, v in enumerate(t_slew[:-1])}

    def controller(tk, x):
        return table[round(tk, 9)]

    cases = {
        "free": lambda p, method: p.simulate(t_free, np.zeros(3), x0=x0, method=method),
        "slew": lambda p, method: p.simulate(t_slew, U, start, method=method),
        "loop": lambda p, method: p.simulate(t_slew, controller, start, method=method),
    }
    span = {"free": t_free[-1], "slew": t_slew[-1], "loop": t_slew[-1]}
    print("== energy drift in free motion (zero torque), max |E(t) - E(0)| / E(0) ==")
    print(f"{'rtol':>8}{'atol':>10}{'horizon [τ]':>13}{'drift':>12}{'drift / rtol':>14}")
    for rtol in (1e-6, 1e-8, 1e-10):
        ds = plant.simulate(t_free, np.zeros(3), x0=x0, rtol=rtol, atol=1e-2 * rtol)
        E = (ds.kinetic_energy + ds.potential_energy).values
        drift = float(np.abs(E - E[0]).max() / E[0])
        print(f"{rtol:>8.0e}{1e-2 * rtol:>10.0e}{t_free[-1]:>13.1f}{drift:>12.2e}{drift / rtol:>14.1f}")
    print()
    print(f"== real-time factor (normalized time τ per wall second; dt = {args.dt} τ, rtol 1e-8) ==")
    print("baseline: CVODES BDF/Newton (casadi's default), casadi SX virtual machine, same grid")
    print(f"{'case':<8}{'rhs':<8}{'method':<8}{'horizon [τ]':>12}{'wall [s]':>10}{'RTF':>10}{'ratio':>8}")
    for name, run in cases.items():
        base = None
        for label, p in plants.items():
            for method in (("bdf", "adams") if label == "casadi" else ("adams",)):
                run(p, method)  # build and cache the integrators
                wall = best(lambda: run(p, method), args.repeat)
                base = wall if base is None else base
                print(f"{name:<8}{label:<8}{method:<8}{span[name]:>12.1f}{wall:>10.3f}{span[name] / wall:>10.1f}"
                      f"{base / wall:>8.2f}")


if __name__ == "__main__":
    main()
