r"""Second-order benchmarks of the M.E.S.S. / MORwiki collections, generated from their published definitions.

* :func:`triple_chain` — the triple chain oscillator of N. Truhar and K. Veselić, "An efficient
  method for estimating the optimal dampers' viscosity for linear vibrating systems using
  Lyapunov equations", SIAM J. Matrix Anal. Appl. 31(1), 18–39 (2009), example 2, as M-M.E.S.S.
  generates it (``triplechain_MSD(n1, alpha, beta, v)``, Saak, Köhler, Benner et al., BSD-2):
  three chains of ``n1`` masses ``m1 = 1, m2 = 2, m3 = 3`` and springs ``k1 = 10, k2 = 20, k3 = 1``
  (chains 1 and 2 have the same stiffness-to-mass ratio, hence nearly repeated eigenvalues),
  each fixed at its first mass and tied at its last to a common mass ``m0 = 10`` grounded by
  ``k0 = 50``; ``n = 3 n1 + 1``; Rayleigh damping ``α M + β K`` plus three dampers of viscosity
  ``v`` on the first masses ``1``, ``n1`` and ``2 n1 + 1`` (the M.E.S.S. indexing, kept as
  published). M.E.S.S.'s demos take ``n1 = 500, α = β = 0.002, v = 5`` with ``B = ones``,
  ``C = onesᵀ`` (position); MORwiki lists it as "Triple chain oscillator".
* :func:`mass_spring_damper_chain` — the same generator with ``v = 0``: Rayleigh damping only
  (the undamped modes diagonalize the damping), the variant M.E.S.S.'s frequency-limited and
  second-order BT demos use (``triplechain_MSD(n1, .002, .002, 0)``).

Examples
--------
>>> model = triple_chain(10)
>>> model.n, model.B.shape, model.C.shape
(31, (31, 1), (1, 31))
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from flexred.models.checks import check_integer, check_real_scalar
from flexred.errors import FlexredValueError
from flexred.models.sparse_second_order import SparseSecondOrderModel

__all__ = ["triple_chain_matrices", "triple_chain", "mass_spring_damper_chain"]

MASSES = (1.0, 2.0, 3.0)  #: m1, m2, m3 (kg)
COUPLING_MASS = 10.0  #: m0 (kg)
STIFFNESSES = (10.0, 20.0, 1.0)  #: k1, k2, k3 (N/m)
GROUND_STIFFNESS = 50.0  #: k0 (N/m)


def triple_chain_matrices(n1: int, alpha: float, beta: float, v: float):
    r"""``(M, D, K)`` of ``triplechain_MSD(n1, alpha, beta, v)``, sparse, shape ``(3 n1 + 1, 3 n1 + 1)``.

    Parameters
    ----------
    n1 : int
        Masses per chain (``>= 2``).
    alpha, beta : float
        Rayleigh coefficients (1/s and s), ``>= 0``.
    v : float
        Viscosity of the three extra dampers (N s/m), ``>= 0``.
    """
    n1 = check_integer(n1, "n1", minimum=2)
    for name, value in (("alpha", alpha), ("beta", beta), ("v", v)):
        if check_real_scalar(value, name) < 0:
            raise FlexredValueError(f"{name} must be >= 0, got {name}={value!r}")
    n = 3 * n1 + 1
    M = sp.diags(np.r_[np.repeat(MASSES, n1), COUPLING_MASS]).tocsr()
    chain = sp.diags([-np.ones(n1 - 1), 2.0 * np.ones(n1), -np.ones(n1 - 1)], [-1, 0, 1])
    K = sp.lil_matrix((n, n))
    for j, kj in enumerate(STIFFNESSES):
        block = slice(j * n1, (j + 1) * n1)
        K[block, block] = kj * chain
        last = (j + 1) * n1 - 1
        K[last, n - 1] = -kj
        K[n - 1, last] = -kj
    K[n - 1, n - 1] = sum(STIFFNESSES) + GROUND_STIFFNESS
    K = K.tocsr()
    D = (alpha * M + beta * K).tolil()
    for i in (0, n1 - 1, 2 * n1):  # MATLAB's D(1,1), D(n1,n1), D(2*n1+1,2*n1+1)
        D[i, i] += v
    return M, D.tocsr(), K


def triple_chain(n1: int = 500, alpha: float = 0.002, beta: float = 0.002, v: float = 5.0) -> SparseSecondOrderModel:
    """The triple chain oscillator with ``B = ones``, ``C = onesᵀ`` (position), ``n = 3 n1 + 1`` (default 1,501)."""
    M, D, K = triple_chain_matrices(n1, alpha, beta, v)
    n = M.shape[0]
    return SparseSecondOrderModel(
        M=M, K=K, damping=D, B=np.ones((n, 1)), C=np.ones((1, n)), inputs=("u",), outputs=("y",)
    )


def mass_spring_damper_chain(n1: int = 500, alpha: float = 0.002, beta: float = 0.002) -> SparseSecondOrderModel:
    """The triple chain with Rayleigh damping only (``v = 0``), ``B = ones``, ``C = onesᵀ``."""
    return triple_chain(n1, alpha, beta, 0.0)
