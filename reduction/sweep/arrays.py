"""The per-configuration arrays of one chunk of a sweep, shared by every reduction path of a chunk.

:mod:`flexred.reduction.sweep.chunk` (undamped models, the batched kernel) and
:mod:`flexred.reduction.sweep.general` (damping, velocity or acceleration outputs) both fill the same
arrays: empty ones (:func:`empty_reduction`), the first failure's reason (:func:`note_failure`),
the registered method called once per configuration (:func:`generic_reductions`), the reduced
poles (:func:`reduced_poles`) and the common end (:func:`finish_arrays`: status of non-finite
results, right-half-plane counts, certificates). Kept here, apart from both, so that neither
imports the other.
"""

from __future__ import annotations

import numpy as np

from flexred.models.errors import FlexredError, FlexredValueError
from flexred.reduction.reductors.info import METHOD_INFO
from flexred.reduction.sweep.kernel import count_rhp

__all__ = [
    "DC_CORRECTION_METHODS",
    "RHP_RTOL",
    "METHOD_FAILURES",
    "empty_reduction",
    "note_failure",
    "reduced_poles",
    "generic_reductions",
    "finite_results",
    "finish_arrays",
]

#: methods with a ``dc_correction`` option (the feedthrough that restores the DC gain of the
#: flexible part); the sweep passes its ``dc_correction`` to them, always explicitly
DC_CORRECTION_METHODS = frozenset(name for name, info in METHOD_INFO.items() if info.dc_correction)

#: a reduced pole counts as right-half-plane when Re λ > RHP_RTOL · max(1, max|λ_full|). A double
#: pole at 0 kept by the reduction is split by rounding into ±√(ε‖A_r‖) (a Jordan block; ~1e-8 for
#: the radial model), hence not ε; Example 2's reduced model has a genuine pair at Re λ ≈ 7e-6
RHP_RTOL = 1e-7


def reduced_poles(A_r: np.ndarray, orders: np.ndarray, r_max: int) -> np.ndarray:
    poles = np.full((A_r.shape[0], r_max), np.nan + 1j * np.nan, dtype=complex)
    for r in np.unique(orders):
        sel = np.flatnonzero(orders == r)
        block = A_r[sel, :r, :r]
        ok = np.isfinite(block).all(axis=(1, 2))
        if ok.any():
            poles[sel[ok], :r] = np.sort_complex(np.linalg.eigvals(block[ok]))
    return poles


#: what a reduction method may raise for one configuration (marked failed, the sweep goes on)
METHOD_FAILURES = (FlexredError, ArithmeticError, ValueError, RuntimeError, np.linalg.LinAlgError)


def note_failure(arrays: dict, reason: str) -> None:
    """Keep the first failure's reason of a batch (one line) in ``arrays["failure"]``."""
    if not str(arrays["failure"][0]):
        arrays["failure"] = np.array([" ".join(reason.split())[:300]])


def empty_reduction(task) -> dict[str, np.ndarray]:
    """The reduction arrays of a batch, NaN (status 0, order 0) until filled."""
    N, n2, r_max = task.M.shape[0], 2 * task.M.shape[1], task.r_max
    m = task.B.shape[1]
    p = sum(X.shape[-2] for X in (task.C, task.C_velocity, task.C_acceleration) if X is not None)
    return {
        "hsv": np.full((N, n2), np.nan),
        "order": np.zeros(N, dtype=np.int64),
        "A_r": np.full((N, r_max, r_max), np.nan),
        "B_r": np.full((N, r_max, m), np.nan),
        "C_r": np.full((N, p, r_max), np.nan),
        "D_r": np.full((N, p, m), np.nan),
        "bound": np.full(N, np.nan),
        "certificate": np.full(N, np.nan),
        "status": np.zeros(N, dtype=np.int64),
        "failure": np.array([""]),
    }


def finite_results(arrays: dict[str, np.ndarray], horizon) -> np.ndarray:
    """Per configuration: the reduced model (within its order), its poles and (with a horizon) the
    step error are finite numbers."""
    orders = arrays["order"]
    r_max = arrays["A_r"].shape[1]
    inside = np.arange(r_max)[None, :] < orders[:, None]
    ok = np.all(np.isfinite(arrays["A_r"]) | ~(inside[:, :, None] & inside[:, None, :]), axis=(1, 2))
    ok &= np.all(np.isfinite(arrays["B_r"]) | ~inside[:, :, None], axis=(1, 2))
    ok &= np.all(np.isfinite(arrays["C_r"]) | ~inside[:, None, :], axis=(1, 2))
    ok &= np.isfinite(arrays["D_r"]).all(axis=(1, 2))
    ok &= np.all(np.isfinite(arrays["poles_reduced"]) | ~inside, axis=1)
    if horizon is not None:
        ok &= np.isfinite(arrays["step_error"])
    return ok


def generic_reductions(task, modal=None, models=None):
    """Call a registered method once per configuration; returns the padded arrays (``models``:
    the configurations' SecondOrderModels when given, else built from ``task.M``, ``K``, ``C``)."""
    from flexred.models.second_order import SecondOrderModel
    from flexred.reduction.reductors.methods import get_method

    method = get_method(task.method)
    options = {"dc_correction": task.dc_correction} if task.method in DC_CORRECTION_METHODS else {}
    N, n2 = task.M.shape[0], 2 * task.M.shape[1]
    out = empty_reduction(task)
    for k in range(N):
        model = models[k] if models is not None else SecondOrderModel(
            M=task.M[k], K=task.K[k], B=task.B, C=task.C[k] if task.C.ndim == 3 else task.C,
            coordinates=task.coordinates, inputs=task.inputs, outputs=task.outputs,
        )  # fmt: skip
        orders = [task.order] if task.order is not None else range(1, n2)
        result = None
        for r in orders:
            try:
                candidate = method(model, r, task.shift, **options)
            except METHOD_FAILURES as exc:  # fixed order: failed; tol: try the next order, keep the last result
                note_failure(out, f"{task.method} at order {r}: {type(exc).__name__}: {exc}")
                if task.order is not None:
                    break
                continue
            result = candidate
            if task.tol is None:
                break
            if result.error_bound is None:
                raise FlexredValueError(
                    f"method {task.method!r} gives no a-priori error bound, so tol cannot choose the order; give order instead"
                )
            if result.error_bound <= task.tol:
                break
        if result is None:
            out["status"][k] = 1
            out["order"][k] = task.order or n2 - 1
            continue
        reduced = result.reduced
        A, B, C, D = (np.asarray(x, dtype=float) for x in (reduced.A, reduced.B, reduced.C, reduced.D))
        r = A.shape[0]
        out["order"][k] = r
        out["A_r"][k, :r, :r], out["B_r"][k, :r], out["C_r"][k, :, :r], out["D_r"][k] = A, B, C, D
        hsv = np.asarray(result.hankel_singular_values, dtype=float)
        out["hsv"][k, : min(hsv.size, n2)] = hsv[:n2]
        out["bound"][k] = np.nan if result.error_bound is None else float(result.error_bound)
    return out


def finish_arrays(
    task, arrays: dict, *, poles_full, poles_red, err, rel, frequencies, n_rigid, certify
) -> dict[str, np.ndarray]:
    """The common end of every reduction path of a chunk: status of non-finite results, RHP counts,
    certificates (``certify(valid) -> (N,)``, called only with ``task.certificate``) and the per-configuration
    arrays of :func:`reduce_chunk`."""
    arrays.update(poles_reduced=poles_red, step_error=err)
    not_finite = (arrays["status"] == 0) & ~finite_results(arrays, task.horizon)
    if not_finite.any():
        arrays["status"][not_finite] = 2
        note_failure(arrays, f"{task.method}: results not finite (NaN or infinite) at shift {task.shift:g}"
                              + ("" if task.horizon is None else f", horizon {task.horizon:g}"))  # fmt: skip
    scale = np.maximum(1.0, np.abs(poles_full).max(axis=1))
    n_rhp = count_rhp(poles_red, RHP_RTOL * scale)
    real = poles_red.real
    finite = np.isfinite(real)
    max_real = np.where(finite.any(axis=1), np.where(finite, real, -np.inf).max(axis=1), np.nan)
    valid = arrays["status"] == 0
    if task.certificate:
        arrays["certificate"] = certify(valid)
    arrays.update(
        index=np.asarray(task.indices, dtype=np.int64),
        M=np.array(task.M),
        K=np.array(task.K),
        frequencies=frequencies,
        n_rigid=n_rigid,
        poles_full=poles_full,
        poles_reduced=poles_red,
        step_error=err,
        step_error_rel=rel,
        n_rhp_poles=np.where(valid, n_rhp, -1).astype(np.int64),
        max_real_pole_reduced=np.where(valid, max_real, np.nan),
    )
    return arrays
