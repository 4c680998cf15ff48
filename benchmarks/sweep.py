"""Throughput of the configuration sweep against the python-control loop a user would write.

Run from the repository root::

    python benchmarks/sweep.py                                  # radial, tangential, coupled on 46 x 91
    python benchmarks/sweep.py --models coupled --grid 0:90:91,0:180:181 --loop-sample 100

For every model (radial, tangential, coupled) and method (the sweep's default, ``structure_bt`` and the report's
``shifted_bt``), on one grid, shift 0.2, the method's default order, step responses on 501 samples
of [0, 5] (the sweep's defaults), this prints **configurations per second per distinct
configuration** (bitwise-distinct M, K; the radial model does not depend on θ2, so its 46 x 91 grid
has 91: a sweep gets no credit for de-duplicating) for

* **flexred sweep (CLI)**: the ``flexred sweep`` command as a subprocess, end to end: interpreter
  start, imports, the sweep, the NetCDF file and the summary PNG;
* **compute, step errors**: :func:`flexred.reduction.sweep.sweep` in-process, no file, no figure
  (``executor="auto"``);
* **compute, no step errors**: the same with ``horizon=None``;
* **python-control loop, step errors**: what a user writes without flexred, per configuration:
  ``control.ss`` of the contract's realization ``A = [[0, I], [-M⁻¹K, 0]]``, the report's shifted
  balanced truncation through python-control (``control.balred`` of ``(A - aI, B, C)``, slycot
  ab09ad, shifted back), ``control.step_response`` of the full and the reduced model on the same
  501 samples, the largest difference, the reduced poles. Timed on ``--loop-sample`` configurations
  spread over the grid (the loop does the same work for every configuration);
* **python-control loop, no step errors**: the same without the step responses.

* **closed-form floor, steps**: the least work any step-error sweep of these models does, in-process
  on the distinct configurations: the modal form (Cholesky of M, ``eigh``, modal gains) and the
  closed-form step response of the modes a modal truncation of the same order drops, on the same
  samples, with its largest value per channel (:func:`closed_form_floor`); printed beside
  "compute, steps" with their ratio;
* **fixed cost**: ``flexred sweep`` on a one-configuration grid (θ2 = 45°, θ3 = 90°, and θ2 = 90°,
  θ3 = 0° at order 10, a configuration with modes without input-output effect), warm code cache,
  NetCDF file and summary PNG included.

The machine's load average (``os.getloadavg``) is printed with every table: on a shared machine
the figures are under that load, not idle ones.

The ratios compare like with like: compute with step errors and the CLI against the loop with
step errors, compute without against the loop without. python-control has no structure-preserving
reduction, so the loop is the same for both methods (the report's algorithm). A breakdown of the
CLI's time (interpreter and imports, M(θ) K(θ), the reduction kernel, poles, step errors, the rest
of the sweep, the NetCDF write, the figure) follows for every model and method. Every time is the
best of ``--repeat`` runs (the machine is shared; expect ±30 % between runs). The loop's step
errors are compared with the sweep's at the sampled configurations (same numbers for shifted_bt).
"""

from __future__ import annotations

import argparse
import inspect
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

# running "python benchmarks/sweep.py" puts benchmarks/ first on sys.path, where a benchmark
# module named like a package (benchmarks/codegen*.py) could shadow it
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

MODELS = ("radial", "tangential", "coupled")
SHIFT, HORIZON, N_TIME = 0.2, 5.0, 501
LINES = ("CLI", "compute, steps", "compute, no steps", "loop, steps", "loop, no steps")


def load_line() -> str:
    """The machine's load average, for the line above every table."""
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f} (1, 5, 15 min) on {os.cpu_count()} cores"


def _cpu_seconds() -> float:
    """CPU time [s] of this process and of its finished children (user + system)."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


#: the clock of every time: wall (``time.perf_counter``) or CPU (``--clock cpu``: this process and its
#: children, user + system; on a loaded shared machine it is inflated much less than the wall time)
CLOCK = {"now": time.perf_counter}


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = CLOCK["now"]()
        fn()
        best = min(best, CLOCK["now"]() - t0)
    return best


def _grid(text: str):
    from flexred.reduction.sweep import parse_axis

    t2, t3 = text.split(",")
    return parse_axis(t2, "theta2").degrees, parse_axis(t3, "theta3").degrees


def default_method() -> str:
    from flexred.reduction.sweep import sweep

    return inspect.signature(sweep).parameters["method"].default


def _setup(name: str, t2, t3):
    from flexred import codegen
    from flexred.reduction.sweep import default_parameters

    model = codegen.load(name)
    params = default_parameters(model)
    g2, g3 = np.meshgrid(t2, t3, indexing="ij")
    angles = np.deg2rad(np.stack([np.zeros(g2.size), g2.ravel(), g3.ravel()], axis=1))
    M, K = model.M_K_batch(angles, params)
    return model, params, angles, np.ascontiguousarray(M, float), np.ascontiguousarray(K, float)


def _flexred_command() -> list[str]:
    script = Path(sys.executable).parent / "flexred"
    if script.exists():
        return [str(script)]
    return [sys.executable, "-c", "import sys; from flexred.reduction.cli import main; sys.exit(main())"]


def python_control_loop(M, K, B, C, order: int, rows, with_steps: bool):
    """The per-configuration loop of the module docstring; returns {row: step error} (NaN if short)."""
    import control

    n = M.shape[1]
    times = np.linspace(0.0, HORIZON, N_TIME)
    errors = {}
    for k in rows:
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -np.linalg.solve(M[k], K[k])
        Bf = np.vstack([np.zeros_like(B), np.linalg.solve(M[k], B)])
        Cf = np.hstack([C, np.zeros_like(C)])
        full = control.ss(A, Bf, Cf, 0)
        shifted = control.balred(control.ss(A - SHIFT * np.eye(2 * n), Bf, Cf, 0), order)
        reduced = control.ss(shifted.A + SHIFT * np.eye(shifted.nstates), shifted.B, shifted.C, shifted.D)
        control.poles(reduced)
        if with_steps:
            y_full = control.step_response(full, times).outputs
            y_red = control.step_response(reduced, times).outputs
            errors[k] = float(np.abs(y_full - y_red).max()) if reduced.nstates == order else np.nan
    return errors


def _cli_breakdown(name: str, method: str, t2, t3, repeat: int, workdir: Path) -> dict[str, float]:
    """Where the CLI's time goes: seconds per part (in-process, the sweep's own functions)."""
    from flexred.reduction.sweep import kernel
    from flexred.reduction.sweep import sweep
    from flexred.reduction.sweep.chunk import _reduced_poles
    from flexred.reduction.sweep.summary import plot_summary

    model, params, angles, M, K = _setup(name, t2[:1], t3[:1])
    kw = dict(theta2=t2, theta3=t3, method=method, shift=SHIFT, progress=False)
    parts = {}
    env = dict(os.environ)
    parts["interpreter + imports"] = _best(
        lambda: subprocess.run([sys.executable, "-c", "import flexred.reduction.cli.sweep, flexred.reduction.sweep, "
                                "flexred.reduction.sweep.summary, matplotlib.figure, xarray"], check=True, env=env),
        repeat,
    )  # fmt: skip
    out = workdir / "b.nc"

    def with_file():
        for p in (out, out.with_suffix(".png")):
            p.unlink(missing_ok=True)
        return sweep(model, out=out, **kw)

    t_file = _best(with_file, repeat)
    t_mem = _best(lambda: sweep(model, **kw), repeat)
    ds = with_file()
    parts["figure (PNG)"] = _best(lambda: plot_summary(ds, workdir / "b.png"), repeat)
    parts["NetCDF write + read-back"] = max(0.0, t_file - t_mem)
    # the compute, by stage, on the distinct configurations (what the sweep computes)
    _, _, _, M, K = _setup(name, t2, t3)
    keys = np.concatenate([M.reshape(M.shape[0], -1), K.reshape(K.shape[0], -1)], axis=1)
    _, first = np.unique(keys, axis=0, return_index=True)
    M, K = M[np.sort(first)], K[np.sort(first)]
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    g2, g3 = np.meshgrid(t2, t3, indexing="ij")
    all_angles = np.deg2rad(np.stack([np.zeros(g2.size), g2.ravel(), g3.ravel()], axis=1))
    parts["M(θ), K(θ) (codegen)"] = _best(lambda: model.M_K_batch(all_angles, params), repeat)
    times = np.linspace(0.0, HORIZON, N_TIME)
    from flexred.reduction.reductors.methods import default_order

    order = default_order(method, 2 * M.shape[1])
    modal = kernel.modal_form(M, K, B, C)
    t_modal = _best(lambda: kernel.modal_form(M, K, B, C), repeat)
    if method == "shifted_bt":
        red = kernel.balance_and_truncate(modal, SHIFT, np.full(M.shape[0], order), order)
        t_red = _best(lambda: kernel.balance_and_truncate(modal, SHIFT, np.full(M.shape[0], order), order), repeat)
        ok = red.valid
        sub = kernel.ModalForm(*(np.asarray(a)[ok] for a in (modal.omega2, modal.Phi, modal.beta, modal.gamma)))
        parts["poles of the reduced models"] = _best(lambda: _reduced_poles(red.A, red.order, order), repeat)
        parts["step errors"] = _best(
            lambda: kernel.step_response_errors(
                sub, red.A[ok], red.B[ok], red.C[ok], red.D[ok], times, per_channel=True
            ),
            repeat,
        )
    elif method == "structure_bt":
        red = kernel.structure_bt(modal, SHIFT, order, dc_correction=False)  # the sweep's default
        t_red = _best(lambda: kernel.structure_bt(modal, SHIFT, order, dc_correction=False), repeat)
        parts["poles of the reduced models"] = 0.0  # ±jω_r, read off the modal form
        parts["step errors"] = _best(
            lambda: kernel.modal_step_response_errors(modal, red, times, per_channel=True), repeat
        )
    else:
        t_red = np.nan
    parts["reduction kernel (modal form, Gramians, SVD)"] = t_modal + t_red
    known = sum(parts[k] for k in ("M(θ), K(θ) (codegen)", "reduction kernel (modal form, Gramians, SVD)",
                                   "poles of the reduced models", "step errors"))  # fmt: skip
    parts["rest of sweep() (checks, de-duplication, chunks, Dataset)"] = max(0.0, t_mem - known)
    return parts


def closed_form_floor(modal, order: int, times) -> tuple[np.ndarray, np.ndarray]:
    """The floor of a step-error sweep: the closed-form step error of the modes that a modal truncation
    to ``order`` states drops (the highest ones), largest per channel, (N, p, m); the modal form is timed
    separately by the caller."""
    from flexred.reduction.sweep import kernel

    keep = order // 2
    dropped = kernel.ModalForm(omega2=modal.omega2[:, keep:], Phi=modal.Phi[:, :, keep:], beta=modal.beta[:, keep:],
                               gamma=modal.gamma[:, :, keep:])  # fmt: skip
    dt = float(times[1] - times[0])
    L, J = kernel._time_blocks(times.size)
    Y = kernel._full_block_outputs(dropped, dt, L, J)  # (N, p, L, J, m), the closed form of the kernel
    N, p, _, _, m = Y.shape
    Y[:, :, times.size - (J - 1) * L :, J - 1, :] = 0.0  # beyond the last sample
    Z = Y.reshape(N, p, L, J * m)  # extremes over L first (contiguous rows), then over J
    top = Z.max(axis=2).reshape(N, p, J, m).max(axis=2)
    bottom = Z.min(axis=2).reshape(N, p, J, m).min(axis=2)
    return np.maximum(top, -bottom)


def floor_seconds(name: str, order: int, t2, t3, repeat: int) -> float:
    """Seconds of the closed-form floor (modal form + :func:`closed_form_floor`) on the distinct configurations."""
    from flexred.reduction.sweep import kernel

    model, _, _, M, K = _setup(name, t2, t3)
    keys = np.concatenate([M.reshape(M.shape[0], -1), K.reshape(K.shape[0], -1)], axis=1)
    _, first = np.unique(keys, axis=0, return_index=True)
    M, K = M[np.sort(first)], K[np.sort(first)]
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    times = np.linspace(0.0, HORIZON, N_TIME)
    batch = 256  # the sweep's chunks: arrays of a few MB

    def run():
        for start in range(0, M.shape[0], batch):
            modal = kernel.modal_form(M[start : start + batch], K[start : start + batch], B, C)
            closed_form_floor(modal, order, times)

    return _best(run, repeat)


def fixed_cost(name: str, repeat: int, workdir: Path) -> dict[str, float]:
    """Wall seconds of ``flexred sweep`` on one-configuration grids (warm cache, file and figure included)."""
    out = workdir / f"fixed-{name}.nc"
    seconds = {}
    # the second: modes without input-output effect, order 10 (the minimal order there; the default 12 fails)
    for t2, t3, extra in (("45:45:1", "90:90:1", []), ("90:90:1", "0:0:1", ["--order", "10"])):
        command = _flexred_command() + ["sweep", "--model", name, "--theta2", t2, "--theta3", t3, "--out", str(out), "--quiet",
                                        *extra]  # fmt: skip

        cpu = []

        def cli():
            for p in (out, out.with_suffix(".png")):
                p.unlink(missing_ok=True)
            before = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run(command, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            after = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu.append(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)

        cli()  # warm the code cache
        cpu.clear()
        where = f"theta2={t2.split(':')[0]}, theta3={t3.split(':')[0]}" + (f", order {extra[1]}" if extra else "")
        seconds[where] = _best(cli, repeat)
        seconds[where + " (CPU)"] = min(cpu)
    return seconds


_LOOP_CACHE: dict[str, tuple] = {}


def bench(name: str, method: str, t2, t3, repeat: int, loop_sample: int, workdir: Path) -> dict:
    """Times [s] of every line for one model and method, plus the breakdown."""
    from flexred.reduction.reductors.methods import default_order
    from flexred.reduction.sweep import sweep

    model, params, angles, M, K = _setup(name, t2, t3)
    N, n = M.shape[0], M.shape[1]
    B, C = np.asarray(model.B, float), np.asarray(model.C, float)
    keys = np.concatenate([M.reshape(N, -1), K.reshape(N, -1)], axis=1)
    distinct = np.unique(keys, axis=0).shape[0]
    order = default_order(method, 2 * n)
    grid = (f"{t2[0]:g}:{t2[-1]:g}:{t2.size}", f"{t3[0]:g}:{t3[-1]:g}:{t3.size}")
    out = workdir / f"{name}-{method}.nc"
    command = _flexred_command() + ["sweep", "--model", name, "--theta2", grid[0], "--theta3", grid[1],
                                    "--method", method, "--order", str(order), "--shift", str(SHIFT), "--out", str(out),
                                    "--quiet"]  # fmt: skip

    def cli():
        for p in (out, out.with_suffix(".png")):
            p.unlink(missing_ok=True)
        subprocess.run(command, check=True)

    kw = dict(theta2=t2, theta3=t3, method=method, order=order, shift=SHIFT, params=params, progress=False)
    sweep(model, theta2=t2[:1], theta3=t3[:2], method=method, order=order, shift=SHIFT, params=params, progress=False)
    rows = np.unique(np.linspace(0, N - 1, min(loop_sample, N)).round().astype(int))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # slycot's "selected order greater than the minimal order"
        times = {
            "CLI": _best(cli, repeat),
            "compute, steps": _best(lambda: sweep(model, **kw), repeat),
            "compute, no steps": _best(lambda: sweep(model, horizon=None, **kw), repeat),
        }
        if name not in _LOOP_CACHE:  # the same loop for every method
            _LOOP_CACHE[name] = (
                _best(lambda: python_control_loop(M, K, B, C, 2 * n - 1, rows, True), max(1, repeat - 1)),
                _best(lambda: python_control_loop(M, K, B, C, 2 * n - 1, rows, False), repeat),
                python_control_loop(M, K, B, C, 2 * n - 1, rows, True),
            )
        times["loop, steps"], times["loop, no steps"], loop_errors = _LOOP_CACHE[name]
    times["floor, steps"] = floor_seconds(name, order, t2, t3, repeat)
    rates = {k: (distinct if not k.startswith("loop") else rows.size) / t for k, t in times.items()}
    agreement = np.nan
    if method == "shifted_bt":
        ds = sweep(model, **kw)
        ours = ds.step_error.values.reshape(-1)[rows]
        theirs = np.array([loop_errors[k] for k in rows])
        ok = np.isfinite(ours) & np.isfinite(theirs)
        agreement = float(np.abs(ours[ok] - theirs[ok]).max() / np.abs(theirs[ok]).max()) if ok.any() else np.nan
    return {
        "name": name,
        "method": method,
        "order": order,
        "N": N,
        "distinct": distinct,
        "states": 2 * n,
        "rates": rates,
        "loop_rows": rows.size,
        "agreement": agreement,
        "breakdown": _cli_breakdown(name, method, t2, t3, repeat, workdir),
        "cli_seconds": times["CLI"],
    }


def table(results: list[dict], default: str) -> str:
    """The markdown table of docs/performance.md."""
    head = ("| model | method | configs (distinct) | " + " | ".join(LINES) + " | closed-form floor, steps | CLI ÷ loop | "
            "compute ÷ loop, steps | compute ÷ loop, no steps | compute ÷ floor, steps (time) |")  # fmt: skip
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for r in results:
        x = r["rates"]
        method = r["method"] + (" (default)" if r["method"] == default else "")
        lines.append(
            f"| {r['name']} | {method}, order {r['order']} | {r['N']} ({r['distinct']}) | "
            + " | ".join(f"{x[k]:,.0f}" for k in LINES)
            + f" | {x['floor, steps']:,.0f} | **{x['CLI'] / x['loop, steps']:.0f}x** | {x['compute, steps'] / x['loop, steps']:.0f}x | "
            f"{x['compute, no steps'] / x['loop, no steps']:.1f}x | {x['floor, steps'] / x['compute, steps']:.2f}x |"
        )
    return "\n".join(lines)


def breakdown_table(results: list[dict]) -> str:
    parts = list(results[0]["breakdown"])
    order = [p for p in ("interpreter + imports", "M(θ), K(θ) (codegen)", "reduction kernel (modal form, Gramians, SVD)",
                         "poles of the reduced models", "step errors", "rest of sweep() (checks, de-duplication, chunks, Dataset)",
                         "NetCDF write + read-back", "figure (PNG)") if p in parts]  # fmt: skip
    head = "| part [s] | " + " | ".join(f"{r['name']} {r['method']}" for r in results) + " |"
    lines = [head, "|" + "---|" * (len(results) + 1)]
    for p in order:
        lines.append(f"| {p} | " + " | ".join(f"{r['breakdown'][p]:.3f}" for r in results) + " |")
    lines.append(
        "| **CLI end to end (measured)** | " + " | ".join(f"**{r['cli_seconds']:.2f}**" for r in results) + " |"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default=",".join(MODELS), help="comma-separated model names")
    parser.add_argument(
        "--methods",
        default=None,
        help="comma-separated methods (default: the sweep's default, structure_bt and shifted_bt)",
    )
    parser.add_argument("--grid", default="0:90:46,0:180:91", help="THETA2,THETA3 [deg] (default 0:90:46,0:180:91)")
    parser.add_argument("--loop-sample", type=int, default=60, help="configurations timed in the python-control loop")
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="time on the wall clock (default) or in CPU seconds of the process and its children",
    )
    args = parser.parse_args(argv)
    if args.clock == "cpu":
        CLOCK["now"] = _cpu_seconds

    import control

    from flexred.reduction.sweep.executors import local_cores

    default = default_method()
    methods = args.methods.split(",") if args.methods else list(dict.fromkeys([default, "structure_bt", "shifted_bt"]))
    t2, t3 = _grid(args.grid)
    print(
        f"grid theta2 {args.grid.split(',')[0]}, theta3 {args.grid.split(',')[1]} ({t2.size * t3.size} configurations), "
        f"shift {SHIFT}, step responses on {N_TIME} samples of [0, {HORIZON:g}]; the loop on {args.loop_sample} "
        f"configurations; best of {args.repeat}; {args.clock} clock; {local_cores()} cores; numpy {np.__version__}, control {control.__version__}\n"
    )
    started = time.perf_counter()
    workdir = Path(tempfile.mkdtemp(prefix="flexred-bench-"))
    try:
        results = [bench(name, method, t2, t3, args.repeat, args.loop_sample, workdir)
                   for name in args.models.split(",") if name for method in methods]  # fmt: skip
        fixed = {name: fixed_cost(name, args.repeat, workdir) for name in args.models.split(",") if name}
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    print("configurations per second per distinct configuration (the loop: per configuration)")
    print(load_line() + "\n")
    print(table(results, default))
    print("\nwhere the time of `flexred sweep` goes [s] (in-process, best of the repeats; the parts overlap a little)")
    print(load_line() + "\n")
    print(breakdown_table(results))
    print("\nfixed cost: `flexred sweep` on a one-configuration grid, warm cache, NetCDF and PNG included [s];")
    print(
        f"time on the {args.clock} clock (best of the repeats) and the child's CPU time (user + system), which load inflates less"
    )
    print(load_line() + "\n")
    for name, seconds in fixed.items():
        print(f"{name}: " + ", ".join(f"{where}: {value:.2f}" for where, value in seconds.items()))
    for r in results:
        if np.isfinite(r["agreement"]):
            print(f"\n{r['name']} {r['method']}: step errors of the loop and the sweep at {r['loop_rows']} configurations "
                  f"agree to {r['agreement']:.1e} (largest difference / largest error)", end="")  # fmt: skip
    print(f"\n\nbenchmark time {time.perf_counter() - started:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
