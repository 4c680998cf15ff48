r"""Numeric second-order models :math:`M \ddot q + D \dot q + K q = B u` with position, velocity and acceleration outputs.

:class:`SecondOrderModel` is the hand-over object between the model builders (Example 1, the
manipulator's ``M(θ)``, ``K(θ)``, user-defined arms) and :mod:`flexred.reduction`. It is
immutable: the arrays are read-only copies of what it was given, validated once. The damping
matrix ``D`` (``damping``) defaults to zero; :func:`rayleigh_damping` and
:func:`modal_damping` build the two common kinds (see ``docs/damping.md``).

Examples
--------
A free mass (rigid-body mode) coupled by a spring to a second mass:

>>> import numpy as np
>>> from flexred.models.second_order import SecondOrderModel
>>> model = SecondOrderModel(
...     M=np.diag([1.0, 2.0]), K=np.array([[4.0, -4.0], [-4.0, 4.0]]),
...     B=np.array([[1.0], [0.0]]), C=np.array([[0.0, 1.0]]))
>>> model.n_rigid
1
>>> np.round(model.natural_frequencies(), 6)
array([0.     , 2.44949])
>>> model.to_statespace().nstates
4

The same model with 2 % modal damping of its flexible mode and a velocity sensor on mass 1:

>>> damped = model.with_modal_damping(0.02).with_outputs(C_velocity=[[1.0, 0.0]], outputs=("x2", "v1"))
>>> damped.output_kinds
('position', 'velocity')
>>> real_parts = np.sort(np.linalg.eigvals(damped.to_statespace().A).real)
>>> (np.round(real_parts, 4) + 0.0).tolist()  # the rigid mode's double zero: digits of ~1e-8 and a sign of noise
[-0.049, -0.049, 0.0, 0.0]
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = ["SecondOrderModel", "SYMMETRY_RTOL", "RIGID_RTOL", "OUTPUT_KINDS", "rayleigh_damping", "modal_damping"]

#: Largest accepted ``||X - X^T||_F / ||X||_F`` for the symmetric matrices ``M`` and ``K``
#: (numerically evaluated Hessians are symmetric up to rounding, about 1e-16).
SYMMETRY_RTOL = 1e-10

#: An eigenvalue ``λ`` of ``K`` with ``|λ| <= RIGID_RTOL * max|λ(K)|`` counts as zero (a rigid-body
#: mode); ``λ < -RIGID_RTOL * max|λ(K)|`` makes ``K`` indefinite (rejected).
RIGID_RTOL = 1e-9

#: The kinds of output a :class:`SecondOrderModel` has, in the order its outputs are stacked.
OUTPUT_KINDS = ("position", "velocity", "acceleration")


def _real_matrix(value: Any, name: str) -> np.ndarray:
    """A finite, real, 2-d float64 *copy* of ``value`` (read-only)."""
    if isinstance(value, (str, bytes)) or value is None:
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {type(value).__name__} {value!r}")
    try:
        array = np.array(value)
    except (TypeError, ValueError) as exc:
        raise FlexredTypeError(f"{name} must be a real numeric matrix, got {type(value).__name__}") from exc
    if array.dtype.kind not in "iuf":
        raise FlexredTypeError(
            f"{name} must have a real numeric dtype (integer or float), got dtype {array.dtype} of shape {array.shape}"
        )
    if array.ndim != 2:
        raise DimensionError(f"{name} must be a two-dimensional matrix, got shape {array.shape}")
    array = np.array(array, dtype=np.float64)  # own copy
    if not np.isfinite(array).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
        raise NonFiniteError(f"{name} must contain only finite numbers, got {float(array[bad])!r} at index {bad}")
    array.flags.writeable = False
    return array


def names_or_default(value: Any, count: int, name: str, prefix: str) -> tuple[str, ...]:
    """``count`` distinct signal names: ``value`` checked, or ``prefix1 ... prefixN`` when it is None
    (``name`` is the argument named in the errors)."""
    if value is None:
        return tuple(f"{prefix}{i + 1}" for i in range(count))
    if isinstance(value, str) or not all(isinstance(item, str) for item in value):
        raise FlexredTypeError(f"{name} must be a sequence of str, got {value!r}")
    names = tuple(value)
    if len(names) != count:
        raise DimensionError(f"{name} must have {count} entries, got {len(names)}: {names!r}")
    if len(set(names)) != count:
        raise FlexredValueError(f"{name} must be distinct, got {names!r}")
    return names


def _asymmetry(X: np.ndarray) -> float:
    norm = np.linalg.norm(X)
    return 0.0 if norm == 0.0 else float(np.linalg.norm(X - X.T) / norm)


def _check_symmetric(X: np.ndarray, name: str) -> None:
    asym = _asymmetry(X)
    if asym > SYMMETRY_RTOL:
        raise FlexredValueError(
            f"{name} must be symmetric: ||{name} - {name}^T||_F / ||{name}||_F = {asym:.3g} exceeds {SYMMETRY_RTOL:g}"
        )


def _check_psd(X: np.ndarray, name: str) -> np.ndarray:
    """Eigenvalues of the symmetric ``X`` after checking ``X >= 0`` (relative tolerance RIGID_RTOL)."""
    eig = np.linalg.eigvalsh(X)
    scale = float(np.max(np.abs(eig))) if eig.size else 0.0
    if eig[0] < -RIGID_RTOL * scale:
        raise FlexredValueError(
            f"{name} must be positive semidefinite; smallest eigenvalue {eig[0]:.6g} is below "
            f"-{RIGID_RTOL:g} * max|eig({name})| = {-RIGID_RTOL * scale:.6g}"
        )
    return eig


def _output_matrix(value: Any, name: str, n: int) -> np.ndarray:
    """``value`` as a read-only (p, n) matrix; ``None`` gives (0, n)."""
    if value is None:
        array = np.zeros((0, n))
        array.flags.writeable = False
        return array
    array = _real_matrix(value, name)
    if array.shape[1] != n:
        raise DimensionError(f"{name} must have shape (p, {n}) (one column per coordinate), got shape {array.shape}")
    return array


def _check_nonnegative(value: Any, name: str) -> float:
    from flexred.models.checks import check_real_scalar

    value = check_real_scalar(value, name)
    if value < 0.0:
        raise FlexredValueError(f"{name} must be >= 0, got {name}={value!r}")
    return value


def rayleigh_damping(M: Any, K: Any, alpha: float, beta: float) -> np.ndarray:
    r"""Rayleigh (proportional) damping matrix :math:`D = \alpha M + \beta K`.

    A mode of natural frequency :math:`\omega_i` gets the damping ratio
    :math:`\zeta_i = \alpha / (2\omega_i) + \beta\omega_i / 2`; with ``alpha > 0`` the rigid-body
    modes are damped too (their double pole at 0 becomes poles at 0 and :math:`-\alpha`).

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Mass and stiffness matrices.
    alpha : float
        Mass-proportional coefficient, >= 0 (1/s).
    beta : float
        Stiffness-proportional coefficient, >= 0 (s).

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Symmetric positive semidefinite ``D`` (same units as ``M`` / s).

    Raises
    ------
    FlexredValueError
        Negative ``alpha`` or ``beta``.
    DimensionError
        ``M`` and ``K`` of different shapes.
    """
    alpha = _check_nonnegative(alpha, "alpha")
    beta = _check_nonnegative(beta, "beta")
    M = _real_matrix(M, "M")
    K = _real_matrix(K, "K")
    if M.shape != K.shape:
        raise DimensionError(f"K must have the shape of M, {M.shape}, got shape {K.shape}")
    return alpha * M + beta * K


def modal_damping(M: Any, K: Any, zeta: Any) -> np.ndarray:
    r"""Damping matrix with the given damping ratio for each flexible mode.

    With the mass-normalized modes :math:`\Phi` (:math:`\Phi^T M \Phi = I`,
    :math:`\Phi^T K \Phi = \Omega^2`) of the flexible part,

    .. math::

        D = M \Phi_f \operatorname{diag}(2 \zeta_i \omega_i) \Phi_f^T M ,

    so that :math:`\Phi^T D \Phi = \operatorname{diag}(0, \dots, 0, 2\zeta_i\omega_i)`: the
    modes stay decoupled, mode ``i`` has poles
    :math:`-\zeta_i\omega_i \pm j\omega_i\sqrt{1-\zeta_i^2}`, and the rigid-body modes get no
    damping (their double pole at 0 stays).

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Symmetric positive definite mass and positive semidefinite stiffness matrices.
    zeta : float or array_like, shape (n_flexible,)
        Damping ratio(s) >= 0 (dimensionless): one for every flexible mode, or one per flexible
        mode in ascending order of frequency.

    Returns
    -------
    numpy.ndarray, shape (n, n)
        Symmetric positive semidefinite ``D``.

    Raises
    ------
    FlexredValueError
        A negative or non-finite ratio; ``M``, ``K`` not a valid pair (see :class:`SecondOrderModel`).
    DimensionError
        ``zeta`` of the wrong length.
    """
    model = SecondOrderModel(M=M, K=K, B=np.zeros((np.shape(M)[0], 1)), C=np.zeros((1, np.shape(M)[0])))
    return model._modal_damping_matrix(zeta)


@dataclass(frozen=True, eq=False)
class SecondOrderModel:
    r"""Linear second-order model :math:`M \ddot q + D \dot q + K q = B u` with named outputs.

    The outputs are stacked by kind: position outputs :math:`C q`, velocity outputs
    :math:`C_v \dot q` and acceleration outputs
    :math:`C_a \ddot q = C_a M^{-1}(B u - D \dot q - K q)` (these have a feedthrough
    :math:`C_a M^{-1} B`).

    Parameters
    ----------
    M : array_like, shape (n, n)
        Mass matrix, symmetric positive definite (units of the generalized coordinates: kg,
        kg m^2, ...).
    K : array_like, shape (n, n)
        Stiffness matrix, symmetric positive semidefinite; its null space holds the rigid-body
        modes.
    B : array_like, shape (n, m)
        Force input matrix (generalized force per input unit).
    C : array_like, shape (p, n)
        Position output matrix (``p = 0`` rows allowed when there are other outputs).
    coordinates : sequence of str, optional
        Names of the ``n`` generalized coordinates (default ``q1 .. qn``).
    inputs : sequence of str, optional
        Names of the ``m`` inputs (default ``u1 .. um``).
    outputs : sequence of str, optional
        Names of *all* ``p + p_v + p_a`` outputs, position outputs first, then velocity, then
        acceleration outputs (default ``y1 ..``).
    damping : array_like, shape (n, n), optional
        Damping matrix ``D``, symmetric positive semidefinite (default zero: undamped). See
        :func:`rayleigh_damping`, :func:`modal_damping`, :meth:`with_rayleigh_damping`,
        :meth:`with_modal_damping`.
    C_velocity : array_like, shape (p_v, n), optional
        Velocity output matrix (default: no velocity outputs).
    C_acceleration : array_like, shape (p_a, n), optional
        Acceleration output matrix (default: no acceleration outputs).
    units : ArmUnits, optional
        Units of time, coordinates, inputs and outputs (:class:`flexred.models.arm.spec.ArmUnits`;
        models of an :class:`~flexred.models.arm.ArmModel` carry them); they label the signals
        of :meth:`to_statespace`.
    allow_indefinite_stiffness : bool, keyword only
        Accept a ``K`` with negative eigenvalues (a gravity-loaded arm held open loop above
        horizontal; default False: ``K >= 0`` is required). Such a model is unstable; only
        ``shifted_bt`` with a shift beyond its largest real pole reduces it (the structure-preserving
        methods refuse it).

    Raises
    ------
    FlexredTypeError
        Non-numeric or complex matrices, names that are not strings.
    DimensionError
        Shapes that do not fit together; no output at all; wrong number of names.
    NonFiniteError
        NaN or infinite entries.
    FlexredValueError
        ``M``, ``K`` or ``damping`` not symmetric (relative tolerance :data:`SYMMETRY_RTOL`), ``M``
        not positive definite (its Cholesky factorization fails), ``K`` or ``damping`` indefinite
        (an eigenvalue below ``-RIGID_RTOL * max|λ|``), repeated names.

    Notes
    -----
    The arrays are stored as read-only copies; the Cholesky factor of ``M`` and the
    eigen-decomposition are computed once and cached. ``D`` denotes the damping matrix in the
    formulas; the first-order feedthrough is written :math:`D_{ss}`.
    """

    M: np.ndarray
    K: np.ndarray
    B: np.ndarray
    C: np.ndarray
    coordinates: tuple[str, ...] | None = field(default=None)
    inputs: tuple[str, ...] | None = field(default=None)
    outputs: tuple[str, ...] | None = field(default=None)
    damping: np.ndarray | None = field(default=None)
    C_velocity: np.ndarray | None = field(default=None)
    C_acceleration: np.ndarray | None = field(default=None)
    units: Any = field(default=None)
    allow_indefinite_stiffness: bool = field(default=False, kw_only=True)

    def __post_init__(self) -> None:
        M = _real_matrix(self.M, "M")
        K = _real_matrix(self.K, "K")
        B = _real_matrix(self.B, "B")
        n = M.shape[0]
        if M.shape != (n, n) or n == 0:
            raise DimensionError(f"M must be square with at least one row, got shape {M.shape}")
        if K.shape != (n, n):
            raise DimensionError(f"K must have the shape of M, ({n}, {n}), got shape {K.shape}")
        if B.shape[0] != n or B.shape[1] == 0:
            raise DimensionError(f"B must have shape ({n}, m) with m >= 1, got shape {B.shape}")
        C = _output_matrix(self.C, "C", n)
        C_v = _output_matrix(self.C_velocity, "C_velocity", n)
        C_a = _output_matrix(self.C_acceleration, "C_acceleration", n)
        if C.shape[0] + C_v.shape[0] + C_a.shape[0] == 0:
            raise DimensionError(
                f"the model needs at least one output: C has shape {C.shape} and there are no "
                "C_velocity or C_acceleration rows"
            )
        if self.damping is None:
            D = np.zeros((n, n))
            D.flags.writeable = False
        else:
            D = _real_matrix(self.damping, "damping")
            if D.shape != (n, n):
                raise DimensionError(f"damping must have the shape of M, ({n}, {n}), got shape {D.shape}")
        for name, X in (("M", M), ("K", K), ("damping", D)):
            _check_symmetric(X, name)
        try:
            cholesky = scipy.linalg.cho_factor(M, lower=True, check_finite=False)
        except np.linalg.LinAlgError as exc:
            eig_min = float(np.linalg.eigvalsh(M)[0])
            raise FlexredValueError(
                f"M must be positive definite (its Cholesky factorization failed); smallest "
                f"eigenvalue of M = {eig_min:.6g}"
            ) from exc
        # an indefinite K (a gravity-loaded arm held open loop above horizontal) only when asked for: such a
        # model is unstable, and only the first-order methods (shifted_bt with a shift beyond its poles) apply
        eig_K = np.linalg.eigvalsh(K) if self.allow_indefinite_stiffness else _check_psd(K, "K")
        scale = float(np.max(np.abs(eig_K))) if eig_K.size else 0.0
        if self.damping is not None:
            _check_psd(D, "damping")
        object.__setattr__(self, "M", M)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "C", C)
        object.__setattr__(self, "damping", D)
        object.__setattr__(self, "C_velocity", C_v)
        object.__setattr__(self, "C_acceleration", C_a)
        p_all = C.shape[0] + C_v.shape[0] + C_a.shape[0]
        object.__setattr__(self, "coordinates", names_or_default(self.coordinates, n, "coordinates", "q"))
        object.__setattr__(self, "inputs", names_or_default(self.inputs, B.shape[1], "inputs", "u"))
        object.__setattr__(self, "outputs", names_or_default(self.outputs, p_all, "outputs", "y"))
        # private caches (not dataclass fields)
        object.__setattr__(self, "_cholesky", cholesky)
        object.__setattr__(self, "_n_rigid", int(np.count_nonzero(np.abs(eig_K) <= RIGID_RTOL * scale)))

    def __reduce__(self):
        # rebuild (and re-validate) through the constructor: arrays read-only again, caches fresh
        args = (
            np.array(self.M),
            np.array(self.K),
            np.array(self.B),
            np.array(self.C),
            self.coordinates,
            self.inputs,
            self.outputs,
            np.array(self.damping),
            np.array(self.C_velocity),
            np.array(self.C_acceleration),
            self.units,
        )
        if self.allow_indefinite_stiffness:
            return (_rebuild_indefinite, args)
        return (SecondOrderModel, args)

    # --- sizes -------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of generalized coordinates (the state dimension is ``2 n``)."""
        return self.M.shape[0]

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m``."""
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        """Number of outputs of every kind, ``p + p_v + p_a``."""
        return self.C.shape[0] + self.C_velocity.shape[0] + self.C_acceleration.shape[0]

    @property
    def n_rigid(self) -> int:
        """Dimension of the null space of ``K`` (number of rigid-body modes).

        Counted as the eigenvalues of ``K`` with ``|λ| <= RIGID_RTOL * max|λ(K)|``.
        """
        return self._n_rigid

    # --- damping and output kinds ------------------------------------------------------------
    @property
    def is_damped(self) -> bool:
        """True when the damping matrix has a nonzero entry."""
        return bool(np.any(self.damping))

    @property
    def output_kinds(self) -> tuple[str, ...]:
        """Kind of each output (``"position"``, ``"velocity"`` or ``"acceleration"``), in output order."""
        counts = (self.C.shape[0], self.C_velocity.shape[0], self.C_acceleration.shape[0])
        return tuple(kind for kind, count in zip(OUTPUT_KINDS, counts) for _ in range(count))

    @property
    def has_only_position_outputs(self) -> bool:
        """True when every output is a position output ``C q`` (the report's case)."""
        return self.C_velocity.shape[0] == 0 and self.C_acceleration.shape[0] == 0

    def _kind_names(self, kind: str) -> tuple[str, ...]:
        return tuple(name for name, k in zip(self.outputs, self.output_kinds) if k == kind)

    @property
    def position_outputs(self) -> tuple[str, ...]:
        """Names of the position outputs (rows of ``C``)."""
        return self._kind_names("position")

    @property
    def velocity_outputs(self) -> tuple[str, ...]:
        """Names of the velocity outputs (rows of ``C_velocity``)."""
        return self._kind_names("velocity")

    @property
    def acceleration_outputs(self) -> tuple[str, ...]:
        """Names of the acceleration outputs (rows of ``C_acceleration``)."""
        return self._kind_names("acceleration")

    def _modal_damping_matrix(self, zeta: Any) -> np.ndarray:
        n_flex = self.n - self.n_rigid
        try:
            zeta_array = np.asarray(zeta)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(f"zeta must be a real number or a sequence of real numbers, got {zeta!r}") from exc
        if isinstance(zeta, bool) or zeta_array.dtype.kind not in "iuf":
            raise FlexredTypeError(f"zeta must be a real number or a sequence of real numbers, got {zeta!r}")
        zeta_array = zeta_array.astype(float)
        if zeta_array.ndim == 0:
            zeta_array = np.full(n_flex, float(zeta_array))
        if zeta_array.shape != (n_flex,):
            raise DimensionError(
                f"zeta must be one number or one ratio per flexible mode, shape ({n_flex},), "
                f"got shape {zeta_array.shape}"
            )
        if not np.isfinite(zeta_array).all():
            raise NonFiniteError(f"zeta must be finite, got {zeta_array.tolist()!r}")
        if np.any(zeta_array < 0.0):
            bad = int(np.flatnonzero(zeta_array < 0.0)[0])
            raise FlexredValueError(
                f"zeta must be >= 0 (a damping ratio), got zeta[{bad}]={float(zeta_array[bad])!r} for flexible mode {bad + 1}"
            )
        omega = self.natural_frequencies()[self.n_rigid :]
        MPhi = self.M @ self.mode_shapes()[:, self.n_rigid :]
        D = (MPhi * (2.0 * zeta_array * omega)) @ MPhi.T
        return (D + D.T) / 2.0

    def with_damping(self, damping: Any) -> "SecondOrderModel":
        """A copy of this model with the damping matrix ``damping`` (n, n) (validated)."""
        return replace(self, damping=damping)

    def with_rayleigh_damping(self, alpha: float, beta: float) -> "SecondOrderModel":
        r"""A copy with Rayleigh damping :math:`D = \alpha M + \beta K` (see :func:`rayleigh_damping`).

        Parameters
        ----------
        alpha : float
            Mass-proportional coefficient >= 0 (1/s).
        beta : float
            Stiffness-proportional coefficient >= 0 (s).
        """
        return self.with_damping(rayleigh_damping(self.M, self.K, alpha, beta))

    def with_modal_damping(self, zeta: Any) -> "SecondOrderModel":
        r"""A copy whose flexible modes have the damping ratios ``zeta`` (see :func:`modal_damping`).

        Parameters
        ----------
        zeta : float or array_like, shape (n - n_rigid,)
            Damping ratio >= 0 of every flexible mode, or one per flexible mode (ascending frequency).
        """
        return self.with_damping(self._modal_damping_matrix(zeta))

    def with_outputs(
        self, *, C: Any = None, C_velocity: Any = None, C_acceleration: Any = None, outputs: Any = None
    ) -> "SecondOrderModel":
        """A copy with other outputs: each matrix not given is kept; ``outputs`` names them all.

        Without ``outputs`` the old names are kept if the number of outputs is unchanged, and
        default names ``y1 ..`` are given otherwise.
        """
        C = self.C if C is None else C
        C_v = self.C_velocity if C_velocity is None else C_velocity
        C_a = self.C_acceleration if C_acceleration is None else C_acceleration
        if outputs is None:
            count = np.shape(C)[0] + np.shape(C_v)[0] + np.shape(C_a)[0]
            outputs = self.outputs if count == self.n_outputs else None
        return replace(self, C=C, C_velocity=C_v, C_acceleration=C_a, outputs=outputs)

    # --- derived quantities ------------------------------------------------------------------
    def _solve_M(self, rhs: np.ndarray) -> np.ndarray:
        """``M^{-1} rhs`` by the cached Cholesky factorization (no explicit inverse)."""
        return scipy.linalg.cho_solve(self._cholesky, rhs, check_finite=False)

    @cached_property
    def _eigh(self) -> tuple[np.ndarray, np.ndarray]:
        values, vectors = scipy.linalg.eigh(self.K, self.M, check_finite=False)
        values.flags.writeable = False
        vectors.flags.writeable = False
        return values, vectors

    def natural_frequencies(self) -> np.ndarray:
        r"""Undamped natural frequencies :math:`\omega_i` (rad/s), ascending, shape (n,).

        From the generalized symmetric eigenproblem :math:`K \phi = \omega^2 M \phi`
        (``scipy.linalg.eigh(K, M)``); the damping matrix plays no part. The ``n_rigid``
        rigid-body modes give 0 (eigenvalues within ``RIGID_RTOL`` of zero, which rounding may
        make slightly negative, are set to 0).
        """
        values = self._eigh[0]
        scale = float(np.max(np.abs(values)))
        zero = np.abs(values) <= RIGID_RTOL * scale
        omega_sq = np.where(zero, 0.0, values)
        out = np.sqrt(np.maximum(omega_sq, 0.0))
        out.flags.writeable = False
        return out

    def mode_shapes(self) -> np.ndarray:
        """Mass-normalized (undamped) mode shapes ``Phi`` (n, n): ``Phi.T M Phi = I``, ``Phi.T K Phi = diag(ω²)``.

        Columns in the order of :meth:`natural_frequencies`.
        """
        return self._eigh[1]

    def modal_damping_ratios(self) -> np.ndarray:
        r"""Damping ratios :math:`\zeta_i = (\Phi^T D \Phi)_{ii} / (2\omega_i)` of the flexible modes, shape (n - n_rigid,).

        Exact for damping that the undamped modes diagonalize (Rayleigh, modal); for other
        damping matrices it ignores the coupling terms (off-diagonal :math:`\Phi^T D \Phi`).
        """
        Phi = self.mode_shapes()[:, self.n_rigid :]
        diag = np.einsum("ij,ik,kj->j", Phi, self.damping, Phi)
        return diag / (2.0 * self.natural_frequencies()[self.n_rigid :])

    def state_matrices(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """First-order matrices ``(A (2n, 2n), B (2n, m), C (p_all, 2n), D_ss (p_all, m))`` of :meth:`to_statespace`."""
        n, m = self.n, self.n_inputs
        MinvK = self._solve_M(self.K)
        MinvB = self._solve_M(self.B)
        A = np.zeros((2 * n, 2 * n))
        A[:n, n:] = np.eye(n)
        A[n:, :n] = -MinvK
        if self.is_damped:
            MinvD = self._solve_M(self.damping)
            A[n:, n:] = -MinvD
        B = np.zeros((2 * n, m))
        B[n:] = MinvB
        p, p_v, p_a = self.C.shape[0], self.C_velocity.shape[0], self.C_acceleration.shape[0]
        C = np.zeros((p + p_v + p_a, 2 * n))
        C[:p, :n] = self.C
        C[p : p + p_v, n:] = self.C_velocity
        D = np.zeros((p + p_v + p_a, m))
        if p_a:
            C_a = self.C_acceleration
            C[p + p_v :] = C_a @ A[n:]  # C_a [-M^-1 K, -M^-1 D]
            D[p + p_v :] = C_a @ MinvB
        return A, B, C, D

    def to_statespace(self):
        r"""First-order realization with state :math:`x = [q; \dot q]`.

        .. math::

            A = \begin{bmatrix} 0 & I \\ -M^{-1}K & -M^{-1}D \end{bmatrix}, \quad
            B = \begin{bmatrix} 0 \\ M^{-1}B \end{bmatrix}, \quad
            C = \begin{bmatrix} C & 0 \\ 0 & C_v \\ -C_a M^{-1}K & -C_a M^{-1}D \end{bmatrix}, \quad
            D_{ss} = \begin{bmatrix} 0 \\ 0 \\ C_a M^{-1} B \end{bmatrix},

        with :math:`M^{-1}K`, :math:`M^{-1}D`, :math:`M^{-1}B` from Cholesky solves (never an
        explicit inverse). The rigid part of a velocity output is an integrator :math:`1/s`
        (marginally stable, as the double integrator of a position output).

        Returns
        -------
        control.StateSpace
            Continuous time, ``2 n`` states (``q`` then ``q'``), named after ``coordinates``,
            ``inputs`` and ``outputs``.
        """
        import control

        A, B, C, D = self.state_matrices()
        coordinates, inputs, outputs = self.labels()
        rates = [f"d{name}/dt" for name in self.coordinates]
        return control.ss(A, B, C, D, states=coordinates + rates, inputs=inputs, outputs=outputs)

    def labels(self) -> tuple[list[str], list[str], list[str]]:
        """Signal names of :meth:`to_statespace` (coordinates, inputs, outputs): bare names, so that
        matching by name never depends on units; the units are :meth:`signal_units`."""
        return list(self.coordinates), list(self.inputs), list(self.outputs)

    def signal_units(self) -> dict[str, tuple[str, ...]]:
        """The units beside the signal names of :meth:`to_statespace` (``""``: unknown).

        Returns
        -------
        dict
            ``{"states": (2 n,), "inputs": (m,), "outputs": (p,)}``: the coordinates' units, then
            the rates' (``<unit>/<time unit>``), the inputs' and the outputs'.
        """
        n, m, p = len(self.coordinates), len(self.inputs), len(self.outputs)
        if self.units is None:
            return {"states": ("",) * (2 * n), "inputs": ("",) * m, "outputs": ("",) * p}
        time = getattr(self.units, "time", "")
        coordinates = tuple(str(u or "") for u in self.units.coordinates)
        rates = tuple(f"{u}/{time}" if u and time else "" for u in coordinates)
        return {"states": coordinates + rates, "inputs": tuple(str(u or "") for u in self.units.inputs),
                "outputs": tuple(str(u or "") for u in self.units.outputs)}  # fmt: skip


def _rebuild_indefinite(*args) -> SecondOrderModel:
    """Unpickle a :class:`SecondOrderModel` built with ``allow_indefinite_stiffness=True``."""
    return SecondOrderModel(*args, allow_indefinite_stiffness=True)
