"""The sweep of damped models and of models with velocity or acceleration outputs (one chunk).

The batched kernel (:mod:`flexred.reduction.sweep.kernel`) works in the undamped modal form with
position outputs; a damped model (``D(θ) ≠ 0``) or one with velocity outputs ``y = C_v q'`` or
acceleration outputs ``y = C_a q''`` (feedthrough ``C_a M⁻¹ B``) goes through this general path
instead, configuration by configuration:

- the reduction: the registered method on the :class:`~flexred.models.second_order.SecondOrderModel`
  of the configuration, with its damping and every output kind (as the methods do for one model);
- ``poles_full``: the eigenvalues of the first-order realization ``A`` (``2 n`` of them);
- ``frequencies``, ``n_rigid``: of the undamped ``(M, K)`` (the natural frequencies);
- ``hsv``: those the method reports (for ``shifted_bt``, of the shifted full model);
- ``step_error``: full and reduced step responses by the exact zero-order hold of
  :func:`~flexred.reduction.sweep.kernel.reduced_step_responses` (the full model's first-order
  realization in the same routine), max over samples, outputs, inputs, as the kernel.

Cost: one ``2 n``-state eigenvalue problem, one reduction and one ``2 n``-state matrix
exponential per configuration (no batching over configurations), so about the per-configuration
cost of the method itself.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from flexred.models.errors import FlexredError
from flexred.reduction.sweep.arrays import finish_arrays, generic_reductions, reduced_poles

__all__ = ["is_general", "reduce_general"]


def is_general(task) -> bool:
    """Whether a chunk task needs the general path (damping, velocity or acceleration outputs)."""
    return (
        task.D is not None
        or task.C_velocity is not None
        or task.C_acceleration is not None
        or getattr(task, "indefinite_stiffness", False)
    )


def _row(X, k):
    if X is None:
        return None
    return X[k] if X.ndim == 3 else X


def second_order_models(task) -> list:
    """The :class:`SecondOrderModel` of every configuration of ``task`` (damping and all output kinds)."""
    from flexred.models.second_order import SecondOrderModel

    models = []
    for k in range(task.M.shape[0]):
        kwargs = {}
        if task.D is not None:
            kwargs["damping"] = task.D[k]
        for label in ("C_velocity", "C_acceleration"):
            X = _row(getattr(task, label), k)
            if X is not None:
                kwargs[label] = X
        if getattr(task, "indefinite_stiffness", False):
            kwargs["allow_indefinite_stiffness"] = True
        models.append(SecondOrderModel(M=task.M[k], K=task.K[k], B=task.B, C=_row(task.C, k), coordinates=task.coordinates,
                                       inputs=task.inputs, outputs=task.outputs, **kwargs))  # fmt: skip
    return models


def _natural_frequencies(model) -> np.ndarray:
    w2 = scipy.linalg.eigh(model.K, model.M, eigvals_only=True)
    w2 = np.sort(np.clip(w2, 0.0, None))
    w2[: model.n_rigid] = 0.0
    return np.sqrt(w2)


def chunk_step_errors(full_ss, arrays, times) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``step_error``, ``step_error_rel``, ``step_error_rel_channel``, ``step_peak_channel`` (see
    :func:`~flexred.reduction.algorithms.metrics.channel_step_errors`) from the full models' state matrices."""
    from flexred.reduction.algorithms.metrics import channel_step_errors
    from flexred.reduction.sweep.kernel import reduced_step_responses

    A, B, C, D = (np.stack([s[i] for s in full_ss]) for i in range(4))
    with np.errstate(over="ignore", invalid="ignore"):
        y_full = reduced_step_responses(A, B, C, D, times)
    N = A.shape[0]
    err = np.full(y_full.shape[:1] + y_full.shape[2:], np.nan)  # (N, p, m)
    peak = np.abs(y_full).max(axis=1)
    orders = arrays["order"]
    for r in np.unique(orders):
        sel = np.flatnonzero(orders == r)
        ok = sel[np.isfinite(arrays["A_r"][sel, :r, :r]).all(axis=(1, 2))]
        if ok.size == 0 or r == 0:
            continue
        with np.errstate(over="ignore", invalid="ignore"):
            y_red = reduced_step_responses(arrays["A_r"][ok, :r, :r], arrays["B_r"][ok, :r], arrays["C_r"][ok, :, :r],
                                           arrays["D_r"][ok], times)  # fmt: skip
        err[ok] = np.abs(y_full[ok] - y_red).max(axis=1)
    return (*channel_step_errors(err, peak), peak)


def reduce_general(task) -> dict[str, np.ndarray]:
    """Every configuration of a chunk on the general path; the arrays of ``reduce_chunk``."""
    from flexred.reduction.certificate import horizon_certificate

    models = second_order_models(task)
    N = len(models)
    arrays = generic_reductions(task, None, models=models)
    full_ss = [m.state_matrices() for m in models]
    poles_full = np.stack([np.sort_complex(np.linalg.eigvals(s[0])) for s in full_ss])
    poles_red = reduced_poles(arrays["A_r"], arrays["order"], task.r_max)
    if task.horizon is None:
        err = rel = np.full(N, np.nan)
        rel_channel = peak_channel = np.full((N,) + full_ss[0][3].shape, np.nan)
    else:
        err, rel, rel_channel, peak_channel = chunk_step_errors(
            full_ss, arrays, np.linspace(0.0, task.horizon, task.n_time)
        )
    arrays.update(step_error_rel_channel=rel_channel, step_peak_channel=peak_channel)

    def certify(valid):
        cert = np.array(arrays["certificate"], dtype=float)
        for k in np.flatnonzero(valid):
            r = int(arrays["order"][k])
            reduced = (arrays["A_r"][k, :r, :r], arrays["B_r"][k, :r], arrays["C_r"][k, :, :r], arrays["D_r"][k])
            try:
                cert[k] = horizon_certificate(full_ss[k], reduced, task.horizon).step
            except (FlexredError, np.linalg.LinAlgError):
                cert[k] = np.nan
        return cert

    return finish_arrays(task, arrays, poles_full=poles_full, poles_red=poles_red, err=err, rel=rel,
                               frequencies=np.stack([_natural_frequencies(m) for m in models]),
                               n_rigid=np.array([m.n_rigid for m in models], dtype=np.int64), certify=certify)  # fmt: skip
