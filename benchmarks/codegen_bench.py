"""Benchmark of code generation and batched evaluation of M(θ), K(θ).

Run from the repository root::

    python benchmarks/codegen_bench.py            # all four models, N = 20000 configurations
    python benchmarks/codegen_bench.py --n 5000 --models full13

Prints three tables:

1. regeneration: ``flexred regen`` in a fresh process and an empty cache directory (cold:
   derivation, code generation, compilation of all models), then again with the warm cache;
   targets 15 s and 1 s;
2. batched evaluation of M and K per configuration [µs] for each back end, with the ratio
   against the baseline in the same run: sympy ``lambdify`` (numpy module) called once per
   configuration; target 2 µs per configuration for ``full13``;
3. the cost of one call of ``M_K_batch`` for small batches (N = 1, 10, 100) per back end.

Timings are the best of ``--repeat`` runs (the machine is shared; the minimum is the least
disturbed figure).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))


def _regen_seconds(cache_dir: str, extra: list[str]) -> tuple[float, str]:
    command = [sys.executable, "-m", "flexred.reduction.cli", "regen", "--cache-dir", cache_dir, *extra]
    env = dict(os.environ, MPLBACKEND="Agg")
    start = time.perf_counter()
    done = subprocess.run(command, check=True, capture_output=True, text=True, cwd=REPO, env=env)
    return time.perf_counter() - start, done.stdout


def regeneration_table(models: list[str]) -> None:
    extra = [arg for name in models for arg in ("--model", name)]
    with tempfile.TemporaryDirectory(prefix="flexred-bench-cache-") as cache_dir:
        cold, cold_out = _regen_seconds(cache_dir, extra)
        warm, warm_out = _regen_seconds(cache_dir, extra)
    print("== regeneration (fresh process, `flexred regen`) ==")
    print(cold_out.rstrip())
    print(f"{'case':<28}{'wall [s]':>10}{'target [s]':>12}{'ratio to cold':>15}")
    print(f"{'cold (empty cache)':<28}{cold:>10.2f}{15.0:>12.1f}{1.0:>15.2f}")
    print(f"{'warm (cache current)':<28}{warm:>10.2f}{1.0:>12.1f}{warm / cold:>15.3f}")
    print()


#: batch sizes of the latency table
SMALL_BATCHES = (1, 10, 100)


def _best(function, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def _mapped_casadi(function, N: int, parallelization: str):
    """M, K over N configurations through Function.map and a FunctionBuffer (what codegen.evaluate does)."""
    mapped = function.map(N, parallelization, 2) if parallelization == "thread" else function.map(N, parallelization)
    n = function.size_out(0)[0]

    def run(angles, p):
        buffer, evaluate = mapped.buffer()
        p_all = np.ascontiguousarray(np.broadcast_to(p, (N, p.shape[0])))
        M = np.empty((N, n, n))
        K = np.empty((N, n, n))
        for i, a in enumerate((angles, p_all)):
            buffer.set_arg(i, memoryview(a))
        buffer.set_res(0, memoryview(M))
        buffer.set_res(1, memoryview(K))
        evaluate()
        return M, K

    return run


def evaluation_table(models: list[str], N: int, N_baseline: int, repeat: int) -> dict:
    import sympy as sp

    from flexred import codegen
    from flexred.codegen import cache

    rng = np.random.default_rng(0)
    latency: dict = {}
    angles = np.ascontiguousarray(rng.uniform(-np.pi, np.pi, size=(N, 3)))
    results = {}
    print(f"== batched evaluation of M and K, µs per configuration (N = {N}; baseline N = {N_baseline}) ==")
    header = f"{'model':<12}{'n':>4}  {'path':<32}{'µs/config':>12}{'vs baseline':>13}"
    print(header)
    with tempfile.TemporaryDirectory(prefix="flexred-bench-eval-") as cache_dir:
        for name in models:
            symbolic = codegen.symbolic_model(name)
            n = len(symbolic.coordinates)
            params = rng.uniform(0.5, 2.0, size=len(symbolic.parameters))
            generated = {b: codegen.from_symbolic(symbolic, b, cache_dir=cache_dir) for b in codegen.BACKENDS}
            entry = cache.read_entry(name, symbolic.source_hash, cache_dir)
            sx = cache.load_artefact("function", entry.paths["function"], entry.manifest)
            external = cache.load_artefact("library", entry.paths["library"], entry.manifest)

            f = sp.lambdify(list(symbolic.angles) + list(symbolic.parameters), [symbolic.M, symbolic.K], "numpy")

            def baseline():
                for a in angles[:N_baseline]:
                    M, K = f(*a, *params)
                    np.asarray(M, dtype=float), np.asarray(K, dtype=float)

            rows = [("sympy lambdify, loop (baseline)", _best(baseline, repeat) / N_baseline)]
            for label, fun in (("casadi SX", sx), ("casadi compiled C", external)):
                for parallelization in ("serial", "thread"):
                    run = _mapped_casadi(fun, N, parallelization)
                    rows.append((f"{label}, map {parallelization}", _best(lambda: run(angles, params), repeat) / N))
            for backend in codegen.BACKENDS:
                model = generated[backend]
                rows.append(
                    (f"load(backend={backend!r}).M_K_batch", _best(lambda: model.M_K_batch(angles, params), repeat) / N)
                )
            base = rows[0][1]
            for label, seconds in rows:
                print(f"{name:<12}{n:>4}  {label:<32}{seconds * 1e6:>12.3f}{base / seconds:>12.1f}x")
            results[name] = dict(rows)
            latency[name] = {}
            for size in SMALL_BATCHES:
                few = angles[:size]
                latency[name][size] = {
                    backend: _best(lambda m=generated[backend]: m.M_K_batch(few, params), 5 * repeat)
                    for backend in codegen.BACKENDS
                }
    print()
    print("== small batches: µs per call of load(backend).M_K_batch (what one-configuration users pay) ==")
    print(f"{'model':<12}{'N':>6}" + "".join(f"{b:>12}" for b in codegen.BACKENDS) + f"{'numpy/casadi-c':>16}")
    for name, by_size in latency.items():
        for size, by_backend in by_size.items():
            cells = "".join(f"{by_backend[b] * 1e6:>12.1f}" for b in codegen.BACKENDS)
            print(f"{name:<12}{size:>6}{cells}{by_backend['numpy'] / by_backend['casadi-c']:>15.1f}x")
    print()
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", nargs="+", default=["full13", "tangential", "radial", "coupled"])
    parser.add_argument("--n", type=int, default=20000, help="configurations per batch")
    parser.add_argument("--n-baseline", type=int, default=300, help="configurations for the (slow) baseline")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--skip-regen", action="store_true", help="only the evaluation table")
    args = parser.parse_args(argv)
    print(f"{os.cpu_count()} CPUs, python {sys.version.split()[0]}")
    if not args.skip_regen:
        regeneration_table(args.models)
    evaluation_table(args.models, args.n, args.n_baseline, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
