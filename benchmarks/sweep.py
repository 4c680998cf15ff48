"""Throughput of the configuration sweep against a python-control loop and the bare LAPACK floor.

Run from the repository root::

    python benchmarks/sweep.py                       # radial model, 19 x 37 grid, order 7, shift 0.2
    python benchmarks/sweep.py --model tangential --order 5

All figures come from the same run on the same grid and the same M(θ), K(θ):

* **flexred kernel**: the batched reduction of :mod:`reduction.sweep_kernel` (modal form,
  closed-form shifted Gramians, square-root balancing and truncation) for the whole grid,
  what ``flexred sweep`` does per chunk apart from poles and step responses;
* **flexred sweep**: :func:`reduction.sweep.sweep` end to end (M, K evaluation, validation,
  reduction, poles of full and reduced models, step responses on the horizon, Dataset), serial
  and on processes, and without the step responses (``horizon=None``). The sweep computes
  bitwise-identical (M, K) of a chunk once (the radial model does not depend on θ2, so its grid
  repeats every θ3 column); the kernel line and the tangential/coupled models show the speed
  without that;
* **python-control loop**: per configuration ``control.ss`` of ``(A - aI, B, C, 0)``,
  ``control.balred`` (slycot ab09ad) and the shift back ``control.ss(A_r + aI, ...)``;
* **floor**: the bare LAPACK work of a per-configuration balanced truncation, two Lyapunov solves
  and one SVD per configuration -- scipy ``solve_continuous_lyapunov`` (Bartels-Stewart) and
  slycot ``sb03od`` (Hammarling, Cholesky factors directly).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
# running "python benchmarks/sweep.py" puts benchmarks/ first on sys.path, where benchmarks/codegen.py
# would shadow the codegen package
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]


def _load_model(name: str):
    if name == "toy":  # codegen's 5-coordinate toy model (3 rigid + 2 flexible modes), generated code
        import codegen
        from codegen.toy import TOY_PARAMETER_NAMES, toy_model

        params = dict(zip(TOY_PARAMETER_NAMES, (1.0, 0.8, 0.5, 1.2, 0.7, 1.0, 0.8, 30.0, 20.0, 5.0)))
        return codegen.from_symbolic(toy_model()), params, "codegen toy model (generated)"
    import codegen
    from reduction.sweep import _default_parameters

    try:
        model = codegen.load(name)
        how = "codegen.load"
    except Exception as exc:  # noqa: BLE001 - report it and generate from the symbolic model directly
        from models.manipulator.symbolic import symbolic_model

        model = codegen.from_symbolic(symbolic_model(name))
        how = f"codegen.from_symbolic (codegen.load failed: {type(exc).__name__}: {exc})"
    return model, _default_parameters(model), f"{name}, generated ({how}, backend {model.backend})"


def _best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="radial")
    parser.add_argument("--theta2", default="0:90:19")
    parser.add_argument("--theta3", default="0:180:37")
    parser.add_argument("--order", type=int, default=None)
    parser.add_argument("--shift", type=float, default=0.2)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args(argv)

    import control
    import scipy.linalg as sla
    from slycot import sb03od

    from reduction import sweep_kernel as kernel
    from reduction.executors import local_cores
    from reduction.sweep import parse_axis, sweep

    model, params, label = _load_model(args.model)
    a = args.shift
    t2, t3 = parse_axis(args.theta2, "theta2").degrees, parse_axis(args.theta3, "theta3").degrees
    g2, g3 = np.meshgrid(t2, t3, indexing="ij")
    angles = np.deg2rad(np.stack([np.zeros(g2.size), g2.ravel(), g3.ravel()], axis=1))
    N = angles.shape[0]
    M, K = model.M_K_batch(angles, params)
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    n = M.shape[1]
    order = args.order if args.order is not None else 2 * n - 1
    print(f"model: {label}; {t2.size} x {t3.size} = {N} configurations, {2 * n} states -> order {order}, shift {a}")
    print(f"cores: {local_cores()}; numpy {np.__version__}, control {control.__version__}")

    # first-order realizations of the contract, built once (not timed for the baselines)
    A_all = np.zeros((N, 2 * n, 2 * n))
    A_all[:, :n, n:] = np.eye(n)
    A_all[:, n:, :n] = -np.linalg.solve(M, K)
    B_all = np.concatenate([np.zeros((N, n, B.shape[1])), np.linalg.solve(M, np.broadcast_to(B, (N,) + B.shape))], axis=1)
    C_all = np.concatenate([C, np.zeros_like(C)], axis=1)
    A_shift = A_all - a * np.eye(2 * n)

    def flexred_kernel():
        modal = kernel.modal_form(M, K, B, C)
        return kernel.balance_and_truncate(modal, a, np.full(N, order), order)

    def control_loop():
        for k in range(N):
            sys_k = control.ss(A_shift[k], B_all[k], C_all, 0)
            red = control.balred(sys_k, order)
            control.ss(red.A + a * np.eye(red.nstates), red.B, red.C, red.D)  # balred may stop at the minimal order

    def floor_scipy():
        for k in range(N):
            P = sla.solve_continuous_lyapunov(A_shift[k], -B_all[k] @ B_all[k].T)
            Q = sla.solve_continuous_lyapunov(A_shift[k].T, -C_all.T @ C_all)
            np.linalg.svd(P @ Q)  # one SVD of the same size as the square-root method's

    def _factor(Ak, Bt):
        m_rows, nn = Bt.shape
        padded = np.zeros((max(m_rows, nn), nn))
        padded[:m_rows] = Bt
        U, scale, _ = sb03od(nn, m_rows, Ak.copy(), np.zeros((nn, nn)), padded, dico="C")
        return U / scale

    def floor_slycot():
        for k in range(N):
            Uc = _factor(A_shift[k].T, B_all[k].T)
            Uo = _factor(A_shift[k], C_all)
            np.linalg.svd(Uo @ Uc.T)

    kw = dict(theta2=t2, theta3=t3, order=order, shift=a, params=params, progress=False)
    timings = {
        "flexred kernel (reduction only, serial)": _best(flexred_kernel, args.repeat),
        "flexred sweep (no step responses, serial)": _best(lambda: sweep(model, executor="serial", horizon=None, **kw), args.repeat),
        "flexred sweep (everything, serial)": _best(lambda: sweep(model, executor="serial", **kw), args.repeat),
        f"flexred sweep (everything, {local_cores()} processes)": _best(
            lambda: sweep(model, executor="processes", chunk_size=max(16, -(-N // (4 * local_cores()))), **kw), args.repeat
        ),
        "python-control loop (ss + balred + shift back)": _best(control_loop, max(1, args.repeat - 1)),
        "floor: scipy Lyapunov x2 + SVD": _best(floor_scipy, max(1, args.repeat - 1)),
        "floor: slycot sb03od x2 + SVD": _best(floor_slycot, max(1, args.repeat - 1)),
    }
    # agreement of the kernel with the python-control loop (HSVs), so the speed is for the same numbers
    red = flexred_kernel()
    hsv_ref = np.array([control.hankel_singular_values(control.ss(A_shift[k], B_all[k], C_all, 0)) for k in range(0, N, max(1, N // 20))])
    hsv_err = np.abs(red.hsv[:: max(1, N // 20)] - hsv_ref).max() / hsv_ref.max()

    keys = np.concatenate([M.reshape(N, -1), K.reshape(N, -1)], axis=1)
    print(f"distinct (M, K) among the {N} configurations: {np.unique(keys, axis=0).shape[0]}")
    width = max(len(k) for k in timings)
    print(f"\n{'':{width}}  {'time [s]':>9}  {'configs/s':>10}")
    for name, t in timings.items():
        print(f"{name:{width}}  {t:9.4f}  {N / t:10.0f}")
    loop = timings["python-control loop (ss + balred + shift back)"]
    floor = min(timings["floor: scipy Lyapunov x2 + SVD"], timings["floor: slycot sb03od x2 + SVD"])
    print()
    for name in [k for k in timings if k.startswith("flexred")]:
        t = timings[name]
        print(f"{name:{width}}  {loop / t:6.1f}x the python-control loop, {floor / t:6.2f}x the floor's speed")
    print(f"\nmax relative HSV difference kernel vs python-control (hankel_singular_values), 20 configs: {hsv_err:.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
