r"""Gravity in arms from energies: the gravity vector, the static equilibrium and the linearization about it.

An arm on the ground is held at a configuration ``θ`` (the joint angles) by constant joint torques
against gravity. Its potential energy ``U(q)`` then has a nonzero gradient at zero deflection, and the
model is linearized about the *static equilibrium* instead of about zero deflection:

* the deflections ``e*(θ)`` and the holding torques ``τ*(θ)`` solve ``∂U/∂q (θ, e*) = B τ*`` (with the
  joint torques acting on the joint angles only, ``B = [I; 0]``, that is ``∂U/∂e = 0`` and
  ``τ* = ∂U/∂θ``);
* ``M = ∂²T/∂q̇²`` and ``K = ∂²U/∂q²`` at ``(θ, e*)``, so ``K`` has the gravity terms: the joint rows
  get the pendulum stiffness (positive hanging, negative above horizontal), and the deflection
  block the geometric stiffness of the gravity preload where the energies have it (foreshortening).

Write the gravity potential with the symbols :data:`GRAVITY_SYMBOLS` ``(g_x, g_y, g_z)`` of the
free-fall acceleration vector ``g`` in the base frame, ``U_g = -Σ m_i g·p_i``
(:func:`gravity_potential`), and pass ``gravity=(0, -9.81, 0)`` (y up) to
:meth:`flexred.models.arm.ArmModel.from_energies`; see ``docs/own-arm.md`` (*Gravity*).

The equilibrium is exact and symbolic when the equilibrium equations are linear in the deflections
(``U`` quadratic in ``e``, the assumed-modes and finite-element links); otherwise ``from_energies``
refuses and :func:`newton_equilibrium` solves it numerically per configuration.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import sympy as sp

from flexred.errors import DimensionError, EquilibriumError, FlexredTypeError, FlexredValueError, NonFiniteError

__all__ = [
    "GRAVITY_SYMBOLS", "STANDARD_GRAVITY", "Gravity", "gravity_spec", "gravity_potential", "GravityEquilibrium",
    "equilibrium_linearization", "newton_equilibrium", "velocity_hessian",
]  # fmt: skip

#: The components of the free-fall acceleration vector ``g`` [m/s²] in the base frame, as they appear in ``U``.
GRAVITY_SYMBOLS = sp.symbols("g_x g_y g_z", real=True)

#: Standard gravity [m/s²].
STANDARD_GRAVITY = 9.80665

#: A direction is a unit vector when ``| |d| - 1 | <= UNIT_RTOL``.
UNIT_RTOL = 1e-9


def _finite_vector(value, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)) or isinstance(value, numbers.Number) or value is None:
        raise FlexredTypeError(
            f"{name}={value!r}: give the free-fall acceleration as a vector in the base frame [m/s²], e.g. "
            f"{name}=(0, -9.81, 0) for an arm whose y axis points up (a scalar has no direction)"
        )
    try:
        vec = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise FlexredTypeError(f"{name}={value!r} must be a sequence of 2 or 3 numbers [m/s²]") from None
    if vec.size not in (2, 3):
        raise DimensionError(f"{name}={value!r} has {vec.size} components; 2 (planar x, y) or 3 (x, y, z) are required")
    if not np.isfinite(vec).all():
        raise NonFiniteError(f"{name}={value!r} has NaN or infinite components; finite numbers are required")
    return np.concatenate([vec, np.zeros(3 - vec.size)])


@dataclass(frozen=True)
class Gravity:
    """The free-fall acceleration vector in the base frame.

    Attributes
    ----------
    vector : tuple of 3 float
        ``g`` [m/s²]: the acceleration of a body falling freely, pointing *down* (``(0, -9.81, 0)``
        when the base frame's y axis points up). The gravity potential is ``U_g = -m g·p``.
    """

    vector: tuple[float, float, float]

    def __post_init__(self) -> None:
        vec = _finite_vector(self.vector, "gravity")
        if not np.any(vec):
            raise FlexredValueError("gravity=(0, 0, 0) is no gravity; pass gravity=None for an arm without gravity")
        object.__setattr__(self, "vector", tuple(float(v) for v in vec))

    @classmethod
    def from_direction(cls, direction, magnitude: float = STANDARD_GRAVITY) -> "Gravity":
        """Gravity of ``magnitude`` [m/s², >= 0] along the unit vector ``direction`` (the direction of free fall).

        Raises
        ------
        FlexredValueError
            ``direction`` is not a unit vector, or ``magnitude`` is negative or zero (a negative magnitude
            would make gravity point against ``direction``: give the direction of free fall instead).
        """
        d = _finite_vector(direction, "direction")
        norm = float(np.linalg.norm(d))
        if abs(norm - 1.0) > UNIT_RTOL:
            raise FlexredValueError(
                f"direction={direction!r} has length {norm:.6g}; a unit vector (length 1) is required: it is the "
                "direction of free fall, the strength is magnitude= [m/s²] (or pass the vector itself, gravity=(0, -9.81, 0))"
            )
        if isinstance(magnitude, bool) or not isinstance(magnitude, numbers.Real) or not math.isfinite(magnitude):
            raise FlexredValueError(f"magnitude={magnitude!r} must be a finite number [m/s²] > 0")
        if magnitude <= 0:
            raise FlexredValueError(
                f"magnitude={magnitude!r}: the magnitude of gravity must be > 0 [m/s²]; direction= is the direction of "
                "free fall (down), so a negative magnitude contradicts it: flip direction instead"
            )
        return cls(tuple(float(magnitude) * d))

    @property
    def magnitude(self) -> float:
        """``|g|`` [m/s²]."""
        return float(np.linalg.norm(self.vector))

    @property
    def direction(self) -> tuple[float, float, float]:
        """``g / |g|``, the direction of free fall."""
        return tuple(float(v) / self.magnitude for v in self.vector)

    def substitution(self) -> dict:
        """``{g_x: ..., g_y: ..., g_z: ...}`` for the symbols :data:`GRAVITY_SYMBOLS` (zero components exactly 0)."""
        return {s: sp.Integer(0) if v == 0 else sp.Float(v) for s, v in zip(GRAVITY_SYMBOLS, self.vector)}

    def as_json(self) -> dict:
        return {"vector": list(self.vector), "units": "m/s^2"}


def gravity_spec(value) -> Gravity | None:
    """``None``, a :class:`Gravity`, or the free-fall vector ``(g_x, g_y[, g_z])`` [m/s²] as a :class:`Gravity`."""
    if value is None or isinstance(value, Gravity):
        return value
    if isinstance(value, Mapping):
        unknown = set(value) - {"direction", "magnitude", "vector"}
        if unknown or ("vector" in value) == ("direction" in value):
            raise FlexredValueError(
                f"gravity={value!r}: a mapping needs either 'vector' or 'direction' (and optionally 'magnitude' [m/s²])"
            )
        if "vector" in value:
            return Gravity(value["vector"])
        return Gravity.from_direction(value["direction"], value.get("magnitude", STANDARD_GRAVITY))
    return Gravity(_finite_vector(value, "gravity"))


def gravity_potential(mass, position) -> sp.Expr:
    """``-m g·p``: the gravity potential [J] of a point mass ``mass`` [kg] at ``position`` [m] (2 or 3 components in
    the base frame), in the symbols :data:`GRAVITY_SYMBOLS`. For a distributed mass integrate ``-ρ g·p(x) dx``."""
    p = list(position)
    if len(p) not in (2, 3):
        raise DimensionError(f"position has {len(p)} components; 2 (x, y) or 3 (x, y, z) are required")
    return -sp.sympify(mass) * sum((g * sp.sympify(x) for g, x in zip(GRAVITY_SYMBOLS, p)), sp.Integer(0))


def check_gravity_symbols(T, U, gravity: Gravity | None) -> None:
    """``T`` free of the gravity symbols; ``U`` depends on them exactly when ``gravity`` is given.

    Raises
    ------
    FlexredValueError
        ``U`` contains ``g_x, g_y, g_z`` and ``gravity`` is None, or ``gravity`` is given and ``U`` has no
        gravity term, or ``T`` contains the gravity symbols.
    """
    gs = set(GRAVITY_SYMBOLS)
    in_T = sorted(s.name for s in sp.sympify(T).free_symbols & gs)
    in_U = sorted(s.name for s in sp.sympify(U).free_symbols & gs)
    if in_T:
        raise FlexredValueError(f"T depends on the gravity symbols {in_T}; gravity enters the potential energy U only")
    if gravity is None and in_U:
        raise FlexredValueError(
            f"U depends on the gravity symbols {in_U}; pass gravity= (the free-fall vector in the base frame [m/s²], "
            "e.g. gravity=(0, -9.81, 0) for y up)"
        )
    if gravity is not None and not in_U:
        raise FlexredValueError(
            f"gravity={gravity.vector} is given but U has no gravity term in {[s.name for s in GRAVITY_SYMBOLS]}; write "
            "the gravity potential with flexred.models.gravity.gravity_potential (U_g = -m g·p) or leave gravity=None"
        )


@dataclass(frozen=True, eq=False)
class GravityEquilibrium:
    """The static equilibrium of a gravity-loaded arm as functions of its configuration (symbolic, exact).

    Attributes
    ----------
    gravity : Gravity
    deflections : tuple of str
        The coordinates that are not angles (deflections, massless ones included), in order.
    deflection : sympy.ImmutableMatrix, shape (n_e, 1)
        ``e*(θ, p)`` in the angle and parameter symbols [coordinate units].
    inputs : tuple of str
    holding_torque : sympy.ImmutableMatrix, shape (m, 1)
        ``τ*(θ, p)``: the constant inputs that hold the arm at ``θ`` [input units].
    polynomial : bool
        ``e*`` is a polynomial in sin/cos of the angles (the equilibrium equations' matrix does not
        depend on θ); False: rational (a geometric stiffness from gravity), so ``M``, ``K`` are too.
    """

    gravity: Gravity
    deflections: tuple[str, ...]
    deflection: sp.ImmutableMatrix
    inputs: tuple[str, ...]
    holding_torque: sp.ImmutableMatrix
    polynomial: bool = True

    def digest(self) -> str:
        import hashlib

        h = hashlib.sha256(repr(self.gravity.vector).encode())
        h.update(repr((self.deflections, self.inputs)).encode())
        h.update(sp.srepr(self.deflection).encode() + sp.srepr(self.holding_torque).encode())
        return h.hexdigest()

    def as_json(self) -> dict:
        return {"gravity": self.gravity.as_json(), "deflections": list(self.deflections), "inputs": list(self.inputs)}


def _nullspace_rows(B: np.ndarray) -> sp.Matrix:
    """Rows spanning the left null space of ``B`` (``N B = 0``), exact in rationals of ``B``'s entries."""
    Bs = sp.Matrix(B.shape[0], B.shape[1], lambda i, j: sp.nsimplify(float(B[i, j]), rational=True))
    basis = Bs.T.nullspace()
    return sp.Matrix.hstack(*basis).T if basis else sp.zeros(0, B.shape[0])


def equilibrium_linearization(T, U, q, qd, angles, deflections, B: np.ndarray, input_names, gravity: Gravity):
    r"""``M``, ``K`` about the static equilibrium, the substitution ``e -> e*(θ)`` and the :class:`GravityEquilibrium`.

    Parameters
    ----------
    T, U : sympy.Expr
        Energies; ``U`` in the gravity symbols (substituted here by ``gravity``).
    q, qd : list of sympy.Symbol
        Coordinates and velocities.
    angles, deflections : sequence of sympy.Symbol
        The configuration coordinates and the others.
    B : ndarray (n, m)
        Generalized force per unit input.
    input_names : sequence of str
    gravity : Gravity

    Returns
    -------
    M, K : sympy.Matrix (n, n)
        ``∂²T/∂q̇²`` and ``∂²U/∂q²`` at ``(θ, e*(θ))``.
    rest : dict
        ``{e_i: e_i*(θ)}`` (for the output matrices).
    equilibrium : GravityEquilibrium

    Raises
    ------
    FlexredValueError
        The inputs cannot hold every configuration (``n - rank B`` differs from the number of
        deflections: underactuated or redundant), the equilibrium equations ``N ∂U/∂q = 0``
        (``N B = 0``) are not linear in the deflections (use :func:`newton_equilibrium`), or their
        matrix is singular at the default configuration.
    """
    U = sp.sympify(U).xreplace(gravity.substitution())
    n, e = len(q), list(deflections)
    Nrows = _nullspace_rows(B)
    if Nrows.shape[0] != len(e):
        raise FlexredValueError(
            f"gravity: the inputs {list(input_names)} span {n - Nrows.shape[0]} generalized-force directions but the arm "
            f"has {len(angles)} angles: to hold every configuration against gravity by constant inputs, the inputs must "
            f"span exactly the {len(angles)} directions of the angles (one torque per joint, n - rank B = {len(e)} deflections)"
        )
    grad = sp.Matrix([sp.diff(U, s) for s in q])
    residual = (Nrows * grad).applyfunc(sp.expand) if e else sp.zeros(0, 1)
    zero = {s: 0 for s in e}
    if e:
        A = residual.jacobian(e).applyfunc(sp.expand)
        if A.free_symbols & set(e):
            raise FlexredValueError(
                "gravity: the static equilibrium equations (∂U/∂e = 0 along the directions no input drives) are not "
                f"linear in the deflections {[s.name for s in e]} (U is not quadratic in them), so e*(θ) has no exact "
                "symbolic form; solve it per configuration with flexred.models.gravity.newton_equilibrium"
            )
        b = -residual.xreplace(zero)
        e_star = A.LUsolve(b) if A.shape[0] > 1 else sp.Matrix([b[0] / A[0, 0]])
        constant = not (A.free_symbols & set(angles))
    else:
        e_star, constant = sp.zeros(0, 1), True
    # A constant in θ (no geometric stiffness): e*(θ) and everything below are polynomials in sin/cos, expanded
    # (the exact affine form exists); otherwise rational in θ, kept unexpanded (expanding them costs minutes)
    tidy = sp.expand if constant else (lambda x: x)
    e_star = e_star.applyfunc(tidy)
    rest = dict(zip(e, list(e_star)))
    Bq = sp.Matrix(B.shape[0], B.shape[1], lambda i, j: sp.nsimplify(float(B[i, j]), rational=True))
    pinv = (Bq.T * Bq).inv() * Bq.T
    tau = (pinv * grad.xreplace(rest)).applyfunc(tidy)
    M = velocity_hessian(T, qd).xreplace(rest).applyfunc(tidy)
    K = sp.hessian(U, q).xreplace(rest).applyfunc(tidy)
    eq = GravityEquilibrium(gravity=gravity, deflections=tuple(s.name for s in e), deflection=sp.ImmutableMatrix(e_star),
                            inputs=tuple(input_names), holding_torque=sp.ImmutableMatrix(tau), polynomial=constant)  # fmt: skip
    return M, K, rest, eq


def velocity_hessian(T, qd) -> sp.Matrix:
    """``∂²T/∂q̇²`` of ``T``, a quadratic form in ``qd``, read from its coefficients (faster than differentiating).

    Raises
    ------
    FlexredValueError
        ``T`` is not a quadratic form in ``qd``.
    """
    n = len(qd)
    try:
        terms = sp.Poly(sp.expand(sp.sympify(T)), *qd).as_dict()
    except sp.PolynomialError:
        terms = None
    if terms is None or any(sum(k) != 2 for k, v in terms.items() if v != 0):
        raise FlexredValueError(
            f"energies.T is not a quadratic form in the velocities {[str(s) for s in qd]}; allowed is T = ½ q̇ᵀ M(q) q̇"
        )
    H = sp.zeros(n, n)
    for powers, coeff in terms.items():
        idx = [i for i, k in enumerate(powers) for _ in range(k)]
        i, j = idx
        if i == j:
            H[i, i] += 2 * coeff
        else:
            H[i, j] += coeff
            H[j, i] += coeff
    return H


def newton_equilibrium(gradient, hessian, theta: Mapping[str, float], e0: np.ndarray, B: np.ndarray, angle_index,
                       *, tol: float = 1e-10, max_iter: int = 50) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    r"""The static equilibrium at one configuration by Newton's method (any ``U``).

    Solves ``N ∇U(q) = 0`` for the deflections (``N B = 0``), the angles held at ``theta``, then
    ``τ* = B⁺ ∇U``.

    Parameters
    ----------
    gradient, hessian : callable q -> ndarray
        ``∇U`` (n,) and ``∇²U`` (n, n) at the coordinates ``q`` (n,).
    theta : mapping angle name -> value [rad]
        The configuration (for the coordinates ``angle_index`` and the messages).
    e0 : ndarray (n_e,)
        Starting deflections.
    B : ndarray (n, m)
    angle_index : sequence of int
        Positions of the angles in ``q`` (in the order of ``theta``).
    tol : float
        Convergence: ``|N ∇U| <= tol (1 + |∇U|)`` and the step below ``tol (1 + |e|)``.
    max_iter : int

    Returns
    -------
    q_star : ndarray (n,)
        The coordinates at the equilibrium.
    tau_star : ndarray (m,)
        The holding inputs.

    Raises
    ------
    EquilibriumError
        No convergence, a singular Jacobian or non-finite values (the message names the configuration,
        the residual and the iteration).
    """
    import scipy.linalg

    n = B.shape[0]
    idx = list(angle_index)
    e_idx = [i for i in range(n) if i not in idx]
    N = scipy.linalg.null_space(B.T).T
    q = np.zeros(n)
    q[idx] = list(theta.values())
    q[e_idx] = np.asarray(e0, dtype=float)
    where = ", ".join(f"{k}={v:.6g} rad" for k, v in theta.items())
    res = np.inf
    for it in range(max_iter):
        g = np.asarray(gradient(q), dtype=float).ravel()
        r = N @ g
        res = float(np.linalg.norm(r))
        if not np.isfinite(g).all():
            raise EquilibriumError(f"static equilibrium at {where}: ∇U is not finite at iteration {it}")
        J = N @ np.asarray(hessian(q), dtype=float)[:, e_idx]
        try:
            step = np.linalg.solve(J, -r) if e_idx else np.zeros(0)
        except np.linalg.LinAlgError:
            raise EquilibriumError(f"static equilibrium at {where}: the Jacobian ∂(N ∇U)/∂e is singular at iteration {it} "
                                   f"(residual {res:.3g})") from None  # fmt: skip
        q[e_idx] += step
        if res <= tol * (1.0 + float(np.linalg.norm(g))) and float(np.linalg.norm(step)) <= tol * (
            1.0 + float(np.linalg.norm(q[e_idx]))
        ):
            g = np.asarray(gradient(q), dtype=float).ravel()
            return q, np.linalg.lstsq(B, g, rcond=None)[0]
    raise EquilibriumError(
        f"static equilibrium at {where}: Newton's method did not converge in {max_iter} iterations (residual {res:.3g}); "
        "the arm may have no equilibrium near zero deflection there (buckled), or the start e0 is too far"
    )


def check_equilibrium_arm(arm) -> None:
    """The checks of a gravity-loaded arm at construction: ``M`` symmetric and positive semidefinite, ``K`` symmetric
    at the default parameters and a few configurations (``K`` may be indefinite: a joint above horizontal).

    Raises
    ------
    FlexredValueError
        ``M`` or ``K`` not symmetric, ``M`` with a negative eigenvalue, or non-finite entries (the
        configuration named).
    """
    if arm.parameter_defaults is None and arm.parameters:
        return
    rng = np.random.default_rng(0)
    samples = np.vstack([np.zeros(len(arm.angles)), rng.uniform(-np.pi, np.pi, (3, len(arm.angles)))])
    mats = arm.evaluate(samples, None)
    for k, theta in enumerate(samples):
        where = dict(zip(arm.angle_names, theta.round(4).tolist()))
        for label in ("M", "K"):
            X = mats[label][k]
            if not np.isfinite(X).all():
                raise NonFiniteError(
                    f"{label} is not finite at the static equilibrium at {where} rad (default parameters)"
                )
            scale = max(float(np.abs(X).max(initial=0.0)), np.finfo(float).tiny)
            if np.abs(X - X.T).max(initial=0.0) > 1e-9 * scale:
                raise FlexredValueError(
                    f"{label} is not symmetric at the static equilibrium at {where} rad; {label} must be symmetric"
                )
        w = np.linalg.eigvalsh(mats["M"][k])
        if w[0] < -1e-9 * max(abs(w[-1]), np.finfo(float).tiny):
            raise FlexredValueError(
                f"M is indefinite at the static equilibrium at {where} rad with the default parameters: smallest "
                f"eigenvalue {w[0]:.4g}; M must be positive semidefinite"
            )
