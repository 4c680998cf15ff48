r"""Certified lowest eigenpairs of a sparse symmetric definite pencil :math:`K\phi = \lambda M\phi` (issue 16).

A single-vector Krylov method (ARPACK's shift-invert Lanczos) sees one vector per eigenspace
whatever its start, and with a structured start vector it can skip nearly repeated eigenpairs
without any sign of it. :func:`certified_lowest_modes` therefore

1. computes the modes by **block shift-invert Krylov** (Rayleigh–Ritz on
   :math:`\mathrm{span}\{X, TX, T^2X, \dots\}`, :math:`T = (K - \sigma M)^{-1}M`, a random block
   ``X`` of ``k + max(MIN_BLOCK, k / 4)`` columns, full ``M``-orthogonalization, restarted with
   the converged columns no longer extended; one
   sparse LU of :math:`K - \sigma M`, ``σ < 0`` so that it is positive definite even with rigid
   modes, and from the second cycle on a rational block with a shift at the top of the wanted
   range, which resolves the stiff upper modes that ``σ < 0`` resolves slowly; Rayleigh–Ritz with
   the pencil itself). A block method finds every vector of an eigenspace whose multiplicity is
   below the block size;
2. checks **every returned pair by its residual**
   :math:`\rho_i = \|K x_i - \lambda_i M x_i\| / (\|K x_i\| + |\lambda_i|\,\|M x_i\|)` against
   :data:`RESIDUAL_RTOL` plus the rounding level of the residual itself
   (:math:`\gamma\,\varepsilon\,(\||K||x_i|\| + |\lambda_i|\,\||M||x_i|\|)` over the same
   denominator, ``γ`` the largest row count of ``K`` or ``M``: a rigid mode's ``K x`` is pure
   rounding);
3. certifies **completeness by an independent count**: Sylvester's law of inertia says that the
   number of negative eigenvalues of :math:`K - \tau M` is the number of eigenvalues of the pencil
   below ``τ``; it is read from a symmetric indefinite factorization (:func:`inertia_count`: the
   ``1 × 1`` / ``2 × 2`` blocks of LAPACK's Bunch–Kaufman ``dsytrf``, for ``n <=``
   :data:`DENSE_INERTIA_MAX`; above, SuperLU in symmetric mode with diagonal pivots, accepted only
   when its factorization residual is measured small). ``τ`` is put in the middle of the first
   clear gap (relative :data:`GAP_RTOL`) after the wanted eigenvalues. If the count exceeds the
   number of pairs found below ``τ``, the block is doubled and the computation repeated; if that
   does not help, :class:`ModesNotCertifiedError` is raised. A wrong answer is never returned
   silently.

MUMPS reports the inertia of a sparse ``LDLᵀ`` too, but its Python bindings need the MUMPS
libraries from the system (not a PyPI wheel), so flexred does not depend on them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexred.errors import ModesNotCertifiedError

__all__ = ["ModeCertificate", "ModesNotCertifiedError", "certified_lowest_modes", "inertia_count"]

#: a returned pair is accepted when its relative residual is below this (plus its rounding level)
RESIDUAL_RTOL = 1e-8

#: smallest block of the block Krylov method (above the multiplicity of any eigenvalue it must find)
MIN_BLOCK = 12

#: the count's cutoff goes into a gap between consecutive eigenvalues wider than this (relative)
GAP_RTOL = 1e-6

#: up to this many coordinates the inertia comes from a dense Bunch–Kaufman ``LDLᵀ`` (O(n³), 0.2 s at 2,000)
DENSE_INERTIA_MAX = 4000

#: the sparse ``LDLᵀ`` (no off-diagonal pivoting) is trusted when ``||P A Pᵀ - L D Lᵀ||_F <= this * ||A||_F``
SPARSE_LDL_RTOL = 1e-10

#: times the block is enlarged (by half the wanted count, at least MIN_BLOCK) before the eigensolver gives up
MAX_ENLARGE = 2

#: Krylov blocks ``T X, T² X`` added to the block ``X`` per restart cycle, and the most cycles
KRYLOV_STEPS = 2
MAX_CYCLES = 60


@dataclass(frozen=True)
class ModeCertificate:
    r"""How the lowest modes were checked.

    Attributes
    ----------
    method : str
        ``"dense eigh"`` or ``"block shift-invert Krylov"``.
    block_size : int
        Columns of the Krylov block (0 for the dense path).
    residuals : ndarray, shape (k,)
        Relative residual :math:`\rho_i` of each returned pair (module docstring).
    residual_limits : ndarray, shape (k,)
        Its accepted limit: :data:`RESIDUAL_RTOL` plus the pair's rounding level.
    cutoff : float
        ``τ`` (1/s²): the count is of the eigenvalues below it.
    count : int
        Eigenvalues below ``cutoff`` by the inertia of :math:`K - \tau M`.
    found : int
        Computed pairs below ``cutoff`` (equal to ``count``: else the modes were refused).
    next_value : float
        Ritz value just above the cutoff (an upper bound of the first eigenvalue not returned's
        neighbour; ``inf`` when every eigenvalue was computed).
    inertia_method : str
        ``"dense LDLT (Bunch-Kaufman)"`` or ``"sparse LDLT (SuperLU, diagonal pivots)"``.
    factorization_residual : float
        ``||P A Pᵀ - L D Lᵀ||_F / ||A||_F`` of the sparse factorization (``nan`` for the dense one,
        which is backward stable).
    """

    method: str
    block_size: int
    residuals: np.ndarray
    residual_limits: np.ndarray
    cutoff: float
    count: int
    found: int
    next_value: float
    inertia_method: str
    factorization_residual: float

    @property
    def complete(self) -> bool:
        """True when the count of eigenvalues below the cutoff equals the pairs found there."""
        return self.count == self.found


def _block_inertia(factor: np.ndarray, ipiv: np.ndarray) -> int:
    """Negative eigenvalues of ``D`` from LAPACK ``dsytrf`` (lower).

    ``ipiv[k] > 0``: a 1 × 1 pivot ``D[k, k]``; ``ipiv[k] = ipiv[k + 1] < 0``: the 2 × 2 block
    ``D[k:k+2, k:k+2]`` (``det < 0``: one negative eigenvalue; ``det > 0``: two of the sign of ``D[k, k]``).
    """
    diag, sub = factor.diagonal(), factor.diagonal(-1)
    negative, k, n = 0, 0, diag.size
    while k < n:
        if ipiv[k] < 0 and k + 1 < n:
            a, b, c = diag[k], sub[k], diag[k + 1]
            det = a * c - b * b
            negative += 1 if det < 0.0 else (2 if (det > 0.0 and a + c < 0.0) else 0)
            k += 2
        else:
            negative += int(diag[k] < 0.0)
            k += 1
    return negative


def inertia_count(K, M, tau: float) -> tuple[int, str, float]:
    r"""Number of eigenvalues of the pencil ``(K, M)`` below ``tau`` (Sylvester's law of inertia).

    Parameters
    ----------
    K, M : scipy.sparse matrix, shape (n, n)
        Symmetric; ``M`` positive definite.
    tau : float
        Cutoff (same unit as the eigenvalues).

    Returns
    -------
    count : int
        Negative eigenvalues of :math:`K - \tau M`.
    method : str
    factorization_residual : float
        ``nan`` for the dense factorization.

    Raises
    ------
    ModesNotCertifiedError
        Above :data:`DENSE_INERTIA_MAX` coordinates, when the sparse ``LDLᵀ`` needs off-diagonal
        pivots or its measured residual exceeds :data:`SPARSE_LDL_RTOL`.
    """
    A = (sp.csr_matrix(K) - tau * sp.csr_matrix(M)).tocsc()
    n = A.shape[0]
    if n <= DENSE_INERTIA_MAX:
        factor, ipiv, info = sla.lapack.dsytrf(A.toarray(), lower=1, overwrite_a=1)
        if info < 0:  # pragma: no cover - an argument error of the LAPACK call
            raise ModesNotCertifiedError(f"inertia of K - tau M: dsytrf failed (info={info})")
        return _block_inertia(factor, ipiv), "dense LDLT (Bunch-Kaufman)", float("nan")
    lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
    if not np.array_equal(lu.perm_r, lu.perm_c):
        raise ModesNotCertifiedError(
            f"inertia of K - tau M (tau={tau:.6g}): the sparse factorization pivoted off the diagonal, so it is not "
            "an LDLT; the count of eigenvalues cannot be certified"
        )
    U = lu.U.tocsc()
    d = U.diagonal()
    L = lu.L.tocsc()
    P = sp.csc_matrix((np.ones(n), (lu.perm_r, np.arange(n))), shape=(n, n))
    permuted = P @ A @ P.T
    residual = spla.norm(permuted - L @ sp.diags(d) @ L.T) / spla.norm(A)
    if not residual <= SPARSE_LDL_RTOL:
        raise ModesNotCertifiedError(
            f"inertia of K - tau M (tau={tau:.6g}): the sparse LDLT has relative residual {residual:.3g} > "
            f"{SPARSE_LDL_RTOL:g}; the count of eigenvalues cannot be certified"
        )
    return int(np.count_nonzero(d < 0.0)), "sparse LDLT (SuperLU, diagonal pivots)", float(residual)


def _m_orthonormalize(W: np.ndarray, M, basis: np.ndarray | None, drop_rtol: float = 1e-10) -> np.ndarray:
    """``W`` made ``M``-orthogonal to ``basis`` (two passes) and ``M``-orthonormal, dependent directions dropped."""
    for _ in range(2):
        if basis is not None and basis.shape[1]:
            W = W - basis @ (basis.T @ (M @ W))
    G = W.T @ (M @ W)
    w, U = np.linalg.eigh((G + G.T) / 2)
    keep = w > drop_rtol * max(w.max(initial=0.0), 1e-300)
    W = W @ (U[:, keep] / np.sqrt(w[keep]))
    if basis is not None and basis.shape[1]:  # one more pass after the scaling (rounding of the small directions)
        W = W - basis @ (basis.T @ (M @ W))
    G = W.T @ (M @ W)
    Lg = np.linalg.cholesky((G + G.T) / 2)
    return sla.solve_triangular(Lg, W.T, lower=True).T


def _m_normalize_columns(X: np.ndarray, M) -> np.ndarray:
    return X / np.sqrt(np.einsum("ij,ij->j", X, M @ X))


def _residuals(K, M, values, X, gamma: float, zero_below: float, norm_K: float):
    KX, MX = K @ X, M @ X
    R = KX - MX * values
    nk, nm = np.linalg.norm(KX, axis=0), np.linalg.norm(MX, axis=0)
    absX = np.abs(X)
    floor = (
        gamma
        * np.finfo(float).eps
        * (np.linalg.norm(abs(K) @ absX, axis=0) + np.abs(values) * np.linalg.norm(abs(M) @ absX, axis=0))
    )
    # a zero eigenvalue (rigid mode) has K x at rounding level: there the residual is measured
    # against ||K||_1 ||x|| (the normwise backward error), not against K x itself
    denominator = np.where(np.abs(values) <= zero_below, norm_K * np.linalg.norm(X, axis=0), nk + np.abs(values) * nm)
    denominator = np.maximum(denominator, np.finfo(float).tiny)
    rho = np.linalg.norm(R, axis=0) / denominator
    return rho, RESIDUAL_RTOL + floor / denominator


def _first_gap(values: np.ndarray, k: int, scale: float) -> int | None:
    """Smallest ``j >= k`` with ``values[j] - values[j - 1]`` a clear gap (``None``: none among the values)."""
    for j in range(k, values.size):
        if values[j] - values[j - 1] > GAP_RTOL * max(abs(values[j]), 1e-12 * scale):
            return j
    return None


def _block_krylov(
    K, M, k: int, sigma: float, block: int, rng, gamma: float, scale: float, zero_below: float, norm_K: float
):
    """Ritz pairs of ``T = (K - σM)⁻¹ M`` by restarted block Krylov, ascending in λ.

    Each cycle builds ``[X, T X, T² X]`` (``X``: ``block`` columns, ``M``-orthonormal), takes the
    Rayleigh–Ritz pairs of ``T`` on it, purifies the Ritz vectors by one more ``T`` and restarts
    from the ``block`` best. Stops when the lowest ``k`` pairs and those up to the first gap after
    them pass the residual test, or after :data:`MAX_CYCLES` cycles. Returns ``(values, vectors)``.
    """
    n = K.shape[0]
    lu = spla.splu((K - sigma * M).tocsc())
    X = _m_orthonormalize(rng.standard_normal((n, block)), M, None)
    top = None  # Ritz value of the highest wanted pair: the second shift after the first cycle
    start = 0  # first column not yet converged: only those (and the guard columns) are extended
    for _ in range(MAX_CYCLES):
        blocks = [X]
        W = X[:, start:]
        for _step in range(KRYLOV_STEPS):
            W = _m_orthonormalize(lu.solve(M @ W), M, np.hstack(blocks))
            if W.shape[1] == 0:
                break
            blocks.append(W)
        if top is not None:
            # a rational Krylov block at the top of the wanted range: the solves with K - σM (σ < 0)
            # err along the low modes and resolve the stiff upper ones slowly; this shift does the opposite
            lu_top = spla.splu((K - top * M).tocsc())
            W = _m_orthonormalize(lu_top.solve(M @ X[:, max(start, k // 2) : check]), M, np.hstack(blocks))
            if W.shape[1]:
                blocks.append(W)
        V = np.hstack(blocks)
        # Rayleigh-Ritz with the pencil itself: it keeps the rounding noise of the orthogonalization
        # (along stiff modes, huge Rayleigh quotient) out of the lowest Ritz vectors
        H = V.T @ (K @ V)
        values, Y = np.linalg.eigh((H + H.T) / 2)
        values, X = values[:block], V @ Y[:, :block]
        j = _first_gap(values, k, scale) if values.size > k else None
        check = j if j is not None else min(values.size, k)
        rho, limit = _residuals(K, M, values[:check], X[:, :check], gamma, zero_below, norm_K)
        if values.size >= k and j is not None and np.all(rho <= limit):
            return values, X
        bad = np.flatnonzero(rho > limit)
        start = int(bad[0]) if bad.size else check
        top = float(values[check - 1]) * (1.0 + 1e-3) + 1e-3 * abs(sigma)
    return values, X


def certified_lowest_modes(K, M, k: int, sigma: float, *, dense: bool, zero_below: float = 0.0, seed: int = 0):
    r"""The lowest ``k`` eigenpairs of ``K x = λ M x``, every pair residual-checked, the set counted complete.

    Parameters
    ----------
    K, M : scipy.sparse matrix, shape (n, n)
        Symmetric; ``M`` positive definite, ``K - σM`` positive definite.
    k : int
        ``1 <= k <= n``.
    sigma : float
        Shift of the factorization (``< 0``; below every eigenvalue).
    dense : bool
        Dense ``eigh`` instead of the block Krylov method (small ``n`` or ``k`` near ``n``).
    zero_below : float
        Eigenvalues with ``|λ| <=`` this are zero (rigid modes): their residual is measured
        against ``||K||_1 ||x||`` (normwise backward error) instead of ``||K x||``.
    seed : int
        Seed of the random starting block.

    Returns
    -------
    values : ndarray, shape (k,)
        Ascending.
    vectors : ndarray, shape (n, k)
        ``M``-orthonormal.
    certificate : ModeCertificate

    Raises
    ------
    ModesNotCertifiedError
        A pair fails its residual test, or the inertia count below the cutoff disagrees with the
        pairs found there even after enlarging the block :data:`MAX_ENLARGE` times.
    """
    K, M = sp.csr_matrix(K), sp.csr_matrix(M)
    n = K.shape[0]
    norm_K = float(spla.norm(K, 1))
    scale = norm_K / float(spla.norm(M, 1))
    gamma = float(max(np.diff(K.indptr).max(initial=1), np.diff(M.indptr).max(initial=1)))
    if dense:
        top = min(n - 1, k + MIN_BLOCK)
        values, vectors = sla.eigh(K.toarray(), M.toarray(), subset_by_index=(0, top))
        attempts = [("dense eigh", 0, values, vectors)]
    else:
        attempts = None
    rng = np.random.default_rng(seed)
    block = min(n, k + max(MIN_BLOCK, k // 4))
    for attempt in range(MAX_ENLARGE + 1):
        if attempts is not None:
            method, used_block, values, vectors = attempts[0]
        else:
            method, used_block = "block shift-invert Krylov", block
            values, vectors = _block_krylov(K, M, k, sigma, block, rng, gamma, scale, zero_below, norm_K)
        j = _first_gap(values, k, scale) if values.size > k else None
        if values.size < k:
            raise ModesNotCertifiedError(f"only {values.size} of {k} modes were found (n={n})")
        if j is None and values.size == n:  # every eigenvalue: complete by construction of the count below
            cutoff, next_value, last = values[-1] + max(abs(values[-1]), scale) * 1.0, float("inf"), n
        elif j is None:
            if attempts is None and attempt < MAX_ENLARGE:
                block = min(n, block + max(MIN_BLOCK, k // 2))
                continue
            raise ModesNotCertifiedError(
                f"no clear gap (relative {GAP_RTOL:g}) after the {k} lowest eigenvalues among the {values.size} "
                f"computed; ask for more or fewer modes"
            )
        else:
            cutoff, next_value, last = 0.5 * (values[j - 1] + values[j]), float(values[j]), j
        rho, limit = _residuals(K, M, values[:last], vectors[:, :last], gamma, zero_below, norm_K)
        count, inertia_method, fact_residual = inertia_count(K, M, cutoff)
        if count == last and np.all(rho <= limit):
            vectors = vectors[:, :k]
            # make the returned vectors M-orthonormal to working precision
            G = vectors.T @ (M @ vectors)
            Lg = np.linalg.cholesky((G + G.T) / 2)
            vectors = sla.solve_triangular(Lg, vectors.T, lower=True).T
            certificate = ModeCertificate(
                method=method,
                block_size=used_block,
                residuals=rho[:k],
                residual_limits=limit[:k],
                cutoff=float(cutoff),
                count=int(count),
                found=int(last),
                next_value=next_value,
                inertia_method=inertia_method,
                factorization_residual=fact_residual,
            )
            return values[:k], vectors, certificate
        if attempts is not None or attempt == MAX_ENLARGE:
            bad = np.flatnonzero(rho > limit)
            raise ModesNotCertifiedError(
                f"lowest {k} modes not certified: {count} eigenvalues below the cutoff {cutoff:.6g} by the inertia of "
                f"K - cutoff M, {last} pairs found there; {bad.size} pairs above their residual limit "
                f"(largest relative residual {rho.max():.3g})"
            )
        block = min(n, block + max(MIN_BLOCK, k // 2))
    raise AssertionError("unreachable")  # pragma: no cover
