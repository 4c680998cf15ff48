"""Array-level (shifted) balanced truncation against the bare LAPACK/SLICOT work.

Prints, for random stable systems with 8 and 40 states (2 inputs, 3 outputs), the best time per
call of

* ``floor``        two SLICOT SB03OD solves (each with its own Schur factorization, through the
                   public ``slycot.sb03od``) and one SVD of the product of the factors,
* ``floor_raw``    the same through slycot's f2py layer (no Python wrapper),
* ``floor_scipy``  two Bartels-Stewart solves (``scipy.linalg.solve_continuous_lyapunov``) and an
                   SVD of ``P Q`` (no factors; for orientation only),
* ``bt_arrays``    :func:`flexred.reduction.reductors.balanced.balanced_truncation_arrays` (validation, stability
                   margin, Lyapunov residual checks, truncation, result dataclass),
* ``shifted_arrays`` :func:`flexred.reduction.reductors.shifted.shifted_balanced_truncation_arrays` (shift 0.1),

and the ratio to ``floor``. The calls are interleaved and the minimum over 25 rounds is kept, so
that load from other processes affects all of them alike. Run with one BLAS thread for stable
numbers: ``OPENBLAS_NUM_THREADS=1 python benchmarks/balanced.py``.
"""

from __future__ import annotations

import os
import timeit

import numpy as np
import scipy.linalg
from slycot import sb03od
from slycot._wrapper import sb03od as sb03od_raw

from flexred.reduction.reductors.balanced import balanced_truncation_arrays
from flexred.reduction.reductors.shifted import shifted_balanced_truncation_arrays


def random_stable(rng, n: int, m: int, p: int):
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    return A, rng.standard_normal((n, m)), rng.standard_normal((p, n)), np.zeros((p, m))


def main() -> None:
    rng = np.random.default_rng(0)
    print("OPENBLAS_NUM_THREADS =", os.environ.get("OPENBLAS_NUM_THREADS"))
    for n in (8, 40):
        m, p = 2, 3
        A, B, C, D = random_stable(rng, n, m, p)

        def floor():
            Bp = np.zeros((n, n))
            Bp[:, :m] = B
            Uc, _, _ = sb03od(n, m, A.copy(), np.zeros((n, n)), Bp, "C", fact="N", trans="T")
            Cp = np.zeros((n, n))
            Cp[:p] = C
            Uo, _, _ = sb03od(n, p, A.copy(), np.zeros((n, n)), Cp, "C", fact="N", trans="N")
            return np.linalg.svd(Uo @ Uc)

        def floor_raw():
            Bp = np.zeros((n, n))
            Bp[:, :m] = B
            Uc = sb03od_raw("C", n, m, A.copy(), np.zeros((n, n)), Bp, fact="N", trans="T")[0]
            Cp = np.zeros((n, n))
            Cp[:p] = C
            Uo = sb03od_raw("C", n, p, A.copy(), np.zeros((n, n)), Cp, fact="N", trans="N")[0]
            return np.linalg.svd(Uo @ Uc)

        def floor_scipy():
            P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
            Q = scipy.linalg.solve_continuous_lyapunov(A.T, -C.T @ C)
            return np.linalg.svd(P @ Q)

        funcs = {
            "floor": floor,
            "floor_raw": floor_raw,
            "floor_scipy": floor_scipy,
            "bt_arrays": lambda: balanced_truncation_arrays(A, B, C, D, n // 2),
            "shifted_arrays": lambda: shifted_balanced_truncation_arrays(A, B, C, D, n // 2, 0.1),
        }
        number = 500 if n <= 8 else 50
        best = dict.fromkeys(funcs, np.inf)
        for _ in range(25):
            for name, func in funcs.items():
                best[name] = min(best[name], timeit.timeit(func, number=number) / number)
        base = best["floor"]
        print(
            f"n={n:2d} (m={m}, p={p}): "
            + " | ".join(f"{name} {t * 1e6:.1f} us ({t / base:.2f}x)" for name, t in best.items())
        )


if __name__ == "__main__":
    main()
