"""The work on one chunk of a sweep: reduce every configuration of the chunk (runs in a worker).

:func:`reduce_chunk` is a top-level function of a picklable :class:`ChunkTask`, so it can be sent
to worker processes or a dask cluster. Configurations whose ``M`` and ``K`` are bitwise identical
are computed once and copied (within the chunk, and across the chunks of one sweep that run in the
same process). Shifted balanced truncation and, at a fixed order, the structure-preserving
``structure_bt`` run on the batched kernel :mod:`flexred.reduction.sweep.kernel` (the latter with
closed-form step responses of its modal reduced models); other registered methods are called
once per configuration.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass

import numpy as np

from flexred.models.errors import FlexredError
from flexred.reduction.algorithms.metrics import channel_step_errors
from flexred.reduction.sweep import kernel
from flexred.reduction.sweep.arrays import (  # noqa: F401  (re-exported: the sweep's tests and benchmarks import them from here)
    DC_CORRECTION_METHODS,
    RHP_RTOL,
    empty_reduction as _empty_reduction,
    finish_arrays,
    generic_reductions as _generic_reductions,
    note_failure as _note_failure,
    reduced_poles as _reduced_poles,
)
from flexred.reduction.sweep.general import is_general, reduce_general

__all__ = [
    "FAST_METHOD",
    "DC_CORRECTION_METHODS",
    "RHP_RTOL",
    "SHARED_RESULT_ROWS",
    "ChunkTask",
    "reduce_chunk",
    "clear_shared_results",
]

#: the method computed by the batched kernel :mod:`flexred.reduction.sweep.kernel`; other registered
#: methods are called once per configuration
FAST_METHOD = "shifted_bt"

#: methods that the batched kernel computes at a fixed order (``tol`` needs an a-priori bound,
#: which structure_bt does not have)
BATCHED_FIXED_ORDER_METHODS = ("structure_bt",)


@dataclass(frozen=True)
class ChunkTask:
    """One chunk of configurations to reduce (arrays are the chunk's rows of the grid)."""

    chunk_id: int
    indices: np.ndarray
    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray  # (p, n), or (N, p, n) when the output matrix depends on the configuration
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    order: int | None
    tol: float | None
    shift: float
    method: str
    horizon: float | None
    n_time: int
    r_max: int
    certificate: bool = False
    dc_correction: bool = False
    #: the general path (:mod:`flexred.reduction.sweep.general`): the total damping matrices
    #: (N, n, n) and the velocity / acceleration output matrices ((p_v, n) or (N, p_v, n)); the
    #: output names are the position, then velocity, then acceleration outputs
    D: np.ndarray | None = None
    C_velocity: np.ndarray | None = None
    C_acceleration: np.ndarray | None = None
    #: a gravity-loaded arm's open loop: K may be indefinite (general path, shifted_bt only)
    indefinite_stiffness: bool = False


def _poles_full(modal: kernel.ModalForm) -> np.ndarray:
    w = modal.frequencies
    poles = np.empty((w.shape[0], 2 * w.shape[1]), dtype=complex)
    poles[:, 0::2] = -1j * w
    poles[:, 1::2] = 1j * w
    return poles


def chunk_step_errors(
    modal, A_r, B_r, C_r, D_r, orders, times
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``step_error``, ``step_error_rel``, ``step_error_rel_channel`` and ``step_peak_channel`` of every
    model (NaN where the reduced model is NaN); see :func:`~flexred.reduction.algorithms.metrics.channel_step_errors`."""
    N = A_r.shape[0]
    p, m = modal.gamma.shape[1], modal.beta.shape[-1]
    err = np.full((N, p, m), np.nan)
    peak = np.full((N, p, m), np.nan)
    for r in np.unique(orders):
        sel = np.flatnonzero(orders == r)
        ok = sel[np.isfinite(A_r[sel, :r, :r]).all(axis=(1, 2))]
        if ok.size == 0:
            continue
        whole = ok.size == N
        sub = (
            modal
            if whole
            else kernel.ModalForm(*(np.asarray(a)[ok] for a in (modal.omega2, modal.Phi, modal.beta, modal.gamma)))
        )
        pick = slice(None) if whole else ok
        e, pk = kernel.step_response_errors(sub, A_r[pick, :r, :r], B_r[pick, :r], C_r[pick, :, :r], D_r[pick], times,
                                            per_channel=True)  # fmt: skip
        err[ok], peak[ok] = e, pk
    return (*channel_step_errors(err, peak), peak)


def _kernel_reductions(task: ChunkTask, modal: kernel.ModalForm) -> dict[str, np.ndarray]:
    """Shifted balanced truncation of every configuration on the batched kernel; where LAPACK fails
    for the batch (e.g. an SVD that does not converge at an extreme shift), configuration by
    configuration, the failing ones marked failed."""
    N = task.M.shape[0]
    orders = None if task.order is None else np.full(N, task.order)
    out = _empty_reduction(task)
    try:
        parts = [(np.arange(N), kernel.balance_and_truncate(modal, task.shift, orders, task.r_max, tol=task.tol))]
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        parts = []
        for k in range(N):
            sub = kernel.ModalForm(
                *(np.asarray(a)[k : k + 1] for a in (modal.omega2, modal.Phi, modal.beta, modal.gamma))
            )
            try:
                parts.append((np.array([k]), kernel.balance_and_truncate(sub, task.shift, None if orders is None else orders[k : k + 1],
                                                                        task.r_max, tol=task.tol)))  # fmt: skip
            except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc_k:
                out["status"][k] = 1
                out["order"][k] = task.order or task.r_max
                _note_failure(out, f"shifted_bt at shift {task.shift:g}: {type(exc_k).__name__}: {exc_k}")
        if not parts:
            _note_failure(out, f"shifted_bt at shift {task.shift:g}: {type(exc).__name__}: {exc}")
    for rows, red in parts:
        out["hsv"][rows], out["order"][rows], out["bound"][rows] = red.hsv, red.order, red.bound
        out["A_r"][rows], out["B_r"][rows], out["C_r"][rows], out["D_r"][rows] = red.A, red.B, red.C, red.D
        out["status"][rows] = np.where(red.valid, 0, 1)
        if not np.all(red.valid):
            _note_failure(out, f"shifted_bt: the truncation at order {task.order} is undefined (Hankel singular values "
                               "≈ 0: the shifted model is not minimal there)")  # fmt: skip
    return out


def _structure_reductions(task: ChunkTask, modal: kernel.ModalForm):
    """``structure_bt`` of every configuration on the batched kernel: (arrays, modal reduction, poles)."""
    red = kernel.structure_bt(modal, task.shift, task.order, dc_correction=task.dc_correction)
    N = modal.omega2.shape[0]
    A_r, B_r, C_r = red.state_space(task.r_max)
    w = np.sqrt(red.omega2)  # the poles ±jω_r, exactly on the axis (NaN where invalid)
    poles = np.full((N, task.r_max), np.nan + 1j * np.nan, dtype=complex)
    both = np.concatenate([-1j * w, 1j * w], axis=1)
    poles[red.valid, : both.shape[1]] = np.sort_complex(both[red.valid])
    arrays = {
        "hsv": np.array(red.hsv),
        "order": np.array(red.order, dtype=np.int64),
        "A_r": A_r,
        "B_r": B_r,
        "C_r": C_r,
        "D_r": np.array(red.D),
        "bound": np.full(N, np.nan),
        "certificate": np.full(N, np.nan),
        "status": np.where(red.valid, 0, 1).astype(np.int64),
        "failure": np.array([""]),
    }
    if not np.all(red.valid | red.irregular):
        n_rigid = int(np.max(modal.n_rigid))
        if task.order % 2:
            why = f"order must be even for a second-order method, got order={task.order}"
        elif task.order < 2 * n_rigid:
            why = f"order={task.order} is below twice the number of rigid modes ({n_rigid})"
        else:
            why = f"the truncation at order {task.order} is undefined (Hankel singular values ≈ 0)"
        _note_failure(arrays, f"structure_bt: {why}")
    irregular = np.flatnonzero(red.irregular)
    if irregular.size:  # not one canonical mode per mode: the per-configuration method
        sub = dataclasses.replace(task, indices=task.indices[irregular], M=np.ascontiguousarray(task.M[irregular]),
                                  K=np.ascontiguousarray(task.K[irregular]))  # fmt: skip
        generic = _generic_reductions(sub, None)
        for name, value in generic.items():
            if name == "failure":
                if str(value[0]):
                    _note_failure(arrays, str(value[0]))
            else:
                arrays[name][irregular] = value
        poles[irregular] = _reduced_poles(generic["A_r"], generic["order"], task.r_max)
    return arrays, red, poles


def _certificates(modal, arrays, valid, horizon) -> np.ndarray:
    """Certified bound of the step-response error on [0, horizon] (reduction.certificate), per model."""
    from flexred.reduction.certificate import horizon_certificate

    A, B, C = modal.state_space(0.0)
    out = np.array(arrays["certificate"], dtype=float)
    for k in np.flatnonzero(valid):
        r = int(arrays["order"][k])
        full = (A[k], B[k], C[k], np.zeros((C.shape[1], B.shape[2])))
        reduced = (arrays["A_r"][k, :r, :r], arrays["B_r"][k, :r], arrays["C_r"][k, :, :r], arrays["D_r"][k])
        try:
            out[k] = horizon_certificate(full, reduced, horizon).step
        except (FlexredError, np.linalg.LinAlgError):  # documented in docs/sweep.md: NaN, never seen so far
            out[k] = np.nan
    return out


#: configurations whose results :func:`reduce_chunk` keeps for later chunks of the same sweep
#: (per process; :func:`sweep` clears them before and after its work)
SHARED_RESULT_ROWS = 4096

#: settings digest + bytes of (M, K) -> (results of the batch that computed it, row in that batch)
SHARED_RESULTS: dict[bytes, tuple[dict[str, np.ndarray], int]] = {}


def _configuration_fields(task: ChunkTask) -> tuple[str, ...]:
    """The task's arrays with one row per configuration: ``M``, ``K``, the damping ``D`` and the output
    matrices that depend on the configuration (user arms); they make up the de-duplication keys."""
    names = ["M", "K"] + (["D"] if task.D is not None else [])
    for name in ("C", "C_velocity", "C_acceleration"):
        value = getattr(task, name)
        if value is not None and value.ndim == 3:
            names.append(name)
    return tuple(names)


def task_settings_digest(task: ChunkTask) -> bytes:
    """Digest of everything of a task but its configurations (what else determines the numbers)."""
    h = hashlib.sha256()
    per_configuration = _configuration_fields(task)
    for field in dataclasses.fields(task):
        if field.name in ("chunk_id", "indices") or field.name in per_configuration:  # in the row keys instead
            continue
        value = getattr(task, field.name)
        h.update(field.name.encode() + b"=")
        if isinstance(value, np.ndarray):
            h.update(repr((value.dtype.str, value.shape)).encode() + np.ascontiguousarray(value).tobytes())
        else:
            h.update(repr(value).encode())
        h.update(b";")
    return h.digest()


def reduce_chunk(task: ChunkTask) -> dict[str, np.ndarray]:
    """Reduce every configuration of one chunk; returns ``{variable: array (chunk size, ...)}``.

    Configurations whose ``M`` and ``K`` are bitwise identical (e.g. the radial model along θ2,
    which it does not depend on) are computed once and copied, within the chunk and across the
    chunks of one sweep that run in the same process (up to :data:`SHARED_RESULT_ROWS`
    configurations are kept): every model of a batch is processed independently of the others,
    so the copies are the numbers a separate computation would give, bit for bit. Damped models
    and models with velocity or acceleration outputs go through the general path
    (:mod:`flexred.reduction.sweep.general`), de-duplicated the same way (the damping matrix and
    the configuration-dependent output matrices are part of the keys).
    """
    N = task.M.shape[0]
    per_configuration = _configuration_fields(task)
    keys = np.concatenate([getattr(task, name).reshape(N, -1) for name in per_configuration], axis=1)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    settings = task_settings_digest(task)
    row_keys = [settings + keys[i].tobytes() for i in first]
    found = [SHARED_RESULTS.get(key) for key in row_keys]
    missing = [j for j, hit in enumerate(found) if hit is None]
    if len(missing) == N:  # nothing repeated, nothing known: the chunk as it is
        reduced = reduce_unique(task)
        for j, i in enumerate(first):
            if len(SHARED_RESULTS) >= SHARED_RESULT_ROWS:
                break
            SHARED_RESULTS[row_keys[j]] = (reduced, int(i))
        return reduced
    if missing:
        sel = first[missing]
        rows_of = {name: np.ascontiguousarray(getattr(task, name)[sel]) for name in per_configuration}
        computed = reduce_unique(dataclasses.replace(task, indices=task.indices[sel], **rows_of))
        for row, j in enumerate(missing):
            found[j] = (computed, row)
            if len(SHARED_RESULTS) < SHARED_RESULT_ROWS:
                SHARED_RESULTS[row_keys[j]] = (computed, row)
    # gather the distinct configurations' rows, one fancy index per source batch
    sources: dict[int, tuple[dict[str, np.ndarray], list[int], list[int]]] = {}
    for j, (arrays, row) in enumerate(found):
        entry = sources.setdefault(id(arrays), (arrays, [], []))
        entry[1].append(j)
        entry[2].append(row)
    template = found[0][0]
    unique = {
        name: np.empty((first.size,) + value.shape[1:], dtype=value.dtype)
        for name, value in template.items() if name not in ("index", "failure")
    }  # fmt: skip
    for arrays, positions, rows in sources.values():
        for name, value in unique.items():
            value[positions] = arrays[name][rows]
    rows = inverse.reshape(-1)  # distinct configuration of every configuration
    out = {name: np.ascontiguousarray(value[rows]) for name, value in unique.items()}
    out["index"] = np.asarray(task.indices, dtype=np.int64)
    reasons = [str(arrays["failure"][0]) for arrays, _, _ in sources.values() if str(arrays["failure"][0])]
    out["failure"] = np.array([reasons[0] if reasons else ""])
    return out


def reduce_unique(task: ChunkTask) -> dict[str, np.ndarray]:
    if is_general(task):
        return reduce_general(task)
    modal = kernel.modal_form(task.M, task.K, task.B, task.C)
    N = task.M.shape[0]
    modal_red = None
    if task.method == FAST_METHOD:
        arrays = _kernel_reductions(task, modal)
    elif task.method in BATCHED_FIXED_ORDER_METHODS and task.order is not None:
        arrays, modal_red, poles_red = _structure_reductions(task, modal)
        arrays["failure"] = np.array([""])
        if not np.all(arrays["status"] == 0):
            why = (
                "order must be even (the method keeps position/velocity pairs)"
                if task.order % 2
                else "the configuration is not minimal at this order (too few nonzero position Hankel singular values)"
            )
            _note_failure(arrays, f"{task.method} at order {task.order}: {why}")  # fmt: skip
    else:
        arrays = _generic_reductions(task, modal)
    times = None if task.horizon is None else np.linspace(0.0, task.horizon, task.n_time)
    poles_full = _poles_full(modal)
    if modal_red is None:
        poles_red = _reduced_poles(arrays["A_r"], arrays["order"], task.r_max)
    if task.horizon is None:
        err = rel = np.full(N, np.nan)
        rel_channel = peak_channel = np.full((N, modal.gamma.shape[1], modal.beta.shape[-1]), np.nan)
    elif modal_red is not None:  # closed forms for both responses
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            error_channel, peak_channel = kernel.modal_step_response_errors(modal, modal_red, times, per_channel=True)
            err, rel, rel_channel = channel_step_errors(error_channel, peak_channel)
        irregular = np.flatnonzero(modal_red.irregular)
        if irregular.size:  # reduced by the per-configuration method: the zero-order-hold route
            sub = kernel._sub_modal(modal, irregular, slice(None))
            err[irregular], rel[irregular], rel_channel[irregular], peak_channel[irregular] = chunk_step_errors(
                sub, *(arrays[v][irregular] for v in ("A_r", "B_r", "C_r", "D_r", "order")), times
            )
    else:
        with np.errstate(over="ignore", invalid="ignore"):
            err, rel, rel_channel, peak_channel = chunk_step_errors(modal, arrays["A_r"], arrays["B_r"], arrays["C_r"],
                                                               arrays["D_r"], arrays["order"], times)  # fmt: skip
    arrays.update(step_error_rel_channel=rel_channel, step_peak_channel=peak_channel)
    return finish_arrays(task, arrays, poles_full=poles_full, poles_red=poles_red, err=err, rel=rel,
                         frequencies=np.array(modal.frequencies), n_rigid=np.array(modal.n_rigid, dtype=np.int64),
                         certify=lambda valid: _certificates(modal, arrays, valid, task.horizon))  # fmt: skip


def clear_shared_results() -> None:
    """Forget the results kept for later chunks (a sweep calls this before and after its work)."""
    SHARED_RESULTS.clear()
