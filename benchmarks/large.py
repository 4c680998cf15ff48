"""Large finite-element arm: scalable modal reduction against the dense route and pyMOR.

For the two-link finite-element arm (:mod:`flexred.models.examples.fe_arm`) at ``theta = (0, 1)``
with structural (stiffness-proportional Rayleigh) damping ``D = 1e-4 s * K`` and ``N`` elements
per link (``2 (2 + 4 N)`` states: N = 25, 125, 250 give 204, 1004, 2004
states), one reduction to ``ORDER`` states with the shift ``SHIFT`` by

* ``dense``  today's route: :func:`flexred.reduction.shifted.shifted_balanced_truncation_arrays`
  on the dense first-order realization (real Schur form, two SLICOT Lyapunov solves of order
  ``2 n``). Its rounding-margin check (``-max Re λ(A - aI) > 1e-8 ||A||_F``) refuses every FE
  model here (``||A||_F`` grows like ``N^4``), so this benchmark sets the margin to 0 for the
  dense route, i.e. measures the work it would do;
* ``dense_modal`` the same balanced truncation on the first-order realization in *all* modal
  coordinates (dense ``eigh(K, M)``, then the same SLICOT code, margin check off: the rigid
  Jordan blocks are exact there): the dense route done well-conditioned, ``O(n^3)``;
* ``modal``  :func:`flexred.reduction.large.modal_shifted_balanced_truncation`: lowest ``k``
  modes by sparse shift-invert Lanczos, closed-form modal Gramians, square-root BT (``k`` =
  ``N_MODES``);
* ``pymor``  pyMOR's ``BTReductor`` on the shifted sparse descriptor system
  ``(A - aE, B, C, D, E)``, ``E = diag(I, M)`` (pyMOR chooses its Lyapunov solver: low-rank ADI
  above 1000 states), shifted back; only if pyMOR is installed (``pip install -e ".[crosscheck]"``).

Every route runs in a fresh process (``multiprocessing`` spawn, one BLAS thread), which reports
the wall and CPU time of the reduction alone (model assembly and a warm-up on a tiny arm
excluded) and its peak resident memory (``ru_maxrss``) minus the resident memory just before the
reduction; the speed-up ``x dense`` is the ratio of CPU times (robust on a shared machine). A route
that exceeds ``TIMEOUT`` seconds of wall time is stopped and reported as such. The error of each reduced model is measured
against the full sparse model on the line ``Re s = SHIFT``: the largest singular value of
``G - G_r`` on 0, 300 log-spaced frequencies in [0.1, 1e4] rad/s and every natural frequency of
the full model (the resonance peaks on the line), one sparse LU per frequency. Ratios are against
the dense route of the same size, measured in the same run.

Run: ``python benchmarks/large.py`` (a few minutes: the dense route at 2004 states dominates).
"""

from __future__ import annotations

import multiprocessing as mp
import sys
import time

import numpy as np

SIZES = tuple(int(x) for x in sys.argv[1:]) or (25, 125, 250)  # elements per link -> 204, 1004, 2004 states
THETA = (0.0, 1.0)
ORDER = 20
SHIFT = 2.0
N_MODES = 100
TIMEOUT = 1500.0  # s of wall time per route (the machine may be shared)
RAYLEIGH = (0.0, 1e-4)  # structural damping D = beta K: zeta = 0.26 % at the first mode, 5 % at 1 krad/s


def _model(N: int):
    """The arm's sparse model with its four position outputs (theta1, theta2, tip1, tip2).

    Velocity and acceleration outputs are left out: a descriptor system for pyMOR cannot express
    ``C_a M^-1`` sparsely, and a collocated velocity output keeps a peak ``|r_i| / (2a)`` of every
    mode on the line ``Re s = a`` (see docs/large.md), which no reduction removes.
    """
    from dataclasses import replace

    from flexred.models.examples.fe_arm import fe_arm

    model = fe_arm(N, rayleigh=RAYLEIGH).sparse_model(THETA)
    return replace(model, C_velocity=None, C_acceleration=None, outputs=model.outputs[:4])


def _rss_kb() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    return 0


def _run(route: str, N: int, queue) -> None:
    import resource

    try:
        if N > 3:  # warm-up on a tiny arm: imports and first-call set-up are not timed
            _run(route, 3, _Discard())
        model = _model(N)
        if route == "dense":
            from flexred.reduction import balanced
            from flexred.reduction.shifted import shifted_balanced_truncation_arrays

            dense = model.to_dense()
            A, B, C, D = dense.state_matrices()
            del dense
            balanced.DEFAULT_STABILITY_MARGIN_RTOL = 0.0  # see the module docstring
            before = _rss_kb()
            t0, c0 = time.perf_counter(), time.process_time()
            out = shifted_balanced_truncation_arrays(A, B, C, D, ORDER, SHIFT)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            reduced = (np.array(out.A), np.array(out.B), np.array(out.C), np.array(out.D))
            bound = float(out.error_bound)
        elif route == "dense_modal":
            import scipy.linalg as sla

            from flexred.reduction import balanced
            from flexred.reduction.shifted import shifted_balanced_truncation_arrays
            from flexred.reduction.structure_damped import _first_order

            Kd, Md = model.K.toarray(), model.M.toarray()
            Dd = model.damping.toarray()
            balanced.DEFAULT_STABILITY_MARGIN_RTOL = 0.0  # modal blocks: the rigid Jordan blocks are exact
            before = _rss_kb()
            t0, c0 = time.perf_counter(), time.process_time()
            w2, Phi = sla.eigh(Kd, Md)
            w2[np.abs(w2) <= 1e-9 * np.abs(Kd).sum(axis=0).max() / np.abs(Md).sum(axis=0).max()] = 0.0
            A, B, C, D = _first_order(w2, Phi.T @ Dd @ Phi, Phi.T @ model.B, model.C @ Phi,
                                      model.C_velocity @ Phi, model.C_acceleration @ Phi)
            out = shifted_balanced_truncation_arrays(A, B, C, D, ORDER, SHIFT)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            reduced = (np.array(out.A), np.array(out.B), np.array(out.C), np.array(out.D))
            bound = float(out.error_bound)
        elif route == "modal":
            from flexred.reduction.large import modal_shifted_balanced_truncation

            before = _rss_kb()
            t0, c0 = time.perf_counter(), time.process_time()
            out = modal_shifted_balanced_truncation(model, ORDER, SHIFT, n_modes=N_MODES)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            r = out.result.reduced
            reduced = tuple(np.array(x) for x in (r.A, r.B, r.C, r.D))
            bound = float(out.result.error_bound)
        elif route == "pymor":
            import scipy.sparse as sp
            from pymor.models.iosys import LTIModel
            from pymor.reductors.bt import BTReductor

            n = model.n
            I = sp.identity(n, format="csr")
            E = sp.block_diag([I, model.M], format="csc")
            A = sp.bmat([[None, I], [-model.K, -model.damping]], format="csc")
            A = (A - SHIFT * E).tocsc()
            Bf = np.vstack([np.zeros((n, 2)), model.B])
            Cf = np.hstack([np.vstack([model.C, np.zeros((model.C_velocity.shape[0], n))]),
                            np.vstack([np.zeros((model.C.shape[0], n)), model.C_velocity])])
            Cf = np.vstack([Cf, np.zeros((model.C_acceleration.shape[0], 2 * n))])
            if model.C_acceleration.shape[0]:
                raise RuntimeError("acceleration outputs are not set up for the pyMOR route")
            fom = LTIModel.from_matrices(A, Bf, Cf, E=E)
            before = _rss_kb()
            t0, c0 = time.perf_counter(), time.process_time()
            rom = BTReductor(fom).reduce(ORDER)
            elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
            Ar, Br, Cr, Dr, Er = rom.to_matrices()
            Er = np.eye(ORDER) if Er is None else np.asarray(Er)
            Ar = np.linalg.solve(Er, np.asarray(Ar)) + SHIFT * np.eye(ORDER)
            Br = np.linalg.solve(Er, np.asarray(Br))
            Dr = np.zeros((Cf.shape[0], 2)) if Dr is None else np.asarray(Dr)
            reduced = (Ar, Br, np.asarray(Cr), Dr)
            bound = float("nan")
        else:
            raise ValueError(route)
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        queue.put(dict(route=route, N=N, time=elapsed, cpu=cpu, memory_mb=(peak - before) / 1024.0, reduced=reduced,
                       bound=bound, error=None))
    except Exception as exc:  # reported in the table, the benchmark goes on
        queue.put(dict(route=route, N=N, error=f"{type(exc).__name__}: {str(exc)[:160]}"))


class _Discard:
    def put(self, item) -> None:
        pass


def _in_fresh_process(route: str, N: int) -> dict:
    import queue as queue_module

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_run, args=(route, N, queue))
    proc.start()
    try:
        out = queue.get(timeout=TIMEOUT)
    except queue_module.Empty:
        proc.terminate()
        out = dict(route=route, N=N, error=f"timed out after {TIMEOUT:.0f} s wall time")
    proc.join()
    return out


def _frequency_error(model, reduced) -> float:
    import control

    from flexred.reduction.large import shifted_frequency_error

    return shifted_frequency_error(model, control.ss(*reduced), SHIFT, _grid(model))


def _grid(model) -> np.ndarray:
    """0, log-spaced frequencies and every natural frequency of the full model (the peaks on the line)."""
    import scipy.linalg as sla

    omega_n = np.sqrt(np.clip(sla.eigh(model.K.toarray(), model.M.toarray(), eigvals_only=True), 0.0, None))  # dense: reference only
    return np.unique(np.concatenate([[0.0], np.geomspace(0.1, 1e4, 300), omega_n]))


def _peak(model) -> float:
    from flexred.reduction.large import sparse_frequency_response

    G = sparse_frequency_response(model, SHIFT + 1j * _grid(model))
    return float(max(np.linalg.norm(g, 2) for g in G))


def main() -> None:
    import os

    # one BLAS thread in every route (inherited by the spawned processes): CPU time is then the
    # work itself, comparable across routes even on a loaded machine
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[name] = "1"
    try:
        import pymor  # noqa: F401

        routes = ("dense", "dense_modal", "modal", "pymor")
    except ImportError:
        print("pyMOR is not installed: the pymor route is skipped (pip install -e '.[crosscheck]')")
        routes = ("dense", "dense_modal", "modal")
    print(f"FE arm, theta={THETA}, order={ORDER}, shift={SHIFT}, modal route with k={N_MODES} modes")
    print("x base, err/base: against 'dense', or 'dense_modal' where 'dense' failed")
    header = (f"{'states':>7} {'route':>11} {'wall s':>9} {'cpu s':>9} {'x base':>8} {'mem MB':>8} {'error':>11} "
              f"{'bound':>11} {'err/base':>9}")
    print(header)
    print("-" * len(header))
    for N in SIZES:
        model = _model(N)
        print(f"{2 * model.n} states: full model peak on Re s = {SHIFT}: {_peak(model):.4e}")
        rows = {}
        for route in routes:
            out = _in_fresh_process(route, N)
            if out.get("error") is None:
                out["err"] = _frequency_error(model, out["reduced"])
            rows[route] = out
        base = rows["dense"] if rows["dense"].get("error") is None else rows["dense_modal"]
        for route in routes:
            out = rows[route]
            if out.get("error"):
                print(f"{2 * model.n:>7} {route:>11}  failed: {out['error']}")
                continue
            speed = base["cpu"] / out["cpu"] if base.get("cpu") else float("nan")
            rel = out["err"] / base["err"] if base.get("err") else float("nan")
            print(f"{2 * model.n:>7} {route:>11} {out['time']:>9.3f} {out['cpu']:>9.3f} {speed:>8.1f} "
                  f"{out['memory_mb']:>8.1f} {out['err']:>11.4e} {out['bound']:>11.4e} {rel:>9.3f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
