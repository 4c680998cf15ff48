"""Random undamped second-order test systems for the issue-4 tests (seeded, exact spectra)."""

from __future__ import annotations

import numpy as np

from flexred.models.second_order import SecondOrderModel


def random_model(seed: int, n: int = 6, n_rigid: int = 1, m: int = 2, p: int = 3) -> SecondOrderModel:
    """``M = L Lᵀ``, ``K = L diag(ω²) Lᵀ`` so that ``ω²`` (0 for the rigid modes, else in [0.1, 25]) are exact."""
    rng = np.random.default_rng(seed)
    L = rng.standard_normal((n, n)) + 2.0 * np.sqrt(n) * np.eye(n)
    omega_squared = np.concatenate([np.zeros(n_rigid), rng.uniform(0.1, 25.0, n - n_rigid)])
    M = L @ L.T
    K = (L * omega_squared) @ L.T
    return SecondOrderModel(M, (K + K.T) / 2, rng.standard_normal((n, m)), rng.standard_normal((p, n)))
