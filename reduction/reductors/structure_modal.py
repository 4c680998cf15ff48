"""Modal (M-orthonormal) coordinates of an undamped second-order model, with the rigid modes split off.

For ``M q'' + K q = B u``, ``y = C q`` with ``M`` symmetric positive definite and ``K``
symmetric positive semidefinite, the generalized symmetric eigenproblem
``K φ = ω² M φ`` (``scipy.linalg.eigh(K, M)``, backward stable) gives an
``M``-orthonormal basis ``Φ`` (``Φᵀ M Φ = I``, ``Φᵀ K Φ = Ω²``). In ``q = Φ η`` the model
decouples into ``η_i'' + ω_i² η_i = (Φᵀ B)_i u``; the modes with ``ω_i = 0`` are the
rigid-body modes, each contributing an exact 2×2 Jordan block at ``s = 0`` to the
first-order realization. Their eigenvalues are set to exactly 0 (they are ``O(ε ‖K‖)``
in floating point), so the rigid part is kept exactly by every reduction built on this
module.

A control.StateSpace whose transfer function is a function of ``s²`` with poles on the
``jω`` axis (double at 0) can be brought to this form with :func:`modal_form_from_statespace`.

The reductions use the *canonical* modal form (:func:`canonical_modal_form`), a function of the
transfer function alone, so that a :class:`~flexred.models.second_order.SecondOrderModel` and its
``to_statespace()`` give the same reduced model: modes of equal frequency are grouped, each
group's residue ``R = Σ c_i b_iᵀ`` is factored by an SVD ``R = U S Vᵀ`` into ``rank R`` modes with
output vectors ``U √S`` and input vectors ``√S Vᵀ`` (equal norms: the split between ``b`` and ``c``,
which a transfer function does not fix, is balanced), modes without input-output effect are
dropped (``s_k <= 1e-10 max s``), and each mode's sign makes the first entry of its output vector
above ``1e-6`` of its largest positive. (An ``M``-orthonormal basis is not a function of the transfer
function: ``M``, ``K``, ``B`` scaled per mode give the same ``G(s)``, and a one-sided projection
depends on that scaling.)

Examples
--------
>>> import numpy as np
>>> form = modal_form(np.eye(2), np.array([[1.0, -1.0], [-1.0, 1.0]]), np.array([[1.0], [0.0]]),
...                   np.array([[0.0, 1.0]]))
>>> form.n_rigid, np.round(form.omega_squared, 12).tolist()
(1, [0.0, 2.0])
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError
from flexred.arrays import read_only_copy

__all__ = [
    "ModalForm",
    "canonical_modal_form",
    "modal_form",
    "modal_form_from_statespace",
    "modal_statespace",
    "second_order_arrays",
]

#: eigenvalues ω² with ω² <= RIGID_TOLERANCE * max(ω²) count as rigid (exactly 0)
RIGID_TOLERANCE = 1e-9
#: canonical form: singular values of the residues below RANK_TOLERANCE * (largest of all) are dropped
RANK_TOLERANCE = 1e-10
#: canonical form: frequencies within CLUSTER_TOLERANCE * max(1, ω_max) of each other are one group
CLUSTER_TOLERANCE = 1e-8


@dataclass(frozen=True)
class ModalForm:
    """An undamped second-order model in ``M``-orthonormal modal coordinates.

    Attributes
    ----------
    omega_squared : ndarray, shape (n,)
        Squared natural frequencies [rad²/s²], ascending; the first ``n_rigid`` are exactly 0.
    input_matrix : ndarray, shape (n, m)
        ``Φᵀ B``, the modal input matrix.
    output_matrix : ndarray, shape (p, n)
        ``C Φ``, the modal output matrix.
    basis : ndarray, shape (n_q, n)
        Trial vectors: ``q ≈ basis @ η`` in the coordinates ``q`` of a second-order model
        (``Φ``, ``M``-orthonormal mode shapes, for :func:`modal_form`); the identity when built from
        a state-space realization (no physical coordinates).
    n_rigid : int
        Number of rigid-body modes (dimension of the null space of ``K``).
    feedthrough : ndarray, shape (p, m)
        ``D`` of ``y = C q + D u`` (zero for a second-order model; a biproper state-space
        model such as Example 1's keeps its ``D`` here).
    left_basis : ndarray, shape (n_q, n), optional
        Test vectors: ``η = left_basisᵀ M q`` and ``left_basisᵀ (M q'' + K q - B u) = 0`` gives the
        modal equations, ``left_basisᵀ M basis = I``, ``left_basisᵀ K basis = Ω²``. Defaults to
        ``basis`` (``Φ`` for :func:`modal_form`).
    """

    omega_squared: np.ndarray
    input_matrix: np.ndarray
    output_matrix: np.ndarray
    basis: np.ndarray
    n_rigid: int
    feedthrough: np.ndarray | None = None
    left_basis: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.feedthrough is None:
            shape = (self.output_matrix.shape[0], self.input_matrix.shape[1])
            object.__setattr__(self, "feedthrough", read_only_copy(np.zeros(shape)))
        if self.left_basis is None:
            object.__setattr__(self, "left_basis", self.basis)

    @property
    def n_modes(self) -> int:
        """Number of modes ``n`` (the first-order order is ``2 n``)."""
        return int(self.omega_squared.shape[0])

    def residues(self) -> np.ndarray:
        """Modal residue matrices ``R_i = c_i b_iᵀ``, shape (n, p, m): ``G(s) = Σ R_i / (s² + ω_i²)``."""
        return np.einsum("pi,im->ipm", self.output_matrix, self.input_matrix)


def refuse_indefinite_stiffness(model) -> None:
    """Refuse a second-order model whose ``K`` has negative eigenvalues (``allow_indefinite_stiffness``: a
    gravity-loaded arm held open loop): the structure-preserving methods need ``K >= 0``."""
    if getattr(model, "allow_indefinite_stiffness", False):
        K = np.asarray(model.K, dtype=float)
        lam = np.linalg.eigvalsh(0.5 * (K + K.T))
        if lam.size and lam[0] < -1e-9 * max(float(np.abs(lam).max()), np.finfo(float).tiny):
            raise FlexredValueError(
                f"the model's K is indefinite (smallest eigenvalue {lam[0]:.6g}: an unstable open loop, e.g. an arm held "
                "above horizontal against gravity); structure-preserving and rigid-mode-exact methods need K >= 0: use "
                "shifted_bt with a shift beyond the largest unstable real pole, or close a joint servo first"
            )


def second_order_arrays(model) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(M, K, B, C)`` of a second-order model object, validated.

    Parameters
    ----------
    model : object with attributes ``M (n, n)``, ``K (n, n)``, ``B (n, m)``, ``C (p, n)``
        e.g. :class:`flexred.models.second_order.SecondOrderModel`.

    Raises
    ------
    FlexredTypeError
        If ``model`` lacks one of the attributes.
    FlexredValueError
        If ``model`` has a nonzero ``damping`` matrix or velocity / acceleration outputs (they
        would be ignored here).
    DimensionError, NonFiniteError
        If the shapes do not fit or an entry is not finite.
    """
    try:
        M, K, B, C = (np.asarray(getattr(model, name), dtype=float) for name in ("M", "K", "B", "C"))
    except AttributeError as exc:
        raise FlexredTypeError(
            f"model: expected a second-order model with attributes M, K, B, C, got {type(model).__name__}"
        ) from exc
    refuse_indefinite_stiffness(model)
    damping = getattr(model, "damping", None)
    extra_outputs = [
        name for name in ("C_velocity", "C_acceleration") if np.size(getattr(model, name, np.zeros((0, 0))))
    ]
    if (damping is not None and np.any(damping)) or extra_outputs:
        what = (
            "a damping matrix" if damping is not None and np.any(damping) else " and ".join(extra_outputs) + " outputs"
        )
        raise FlexredValueError(
            f"model has {what}; the undamped modal form keeps M, K, B, C only "
            "(use flexred.reduction.reductors.structure_damped for damped models and velocity/acceleration outputs)"
        )
    n = M.shape[0] if M.ndim == 2 else -1
    if M.shape != (n, n) or K.shape != (n, n) or B.ndim != 2 or B.shape[0] != n or C.ndim != 2 or C.shape[1] != n:
        raise DimensionError(
            f"model: shapes M {M.shape}, K {K.shape}, B {B.shape}, C {C.shape} do not fit "
            "(allowed: M, K (n, n), B (n, m), C (p, n))"
        )
    for name, array in (("M", M), ("K", K), ("B", B), ("C", C)):
        if not np.all(np.isfinite(array)):
            raise NonFiniteError(f"model.{name}: contains NaN or infinity (allowed: finite entries)")
    return M, K, B, C


def modal_form(M, K, B, C, rigid_tolerance: float = RIGID_TOLERANCE) -> ModalForm:
    """Modal coordinates of ``M q'' + K q = B u``, ``y = C q``.

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Symmetric positive definite mass and symmetric positive semidefinite stiffness matrix.
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    rigid_tolerance : float
        Relative threshold: ``ω² <= rigid_tolerance * max(ω²)`` is a rigid mode.

    Returns
    -------
    ModalForm

    Raises
    ------
    FlexredValueError
        If ``M`` is not symmetric positive definite, ``K`` not symmetric positive
        semidefinite, or an eigenvalue lies in the ambiguous band between
        ``rigid_tolerance`` and ``1e3 * rigid_tolerance`` (relative).
    """
    M, K, B, C = (np.asarray(x, dtype=float) for x in (M, K, B, C))
    for name, S in (("M", M), ("K", K)):
        scale = max(np.abs(S).max(), np.finfo(float).tiny)
        if np.abs(S - S.T).max() > 1e-10 * scale:
            raise FlexredValueError(f"{name}: not symmetric (max |{name} - {name}ᵀ| = {np.abs(S - S.T).max():.3g})")
    M = (M + M.T) / 2
    K = (K + K.T) / 2
    try:
        omega_squared, basis = sla.eigh(K, M)
    except np.linalg.LinAlgError as exc:
        raise FlexredValueError("M: not positive definite (allowed: symmetric positive definite mass matrix)") from exc
    top = max(float(np.abs(omega_squared).max()), np.finfo(float).tiny)
    threshold = rigid_tolerance * top
    if omega_squared.min() < -threshold:
        raise FlexredValueError(
            f"K: not positive semidefinite relative to M (smallest eigenvalue ω² = {omega_squared.min():.6g}; "
            f"allowed >= -{threshold:.3g})"
        )
    ambiguous = (np.abs(omega_squared) > threshold) & (np.abs(omega_squared) <= 1e3 * threshold)
    if np.any(ambiguous):
        raise FlexredValueError(
            f"K: eigenvalue ω² = {omega_squared[ambiguous][0]:.6g} is neither clearly rigid nor clearly flexible "
            f"(rigid below {threshold:.3g}, flexible above {1e3 * threshold:.3g})"
        )
    rigid = np.abs(omega_squared) <= threshold
    omega_squared = np.where(rigid, 0.0, omega_squared)
    return ModalForm(
        omega_squared=read_only_copy(omega_squared),
        input_matrix=read_only_copy(basis.T @ B),
        output_matrix=read_only_copy(C @ basis),
        basis=read_only_copy(basis),
        n_rigid=int(rigid.sum()),
    )


def modal_statespace(omega_squared, input_matrix, output_matrix, feedthrough=None):
    """First-order realization of a modal model, one 2×2 block per mode.

    State ``x = [η_1, η_1', η_2, η_2', ...]``; block ``[[0, 1], [-ω_i², 0]]``, so a rigid
    mode is the exact Jordan block ``[[0, 1], [0, 0]]`` and every eigenvalue is exactly
    on the ``jω`` axis.

    Parameters
    ----------
    omega_squared : array_like, shape (k,)
    input_matrix : array_like, shape (k, m)
    output_matrix : array_like, shape (p, k)
    feedthrough : array_like, shape (p, m), optional
        ``D`` (zero if omitted).

    Returns
    -------
    control.StateSpace
        Order ``2 k``.
    """
    import control

    omega_squared = np.asarray(omega_squared, dtype=float)
    input_matrix = np.asarray(input_matrix, dtype=float)
    output_matrix = np.asarray(output_matrix, dtype=float)
    k = omega_squared.shape[0]
    m = input_matrix.shape[1]
    p = output_matrix.shape[0]
    A = np.zeros((2 * k, 2 * k))
    Bs = np.zeros((2 * k, m))
    Cs = np.zeros((p, 2 * k))
    for i in range(k):
        A[2 * i, 2 * i + 1] = 1.0
        A[2 * i + 1, 2 * i] = -omega_squared[i]
        Bs[2 * i + 1] = input_matrix[i]
        Cs[:, 2 * i] = output_matrix[:, i]
    D = np.zeros((p, m)) if feedthrough is None else np.asarray(feedthrough, dtype=float)
    return control.ss(A, Bs, Cs, D)


def modal_form_from_statespace(sys, rigid_tolerance: float = 1e-7, tolerance: float = 1e-8) -> ModalForm:
    """Bring a state-space model of an undamped structure to modal second-order form.

    The transfer function must be ``G(s) = D + R_0 / s² + Σ_k R_k / (s² + ω_k²)``: poles
    only on the ``jω`` axis, those at 0 in 2×2 Jordan blocks, no ``1/s`` term and no velocity
    terms ``s / (s² + ω²)``; ``D`` is kept as :attr:`ModalForm.feedthrough`. The eigenvalues are split by an ordered real
    Schur form (rigid cluster ``|λ| <= rigid_tolerance · ρ(A)`` first) and a Sylvester
    equation; each residue matrix is factored by an SVD into rank-many modes.

    Parameters
    ----------
    sys : control.StateSpace
    rigid_tolerance : float
        Relative radius of the eigenvalue cluster at 0.
    tolerance : float
        Relative tolerance for the structural checks (real parts, ``1/s`` and velocity terms).

    Returns
    -------
    ModalForm
        With ``basis`` = identity of the mode count (no physical coordinates).

    Raises
    ------
    FlexredTypeError
        If ``sys`` is not a control.StateSpace.
    FlexredValueError
        If the system does not have the structure above.
    """
    import control

    if not isinstance(sys, control.StateSpace):
        raise FlexredTypeError(f"sys: expected a control.StateSpace, got {type(sys).__name__}")
    A, B, C, D = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    scale_out = max(np.abs(C).max() * np.abs(B).max(), np.finfo(float).tiny)
    eigenvalues = np.linalg.eigvals(A)
    rho = max(np.abs(eigenvalues).max(), 1.0)
    if np.abs(eigenvalues.real).max() > 1e-6 * rho:
        raise FlexredValueError(
            f"sys: pole with real part {eigenvalues.real[np.argmax(np.abs(eigenvalues.real))]:.3g} "
            "(allowed: poles on the jω axis only; a damped model cannot be recovered from a state-space "
            "realization: pass the SecondOrderModel with its damping matrix instead)"
        )
    radius = rigid_tolerance * rho
    T, Z, n_rigid = sla.schur(A, output="real", sort=lambda re, im: abs(complex(re, im)) <= radius)
    # block-diagonalize [[T11, T12], [0, T22]] with [[I, X], [0, I]]: T11 X - X T22 = -T12
    T11, T12, T22 = T[:n_rigid, :n_rigid], T[:n_rigid, n_rigid:], T[n_rigid:, n_rigid:]
    X = sla.solve_sylvester(T11, -T22, -T12) if n_rigid and n_rigid < n else np.zeros((n_rigid, n - n_rigid))
    Bz = Z.T @ B
    Cz = C @ Z
    B1 = Bz[:n_rigid] - X @ Bz[n_rigid:]
    B2 = Bz[n_rigid:]
    C1 = Cz[:, :n_rigid]
    C2 = Cz[:, n_rigid:] + C1 @ X
    groups: list[tuple[float, np.ndarray]] = []  # (ω², residue R of G = Σ R / (s² + ω²))
    if n_rigid:
        # rigid cluster: G_0(s) = C1 (sI - T11)^-1 B1 = C1 B1 / s + C1 T11 B1 / s² + ...
        if np.abs(C1 @ B1).max() > tolerance * scale_out * max(rho, 1.0):
            raise FlexredValueError("sys: the rigid part has a 1/s term (allowed: double integrators only)")
        higher = C1 @ T11 @ T11 @ B1
        if np.abs(higher).max() > tolerance * scale_out * rho**2:
            raise FlexredValueError("sys: the rigid part has a 1/s³ term (allowed: double integrators only)")
        groups.append((0.0, C1 @ T11 @ B1))
    if n_rigid < n:
        lam, W = np.linalg.eig(T22)
        Winv = np.linalg.inv(W)
        positive = np.flatnonzero(lam.imag > 0)
        for cluster in _frequency_clusters(lam.imag[positive]):
            indices = positive[cluster]
            w = float(np.mean(lam[indices].imag))
            residue = (C2 @ W[:, indices]) @ (Winv[indices] @ B2)  # R/(s - jω) + conj
            if np.abs(residue.real).max() > tolerance * scale_out * rho:
                raise FlexredValueError(
                    f"sys: velocity term s/(s² + ω²) at ω = {w:.6g} (allowed: transfer functions of s² only)"
                )
            groups.append((w * w, -2.0 * w * residue.imag))
    omega_squared, inputs, outputs = [], [], []
    top = max((np.linalg.norm(R, 2) for _, R in groups), default=0.0)
    for w2, residue in groups:
        U, sv, Vt = _factor_residue(residue, top)
        for k in range(sv.size):
            omega_squared.append(w2)
            outputs.append(U[:, k] * np.sqrt(sv[k]))
            inputs.append(Vt[k] * np.sqrt(sv[k]))
    k = len(omega_squared)
    return ModalForm(
        omega_squared=read_only_copy(np.array(omega_squared)),
        input_matrix=read_only_copy(np.array(inputs).reshape(k, B.shape[1])),
        output_matrix=read_only_copy(np.array(outputs).reshape(k, C.shape[0]).T),
        basis=read_only_copy(np.eye(k)),
        n_rigid=int(sum(1 for w2 in omega_squared if w2 == 0.0)),
        feedthrough=read_only_copy(D),
    )


def _frequency_clusters(frequencies: np.ndarray) -> list[np.ndarray]:
    """Indices of ``frequencies`` grouped by value (within ``CLUSTER_TOLERANCE * max(1, max ω)``), ascending."""
    frequencies = np.asarray(frequencies, dtype=float)
    if frequencies.size == 0:
        return []
    order = np.argsort(frequencies, kind="stable")
    radius = CLUSTER_TOLERANCE * max(1.0, float(frequencies.max()))
    clusters: list[list[int]] = []
    for index in order:
        if clusters and abs(frequencies[index] - frequencies[clusters[-1][0]]) <= radius:
            clusters[-1].append(int(index))
        else:
            clusters.append([int(index)])
    return [np.array(c, dtype=int) for c in clusters]


def _factor_residue(residue: np.ndarray, top: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``U (p, r)``, ``s (r,)``, ``Vt (r, m)`` of ``residue``, singular values ``> RANK_TOLERANCE * top``.

    Signs are canonical: the first entry of each ``U[:, k]`` with magnitude above ``1e-6`` of the
    column's largest is positive (``Vt[k]`` flipped with it, so ``U S Vt`` is unchanged).
    """
    U, sv, Vt = np.linalg.svd(np.asarray(residue, dtype=float), full_matrices=False)
    keep = sv > RANK_TOLERANCE * top if top > 0 else np.zeros(sv.size, dtype=bool)
    U, sv, Vt = U[:, keep], sv[keep], Vt[keep]
    for k in range(sv.size):
        column = np.abs(U[:, k])
        first = int(np.flatnonzero(column > 1e-6 * column.max())[0])
        if U[first, k] < 0:
            U[:, k] = -U[:, k]
            Vt[k] = -Vt[k]
    return U, sv, Vt


def canonical_modal_form(form: ModalForm) -> ModalForm:
    """The canonical modal form of ``form`` (see the module docstring): a function of ``G(s)`` only.

    Modes of equal frequency are grouped; each group's residue ``R = C_c B_c`` (``C_c``,
    ``B_c``: the group's output and input matrices) is factored as ``R = U S Vᵀ`` (rank ``r``),
    and the new modes have input vectors ``√S Vᵀ``, output vectors ``U √S``, trial vectors
    ``basis_c B_c V S^{-1/2}`` and test vectors ``left_c C_cᵀ U S^{-1/2}`` (so that
    ``left'ᵀ M basis' = I`` still holds). Modes with no input-output effect are dropped.

    Parameters
    ----------
    form : ModalForm
        E.g. from :func:`modal_form`.

    Returns
    -------
    ModalForm
        ``n_modes <= form.n_modes``; rigid modes first, then ascending frequency.
    """
    w2 = np.asarray(form.omega_squared)
    rigid = np.flatnonzero(w2 == 0.0)
    flexible = np.flatnonzero(w2 != 0.0)
    groups = [rigid] if rigid.size else []
    groups += [flexible[c] for c in _frequency_clusters(np.sqrt(w2[flexible]))]
    residues = [form.output_matrix[:, g] @ form.input_matrix[g] for g in groups]
    top = max((np.linalg.norm(R, 2) for R in residues), default=0.0)
    omega_squared, inputs, outputs, trial, test = [], [], [], [], []
    for group, residue in zip(groups, residues):
        U, sv, Vt = _factor_residue(residue, top)
        if sv.size == 0:
            continue
        root = np.sqrt(sv)
        value = 0.0 if w2[group[0]] == 0.0 else float(np.mean(w2[group]))
        omega_squared += [value] * sv.size
        outputs.append(U * root)
        inputs.append(root[:, None] * Vt)
        trial.append(form.basis[:, group] @ (form.input_matrix[group] @ Vt.T) / root)
        test.append(form.left_basis[:, group] @ (form.output_matrix[:, group].T @ U) / root)
    p, m = form.output_matrix.shape[0], form.input_matrix.shape[1]
    n_q = form.basis.shape[0]
    k = len(omega_squared)
    return ModalForm(
        omega_squared=read_only_copy(np.array(omega_squared, dtype=float).reshape(k)),
        input_matrix=read_only_copy(np.vstack(inputs) if inputs else np.zeros((0, m))),
        output_matrix=read_only_copy(np.hstack(outputs) if outputs else np.zeros((p, 0))),
        basis=read_only_copy(np.hstack(trial) if trial else np.zeros((n_q, 0))),
        n_rigid=int(sum(1 for value in omega_squared if value == 0.0)),
        feedthrough=form.feedthrough,
        left_basis=read_only_copy(np.hstack(test) if test else np.zeros((n_q, 0))),
    )
