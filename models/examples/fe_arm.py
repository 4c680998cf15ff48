r"""A planar two-link arm with Euler–Bernoulli finite-element links in floating frames.

The arm moves in a horizontal plane (no gravity). Joint 1 (hub inertia ``J1``) turns link 1 about
the base; the motor of joint 2 (stator mass ``m_joint`` on the tip of link 1, rotor inertia
``J2`` on link 2) turns link 2 relative to the *tangent* of link 1's tip; a payload (mass
``m_payload``, inertia ``J_payload``) sits at the tip of link 2. Each link is clamped to its
floating frame at its root (``w(0) = w'(0) = 0``) and divided into ``N`` equal cubic Hermite
(Euler–Bernoulli) elements, two coordinates per node: the deflection ``w`` (m) and the slope
``w'`` (rad). Coordinates, ``n = 2 + 4 N``::

    theta1, theta2, w1_1, s1_1, ..., w1_N, s1_N, w2_1, s2_1, ..., w2_N, s2_N

Linearized at rest (deflections and velocities zero) about the joint angles ``θ``, the model is
:math:`M(\theta)\ddot q + D\dot q + K q = B\tau`. ``θ1`` drops out (rotation invariance); ``θ2``
enters through the rotation of link 2's frame relative to link 1 (the velocity of link 1's tip
is transverse to link 1, so it has the components :math:`V\sin\theta_2` along and
:math:`V\cos\theta_2` across link 2):

.. math::

    M(\theta) = M_0 + \cos\theta_2\, M_c, \qquad K = \text{const.}

**Derivation.** With :math:`z_i` the *absolute* transverse nodal velocities of link ``i`` in
its own frame (rigid rotation of the frame plus deflection, a field that the Hermite space holds
exactly: nodal value :math:`a x_j + \dot w_j`, slope :math:`a + \dot w'_j`, with the frame rate
:math:`a_1 = \dot\theta_1`, :math:`a_2 = \Omega_2 = \dot\theta_1 + \dot w_1'(L_1) + \dot\theta_2`),
:math:`z_i = T_i \dot q` (sparse), the tip velocity of link 1 :math:`V = L_1\dot\theta_1 + \dot w_1(L_1)`
and the consistent element matrices :math:`M_b, K_b` and load vector :math:`g = \int\rho A N`,

.. math::

    2T = J_1\dot\theta_1^2 + z_1^T M_{b1} z_1 + (\rho_2 A_2 L_2 + m_j + m_p) V^2 + J_2\Omega_2^2
       + z_2^T M_{b2} z_2 + m_p z_{2,\mathrm{tip}}^2 + J_p z_{2,\mathrm{tip}'}^2
       + 2\cos\theta_2\, V\,(g_2 + m_p e_{\mathrm{tip}})^T z_2,
    \qquad 2U = z_1^T K_{b1} z_1 + z_2^T K_{b2} z_2 .

``K`` is the block-diagonal bending stiffness of the deflections; its null space is spanned by
``theta1`` and ``theta2`` (two rigid-body modes). Inputs: the joint torques ``tau1``, ``tau2``
(generalized forces on ``theta1``, ``theta2``). Outputs (position): ``theta1``, ``theta2``, the
transverse tip displacement of link 1 ``tip1 = L1 θ1 + w1(L1)`` and of the arm across link 2
``tip2 = cos θ2 (L1 θ1 + w1(L1)) + L2 (θ1 + w1'(L1) + θ2) + w2(L2)`` (m); velocity:
``dtheta1``, ``dtheta2`` (tachometers, rad/s); acceleration: ``acc_tip2`` (m/s², an
accelerometer across link 2 at the tip).

Every matrix is given in affine form ``[(f_k(θ), X_k), ...]`` with sympy scalar functions
``f_k`` of the angle symbols and numeric (``scipy.sparse``) ``X_k``, the form that
``ArmModel.from_matrices`` takes. SI units throughout (m, kg, s, N m, rad).

Examples
--------
>>> from flexred.models.examples.fe_arm import fe_arm
>>> arm = fe_arm(4)
>>> arm.n, [str(f) for f, _ in arm.M_terms]
(18, ['1', 'cos(theta2)'])
>>> model = arm.second_order([0.0, 0.5])
>>> model.n_rigid, model.outputs[:4]
(2, ('theta1', 'theta2', 'tip1', 'tip2'))
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import scipy.sparse as sp

from flexred.models.checks import check_integer, check_positive_real, check_real_scalar
from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError

__all__ = ["FEArmParameters", "FiniteElementArm", "fe_arm", "beam_element_matrices"]


@dataclass(frozen=True)
class FEArmParameters:
    """Physical parameters of :func:`fe_arm` (SI units).

    Attributes
    ----------
    L1, L2 : float
        Link lengths (m).
    rhoA1, rhoA2 : float
        Mass per length (kg/m).
    EI1, EI2 : float
        Bending stiffness (N m²).
    J1 : float
        Hub inertia of joint 1 (kg m²), >= 0.
    m_joint : float
        Mass of joint 2's motor at the tip of link 1 (kg), >= 0.
    J2 : float
        Rotor inertia of joint 2, turning with link 2's root (kg m²), >= 0.
    m_payload, J_payload : float
        Tip payload mass (kg) and inertia (kg m²), >= 0.
    """

    L1: float = 1.0
    L2: float = 0.8
    rhoA1: float = 1.2
    rhoA2: float = 0.8
    EI1: float = 60.0
    EI2: float = 25.0
    J1: float = 0.05
    m_joint: float = 1.0
    J2: float = 0.005
    m_payload: float = 0.5
    J_payload: float = 0.001

    def __post_init__(self) -> None:
        for name in ("L1", "L2", "rhoA1", "rhoA2", "EI1", "EI2"):
            object.__setattr__(self, name, check_positive_real(getattr(self, name), name))
        for name in ("J1", "m_joint", "J2", "m_payload", "J_payload"):
            value = check_real_scalar(getattr(self, name), name)
            if value < 0.0:
                raise FlexredValueError(f"{name} must be >= 0, got {name}={value!r}")
            object.__setattr__(self, name, value)


def beam_element_matrices(h: float, rhoA: float, EI: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Consistent mass, stiffness (4, 4) and unit-load vector (4,) of a cubic Hermite beam element.

    Element coordinates ``[w_a, w'_a, w_b, w'_b]`` of an element of length ``h`` (m); the load
    vector is :math:`\\int_0^h \\rho A\\, N(x)\\, dx`.
    """
    M = (
        rhoA
        * h
        / 420.0
        * np.array(
            [
                [156.0, 22.0 * h, 54.0, -13.0 * h],
                [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
                [54.0, 13.0 * h, 156.0, -22.0 * h],
                [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
            ]
        )
    )
    K = (
        EI
        / h**3
        * np.array(
            [
                [12.0, 6.0 * h, -12.0, 6.0 * h],
                [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
                [-12.0, -6.0 * h, 12.0, -6.0 * h],
                [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
            ]
        )
    )
    g = rhoA * np.array([h / 2.0, h * h / 12.0, h / 2.0, -h * h / 12.0])
    return M, K, g


def _assemble_beam(N: int, L: float, rhoA: float, EI: float) -> tuple[sp.csr_matrix, sp.csr_matrix, np.ndarray]:
    """Global matrices over the ``2 (N + 1)`` nodal values ``[w_0, w'_0, ..., w_N, w'_N]`` (root included)."""
    h = L / N
    Me, Ke, ge = beam_element_matrices(h, rhoA, EI)
    dofs = 2 * np.arange(N)[:, None] + np.arange(4)[None, :]  # (N, 4)
    rows = np.repeat(dofs, 4, axis=1).ravel()
    cols = np.tile(dofs, (1, 4)).ravel()
    size = 2 * (N + 1)
    M = sp.coo_matrix((np.tile(Me.ravel(), N), (rows, cols)), shape=(size, size)).tocsr()
    K = sp.coo_matrix((np.tile(Ke.ravel(), N), (rows, cols)), shape=(size, size)).tocsr()
    g = np.zeros(size)
    np.add.at(g, dofs.ravel(), np.tile(ge, N))
    return M, K, g


def _sym(X: sp.spmatrix) -> sp.csr_matrix:
    X = sp.csr_matrix(X)
    out = ((X + X.T) * 0.5).tocsr()
    out.eliminate_zeros()
    return out


AffineTerms = tuple[tuple[Any, Any], ...]


@dataclass(frozen=True, eq=False)
class FiniteElementArm:
    r"""The assembled finite-element arm of :func:`fe_arm`: affine terms and names.

    Attributes
    ----------
    n_elements : int
        Elements per link ``N``.
    parameters : FEArmParameters
    angles : tuple of sympy.Symbol
        ``(theta1, theta2)`` (rad).
    coordinates, inputs, outputs : tuple of str
        ``n = 2 + 4 N`` coordinate names, ``("tau1", "tau2")``, and every output name (position,
        then velocity, then acceleration outputs).
    M_terms, K_terms, D_terms : tuple of (sympy.Expr, scipy.sparse.csr_matrix (n, n))
        ``M(θ) = Σ f_k(θ) M_k`` (kg, kg m, kg m² entries), ``K`` (constant), ``D`` (Rayleigh
        ``α M(θ) + β K``; empty when undamped).
    B : ndarray, shape (n, 2)
    C_terms, C_velocity_terms, C_acceleration_terms : tuple of (sympy.Expr, ndarray (p_k, n))
        Output matrices in affine form.
    rayleigh : tuple of float
        ``(alpha, beta)`` of the Rayleigh damping (1/s, s).
    """

    n_elements: int
    parameters: FEArmParameters
    angles: tuple
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    M_terms: AffineTerms
    K_terms: AffineTerms
    D_terms: AffineTerms
    B: np.ndarray
    C_terms: AffineTerms
    C_velocity_terms: AffineTerms
    C_acceleration_terms: AffineTerms
    rayleigh: tuple[float, float] = field(default=(0.0, 0.0))

    @property
    def n(self) -> int:
        """Number of coordinates ``2 + 4 N`` (``2 n`` states)."""
        return len(self.coordinates)

    @cached_property
    def _functions(self):
        import sympy

        exprs = {
            str(f): f
            for terms in (
                self.M_terms,
                self.K_terms,
                self.D_terms,
                self.C_terms,
                self.C_velocity_terms,
                self.C_acceleration_terms,
            )
            for f, _ in terms
        }
        return {key: sympy.lambdify(self.angles, expr, modules="numpy") for key, expr in exprs.items()}

    def _theta(self, theta: Any) -> np.ndarray:
        try:
            values = np.asarray(theta, dtype=float)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(f"theta must be 2 joint angles in rad, got {theta!r}") from exc
        if values.shape != (2,):
            raise DimensionError(f"theta must have shape (2,) (theta1, theta2 in rad), got shape {values.shape}")
        if not np.isfinite(values).all():
            raise FlexredValueError(f"theta must be finite, got {values.tolist()!r}")
        return values

    def _evaluate(self, terms: AffineTerms, theta: np.ndarray, shape):
        total = None
        for f, X in terms:
            value = float(self._functions[str(f)](*theta))
            total = X * value if total is None else total + X * value
        if total is None:
            return sp.csr_matrix(shape) if len(shape) == 2 and shape[0] == shape[1] else np.zeros(shape)
        return total

    def matrices(self, theta: Any) -> dict[str, Any]:
        """``M, D, K`` (csr, (n, n)) and ``C, C_velocity, C_acceleration`` (dense) at ``theta`` (rad)."""
        theta = self._theta(theta)
        n = self.n
        out = {
            "M": sp.csr_matrix(self._evaluate(self.M_terms, theta, (n, n))),
            "K": sp.csr_matrix(self._evaluate(self.K_terms, theta, (n, n))),
            "D": sp.csr_matrix(self._evaluate(self.D_terms, theta, (n, n))) if self.D_terms else None,
        }
        for name, terms in (
            ("C", self.C_terms),
            ("C_velocity", self.C_velocity_terms),
            ("C_acceleration", self.C_acceleration_terms),
        ):
            rows = terms[0][1].shape[0] if terms else 0
            out[name] = np.asarray(self._evaluate(terms, theta, (rows, n)))
        return out

    def sparse_model(self, theta: Any):
        """The :class:`~flexred.models.sparse_second_order.SparseSecondOrderModel` at ``theta`` (rad)."""
        from flexred.models.sparse_second_order import SparseSecondOrderModel

        mats = self.matrices(theta)
        return SparseSecondOrderModel(
            M=mats["M"],
            K=mats["K"],
            B=self.B,
            C=mats["C"],
            damping=mats["D"],
            C_velocity=mats["C_velocity"],
            C_acceleration=mats["C_acceleration"],
            coordinates=self.coordinates,
            inputs=self.inputs,
            outputs=self.outputs,
        )

    def second_order(self, theta: Any):
        """The dense :class:`~flexred.models.second_order.SecondOrderModel` at ``theta`` (rad); ``O(n^3)`` checks."""
        return self.sparse_model(theta).to_dense()


def fe_arm(
    n_elements: int = 10, parameters: FEArmParameters | None = None, *, rayleigh: tuple[float, float] = (0.0, 0.0)
) -> FiniteElementArm:
    r"""Assemble the two-link finite-element arm (see the module docstring).

    Parameters
    ----------
    n_elements : int
        Hermite elements per link ``N >= 1``; ``n = 2 + 4 N`` coordinates (``N = 500``: 2,002
        coordinates, 4,004 states). Assembly is ``O(N)`` (sparse).
    parameters : FEArmParameters, optional
        Physical parameters (defaults: a 1 m + 0.8 m arm, first flexible frequencies of a few Hz).
    rayleigh : (float, float), optional
        Rayleigh damping ``(alpha, beta)``: ``D(θ) = α M(θ) + β K`` (1/s, s), default undamped.

    Returns
    -------
    FiniteElementArm

    Raises
    ------
    FlexredTypeError, FlexredValueError
        ``n_elements`` not an integer >= 1; negative Rayleigh coefficients; bad parameters.
    """
    import sympy

    N = check_integer(n_elements, "n_elements", minimum=1)
    par = FEArmParameters() if parameters is None else parameters
    alpha, beta = _checked_parameters(par, rayleigh)
    n = 2 + 4 * N
    M0, Mc, K, V, z2_tip = _assemble_arm(N, par)

    theta1, theta2 = sympy.symbols("theta1 theta2", real=True)
    one = sympy.Integer(1)
    M_terms = ((one, _sym(M0)), (sympy.cos(theta2), _sym(Mc)))
    K_terms = ((one, _sym(K)),)
    D_terms: tuple = ()
    if alpha or beta:
        D_terms = tuple((f, alpha * X) for f, X in M_terms if alpha) + (((one, beta * K_terms[0][1]),) if beta else ())

    coordinates = ("theta1", "theta2") + tuple(
        name for link in (1, 2) for j in range(1, N + 1) for name in (f"w{link}_{j}", f"s{link}_{j}")
    )
    B, C_terms, C_velocity_terms, C_acceleration_terms = _input_output_terms(n, V, z2_tip, one, sympy.cos(theta2))
    return FiniteElementArm(
        n_elements=N,
        parameters=par,
        angles=(theta1, theta2),
        coordinates=coordinates,
        inputs=("tau1", "tau2"),
        outputs=("theta1", "theta2", "tip1", "tip2", "dtheta1", "dtheta2", "acc_tip2"),
        M_terms=M_terms,
        K_terms=K_terms,
        D_terms=D_terms,
        B=B,
        C_terms=C_terms,
        C_velocity_terms=C_velocity_terms,
        C_acceleration_terms=C_acceleration_terms,
        rayleigh=(alpha, beta),
    )


def _checked_parameters(par, rayleigh) -> tuple[float, float]:
    """``par`` checked to be an :class:`FEArmParameters`; the Rayleigh coefficients ``(alpha, beta)`` checked."""
    if not isinstance(par, FEArmParameters):
        raise FlexredTypeError(f"parameters must be an FEArmParameters, got {type(par).__name__}")
    try:
        alpha, beta = (
            float(check_real_scalar(x, name))
            for x, name in zip(rayleigh, ("rayleigh[0] (alpha)", "rayleigh[1] (beta)"))
        )
    except (TypeError, ValueError) as exc:
        if isinstance(exc, FlexredValueError):
            raise
        raise FlexredTypeError(f"rayleigh must be a pair (alpha, beta) of numbers, got {rayleigh!r}") from exc
    if alpha < 0 or beta < 0:
        raise FlexredValueError(f"rayleigh must have alpha >= 0 and beta >= 0, got rayleigh=({alpha!r}, {beta!r})")
    return alpha, beta


def _assemble_arm(N: int, par: FEArmParameters):
    """The sparse parts of the arm with ``N`` elements per link: ``M0``, ``Mc`` (``M = M0 + cos θ2 Mc``), ``K``,
    the rate row ``V`` of link 1's tip and the row ``z2_tip`` of link 2's tip (see the module docstring)."""
    n = 2 + 4 * N
    TH1, TH2 = 0, 1
    link_offset = (2, 2 + 2 * N)  # first deflection coordinate of each link

    def w_index(link: int, node: int) -> int:  # node 1..N
        return link_offset[link] + 2 * (node - 1)

    beams = [_assemble_beam(N, par.L1, par.rhoA1, par.EI1), _assemble_beam(N, par.L2, par.rhoA2, par.EI2)]
    lengths = (par.L1, par.L2)

    # rate rows (1, n): the frame rate of link 1 and 2, the tip velocity of link 1
    def row(entries: dict[int, float]) -> sp.csr_matrix:
        idx = np.array(list(entries), dtype=int)
        return sp.csr_matrix(
            (np.array(list(entries.values()), dtype=float), (np.zeros(idx.size, dtype=int), idx)), shape=(1, n)
        )

    a1 = row({TH1: 1.0})
    a2 = row({TH1: 1.0, w_index(0, N) + 1: 1.0, TH2: 1.0})
    V = row({TH1: par.L1, w_index(0, N): 1.0})

    def own_deflections(link: int) -> sp.csr_matrix:
        """(2 (N + 1), n): the link's own deflections ``[0, 0, w_1, w'_1, ...]`` (root clamped)."""
        return sp.csr_matrix(
            (np.ones(2 * N), (np.arange(2, 2 * (N + 1)), link_offset[link] + np.arange(2 * N))), shape=(2 * (N + 1), n)
        )

    def transfer(link: int, a: sp.csr_matrix) -> sp.csr_matrix:
        """``T`` (2 (N + 1), n): absolute transverse nodal values ``[a x_j + w_j; a + w'_j]``."""
        L = lengths[link]
        x = np.linspace(0.0, L, N + 1)
        a = a.tocoo()
        nodes = np.arange(N + 1)
        rows = np.concatenate([np.repeat(2 * nodes, a.nnz), np.repeat(2 * nodes + 1, a.nnz)])
        cols = np.tile(a.col, 2 * (N + 1))
        vals = np.concatenate([np.outer(x, a.data).ravel(), np.tile(a.data, N + 1)])
        T = sp.coo_matrix((vals, (rows, cols)), shape=(2 * (N + 1), n)).tocsr()
        return (T + own_deflections(link)).tocsr()

    T1, T2 = transfer(0, a1), transfer(1, a2)
    (Mb1, Kb1, _), (Mb2, Kb2, g2) = beams
    tip = 2 * N  # index of the tip value in z; tip slope is 2 N + 1
    e_tip = np.zeros(2 * (N + 1))
    e_tip[tip] = 1.0
    e_tip_slope = np.zeros(2 * (N + 1))
    e_tip_slope[tip + 1] = 1.0
    z2_tip = sp.csr_matrix(e_tip) @ T2
    z2_tip_slope = sp.csr_matrix(e_tip_slope) @ T2

    M0 = (
        par.J1 * (a1.T @ a1)
        + T1.T @ Mb1 @ T1
        + (par.rhoA2 * par.L2 + par.m_joint + par.m_payload) * (V.T @ V)
        + par.J2 * (a2.T @ a2)
        + T2.T @ Mb2 @ T2
        + par.m_payload * (z2_tip.T @ z2_tip)
        + par.J_payload * (z2_tip_slope.T @ z2_tip_slope)
    )
    h = sp.csr_matrix(g2 + par.m_payload * e_tip) @ T2  # (1, n)
    Mc = V.T @ h + h.T @ V
    # the rigid field a x of T_i has no curvature: K from the own deflections (exact zeros on the angles)
    P1, P2 = own_deflections(0), own_deflections(1)
    K = P1.T @ Kb1 @ P1 + P2.T @ Kb2 @ P2
    return M0, Mc, K, V, z2_tip


def _input_output_terms(n: int, V, z2_tip, one, cos_theta2):
    """``B`` (n, 2) and the affine terms of the position, velocity and acceleration outputs (read-only)."""
    TH1, TH2 = 0, 1
    B = np.zeros((n, 2))
    B[TH1, 0] = 1.0
    B[TH2, 1] = 1.0
    # position outputs: theta1, theta2, tip1, tip2 (tip2 = cos θ2 · tip1 + L2 (θ1 + s1_N + θ2) + w2_N)
    tip1 = V.toarray()[0]  # same row as the tip velocity
    C0 = np.zeros((4, n))
    C0[0, TH1] = 1.0
    C0[1, TH2] = 1.0
    C0[2] = tip1
    C0[3] = z2_tip.toarray()[0]
    Cc = np.zeros((4, n))
    Cc[3] = tip1
    C_terms = ((one, C0), (cos_theta2, Cc))
    Cv = np.zeros((2, n))
    Cv[0, TH1] = 1.0
    Cv[1, TH2] = 1.0
    C_velocity_terms = ((one, Cv),)
    C_acceleration_terms = ((one, C0[3:4].copy()), (cos_theta2, Cc[3:4].copy()))
    for _, X in C_terms + C_velocity_terms + C_acceleration_terms:
        X.flags.writeable = False
    B.flags.writeable = False
    return B, C_terms, C_velocity_terms, C_acceleration_terms
