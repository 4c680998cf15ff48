"""Benchmark of parametric reduced models (issue 10): accuracy over the box, build and evaluation time.

Run from the repository root::

    python benchmarks/lpv.py                       # radial, tangential, coupled; both methods
    python benchmarks/lpv.py --cases coupled --n-validation 400

For every case and method it prints the order, the largest relative H∞ error (Re s = shift) over
the random validation set of the parametric model, of local reductions of the same order at the
same configurations (the best that order can do with this reduction) and of element-wise
interpolation of independent per-configuration models, the ratio parametric / local (target
<= 2), the largest relative step errors, and the build time. Then the evaluation time per
configuration of the global model (batched, N configurations): ``ParametricROM.matrices``
(M_r, K_r, D_r, B_r, C_r), ``state_matrices`` (A, B, C, D), the exported casadi
``rom_matrices`` mapped over chunks of 1000, against the baseline measured in the same run: the
full model's generated ``M(θ)``, ``K(θ)`` (``codegen.load(...).M_K_batch``). Timings are the best
of ``--repeat`` runs (the machine is shared).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

CASES = {
    "radial": ({"theta3": (0, 180, 19)}, 6),
    "tangential": ({"theta2": (0, 90, 7), "theta3": (0, 180, 13)}, 4),
    "coupled": ({"theta2": (0, 90, 7), "theta3": (0, 180, 13)}, 10),
    # the finite-element arm of flexred.models.examples.fe_arm, 500 elements per link: n = 2002
    "fe_arm": ({"theta2": (0, 180, 7)}, 40),
}
FE_ELEMENTS = 500


def _best(fn, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def _eval_times(name, rom, box, n, repeat, model=None):
    import casadi as ca

    from flexred import codegen
    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.parametric.export import casadi_functions

    theta = box.random(n, 123)
    full_angles = np.zeros((n, 3))
    for i, a in enumerate(box.names):
        full_angles[:, int(a[-1]) - 1] = theta[:, i]
    f = casadi_functions(rom)["rom_matrices"]
    chunk = 1000
    fmap = f.map(chunk)
    blocks = [theta[i : i + chunk].T for i in range(0, n - n % chunk, chunk)]

    def run_casadi():
        for b in blocks:
            fmap(b)

    if name == "fe_arm":  # baseline: the full (dense, n = 2002) M(θ), K(θ), D(θ) of the affine form, one configuration
        baseline = _best(lambda: model.evaluate(theta[:1]), repeat) * 1e6
    else:
        gen = codegen.load(name)
        baseline = _best(lambda: gen.M_K_batch(full_angles, DEFAULT_NORMALIZED), repeat) / n * 1e6
    out = {
        "baseline_full_M_K_us": baseline,
        "matrices_us": _best(lambda: rom.matrices(theta), repeat) / n * 1e6,
        "state_matrices_us": _best(lambda: rom.state_matrices(theta), repeat) / n * 1e6,
        "casadi_map_us": _best(run_casadi, repeat) / (len(blocks) * chunk) * 1e6,
    }
    return out


def _g(x) -> str:
    return f"{'-':>9s}" if x is None else f"{x:9.3g}"


def _parser() -> argparse.ArgumentParser:
    """The command line of :func:`main`."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="*", default=list(CASES))
    parser.add_argument("--methods", nargs="*", default=["global", "aligned"])
    parser.add_argument("--n-validation", type=int, default=200)
    parser.add_argument(
        "--n-validation-fe", type=int, default=8, help="validation angles of the FE arm (slow: n = 2002)"
    )
    parser.add_argument("--n-eval", type=int, default=20000)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    return parser


def _print_tables(rows, n_eval: int, repeat: int) -> None:
    """The accuracy and build-time table of every ``(case, method, result)`` row, then the evaluation-time table
    of the global ones (``n_eval`` configurations batched, best of ``repeat``)."""
    print("\naccuracy (relative H∞ error on Re s = 0.2, max over the random validation set) and build time")
    print(
        "(the fe_arm errors are on a frequency grid from its lowest 80 modes plus the static part of the "
        "others; no step errors for it)"
    )
    print(
        f"{'model':10s} {'method':8s} {'order':>5s} {'param':>9s} {'local':>9s} {'elemwise':>9s} {'ratio':>6s} "
        f"{'step p':>9s} {'step loc':>9s} {'step elem':>9s} {'samples':>7s} {'build s':>7s}"
    )
    for name, method, r in rows:
        print(
            f"{name:10s} {method:8s} {r['order']:5d} {r['max_validation_error']:9.3g} {r['max_local_error']:9.3g} "
            f"{r['max_elementwise_error']:9.3g} {r['ratio_to_local']:6.2f} {_g(r['max_validation_step_error'])} "
            f"{_g(r['max_local_step_error'])} {_g(r['max_elementwise_step_error'])} {r['n_samples']:7d} "
            f"{r['build_time_s']:7.2f}"
        )
    print(
        f"\nevaluation per configuration [µs], N = {n_eval} batched, best of {repeat} "
        "(ratio = baseline full M(θ),K(θ) / this)"
    )
    print(
        f"{'model':10s} {'full M,K':>9s} {'matrices':>9s} {'ratio':>6s} {'A,B,C,D':>9s} {'ratio':>6s} "
        f"{'casadi':>9s} {'ratio':>6s}"
    )
    for name, method, r in rows:
        if method != "global":
            continue
        b = r["baseline_full_M_K_us"]
        print(
            f"{name:10s} {b:9.3f} {r['matrices_us']:9.3f} {b / r['matrices_us']:6.2f} {r['state_matrices_us']:9.3f} "
            f"{b / r['state_matrices_us']:6.2f} {r['casadi_map_us']:9.3f} {b / r['casadi_map_us']:6.2f}"
        )


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if "fe_arm" in args.cases:
        try:
            import flexred.models.examples.fe_arm  # noqa: F401
        except ImportError:
            print("fe_arm: flexred.models.examples.fe_arm is not installed; skipped", file=sys.stderr)
            args.cases = [c for c in args.cases if c != "fe_arm"]

    from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED
    from flexred.reduction.parametric import AngleBox, build_parametric
    from flexred.reduction.parametric.build import model_for_box

    rows, results = [], {}
    for name in args.cases:
        spec, order = CASES[name]
        box = AngleBox.from_degrees(spec)
        if name == "fe_arm":
            model = model_for_box(name, box, {"n_elements": FE_ELEMENTS})
            methods, n_val, n_check = ["global"], args.n_validation_fe, 4
        else:
            model = model_for_box(name, box, DEFAULT_NORMALIZED)
            methods, n_val, n_check = args.methods, args.n_validation, 32
        for method in methods:
            built = build_parametric(model, box, order=order, method=method, n_validation=n_val, n_check=n_check)
            s = built.report.summary()
            res = {
                k: s[k]
                for k in (
                    "order",
                    "max_validation_error",
                    "max_local_error",
                    "max_elementwise_error",
                    "ratio_to_local",
                    "max_validation_step_error",
                    "max_local_step_error",
                    "max_elementwise_step_error",
                    "build_time_s",
                    "n_samples",
                )
            }
            if method == "global":
                res.update(_eval_times(name, built.rom, box, args.n_eval, args.repeat, model))
                res["n"] = model.n
            results[f"{name}/{method}"] = res
            rows.append((name, method, res))
            print(
                f"{name:10s} {method:8s} done: {res['max_validation_error']:.3g} in {res['build_time_s']:.1f} s",
                file=sys.stderr,
            )

    _print_tables(rows, args.n_eval, args.repeat)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
