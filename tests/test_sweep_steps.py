"""Step responses of the sweep kernel (block evaluation) against direct, per-sample references.

The kernel evaluates the full models' step responses at ``t = (jL + l)Δt`` by the addition
theorem of the modal closed form and the reduced models' by a zero-order-hold recursion with
doubling (``flexred.reduction.sweep.kernel``). The references here evaluate every sample on its own:
the full model from ``scipy.linalg.eigh`` of ``(K, M)`` and the closed form
``Σ_i φ_i φ_iᵀ (1 - cos ω_i t)/ω_i²`` at each instant; the reduced model from ``scipy.linalg.expm``
of the augmented matrix ``[[A, B], [0, 0]] t`` at each instant (no recursion).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla

from flexred.models.errors import FlexredValueError
from flexred.reduction.sweep import kernel

SHIFT = 0.2


def _random_models(N: int, n: int, m: int, p: int, n_rigid: int, seed: int):
    """N random models M q'' + K q = B u, y = C q with n_rigid rigid-body modes each."""
    rng = np.random.default_rng(seed)
    G = rng.standard_normal((N, n, n))
    M = G @ np.swapaxes(G, -1, -2) + n * np.eye(n)
    H = rng.standard_normal((N, n, n - n_rigid)) * rng.uniform(0.5, 3.0, (N, 1, n - n_rigid))
    K = H @ np.swapaxes(H, -1, -2)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    return M, K, B, C


def _full_reference(M, K, B, C, times):
    """(nt, p, m) step responses of one model, sample by sample from scipy's eigh of (K, M)."""
    w2, Phi = sla.eigh(K, M)  # Φᵀ M Φ = I
    w2 = np.where(w2 < 1e-9 * w2.max(), 0.0, w2)
    beta, gamma = Phi.T @ B, C @ Phi
    out = np.empty((times.size, C.shape[0], B.shape[1]))
    for k, t in enumerate(times):
        shape = np.where(w2 == 0.0, 0.5 * t * t, (1.0 - np.cos(np.sqrt(w2) * t)) / np.where(w2 == 0.0, 1.0, w2))
        out[k] = gamma @ (shape[:, None] * beta)
    return out


def _reduced_reference(A, B, C, D, times):
    """(nt, p, m) step responses of one reduced model: x(t) = [expm([[A, B], [0, 0]] t)]_{12}."""
    r, m = B.shape
    aug = np.zeros((r + m, r + m))
    aug[:r, :r], aug[:r, r:] = A, B
    return np.stack([C @ sla.expm(aug * t)[:r, r:] + D for t in times])


@pytest.fixture(scope="module")
def stack():
    M, K, B, C = _random_models(N=5, n=5, m=2, p=3, n_rigid=2, seed=3)
    modal = kernel.modal_form(M, K, B, C)
    red = kernel.balance_and_truncate(modal, SHIFT, np.full(5, 7), 7)
    assert red.valid.all()
    return M, K, B, C, modal, red


@pytest.mark.parametrize("n_time", [2, 3, 5, 17, 64, 65, 501])
def test_full_step_responses_match_the_closed_form_at_every_sample(stack, n_time):
    M, K, B, C, modal, _ = stack
    times = np.linspace(0.0, 4.0, n_time)
    y = kernel.full_step_responses(modal, times)
    for k in range(M.shape[0]):
        ref = _full_reference(M[k], K[k], B, C, times)
        assert np.abs(y[k] - ref).max() <= 1e-11 * np.abs(ref).max()


def test_full_step_responses_on_a_non_uniform_grid_use_the_closed_form(stack):
    M, K, B, C, modal, _ = stack
    times = np.array([0.0, 0.1, 0.35, 1.0, 2.5, 4.0])
    y = kernel.full_step_responses(modal, times)
    for k in range(M.shape[0]):
        ref = _full_reference(M[k], K[k], B, C, times)
        assert np.abs(y[k] - ref).max() <= 1e-11 * np.abs(ref).max()


@pytest.mark.parametrize("n_time", [2, 3, 17, 64, 65, 501])
def test_reduced_step_responses_match_expm_at_every_sample(stack, n_time):
    *_, red = stack
    times = np.linspace(0.0, 4.0, n_time)
    D = np.full_like(red.D, 0.25)  # a nonzero feedthrough is added at every sample
    y = kernel.reduced_step_responses(red.A, red.B, red.C, D, times)
    for k in range(red.A.shape[0]):
        ref = _reduced_reference(red.A[k], red.B[k], red.C[k], D[k], times)
        assert np.abs(y[k] - ref).max() <= 1e-10 * np.abs(ref).max()


def test_step_errors_do_not_depend_on_the_batch_size(stack, monkeypatch):
    *_, modal, red = stack
    times = np.linspace(0.0, 5.0, 501)
    whole = kernel.step_response_errors(modal, red.A, red.B, red.C, red.D, times)
    monkeypatch.setattr(kernel, "STEP_BATCH_BYTES", 1)  # batches of the minimum size (8 models) ...
    M2 = kernel.ModalForm(*(np.concatenate([x] * 4) for x in (modal.omega2, modal.Phi, modal.beta, modal.gamma)))
    tiled = [np.concatenate([x] * 4) for x in (red.A, red.B, red.C, red.D)]
    batched = kernel.step_response_errors(M2, *tiled, times)  # ... over 20 models, split 8 + 8 + 4
    for a, b in zip(whole, batched):
        assert np.array_equal(np.tile(a, 4), b)


def test_step_errors_equal_the_maximum_over_the_sampled_references(stack):
    M, K, B, C, modal, red = stack
    times = np.linspace(0.0, 3.0, 77)
    err, peak = kernel.step_response_errors(modal, red.A, red.B, red.C, red.D, times)
    for k in range(M.shape[0]):
        full = _full_reference(M[k], K[k], B, C, times)
        reduced = _reduced_reference(red.A[k], red.B[k], red.C[k], red.D[k], times)
        assert err[k] == pytest.approx(np.abs(full - reduced).max(), rel=1e-9)
        assert peak[k] == pytest.approx(np.abs(full).max(), rel=1e-12)


@pytest.mark.parametrize("times", [np.array([0.0]), np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.1, 0.3])])
def test_reduced_responses_need_a_uniform_grid_from_zero(stack, times):
    *_, modal, red = stack
    with pytest.raises(FlexredValueError, match="times must be a uniform grid"):
        kernel.reduced_step_responses(red.A, red.B, red.C, red.D, times)
    with pytest.raises(FlexredValueError, match="times must be a uniform grid"):
        kernel.step_response_errors(modal, red.A, red.B, red.C, red.D, times)
