r"""Exact affine decompositions ``X(θ) = Σ_k f_k(θ) X_k`` of configuration-dependent matrices.

The manipulator's ``M(θ)`` and ``K(θ)`` are, at fixed parameters, rational functions of the
cosines and sines of the joint angles. :func:`affine_decomposition` expands every entry of the
sympy expressions (:mod:`flexred.models.manipulator.symbolic`) into

.. math::

    X_{ij}(θ) = \sum_k f_k(θ)\, (X_k)_{ij}, \qquad
    f_k(θ) = \frac{\prod_a \cos^{p_{ka}}θ_a \,\sin^{q_{ka}}θ_a}{d_{j(k)}(θ)},
    \quad q_{ka} \in \{0, 1\},

with constant numeric coefficient matrices ``X_k`` (``sin² = 1 - cos²`` is applied, so the
monomials of one denominator are linearly independent functions) and denominators ``d_j``,
polynomials of the same kind (``d = 1`` for the entries that are trigonometric polynomials,
such as every entry of ``M``). The result, :class:`AffineModel`, is numeric only (no sympy):
it evaluates batched with numpy, builds the same closed form as casadi SX
(:meth:`TrigBasis.casadi`); its terms ``M, K, D (K, n, n)`` are projected term by term by
:func:`flexred.reduction.algorithms.projection.project_second_order` (the ``LincombOperator`` shape of pyMOR).

Examples
--------
>>> import numpy as np
>>> from flexred.codegen.affine import affine_decomposition                     # doctest: +SKIP
>>> from flexred.models.manipulator.parameters import DEFAULT_NORMALIZED       # doctest: +SKIP
>>> model = affine_decomposition("radial", ["theta3"], DEFAULT_NORMALIZED)       # doctest: +SKIP
>>> M, K = model.evaluate(np.radians([[60.0]]))[:2]                              # doctest: +SKIP
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError
from flexred.arrays import read_only_copy

__all__ = [
    "TrigBasis",
    "AffineModel",
    "affine_decomposition",
    "affine_from_terms",
    "constant_term",
    "RECONSTRUCTION_RTOL",
]

#: Largest accepted ``max|Σ f_k X_k - X| / max|X|`` at the check configurations of
#: :func:`affine_decomposition` (the decomposition is exact; this is rounding).
RECONSTRUCTION_RTOL = 1e-12


@dataclass(frozen=True, eq=False)
class TrigBasis:
    r"""Coefficient functions ``f_k(θ) = Π_a cos^{p_ka} θ_a sin^{q_ka} θ_a / d_{j(k)}(θ)``.

    Attributes
    ----------
    angle_names : tuple of str
        The angles ``θ_a`` (radians), in the order of the columns of ``theta``.
    cos_powers, sin_powers : ndarray of int, shape (n_f, n_a)
        Exponents ``p_ka``, ``q_ka`` of the numerators.
    denominator : ndarray of int, shape (n_f,)
        Index ``j(k)`` into the denominators, ``-1`` for none (``d = 1``).
    den_coef : ndarray, shape (n_d, n_t)
        Coefficients of the denominator polynomials (zero-padded to ``n_t`` terms).
    den_cos_powers, den_sin_powers : ndarray of int, shape (n_d, n_t, n_a)
        Exponents of their terms.
    """

    angle_names: tuple[str, ...]
    cos_powers: np.ndarray
    sin_powers: np.ndarray
    denominator: np.ndarray
    den_coef: np.ndarray
    den_cos_powers: np.ndarray
    den_sin_powers: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "angle_names", tuple(str(a) for a in self.angle_names))
        na = len(self.angle_names)
        for name in ("cos_powers", "sin_powers", "denominator", "den_cos_powers", "den_sin_powers"):
            object.__setattr__(self, name, read_only_copy(getattr(self, name), dtype=np.int64))
        object.__setattr__(self, "den_coef", read_only_copy(self.den_coef))
        nf = self.cos_powers.shape[0] if self.cos_powers.ndim == 2 else -1
        if self.cos_powers.shape != (nf, na) or self.sin_powers.shape != (nf, na) or self.denominator.shape != (nf,):
            raise DimensionError(
                f"TrigBasis: cos_powers {self.cos_powers.shape}, sin_powers {self.sin_powers.shape} and "
                f"denominator {self.denominator.shape} must be (n_f, {na}), (n_f, {na}), (n_f,)"
            )
        nd = self.den_coef.shape[0] if self.den_coef.ndim == 2 else -1
        nt = self.den_coef.shape[1] if self.den_coef.ndim == 2 else -1
        if self.den_cos_powers.shape != (nd, nt, na) or self.den_sin_powers.shape != (nd, nt, na):
            raise DimensionError(
                f"TrigBasis: den_coef {self.den_coef.shape}, den_cos_powers {self.den_cos_powers.shape}, "
                f"den_sin_powers {self.den_sin_powers.shape} do not fit together"
            )
        if nf and (self.sin_powers.min() < 0 or self.sin_powers.max() > 1 or self.cos_powers.min() < 0):
            raise FlexredValueError("TrigBasis: cos powers must be >= 0 and sin powers 0 or 1 (sin² = 1 - cos²)")
        if nf and (self.denominator.min() < -1 or self.denominator.max() >= nd):
            raise FlexredValueError(f"TrigBasis: denominator indices must lie in [-1, {nd - 1}]")

    @property
    def size(self) -> int:
        """Number of coefficient functions ``n_f``."""
        return self.cos_powers.shape[0]

    def check_theta(self, theta) -> np.ndarray:
        """``theta`` as a float array (N, n_a) (a 1-D ``(n_a,)`` becomes ``(1, n_a)``)."""
        try:
            arr = np.asarray(theta, dtype=float)
        except (TypeError, ValueError) as exc:
            raise FlexredTypeError(f"theta = {theta!r} is not a numeric array of angles [rad]") from exc
        na = len(self.angle_names)
        if arr.ndim == 1 and arr.shape == (na,):
            arr = arr[None, :]
        if arr.ndim != 2 or arr.shape[1] != na or arr.shape[0] < 1:
            raise DimensionError(
                f"theta has shape {arr.shape}; expected (N, {na}) or ({na},) with the angles "
                f"{list(self.angle_names)} in radians"
            )
        from flexred.models.angles import finite_angles

        return finite_angles(arr, "theta", "rad")  # NaN, inf: NonFiniteError

    def denominators(self, theta) -> np.ndarray:
        """Values of the denominators ``d_j(θ)``, shape (N, n_d)."""
        theta = self.check_theta(theta)
        c, s = np.cos(theta), np.sin(theta)
        # (N, 1, 1, na) ** (nd, nt, na) -> (N, nd, nt)
        terms = np.prod(
            c[:, None, None, :] ** self.den_cos_powers * s[:, None, None, :] ** self.den_sin_powers, axis=-1
        )
        return np.einsum("ndt,dt->nd", terms, self.den_coef)

    def __call__(self, theta) -> np.ndarray:
        """``f_k(θ)`` for every configuration, shape (N, n_f)."""
        theta = self.check_theta(theta)
        c, s = np.cos(theta), np.sin(theta)
        mono = None
        for a in range(theta.shape[1]):
            # tables of the powers that occur, indexed by the exponents (no float ** int per term)
            top = int(self.cos_powers[:, a].max()) if self.size else 0
            cpow = np.cumprod(np.concatenate([np.ones((theta.shape[0], 1)), np.repeat(c[:, a : a + 1], top, 1)], 1), 1)
            factor = cpow[:, self.cos_powers[:, a]]
            if self.sin_powers[:, a].any():
                spow = np.stack([np.ones(theta.shape[0]), s[:, a], s[:, a] ** 2], axis=1)
                factor = factor * spow[:, self.sin_powers[:, a]]
            mono = factor if mono is None else mono * factor
        if self.den_coef.shape[0]:
            den = np.concatenate([self.denominators(theta), np.ones((theta.shape[0], 1))], axis=1)
            mono = mono / den[:, self.denominator]  # index -1 picks the column of ones
        return mono

    def casadi(self, theta):
        """The ``f_k`` as a casadi expression (column, ``n_f`` rows) of a symbolic ``theta`` (n_a).

        Closed form (``cos``, ``sin``, products, one division per denominator): works with SX
        and MX alike, so a Function built from it expands to SX.
        """
        import casadi as ca

        na = len(self.angle_names)
        c = [ca.cos(theta[a]) for a in range(na)]
        s = [ca.sin(theta[a]) for a in range(na)]

        def monomial(cp, sp_):
            out = 1
            for a in range(na):
                if cp[a]:
                    out = out * c[a] ** int(cp[a]) if cp[a] > 1 else out * c[a]
                if sp_[a]:
                    out = out * s[a] ** int(sp_[a]) if sp_[a] > 1 else out * s[a]
            return out

        dens = []
        for j in range(self.den_coef.shape[0]):
            d = 0
            for t in range(self.den_coef.shape[1]):
                if self.den_coef[j, t] != 0.0:
                    d = d + float(self.den_coef[j, t]) * monomial(self.den_cos_powers[j, t], self.den_sin_powers[j, t])
            dens.append(d)
        inv = [1 / d for d in dens]
        out = []
        for k in range(self.size):
            f = monomial(self.cos_powers[k], self.sin_powers[k])
            if self.denominator[k] >= 0:
                f = f * inv[self.denominator[k]]
            out.append(f)
        return ca.vertcat(*[ca.DM(1.0) * f if isinstance(f, int) else f for f in out])

    def as_arrays(self) -> dict[str, np.ndarray]:
        """The defining arrays (for storage)."""
        return {
            name: np.array(getattr(self, name))
            for name in ("cos_powers", "sin_powers", "denominator", "den_coef", "den_cos_powers", "den_sin_powers")
        }


def constant_index(basis: TrigBasis) -> int | None:
    """Index of the coefficient function ``f_k = 1`` of ``basis`` (None if it has none)."""
    const = (~basis.cos_powers.any(axis=1)) & (~basis.sin_powers.any(axis=1)) & (basis.denominator < 0)
    hits = np.flatnonzero(const)
    return int(hits[0]) if hits.size else None


def constant_term(basis: TrigBasis, X: np.ndarray) -> np.ndarray:
    """Coefficient matrices (n_f, ...) of the constant matrix ``X`` (all in the term ``f_k = 1``).

    Raises
    ------
    FlexredValueError
        ``basis`` has no constant function.
    """
    k = constant_index(basis)
    if k is None:
        raise FlexredValueError("the coefficient functions have no constant term f_k = 1 for a constant matrix")
    out = np.zeros((basis.size,) + np.shape(X))
    out[k] = X
    return out


def with_constant(basis: TrigBasis, *stacks: np.ndarray):
    """``basis`` with a constant function appended if it has none, and the stacks padded to match."""
    if constant_index(basis) is not None:
        return (basis,) + stacks
    na = len(basis.angle_names)
    new = TrigBasis(
        angle_names=basis.angle_names,
        cos_powers=np.vstack([basis.cos_powers, np.zeros((1, na), dtype=int)]),
        sin_powers=np.vstack([basis.sin_powers, np.zeros((1, na), dtype=int)]),
        denominator=np.concatenate([basis.denominator, [-1]]),
        den_coef=basis.den_coef,
        den_cos_powers=basis.den_cos_powers,
        den_sin_powers=basis.den_sin_powers,
    )
    return (new,) + tuple(np.concatenate([X, np.zeros((1,) + X.shape[1:])]) for X in stacks)


@dataclass(frozen=True, eq=False)
class AffineModel:
    r"""``M(θ) q'' + D(θ) q' + K(θ) q = B u``, ``y = C q`` with ``X(θ) = Σ_k f_k(θ) X_k``.

    Attributes
    ----------
    basis : TrigBasis
        The coefficient functions ``f_k`` (``n_f`` of them).
    M, K : ndarray, shape (n_f, n, n)
        Coefficient matrices of mass and stiffness (symmetric).
    D : ndarray, shape (n_f, n, n)
        Coefficient matrices of the damping (zeros for the undamped manipulator models).
    B : ndarray, shape (n, m)
        Constant input matrix.
    C : ndarray, shape (n_f, p, n)
        Coefficient matrices of the output matrix ``C(θ) = Σ_k f_k(θ) C_k`` (a constant ``(p, n)``
        matrix given to the constructor goes into the term ``f_k = 1``).
    coordinates, inputs, outputs : tuple of str
        ``outputs`` names the position outputs (rows of ``C``), then the velocity outputs (rows
        of ``C_velocity``).
    name : str
        Model name (with the fixed angles and parameters it was built at in ``description``).
    description : str
    C_velocity : ndarray, shape (n_f, p_v, n), optional
        Coefficient matrices of velocity outputs ``y_v = C_v(θ) q'`` (default none: ``p_v = 0``).
    units : mapping, optional
        ``{"time": str, "coordinates": [...], "inputs": [...], "outputs": [...]}`` (one unit per
        name; default None: not known, e.g. the report's normalized models).
    damping : mapping, optional
        JSON-ready account of how ``D`` was made (exact Rayleigh, or an affine fit of modal
        damping with its measured error: :mod:`flexred.codegen.affine_arm`).
    equilibrium : EquilibriumMap, optional
        A gravity-loaded arm's static equilibrium ``e*(θ)``, ``τ*(θ)``: the model is one of the deviations
        from it (:mod:`flexred.reduction.parametric.gravity`); None without gravity.
    """

    basis: TrigBasis
    M: np.ndarray
    K: np.ndarray
    D: np.ndarray
    B: np.ndarray
    C: np.ndarray
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    name: str = "affine"
    description: str = ""
    C_velocity: np.ndarray | None = None
    units: Mapping | None = None
    damping: Mapping | None = None
    equilibrium: object = None

    def __post_init__(self) -> None:
        for name in ("M", "K", "D", "B", "C"):
            object.__setattr__(self, name, read_only_copy(getattr(self, name)))
        nf = self.basis.size
        n = self.B.shape[0]
        Cv = np.zeros((nf, 0, n)) if self.C_velocity is None else np.asarray(self.C_velocity, dtype=float)
        if Cv.ndim != 3 or Cv.shape[0] != nf or Cv.shape[2] != n:
            raise DimensionError(f"AffineModel: C_velocity has shape {Cv.shape}, expected ({nf}, p_v, {n})")
        object.__setattr__(self, "C_velocity", read_only_copy(Cv))
        for name in ("M", "K", "D"):
            if getattr(self, name).shape != (nf, n, n):
                raise DimensionError(
                    f"AffineModel: {name} has shape {getattr(self, name).shape}, expected ({nf}, {n}, {n})"
                )
        if self.C.ndim == 2:
            object.__setattr__(self, "C", read_only_copy(constant_term(self.basis, self.C)))
        if self.C.ndim != 3 or self.C.shape[0] != nf or self.C.shape[2] != n:
            raise DimensionError(f"AffineModel: C has shape {self.C.shape}, expected (p, {n}) or ({nf}, p, {n})")
        for name, count in (
            ("coordinates", n),
            ("inputs", self.B.shape[1]),
            ("outputs", self.C.shape[1] + self.C_velocity.shape[1]),
        ):
            names = tuple(getattr(self, name))
            if len(names) != count:
                raise DimensionError(f"AffineModel: {name} has {len(names)} names, expected {count}")
            object.__setattr__(self, name, names)

    @property
    def n(self) -> int:
        """Number of generalized coordinates."""
        return self.B.shape[0]

    @property
    def angle_names(self) -> tuple[str, ...]:
        return self.basis.angle_names

    def evaluate(self, theta) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M, K, D)`` at every configuration, each of shape (N, n, n)."""
        f = self.basis(theta)
        N, n = f.shape[0], self.n
        return tuple((f @ X.reshape(X.shape[0], -1)).reshape(N, n, n) for X in (self.M, self.K, self.D))

    def C_at(self, theta) -> np.ndarray:
        """Position output matrices ``C(θ)``, shape (N, p, n)."""
        f = self.basis(theta)
        return (f @ self.C.reshape(self.C.shape[0], -1)).reshape(f.shape[0], *self.C.shape[1:])

    def C_velocity_at(self, theta) -> np.ndarray:
        """Velocity output matrices ``C_v(θ)``, shape (N, p_v, n) (``p_v = 0``: none)."""
        f = self.basis(theta)
        Cv = self.C_velocity
        return (f @ Cv.reshape(Cv.shape[0], -1)).reshape(f.shape[0], *Cv.shape[1:])


def _basis_from(keys: dict, dens: dict, angles, na: int) -> TrigBasis:
    """The TrigBasis of collected ``{(den key, monomial): k}`` and ``{den key: j}``."""
    nf = len(keys)
    cos_p = np.zeros((nf, na), dtype=int)
    sin_p = np.zeros((nf, na), dtype=int)
    den_idx = np.full(nf, -1, dtype=int)
    for (den_key, mono), k in keys.items():
        cos_p[k] = mono[:na]
        sin_p[k] = mono[na:]
        den_idx[k] = -1 if den_key is None else dens[den_key]
    nt = max((len(d) for d in dens), default=0)
    den_coef = np.zeros((len(dens), nt))
    den_cp = np.zeros((len(dens), nt, na), dtype=int)
    den_sp = np.zeros((len(dens), nt, na), dtype=int)
    for den_key, j in dens.items():
        for t, (mono, coef) in enumerate(den_key):
            den_coef[j, t] = float(coef)
            den_cp[j, t] = mono[:na]
            den_sp[j, t] = mono[na:]
    return TrigBasis(
        angle_names=tuple(angles),
        cos_powers=cos_p,
        sin_powers=sin_p,
        denominator=den_idx,
        den_coef=den_coef,
        den_cos_powers=den_cp,
        den_sin_powers=den_sp,
    )


def affine_from_terms(
    angles: Sequence[str],
    *,
    all_angles: Sequence,
    M_terms,
    K_terms,
    B,
    C_terms,
    D_terms=(),
    fixed: Mapping[str, float] | None = None,
    coordinates: Sequence[str],
    inputs: Sequence[str],
    outputs: Sequence[str],
    name: str = "affine",
    description: str = "",
    C_velocity_terms=(),
) -> AffineModel:
    r"""An :class:`AffineModel` from terms ``[(f_k, X_k), ...]`` with sympy scalar ``f_k``.

    The form of ``ArmModel.from_matrices`` and of the finite-element arm
    (``flexred.models.examples.fe_arm``): ``X(θ) = Σ f_k(θ) X_k`` with ``X_k`` numeric (dense or
    ``scipy.sparse``; densified). Each ``f_k`` is expanded into the monomials of
    :class:`TrigBasis` exactly as in :func:`affine_decomposition` and the ``X_k`` are collected
    with the resulting coefficients.

    Parameters
    ----------
    angles : sequence of str
        Angles kept as variables (the others of ``all_angles`` are fixed).
    all_angles : sequence of sympy.Symbol
        Every angle symbol the ``f_k`` may contain.
    M_terms, K_terms, D_terms, C_terms : sequences of (sympy expression, matrix)
    C_velocity_terms : sequence of (sympy expression, matrix), optional
        Velocity outputs ``y_v = C_v(θ) q'`` (their names follow the position outputs in ``outputs``).
    B : array_like (n, m)
        Constant input matrix.
    fixed : mapping str -> float, optional
        Values [rad] of the other angles (default 0).

    Raises
    ------
    FlexredValueError
        Unknown angle names, or an ``f_k`` that is not a rational function of cos/sin of the angles.
    """
    import scipy.sparse as sps
    import sympy as sp

    by_name = {str(a): a for a in all_angles}
    angles = [str(a) for a in angles]
    if not angles or any(a not in by_name for a in angles) or len(set(angles)) != len(angles):
        raise FlexredValueError(f"angles = {angles!r}: expected distinct names among {list(by_name)}")
    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    bad = [a for a in fixed if a not in by_name or a in angles]
    if bad:
        raise FlexredValueError(f"fixed = {fixed!r}: {bad} are not angles other than {angles}")
    fixed_syms = {by_name[a]: fixed.get(a, 0.0) for a in by_name if a not in angles}
    kept = [by_name[a] for a in angles]
    na = len(kept)
    B = np.asarray(B, dtype=float)
    n = B.shape[0]
    dense = lambda X: np.asarray(X.toarray() if sps.issparse(X) else X, dtype=float)  # noqa: E731
    keys: dict[tuple, int] = {}
    dens: dict[tuple, int] = {}
    collected: dict[str, list] = {"M": [], "K": [], "D": [], "C": [], "Cv": []}
    for mat_name, terms in (("M", M_terms), ("K", K_terms), ("D", D_terms), ("C", C_terms), ("Cv", C_velocity_terms)):
        for f, X in terms:
            num_d, den_d = _entry_terms(sp.sympify(f), kept, fixed_syms, {}, na)
            num_d, den_key = _normalize_den(num_d, den_d)
            if den_key is not None and den_key not in dens:
                dens[den_key] = len(dens)
            Xd = dense(X)
            for mono, coef in num_d.items():
                key = (den_key, mono)
                if key not in keys:
                    keys[key] = len(keys)
                collected[mat_name].append((keys[key], float(coef), Xd))
    basis = _basis_from(keys, dens, angles, na)
    p = dense(C_terms[0][1]).shape[0]
    pv = dense(C_velocity_terms[0][1]).shape[0] if len(C_velocity_terms) else 0
    shapes = {"M": (n, n), "K": (n, n), "D": (n, n), "C": (p, n), "Cv": (pv, n)}
    stacks = {}
    for mat_name, items in collected.items():
        X = np.zeros((basis.size,) + shapes[mat_name])
        for k, coef, Xd in items:
            X[k] += coef * Xd
        stacks[mat_name] = X
    basis, M, K, D, C, Cv = with_constant(basis, stacks["M"], stacks["K"], stacks["D"], stacks["C"], stacks["Cv"])
    return AffineModel(
        basis=basis,
        M=M,
        K=K,
        D=D,
        B=B,
        C=C,
        coordinates=tuple(coordinates),
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        name=name,
        description=description,
        C_velocity=Cv,
    )


# ---------------------------------------------------------------------------------------------
# extraction from sympy


def exact_rational(value: float):
    import sympy as sp

    return sp.Rational(float(value))


def _reduce_terms(poly_dict, na):
    """Apply ``s_a² = 1 - c_a²`` to ``{(c exps..., s exps...): coef}``; returns the reduced dict."""
    out: dict[tuple[int, ...], object] = {}
    from math import comb

    for exps, coef in poly_dict.items():
        ce, se = list(exps[:na]), list(exps[na:])
        # expand Π_a (1 - c_a²)^{floor(s_a / 2)}
        expansions = [((), coef)]
        for a in range(na):
            half = se[a] // 2
            new = []
            for picks, cf in expansions:
                for j in range(half + 1):
                    new.append((picks + (2 * j,), cf * comb(half, j) * (-1) ** j))
            expansions = new
        for picks, cf in expansions:
            key = tuple(ce[a] + picks[a] for a in range(na)) + tuple(se[a] % 2 for a in range(na))
            out[key] = out.get(key, 0) + cf
    return {k: v for k, v in out.items() if v != 0}


def _entry_terms(expr, angles, fixed, params, na):
    """``(numerator dict, denominator dict)`` of one matrix entry, exact rationals."""
    import sympy as sp

    c = sp.symbols(f"_c0:{na}")
    s = sp.symbols(f"_s0:{na}")
    expr = sp.expand_trig(sp.sympify(expr).subs(params))
    trig = {}
    for a, th in enumerate(angles):
        trig[sp.cos(th)] = c[a]
        trig[sp.sin(th)] = s[a]
    for th, value in fixed.items():
        trig[sp.cos(th)] = exact_rational(np.cos(value))
        trig[sp.sin(th)] = exact_rational(np.sin(value))
    expr = expr.subs(trig)
    leftover = expr.free_symbols - set(c) - set(s)
    if leftover:
        raise FlexredValueError(
            f"entry {expr} still depends on {sorted(map(str, leftover))} after substituting the angles and "
            "parameters: only cos/sin of the angles are allowed"
        )
    num, den = sp.fraction(sp.together(expr))
    gens = list(c) + list(s)
    num_d = _reduce_terms(sp.Poly(sp.expand(num), *gens).as_dict(), na)
    den_d = _reduce_terms(sp.Poly(sp.expand(den), *gens).as_dict(), na)
    return num_d, den_d


def _normalize_den(num_d, den_d):
    """Scale so that the denominator's largest coefficient is +1; constant denominators removed."""
    import sympy as sp

    if not num_d:
        return {}, None
    big = max(den_d.values(), key=lambda v: abs(v))
    num_d = {k: sp.Rational(v) / big for k, v in num_d.items()}
    den_d = {k: sp.Rational(v) / big for k, v in den_d.items()}
    if len(den_d) == 1 and all(e == 0 for e in next(iter(den_d))):
        return num_d, None
    return num_d, tuple(sorted(den_d.items()))


def _checked_angles(sym, angles, fixed):
    """The kept ``angles`` (names) of the symbolic model ``sym``, checked to be distinct angles of it, its angle
    symbols by name, and the other angles' symbols with their ``fixed`` values [rad] (default 0)."""
    by_name = {str(a): a for a in sym.angles}
    angles = [str(a) for a in angles]
    unknown = [a for a in angles if a not in by_name]
    if unknown or len(set(angles)) != len(angles) or not angles:
        raise FlexredValueError(
            f"angles = {angles!r}: expected distinct names among the model's angles {list(by_name)}"
        )
    fixed = {str(k): float(v) for k, v in (fixed or {}).items()}
    bad = [a for a in fixed if a not in by_name or a in angles]
    if bad:
        raise FlexredValueError(f"fixed = {fixed!r}: {bad} are not angles of the model other than {angles}")
    fixed_syms = {by_name[a]: fixed.get(a, 0.0) for a in by_name if a not in angles}
    return angles, by_name, fixed_syms


def affine_decomposition(
    model,
    angles: Sequence[str],
    params,
    *,
    fixed: Mapping[str, float] | None = None,
    check: int = 16,
    seed: int = 0,
) -> AffineModel:
    r"""Exact affine decomposition of a symbolic model's ``M(θ)``, ``K(θ)`` at given parameters.

    Parameters
    ----------
    model : str, SymbolicModel or ArmModel
        A model name of :func:`flexred.models.manipulator.symbolic.symbolic_model` (e.g.
        ``"radial"``), a :class:`~flexred.models.manipulator.symbolic.SymbolicModel`, or an
        :class:`~flexred.models.arm.ArmModel` (:func:`flexred.codegen.affine_arm.affine_from_arm`,
        its damping fitted over ``[-π, π]``; ``model_for_box`` fits it over the box instead).
    angles : sequence of str
        The angles kept as variables (e.g. ``["theta3"]``), in the order of ``theta``.
    params : NormalizedParameters, mapping or array
        Parameter values (substituted as exact rationals of the floats).
    fixed : mapping str -> float, optional
        Values [rad] of the model's other angles (default 0).
    check : int
        Number of random configurations (in ``[-π, π]``) at which the reconstruction is checked
        against direct evaluation of the sympy expressions (lambdify), relative tolerance
        :data:`RECONSTRUCTION_RTOL`; 0 skips the check.
    seed : int

    Returns
    -------
    AffineModel
        ``D = 0`` (the manipulator models are undamped).

    Raises
    ------
    FlexredValueError
        Unknown angle names, an angle both kept and fixed, an entry that is not a rational
        function of the cosines and sines, or a failed reconstruction check.
    """
    import sympy as sp

    from flexred.codegen.evaluate import parameter_vector
    from flexred.models.manipulator.symbolic import SymbolicModel, symbolic_model

    if not isinstance(model, (str, SymbolicModel)) and callable(getattr(model, "affine_form", None)):
        # an ArmModel: its own method (flexred.codegen.affine_arm.affine_from_arm); this module does
        # not import the arm (which builds on it)
        return model.affine_form(angles, params=params, fixed=fixed)
    if not isinstance(model, (str, SymbolicModel)):
        raise FlexredTypeError(
            f"model is a {type(model).__name__}; allowed: a model name (e.g. 'radial'), a SymbolicModel or an ArmModel"
        )
    sym = symbolic_model(model) if isinstance(model, str) else model
    angles, by_name, fixed_syms = _checked_angles(sym, angles, fixed)
    pnames = tuple(str(p) for p in sym.parameters)
    pvec = parameter_vector(params, pnames)
    subs = {p: exact_rational(v) for p, v in zip(sym.parameters, pvec)}
    kept = [by_name[a] for a in angles]
    na = len(kept)
    n = sym.M.shape[0]

    # (den key, numerator monomial) -> coefficient per matrix entry
    keys: dict[tuple, int] = {}
    dens: dict[tuple, int] = {}
    entries = {"M": {}, "K": {}}
    for mat_name, mat in (("M", sym.M), ("K", sym.K)):
        for i in range(n):
            for j in range(i, n):
                num_d, den_d = _entry_terms(mat[i, j], kept, fixed_syms, subs, na)
                num_d, den_key = _normalize_den(num_d, den_d)
                if den_key is not None and den_key not in dens:
                    dens[den_key] = len(dens)
                for mono, coef in num_d.items():
                    key = (den_key, mono)
                    if key not in keys:
                        keys[key] = len(keys)
                    entries[mat_name][(i, j, keys[key])] = float(coef)
    basis = _basis_from(keys, dens, angles, na)
    nf = basis.size
    mats = {}
    for mat_name in ("M", "K"):
        X = np.zeros((nf, n, n))
        for (i, j, k), v in entries[mat_name].items():
            X[k, i, j] = v
            X[k, j, i] = v
        mats[mat_name] = X
    basis, mats["M"], mats["K"] = with_constant(basis, mats["M"], mats["K"])
    nf = basis.size
    desc = (
        f"{sym.name}: angles {angles}, fixed {{{', '.join(f'{s}={v:g}' for s, v in fixed_syms.items())}}} rad, "
        f"parameters {dict(zip(pnames, [float(x) for x in pvec]))}"
    )
    result = AffineModel(
        basis=basis,
        M=mats["M"],
        K=mats["K"],
        D=np.zeros((nf, n, n)),
        B=np.array(sym.B),
        C=np.array(sym.C),
        coordinates=sym.coordinates,
        inputs=sym.inputs,
        outputs=sym.outputs,
        name=sym.name,
        description=desc,
    )
    if check:
        rng = np.random.default_rng(seed)
        theta = rng.uniform(-np.pi, np.pi, size=(check, na))
        sub_all = {p: float(v) for p, v in zip(sym.parameters, pvec)}
        sub_all.update({s: v for s, v in fixed_syms.items()})
        fM = sp.lambdify(kept, sym.M.subs(sub_all), "numpy")
        fK = sp.lambdify(kept, sym.K.subs(sub_all), "numpy")
        M_a, K_a, _ = result.evaluate(theta)
        for name, fX, Xa in (("M", fM, M_a), ("K", fK, K_a)):
            ref = np.array([np.array(fX(*t), dtype=float) for t in theta])
            err = np.abs(Xa - ref).max() / max(np.abs(ref).max(), np.finfo(float).tiny)
            if err > RECONSTRUCTION_RTOL:
                raise FlexredValueError(
                    f"affine decomposition of {sym.name}.{name} reconstructs with relative error {err:.3g} > "
                    f"{RECONSTRUCTION_RTOL:g}"
                )
    return result
