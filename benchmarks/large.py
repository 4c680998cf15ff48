"""Large second-order benchmarks: flexred's scalable routes against pyMOR, at orders 20 and 40.

Models (generated here from their published definitions, see docs/large.md):

* ``triple_chain`` — the triple chain oscillator (Truhar & Veselić 2009, example 2) as M-M.E.S.S.'s
  ``triplechain_MSD(500, 0.002, 0.002, 5)`` builds it: n = 1,501 coordinates (3,002 states),
  ``B = ones``, ``C = onesᵀ``, Rayleigh damping plus three dampers (not diagonal in the modes);
  error on the imaginary axis;
* ``msd_chain`` — the same with ``v = 0`` (Rayleigh damping only; M.E.S.S.'s second-order demos);
  imaginary axis;
* ``fe_arm`` — flexred's two-link finite-element arm, 500 elements per link: n = 2,002
  coordinates (4,004 states), ``D = 1e-4 s · K``, torques in, (θ1, θ2, tip1, tip2) out, two rigid
  modes; error on the line ``Re s = 2`` (the report's shifted balanced truncation).

Routes, each model and route in a fresh process (``multiprocessing`` spawn, one BLAS thread; a
warm-up reduction of a small model of the same kind first, so imports are not timed):

* ``flexred_bt``  :func:`flexred.reduction.reductors.large.large_reduction` ``method="modal_shifted_bt"``
  (certified lowest modes, modal Gramians, square-root BT; default ``k = max(6 r, 40)`` modes);
* ``flexred_sobt`` the same with ``method="structure_bt"`` (second-order, rigid modes exact; needs
  a shift > 0, so only on the FE arm);
* ``pymor_bt``  pyMOR's ``BTReductor`` on the first-order descriptor system ``E = diag(I, M)``
  (shifted by ``a`` for the FE arm), pyMOR's default Lyapunov solver (low-rank ADI above 1000 states);
* ``pymor_sobt`` pyMOR's ``SOBTReductor`` (position–position second-order BT) on the second-order
  model; for the FE arm on the shifted second-order model ``M, D + 2aM, K + aD + a²M`` (the same
  transfer function at ``s + a``), shifted back;
* ``dense``  dense ``eigh(K, M)`` of all modes and SLICOT's balanced truncation of the full modal
  realization (the accurate ``O(n³)`` route), only for ``n <= DENSE_MAX`` coordinates.

Reported: wall and CPU time of the reduction (order 20 and 40 are separate reductions: a fresh
reductor each), peak resident memory minus the resident memory before the reduction, the relative
H∞ error ``max σ(G - G_r) / max σ(G)`` on a frequency grid (imaginary axis or ``Re s = 2``;
log-spaced points plus every natural frequency of the model, one sparse LU per point), its ratio
to ``pymor_bt`` and the speed-up against it (wall and CPU time), and flexred's error estimate. The machine
load (``os.getloadavg``) is printed with the table.

Run: ``python benchmarks/large.py [model ...]`` (several minutes: pyMOR's routes dominate).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
import time

import numpy as np

MODELS = ("triple_chain", "msd_chain", "fe_arm")
ORDERS = (20, 40)
FE_SHIFT = 2.0
DENSE_MAX = 1200  # coordinates: above, the dense route (eigh + SLICOT on 2n states) is left out
TIMEOUT = 1500.0  # s of wall time per route and model


def _model(name: str, small: bool = False):
    from dataclasses import replace

    from flexred.models.examples.fe_arm import fe_arm
    from flexred.models.examples.mess_benchmarks import mass_spring_damper_chain, triple_chain

    if name == "triple_chain":
        return triple_chain(20 if small else 500)
    if name == "msd_chain":
        return mass_spring_damper_chain(20 if small else 500)
    model = fe_arm(10 if small else 500, rayleigh=(0.0, 1e-4)).sparse_model([0.0, 1.0])
    return replace(model, C_velocity=None, C_acceleration=None, outputs=model.outputs[:4])


def _shift(name: str) -> float:
    return FE_SHIFT if name == "fe_arm" else 0.0


def _rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _reduce(route: str, model, order: int, shift: float):
    """``(A, B, C, D)`` of the reduced model (unshifted) and flexred's error estimate (or nan)."""
    import scipy.sparse as sp

    if route in ("flexred_bt", "flexred_sobt"):
        from flexred.reduction.reductors.large import large_reduction

        method = "modal_shifted_bt" if route == "flexred_bt" else "structure_bt"
        out = large_reduction(model, order, shift, method=method)
        r = out.result.reduced
        return tuple(np.array(x) for x in (r.A, r.B, r.C, r.D)), out.error_estimate.total
    if route == "dense":
        import scipy.linalg as sla

        from flexred.reduction.algorithms import gramians
        from flexred.reduction.reductors.shifted import shifted_balanced_truncation_arrays
        from flexred.reduction.algorithms.modal import modal_first_order

        Kd, Md = model.K.toarray(), model.M.toarray()
        Dd = model.damping.toarray() if model.is_damped else np.zeros_like(Kd)
        gramians.DEFAULT_STABILITY_MARGIN_RTOL = 0.0  # modal blocks: the rigid Jordan blocks are exact
        w2, Phi = sla.eigh(Kd, Md)
        w2[np.abs(w2) <= 1e-9 * np.abs(Kd).sum(axis=0).max() / np.abs(Md).sum(axis=0).max()] = 0.0
        A, B, C, D = modal_first_order(
            w2, Phi.T @ Dd @ Phi, Phi.T @ model.B, model.C @ Phi, model.C_velocity @ Phi, model.C_acceleration @ Phi
        )
        if shift > 0:
            out = shifted_balanced_truncation_arrays(A, B, C, D, order, shift)
            return (np.array(out.A), np.array(out.B), np.array(out.C), np.array(out.D)), float("nan")
        from flexred.reduction.reductors.balanced import balanced_truncation_arrays

        out = balanced_truncation_arrays(A, B, C, D, order)
        return (np.array(out.A), np.array(out.B), np.array(out.C), np.array(out.D)), float("nan")
    n, m, p = model.n, model.B.shape[1], model.C.shape[0]
    D_mat = model.damping if model.is_damped else sp.csr_matrix((n, n))
    if route == "pymor_bt":
        from pymor.models.iosys import LTIModel
        from pymor.reductors.bt import BTReductor

        I = sp.identity(n, format="csr")
        E = sp.block_diag([I, model.M], format="csc")
        A = sp.bmat([[None, I], [-model.K, -D_mat]], format="csc")
        A = (A - shift * E).tocsc()
        Bf = np.vstack([np.zeros((n, m)), model.B])
        Cf = np.hstack([model.C, np.zeros((p, n))])
        rom = BTReductor(LTIModel.from_matrices(A, Bf, Cf, E=E)).reduce(order)
        Ar, Br, Cr, Dr, Er = rom.to_matrices()
        Er = np.eye(order) if Er is None else np.asarray(Er)
        Ar = np.linalg.solve(Er, np.asarray(Ar)) + shift * np.eye(order)
        Br = np.linalg.solve(Er, np.asarray(Br))
        Dr = np.zeros((p, m)) if Dr is None else np.asarray(Dr)
        return (Ar, Br, np.asarray(Cr), Dr), float("nan")
    if route == "pymor_sobt":
        from pymor.models.iosys import SecondOrderModel
        from pymor.reductors.sobt import SOBTReductor

        M, K = model.M.tocsc(), model.K.tocsc()
        Ds = (D_mat + 2 * shift * M).tocsc()
        Ks = (K + shift * D_mat + shift**2 * M).tocsc()
        rom = SOBTReductor(SecondOrderModel.from_matrices(M, Ds, Ks, model.B, model.C)).reduce(order // 2)
        Mr, Er, Kr, Br, Cpr, Cvr, Dr = rom.to_matrices()
        Mr, Er, Kr = (np.asarray(x) for x in (Mr, Er, Kr))
        Er = Er - 2 * shift * Mr  # back to the unshifted damping and stiffness
        Kr = Kr - shift * Er - shift**2 * Mr
        k = Mr.shape[0]
        A = np.block([[np.zeros((k, k)), np.eye(k)], [-np.linalg.solve(Mr, Kr), -np.linalg.solve(Mr, Er)]])
        B = np.vstack([np.zeros((k, m)), np.linalg.solve(Mr, np.asarray(Br))])
        C = np.hstack([np.asarray(Cpr), np.zeros((p, k)) if Cvr is None else np.asarray(Cvr)])
        return (A, B, C, np.zeros((p, m))), float("nan")
    raise ValueError(route)


def _run(route: str, name: str, queue) -> None:
    import resource

    try:
        if route.startswith("pymor"):
            from pymor.core.logger import set_log_levels

            set_log_levels({"pymor": "WARNING"})  # no per-iteration log lines in the table
        shift = _shift(name)
        _reduce(route, _model(name, small=True), 6, shift)  # warm-up: imports and first calls not timed
        model = _model(name)
        rows = []
        for order in ORDERS:
            before = _rss_kb()
            t0, c0 = time.perf_counter(), time.process_time()
            reduced, estimate = _reduce(route, model, order, shift)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            rows.append(
                dict(
                    order=order,
                    time=elapsed,
                    cpu=cpu,
                    memory_mb=max(peak - before, 0) / 1024.0,
                    reduced=reduced,
                    estimate=estimate,
                )
            )
        queue.put(dict(route=route, rows=rows, error=None))
    except Exception as exc:  # reported in the table, the benchmark goes on
        queue.put(dict(route=route, rows=[], error=f"{type(exc).__name__}: {str(exc)[:160]}"))


def _in_fresh_process(route: str, name: str) -> dict:
    import queue as queue_module

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_run, args=(route, name, queue))
    proc.start()
    try:
        out = queue.get(timeout=TIMEOUT)
    except queue_module.Empty:
        proc.terminate()
        out = dict(route=route, rows=[], error=f"timed out after {TIMEOUT:.0f} s wall time")
    proc.join()
    return out


def _grid(name: str, model) -> np.ndarray:
    """Log-spaced frequencies and every natural frequency of the model (the resonance peaks)."""
    import scipy.linalg as sla

    w2 = sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True)  # dense: reference only
    natural = np.sqrt(np.clip(w2, 0.0, None))
    if name == "fe_arm":
        return np.unique(np.concatenate([[0.0], np.geomspace(0.1, 1e4, 300), natural]))
    return np.unique(np.concatenate([np.geomspace(1e-4, 10.0, 2000), natural]))


def _response(reduced, s_values) -> np.ndarray:
    A, B, C, D = reduced
    I = np.eye(A.shape[0])
    return np.array([C @ np.linalg.solve(s * I - A, B) + D for s in s_values])


def main() -> None:
    from flexred.reduction.reductors.large import sparse_frequency_response

    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"  # inherited by the spawned processes
    names = tuple(sys.argv[1:]) or MODELS
    try:
        import pymor

        have_pymor = True
        print(f"pyMOR {pymor.__version__}")
    except ImportError:
        have_pymor = False
        print("pyMOR is not installed: its routes are skipped (pip install -e '.[crosscheck]')")
    print(f"load average at start (1, 5, 15 min): {os.getloadavg()} on {os.cpu_count()} cores")
    header = (
        f"{'model':>12} {'n':>5} {'r':>3} {'route':>12} {'wall s':>8} {'cpu s':>8} {'x pymor':>8} {'x cpu':>6} "
        f"{'mem MB':>7} {'rel. error':>11} {'/pymor_bt':>9} {'estimate':>10}"
    )
    for name in names:
        model = _model(name)
        shift = _shift(name)
        routes = ["flexred_bt"] + (["flexred_sobt"] if shift > 0 else [])
        routes += ["pymor_bt", "pymor_sobt"] if have_pymor else []
        routes += ["dense"] if model.n <= DENSE_MAX else []
        s_values = shift + 1j * _grid(name, model)
        G = sparse_frequency_response(model, s_values)
        peak = float(max(np.linalg.norm(g, 2) for g in G))
        results = {route: _in_fresh_process(route, name) for route in routes}
        line = "imaginary axis" if shift == 0 else f"Re s = {shift}"
        print(
            f"\n{name}: n = {model.n} coordinates ({2 * model.n} states), error on the {line}, "
            f"peak of G there {peak:.4e}; load now {os.getloadavg()[0]:.2f}"
        )
        print(header)
        print("-" * len(header))
        errors = {}
        for route in routes:
            for row in results[route]["rows"]:
                Gr = _response(row["reduced"], s_values)
                errors[route, row["order"]] = max(np.linalg.norm(g - gr, 2) for g, gr in zip(G, Gr)) / peak
        for order in ORDERS:
            ref = next((r for r in results.get("pymor_bt", {}).get("rows", []) if r["order"] == order), None)
            for route in routes:
                out = results[route]
                if out["error"]:
                    if order == ORDERS[0]:
                        print(f"{name:>12} {model.n:>5} {'':>3} {route:>12}  failed: {out['error']}")
                    continue
                row = next(r for r in out["rows"] if r["order"] == order)
                err = errors[route, order]
                speed = ref["time"] / row["time"] if ref else float("nan")
                speed_cpu = ref["cpu"] / row["cpu"] if ref else float("nan")
                rel = err / errors["pymor_bt", order] if ref else float("nan")
                est = row["estimate"] / peak
                print(
                    f"{name:>12} {model.n:>5} {order:>3} {route:>12} {row['time']:>8.3f} {row['cpu']:>8.3f} "
                    f"{speed:>8.1f} {speed_cpu:>6.1f} {row['memory_mb']:>7.1f} {err:>11.3e} {rel:>9.2f} {est:>10.2e}"
                )
        sys.stdout.flush()
    print(f"\nload average at end (1, 5, 15 min): {os.getloadavg()}")


if __name__ == "__main__":
    main()
