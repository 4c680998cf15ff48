"""Benchmark of the nonlinear plant (issues 11 and 16): build time and real-time factor of the default path.

Run from the repository root::

    python benchmarks/plant.py                  # default parameters, free vibration over 20 τ
    python benchmarks/plant.py --horizon 100 --bdf --lagrange   # also CVODES BDF and the sympy Lagrange baseline

Time is the report's **normalized time** ``τ = ω t`` (the default parameters have
``m3 = ℓ3 = Kb3 = 1``, so ``ω = 1`` and one time unit of the plant is one unit of ``τ``). The
real-time factor (RTF) is simulated ``τ`` per wall-clock second. Cases:

* ``free``: free vibration from a deflected, moving state (zero torque table), ``--horizon`` τ;
* ``slew``: the rigid computed-torque slew of θ3 from 30° to 120° in 20 τ, then 20 τ at rest
  (a torque table: the integrations of all intervals run in one casadi call);
* ``loop``: the same slew under a controller in the loop, a Python callable sampled at every
  grid time with the state (one integrator call per sample): the computed torque plus a PD law
  on the three joint angles about the rigid reference.

Right-hand sides: ``default`` (what ``nonlinear_plant()`` gives: compiled C, from the cache, where
a C compiler exists; casadi SX otherwise), ``SX`` (``compile=False``), both CVODES Adams with
functional iteration; with ``--bdf`` also CVODES BDF/Newton (casadi's default method) on SX. And
``linear RK45``: scipy's ``solve_ivp`` (RK45) of the *linear* model at the start configuration
(``M, K`` of ``plant.linearize``, input matrix from the plant's right-hand side), the same grid,
the same held inputs, the same controller and tolerances: one call over the whole horizon for
``free`` (no input jumps), one call per interval for ``slew`` and ``loop``.

Sample time 0.1 τ, tolerances rtol 1e-8, atol 1e-10. Timings are the best of ``--repeat`` runs;
the machine's load average is printed with each table (the machine may be shared: a load above
its number of cores slows every figure). ``RTF cpu`` divides by this process's CPU time instead
of the wall time: less sensitive to other processes (not insensitive: they share caches and cores).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

TARGET_RTF = 300.0  # issue 16 item 4: the default path, free vibration and controller in the loop
RTOL, ATOL = 1e-8, 1e-10


def best(fn, repeat: int) -> float:
    return best_wall_cpu(fn, repeat)[0]


def best_wall_cpu(fn, repeat: int) -> tuple[float, float]:
    """Best wall-clock and best CPU time (this process) of ``repeat`` runs of ``fn`` [s]."""
    walls, cpus = [], []
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return min(walls), min(cpus)


def load_line() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} / {five:.2f} / {fifteen:.2f} (1/5/15 min) on {os.cpu_count()} logical cores"


def fresh_build(cache_dir: str | None) -> tuple[float, str]:
    """Wall time of ``nonlinear_plant()`` in a fresh process, and what its right-hand side is."""
    code = (
        "import time; t=time.perf_counter(); from flexred.models.nonlinear import nonlinear_plant; "
        "p=nonlinear_plant(); w=time.perf_counter()-t; "
        "print(w); print(p.right_hand_side if p.compiled_ode is None else p.compiled_ode.status)"
    )
    env = dict(os.environ) if cache_dir is None else dict(os.environ, FLEXRED_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env).stdout
    wall, what = out.strip().splitlines()[-2:]
    return float(wall), what


def linear_model(plant, angles):
    """``ẋ = A x + B u`` of the plant linearized at rest at ``angles`` (x: deviation from rest)."""
    M, K = plant.linearize(angles)
    n, m = plant.n, len(plant.inputs)
    a = plant.rest_state(angles)[:n]
    rhs = lambda u: np.array(plant.rhs_function(a, np.zeros(n), u, plant.parameters)).ravel()  # noqa: E731
    Bq = np.column_stack([rhs(np.eye(m)[j]) - rhs(np.zeros(m)) for j in range(m)])
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, np.zeros((n, n))]])
    B = np.vstack([np.zeros((n, m)), Minv @ Bq])
    return A, B


def rk45_linear(A, B, x_rest, t, u, x0) -> np.ndarray:
    """scipy RK45 of the linear model on the grid ``t``: ``u`` a table (held) or a callable ``u(t_k, x_k)``."""
    from scipy.integrate import solve_ivp

    if not callable(u) and not np.any(u):  # no input: one call over the horizon
        sol = solve_ivp(lambda _, x: A @ x, (t[0], t[-1]), x0 - x_rest, method="RK45", t_eval=t, rtol=RTOL, atol=ATOL)
        return sol.y.T + x_rest
    X = np.empty((t.size, x0.size))
    X[0] = x0
    for k in range(t.size - 1):
        uk = u(float(t[k]), X[k].copy()) if callable(u) else u[k]
        Bu = B @ uk
        sol = solve_ivp(lambda _, x: A @ x + Bu, (t[k], t[k + 1]), X[k] - x_rest, method="RK45", rtol=RTOL, atol=ATOL)
        X[k + 1] = sol.y[:, -1] + x_rest
    return X


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=float, default=20.0, help="free-vibration horizon [τ]")
    parser.add_argument("--dt", type=float, default=0.1, help="sample time [τ]")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--bdf", action="store_true", help="also CVODES BDF/Newton on SX (slow: ~10 s per run)")
    parser.add_argument("--lagrange", action="store_true", help="also time the sympy Lagrange equations (about 20 s)")
    args = parser.parse_args(argv)
    print_build_times(args)

    from flexred.models.nonlinear import nonlinear_plant

    default, sx = nonlinear_plant(), nonlinear_plant(compile=False)
    print(f"default right-hand side: {default.right_hand_side}")
    cases, linear, x0, t_free, t_slew = benchmark_cases(sx, args)

    def run_plant(p, case, method="adams"):
        t, u, xs = cases[case]
        return p.simulate(t, u, x0=xs, method=method)

    def run_linear(case):
        t, u, xs = cases[case]
        A, B, rest = linear[case]
        return rk45_linear(A, B, rest, t, u, xs)

    print()
    print_energy_drift(default, t_free, x0)
    print_real_time_factors(cases, args, run_plant, run_linear, default, sx)
    # where the loop's time goes: the same intervals with the loop's own torques as a table (one
    # casadi call, the same restart at every sample); CPU times, measured one after the other
    ds = run_plant(default, "loop")
    table = ds.u.values[:-1]
    samples = t_slew.size - 1
    _, cpu_loop = best_wall_cpu(lambda: run_plant(default, "loop"), args.repeat)
    _, cpu_table = best_wall_cpu(lambda: default.simulate(t_slew, table, x0=cases["loop"][2]), args.repeat)
    print(f"loop, default path, CPU time per sample: {1e3 * cpu_loop / samples:.3f} ms, of which the integration "
          f"{1e3 * cpu_table / samples:.3f} ms (the loop's torques as a table) and the per-sample calls of the "
          f"controller and the integrator {1e3 * (cpu_loop - cpu_table) / samples:.3f} ms")  # fmt: skip
    print("In physical time the factor is divided by ω = sqrt(Kb3/m3).")


def print_build_times(args) -> None:
    """The build of the plant in a fresh process: with the cache, with an empty cache, sympy's Lagrange equations."""
    from flexred.codegen.compiler import find_c_compiler

    print(f"== build (fresh process: imports, sympy -> casadi, automatic differentiation; {load_line()}) ==")
    warm, what = fresh_build(None)
    print(f"nonlinear_plant(), the library in the cache:     {warm:6.2f} s  (right-hand side: {what})")
    if find_c_compiler() is not None:
        with tempfile.TemporaryDirectory(prefix="flexred-bench-cache-") as empty:
            cold, what = fresh_build(empty)
        print(f"nonlinear_plant(), empty cache (compiles, gcc):  {cold:6.2f} s  (right-hand side: {what})")
    if args.lagrange:
        code = (
            "import time; t=time.perf_counter(); from flexred.models.manipulator.lagrange import lagrange_equations; "
            "from flexred.models.manipulator.energies import default_energies; lagrange_equations(default_energies()); "
            "print(time.perf_counter()-t)"
        )
        lag = float(subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True).stdout)
        print(f"sympy Lagrange equations (baseline, not used):   {lag:6.2f} s")
    print()


def benchmark_cases(plant, args):
    """The free motion, the slew and the loop (their times, inputs, initial states) and the linear models beside them."""
    from flexred.models.nonlinear_slews import rigid_slew_torques

    n = plant.n
    j = [plant.coordinates.index(f"theta{i}") for i in (1, 2, 3)]
    x0 = plant.rest_state(np.radians([10.0, 60.0, 60.0]))
    x0[n + j[0]] = 0.2
    x0[n + j[2]] = 0.3
    x0[plant.coordinates.index("vbar_y3")] = 0.01
    t_free = np.arange(0.0, args.horizon + args.dt / 2, args.dt)
    start, stop = np.radians([0.0, 60.0, 30.0]), np.radians([0.0, 60.0, 120.0])
    t_slew = np.arange(0.0, 40.0 + args.dt / 2, args.dt)
    U = rigid_slew_torques(plant, 0.5 * (t_slew[1:] + t_slew[:-1]), start, stop, 20.0)
    # the rigid reference at the sample times (quintic from start to stop in 20 τ, then at rest)
    s = np.clip(t_slew / 20.0, 0.0, 1.0)
    shape, rate = 10 * s**3 - 15 * s**4 + 6 * s**5, (30 * s**2 - 60 * s**3 + 30 * s**4) / 20.0
    reference = {round(v, 9): (start + (stop - start) * shape[k], (stop - start) * rate[k], U[min(k, len(U) - 1)])
                 for k, v in enumerate(t_slew)}  # fmt: skip
    # a PD law on the joint angles about the reference [N m / rad, N m s / rad]; the sampled loop on the
    # linear model at the start and at the end has spectral radius 0.998 and 0.995 (kp = 0.1, kd = 0.3: 1.49)
    kp, kd = 0.05, 0.2

    def controller(tk, x):
        angle, angle_rate, feedforward = reference[round(tk, 9)]
        return feedforward + kp * (angle - x[j]) + kd * (angle_rate - x[[n + i for i in j]])

    cases = {
        "free": (t_free, np.zeros((t_free.size, 3)), x0),
        "slew": (t_slew, U, plant.rest_state(start)),
        "loop": (t_slew, controller, plant.rest_state(start)),
    }
    A_free, B_free = linear_model(plant, np.radians([10.0, 60.0, 60.0]))
    A_slew, B_slew = linear_model(plant, start)
    linear = {
        "free": (A_free, B_free, plant.rest_state(np.radians([10.0, 60.0, 60.0]))),
        "slew": (A_slew, B_slew, plant.rest_state(start)),
        "loop": (A_slew, B_slew, plant.rest_state(start)),
    }

    return cases, linear, x0, t_free, t_slew


def print_energy_drift(default, t_free, x0) -> None:
    """Energy drift in free motion at three tolerances."""
    print("== energy drift in free motion (zero torque, default path), max |E(t) - E(0)| / E(0) ==")
    print(f"{'rtol':>8}{'atol':>10}{'horizon [τ]':>13}{'drift':>12}{'drift / rtol':>14}")
    for rtol in (1e-6, 1e-8, 1e-10):
        ds = default.simulate(t_free, np.zeros(3), x0=x0, rtol=rtol, atol=1e-2 * rtol)
        E = (ds.kinetic_energy + ds.potential_energy).values
        drift = float(np.abs(E - E[0]).max() / E[0])
        print(f"{rtol:>8.0e}{1e-2 * rtol:>10.0e}{t_free[-1]:>13.1f}{drift:>12.2e}{drift / rtol:>14.1f}")
    print()


def print_real_time_factors(cases, args, run_plant, run_linear, default, sx) -> dict:
    """The real-time factor of every case and right-hand side; ``{(case, label, method): RTF}``."""
    print(f"== real-time factor (normalized time τ per wall second; dt = {args.dt} τ, rtol {RTOL:g}, atol {ATOL:g}) ==")
    print(load_line())
    print(f"{'case':<6}{'right-hand side':<17}{'method':<8}{'horizon [τ]':>12}{'wall [s]':>10}{'RTF':>9}"
          f"{'RTF cpu':>9}{'vs SX':>8}{'vs linear':>11}")  # fmt: skip
    rtf = {}
    for case in cases:
        span = cases[case][0][-1]
        rows = [
            ("default", "adams", lambda c=case: run_plant(default, c)),
            ("SX", "adams", lambda c=case: run_plant(sx, c)),
        ]
        if args.bdf:
            rows.append(("SX", "bdf", lambda c=case: run_plant(sx, c, "bdf")))
        rows.append(("linear RK45", "rk45", lambda c=case: run_linear(c)))
        walls, cpus = {}, {}
        for label, method, run in rows:
            run()  # build and cache the integrators
            walls[(label, method)], cpus[(label, method)] = best_wall_cpu(run, args.repeat)
        for (label, method), wall in walls.items():
            rtf[(case, label, method)] = span / wall
            print(
                f"{case:<6}{label:<17}{method:<8}{span:>12.1f}{wall:>10.3f}{span / wall:>9.1f}"
                f"{span / cpus[(label, method)]:>9.1f}"
                f"{walls[('SX', 'adams')] / wall:>8.2f}{walls[('linear RK45', 'rk45')] / wall:>11.2f}"
            )
    print(load_line())
    print()
    for case in ("free", "loop"):
        value = rtf[(case, "default", "adams")]
        verdict = "met" if value >= TARGET_RTF else f"missed by {TARGET_RTF / value:.2f}x"
        print(f"target RTF >= {TARGET_RTF:.0f} for the default path, {case}: {value:.0f} ({verdict})")
    return rtf


if __name__ == "__main__":
    main()
