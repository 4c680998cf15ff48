"""Throughput of the configuration sweep against a python-control loop and the bare LAPACK floor.

Run from the repository root::

    python benchmarks/sweep.py                          # radial, tangential, coupled on 19 x 37, then 91 x 181
    python benchmarks/sweep.py --models coupled --large 0:90:46,0:180:91

Every figure of a table comes from the same run, the same grid and the same M(θ), K(θ)
(``flexred.codegen.load(name).M_K_batch``), shift 0.2, order 2n - 1 (the sweep's default). Each time is
the best of ``--repeat`` runs (the machine is shared; expect ±30 % between runs).

* **flexred sweep, default**: :func:`flexred.reduction.sweep.sweep` as a user calls it (``executor="auto"``,
  step responses on 501 samples of [0, 5], poles, the Dataset), without a file;
* **flexred sweep, no step errors**: the same with ``horizon=None``;
* **flexred reduction only**: the batched kernel of :mod:`flexred.reduction.sweep_kernel` (modal form,
  closed-form shifted Gramians, square-root balancing and truncation) on *every* configuration
  (no de-duplication), i.e. the same work as the python-control loop;
* **python-control loop**: per configuration ``control.ss`` of ``(A - aI, B, C, 0)``,
  ``control.balred`` (slycot ab09ad) and the shift back ``control.ss(A_r + aI, ...)``;
* **floor**: the bare LAPACK work of a per-configuration balanced truncation, two Lyapunov
  solves (slycot ``sb03od``, Hammarling: Cholesky factors directly) and one numpy SVD of the
  factor product per configuration, on precomputed first-order matrices.

The sweep reduces bitwise-identical (M, K) of a chunk once: the radial model does not depend on
θ2, so its 19 x 37 grid has only 37 distinct configurations ("distinct" column); the reduction-only
line and the tangential / coupled models show the speed without that. The targets of issue 5
are "at least 20 x the python-control loop" and "within 2 x the floor's time" (``t / t_floor ≤ 2``).
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

# running "python benchmarks/sweep.py" puts benchmarks/ first on sys.path, where a benchmark
# module named like a package (benchmarks/codegen*.py) could shadow it
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

MODELS = ("radial", "tangential", "coupled")


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _grid(text: str):
    from flexred.reduction.sweep import parse_axis

    t2, t3 = text.split(",")
    return parse_axis(t2, "theta2").degrees, parse_axis(t3, "theta3").degrees


def _setup(name: str, t2, t3):
    from flexred import codegen
    from flexred.reduction.sweep import _default_parameters

    model = codegen.load(name)
    params = _default_parameters(model)
    g2, g3 = np.meshgrid(t2, t3, indexing="ij")
    angles = np.deg2rad(np.stack([np.zeros(g2.size), g2.ravel(), g3.ravel()], axis=1))
    M, K = model.M_K_batch(angles, params)
    return model, params, np.ascontiguousarray(M, float), np.ascontiguousarray(K, float)


def bench_model(name: str, t2, t3, shift: float, repeat: int) -> dict:
    """Configurations per second of every line of the table for one model."""
    import control
    from slycot import sb03od

    from flexred.reduction import sweep_kernel as kernel
    from flexred.reduction.sweep import sweep

    model, params, M, K = _setup(name, t2, t3)
    N, n = M.shape[0], M.shape[1]
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    order = 2 * n - 1
    a = shift
    # the contract's first-order realizations (not timed for the baselines)
    A_all = np.zeros((N, 2 * n, 2 * n))
    A_all[:, :n, n:] = np.eye(n)
    A_all[:, n:, :n] = -np.linalg.solve(M, K)
    B_all = np.concatenate([np.zeros((N, n, B.shape[1])), np.linalg.solve(M, np.broadcast_to(B, (N,) + B.shape))], axis=1)
    C_all = np.concatenate([C, np.zeros_like(C)], axis=1)
    A_shift = A_all - a * np.eye(2 * n)

    def reduction_only():
        modal = kernel.modal_form(M, K, B, C)
        return kernel.balance_and_truncate(modal, a, np.full(N, order), order)

    short = []  # configurations where balred stops below the order (minimal realization smaller)

    def control_loop():
        short.clear()
        for k in range(N):
            red = control.balred(control.ss(A_shift[k], B_all[k], C_all, 0), order)
            control.ss(red.A + a * np.eye(red.nstates), red.B, red.C, red.D)
            if red.nstates < order:
                short.append(k)

    def _factor(Ak, Bt):
        rows, nn = Bt.shape
        padded = np.zeros((max(rows, nn), nn))
        padded[:rows] = Bt
        U, scale, _ = sb03od(nn, rows, Ak.copy(), np.zeros((nn, nn)), padded, dico="C")
        return U / scale

    def floor():
        for k in range(N):
            Uc = _factor(A_shift[k].T, B_all[k].T)
            Uo = _factor(A_shift[k], C_all)
            np.linalg.svd(Uo @ Uc.T)

    kw = dict(theta2=t2, theta3=t3, shift=a, params=params, progress=False)
    sweep(model, theta2=t2[:1], theta3=t3[:2], shift=a, params=params, progress=False)  # warm-up
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # slycot's "selected order greater than the minimal order"
        times = {
            "default": _best(lambda: sweep(model, **kw), repeat),
            "no step errors": _best(lambda: sweep(model, horizon=None, **kw), repeat),
            "reduction only": _best(reduction_only, repeat),
            "python-control": _best(control_loop, max(1, repeat - 1)),
            "floor": _best(floor, max(1, repeat - 1)),
        }
    # the reduction-only line computes the same numbers as the loop: compare the HSVs
    red = reduction_only()
    step = max(1, N // 20)
    ref = np.array([control.hankel_singular_values(control.ss(A_shift[k], B_all[k], C_all, 0)) for k in range(0, N, step)])
    hsv_err = float(np.abs(red.hsv[::step] - ref).max() / ref.max())
    keys = np.concatenate([M.reshape(N, -1), K.reshape(N, -1)], axis=1)
    distinct = np.unique(keys, axis=0).shape[0]
    invalid = int(np.count_nonzero(~red.valid))
    return {
        "name": name, "N": N, "states": 2 * n, "distinct": distinct, "times": times, "hsv_err": hsv_err,
        "balred_short": len(short), "flexred_invalid": invalid,
    }


def print_table(rows: list[dict]) -> None:
    lines = ("default", "no step errors", "reduction only", "python-control", "floor")
    head = f"{'model':<11}{'states':>7}{'configs':>8}{'distinct':>9}  " + "".join(f"{x:>16}" for x in lines)
    print("configurations per second")
    print(head)
    for r in rows:
        cells = "".join(f"{r['N'] / r['times'][x]:16.0f}" for x in lines)
        print(f"{r['name']:<11}{r['states']:>7}{r['N']:>8}{r['distinct']:>9}  {cells}")
    print("\nspeed-up over the python-control loop (target >= 20) and time / floor time (target <= 2)")
    print(f"{'model':<11}" + "".join(f"{x + ' x loop':>22}{'t/t_floor':>11}" for x in lines[:3]) + f"{'HSV rel. diff':>15}")
    for r in rows:
        t = r["times"]
        cells = "".join(f"{t['python-control'] / t[x]:22.1f}{t[x] / t['floor']:11.2f}" for x in lines[:3])
        print(f"{r['name']:<11}{cells}{r['hsv_err']:15.1e}")
    for r in rows:
        if r["balred_short"] or r["flexred_invalid"]:
            print(
                f"note {r['name']}: balred stopped below order {r['states'] - 1} (minimal realization smaller) at "
                f"{r['balred_short']} of {r['N']} configurations; flexred marks {r['flexred_invalid']} as status 1 "
                "(sigma_order / sigma_1 < 1e-10)"
            )


def bench_large(name: str, t2, t3, shift: float) -> None:
    """Serial vs local processes vs auto for the default sweep on a larger grid (one run each)."""
    import flexred.reduction.sweep as sweep_module
    from flexred.reduction.executors import local_cores

    model, params, _, _ = _setup(name, t2[:1], t3[:1])
    N = t2.size * t3.size
    kw = dict(theta2=t2, theta3=t3, shift=shift, params=params, progress=False)
    picked = []
    original = sweep_module.get_executor

    def recording(chosen, **options):  # what "auto" picks
        picked.append(chosen)
        return original(chosen, **options)

    results = {}
    sweep_module.get_executor = recording
    try:
        for executor in ("serial", "processes", "auto"):
            t0 = time.perf_counter()
            sweep_module.sweep(model, executor=executor, **kw)
            results[executor] = time.perf_counter() - t0
    finally:
        sweep_module.get_executor = original
    picked = picked[-1] if picked else "?"
    print(
        f"{name:<11}{2 * len(model.coordinates):>7}{N:>8}  "
        + "".join(f"{N / results[x]:14.0f}" for x in ("serial", "processes", "auto"))
        + f"   processes/serial time {results['processes'] / results['serial']:.2f} ({local_cores()} cores){'' if picked == '?' else ', auto: ' + picked}"
    )


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=",".join(MODELS), help="comma-separated model names")
    parser.add_argument("--grid", default="0:90:19,0:180:37", help="THETA2,THETA3 of the main table [deg]")
    parser.add_argument("--large", default="0:90:91,0:180:181", help="THETA2,THETA3 of the executor comparison; '' skips it")
    parser.add_argument("--large-models", default="radial,tangential,coupled")
    parser.add_argument("--shift", type=float, default=0.2)
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)

    import control

    from flexred.reduction.executors import local_cores

    t2, t3 = _grid(args.grid)
    print(
        f"grid theta2 {args.grid.split(',')[0]}, theta3 {args.grid.split(',')[1]} ({t2.size * t3.size} configurations), "
        f"shift {args.shift}, order 2n-1; {local_cores()} cores; numpy {np.__version__}, control {control.__version__}\n"
    )
    started = time.perf_counter()
    rows = [bench_model(name, t2, t3, args.shift, args.repeat) for name in args.models.split(",") if name]
    print_table(rows)
    if args.large:
        L2, L3 = _grid(args.large)
        print(f"\ndefault sweep on the larger grid {args.large} ({L2.size * L3.size} configurations), configs/s, one run each")
        print(f"{'model':<11}{'states':>7}{'configs':>8}  {'serial':>14}{'processes':>14}{'auto':>14}")
        for name in args.large_models.split(","):
            if name:
                bench_large(name, L2, L3, args.shift)
    print(f"\nbenchmark time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
