r"""From energies to the matrices of an :class:`~flexred.models.arm.ArmModel` (used by ``ArmModel.from_energies``).

The energies are wrapped in an :class:`~flexred.models.manipulator.energies.Energies` and
linearized by :func:`flexred.models.manipulator.linearize.linearize` (eq. 10 of the report: Hessians
at rest with zero deflection). Coordinates whose row of ``M`` vanishes identically (massless)
are eliminated exactly by static condensation with the pivot-by-pivot Schur complement of
:mod:`flexred.models.manipulator.condense`, applied to the symmetric matrix

.. math::

    G = \begin{bmatrix} K & C^T \\ C & 0 \end{bmatrix},

whose condensed blocks are ``K_aa - K_ac K_cc⁻¹ K_ca`` and the output matrix of the retained
coordinates ``C_a - C_c K_cc⁻¹ K_ca`` (the massless coordinates follow the others statically).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import sympy as sp

from flexred.errors import DimensionError, FlexredTypeError, FlexredValueError

__all__ = ["EnergyDerivation", "derive_from_energies"]


@dataclass(frozen=True)
class EnergyDerivation:
    """The condensed matrices and names derived from energies."""

    M: sp.Matrix
    K: sp.Matrix
    B: np.ndarray
    C: sp.Matrix
    C_velocity: sp.Matrix | None
    C_acceleration: sp.Matrix | None
    angles: tuple[sp.Symbol, ...]
    parameters: object
    coordinates: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    condensed: tuple[str, ...]
    equilibrium: object = None  # flexred.models.gravity.GravityEquilibrium when gravity is given


def _from_dynamicsymbols(T, U, coordinates, outputs):
    """Replace sympy ``dynamicsymbols`` q(t), q'(t) by plain symbols ``q``, ``q_dot``."""
    t = next(iter(coordinates[0].args))
    q = [sp.Symbol(c.func.__name__, real=True) for c in coordinates]
    qd = [sp.Symbol(f"{s.name}_dot", real=True) for s in q]
    rep = {sp.Derivative(c, t): d for c, d in zip(coordinates, qd)}
    rep2 = dict(zip(coordinates, q))

    def conv(e):
        return sp.sympify(e).subs(rep).subs(rep2)

    outs = None if outputs is None else {k: conv(v) for k, v in outputs.items()}
    return conv(T), conv(U), q, qd, outs


def _is_zero(expr, angles) -> bool:
    from flexred.models.manipulator.linearize import is_trig_zero

    if expr == 0:
        return True
    try:
        return is_trig_zero(expr, angles)
    except FlexredValueError:  # an angle outside sin/cos: fall back to sympy
        return sp.simplify(expr) == 0


def derive_from_energies(T, U, *, coordinates, angles, inputs, outputs=None, velocities=None,
                         parameters=None, velocity_outputs=None, acceleration_outputs=None,
                         gravity=None) -> EnergyDerivation:  # fmt: skip
    """See :meth:`flexred.models.arm.ArmModel.from_energies` (``gravity``: :func:`flexred.models.gravity.gravity_spec`)."""
    from flexred.models.gravity import check_gravity_symbols, gravity_spec
    from flexred.models.manipulator.energies import Energies

    for label, e in (("T", T), ("U", U)):
        if not isinstance(sp.sympify(e), sp.Expr):
            raise FlexredTypeError(f"{label} = {e!r} must be a sympy scalar expression")
    T, U = sp.sympify(T), sp.sympify(U)
    gravity = gravity_spec(gravity)
    check_gravity_symbols(T, U, gravity)
    if isinstance(coordinates, (str, sp.Basic)) or not coordinates:
        raise FlexredTypeError(f"coordinates = {coordinates!r} must be a non-empty sequence of sympy Symbols")
    coordinates = list(coordinates)
    kinds, outputs = _output_kinds(outputs, velocity_outputs, acceleration_outputs)
    T, U, q, qd, outputs, names, free_T, free_U = _coordinate_symbols(T, U, coordinates, velocities, outputs)
    by_name = dict(zip(names, q))
    angle_syms, deflections = _angle_symbols(angles, q, names, by_name)
    input_names, Bmat, u, forces = _input_matrix(inputs, q, names, by_name)
    out_exprs, param_syms, parameters_arg = _outputs_and_parameters(
        outputs, kinds, parameters, q, qd, names, free_T, free_U, gravity
    )
    energies = Energies(T=T, U=U, coordinates=tuple(q), velocities=tuple(qd), angles=tuple(angle_syms),
                        deflections=deflections, parameters=tuple(param_syms), inputs=tuple(u),
                        generalized_forces=forces, normalization={})  # fmt: skip
    M, K, rest, equilibrium = _linearized(energies, gravity, Bmat, input_names)
    if out_exprs is None:
        out_names = None
        C = None
    else:
        out_names = tuple(out_exprs)
        C = sp.Matrix([list(e for e in out_exprs.values())]).T.jacobian(q)
        C = C.subs(rest).applyfunc(sp.expand) if equilibrium is None or equilibrium.polynomial else C.xreplace(rest)

    # massless: a row of M that vanishes identically (with gravity judged at zero deflection, where M is a
    # polynomial in sin/cos: the rows of T's velocity Hessian that vanish do so at every deflection in practice)
    if equilibrium is None:
        M_rows = M
    else:
        from flexred.models.gravity import velocity_hessian

        M_rows = velocity_hessian(T.xreplace({d: 0 for d in deflections}), qd)
    keep_rational = equilibrium is not None and not equilibrium.polynomial
    M_red, K_red, C_red, retained, massless, out_names = _condensed(
        M, K, C, out_names, Bmat, q, names, input_names, angle_syms, M_rows, keep_rational
    )
    C_red, C_vel, C_acc = _split_by_kind(C_red, kinds, out_exprs)
    return EnergyDerivation(
        C_velocity=C_vel, C_acceleration=C_acc,
        M=M_red, K=K_red, B=Bmat[retained], C=C_red, angles=tuple(angle_syms), parameters=parameters_arg,
        coordinates=tuple(names[i] for i in retained), inputs=tuple(input_names), outputs=out_names,
        condensed=tuple(names[i] for i in massless), equilibrium=equilibrium,
    )  # fmt: skip


def _linearized(energies, gravity, Bmat, input_names):
    """``M``, ``K``, the substitution of the state linearized about and the equilibrium: at rest with zero
    deflection, or (``gravity``) about the static equilibrium e*(θ) held by the inputs (flexred.models.gravity)."""
    from flexred.models.manipulator.linearize import linearize

    if gravity is None:
        lin = linearize(energies)
        return lin.M, lin.K, {d: 0 for d in energies.deflections}, None
    from flexred.models.gravity import equilibrium_linearization

    e = energies
    return equilibrium_linearization(
        e.T, e.U, list(e.coordinates), list(e.velocities), list(e.angles), e.deflections, Bmat, input_names, gravity
    )


def _output_kinds(outputs, velocity_outputs, acceleration_outputs):
    """The outputs by kind (position, velocity, acceleration) and all of them in one mapping (None: the default)."""
    for label, value in (("outputs", outputs), ("velocity_outputs", velocity_outputs),
                         ("acceleration_outputs", acceleration_outputs)):  # fmt: skip
        if value is not None and not isinstance(value, Mapping):
            raise FlexredTypeError(f"{label} = {value!r} must be a mapping name -> sympy expression")
    kinds = {"position": dict(outputs or {}), "velocity": dict(velocity_outputs or {}),
             "acceleration": dict(acceleration_outputs or {})}  # fmt: skip
    if outputs is None and (velocity_outputs or acceleration_outputs):
        outputs = {}
    if outputs is not None:
        outputs = {**kinds["position"], **kinds["velocity"], **kinds["acceleration"]}
        if len(outputs) != sum(len(v) for v in kinds.values()):
            raise FlexredValueError("outputs, velocity_outputs and acceleration_outputs must have distinct names")
    return kinds, outputs


def _coordinate_symbols(T, U, coordinates, velocities, outputs):
    """The coordinate and velocity symbols (from Symbols or dynamicsymbols), their names, the energies' free symbols."""
    from flexred.models.arm.symbols import symbol_list

    if all(isinstance(c, sp.Function) or (isinstance(c, sp.Basic) and c.is_Function) for c in coordinates):
        T, U, q, qd, outputs = _from_dynamicsymbols(T, U, coordinates, outputs)
    else:
        q = list(symbol_list(coordinates, "coordinates", {s.name: s for s in (T.free_symbols | U.free_symbols)}))
        if velocities is None:
            by_name = {s.name: s for s in T.free_symbols}
            qd = [by_name.get(f"{s.name}_dot", sp.Symbol(f"{s.name}_dot", real=True)) for s in q]
        else:
            qd = list(symbol_list(velocities, "velocities", {s.name: s for s in T.free_symbols}))
            if len(qd) != len(q):
                raise DimensionError(f"velocities has {len(qd)} symbols; one per coordinate ({len(q)}) is required")
    names = [s.name for s in q]
    free_T, free_U = T.free_symbols, U.free_symbols
    absent = [s.name for s, d in zip(q, qd) if s not in free_T and s not in free_U and d not in free_T]
    if absent:
        raise FlexredValueError(
            f"coordinates {absent} appear in neither T nor U (nor their velocities in T); every coordinate must "
            f"enter the energies (velocities looked for: {[d.name for d in qd]}; pass velocities= if they are named otherwise)"
        )
    return T, U, q, qd, outputs, names, free_T, free_U


def _angle_symbols(angles, q, names, by_name):
    """The angle symbols (coordinates that set the configuration) and the deflections (the other coordinates)."""
    angle_syms = []
    for a in angles:
        key = (
            a.name
            if isinstance(a, sp.Symbol)
            else (a.func.__name__ if isinstance(a, sp.Basic) and a.is_Function else a)
        )
        if not isinstance(key, str) or key not in by_name:
            raise FlexredValueError(f"angles: {a!r} is not one of the coordinates {names}; angles must be coordinates")
        angle_syms.append(by_name[key])
    if not angle_syms:
        raise FlexredValueError("angles is empty; give the coordinates that set the configuration")
    deflections = tuple(s for s in q if s not in angle_syms)

    return angle_syms, deflections


def _input_matrix(inputs, q, names, by_name):
    """The input names, ``B`` (n, m) of the generalized forces, the input symbols and the forces."""
    if not isinstance(inputs, Mapping) or not inputs:
        raise FlexredTypeError(f"inputs = {inputs!r} must be a non-empty mapping name -> generalized-force direction")
    input_names = list(inputs)
    Bmat = np.zeros((len(q), len(input_names)))
    for j, (iname, direction) in enumerate(inputs.items()):
        if isinstance(direction, (sp.Symbol, str)) or (isinstance(direction, sp.Basic) and direction.is_Function):
            key = (
                direction.name
                if isinstance(direction, sp.Symbol)
                else (direction if isinstance(direction, str) else direction.func.__name__)
            )
            if key not in by_name:
                raise FlexredValueError(f"inputs[{iname!r}] = {direction!r} is not a coordinate; allowed: {names}")
            Bmat[names.index(key), j] = 1.0
        elif isinstance(direction, Mapping):
            for c, coeff in direction.items():
                key = c.name if isinstance(c, sp.Symbol) else str(c)
                if key not in by_name:
                    raise FlexredValueError(
                        f"inputs[{iname!r}] names {c!r}, which is not a coordinate; allowed: {names}"
                    )
                Bmat[names.index(key), j] = float(coeff)
        else:
            vec = np.array(direction, dtype=float).reshape(-1)
            if vec.size != len(q):
                raise DimensionError(
                    f"inputs[{iname!r}] has {vec.size} entries; one per coordinate ({len(q)}) is required"
                )
            Bmat[:, j] = vec
        if not Bmat[:, j].any():
            raise FlexredValueError(f"inputs[{iname!r}] is the zero direction; give a nonzero generalized force")
    u = [sp.Symbol(f"_u_{n}", real=True) for n in input_names]
    forces = tuple(sum((Bmat[i, j] * u[j] for j in range(len(u)) if Bmat[i, j]), sp.Integer(0)) for i in range(len(q)))

    return input_names, Bmat, u, forces


def _outputs_and_parameters(outputs, kinds, parameters, q, qd, names, free_T, free_U, gravity=None):
    """The output expressions, the parameter symbols and the ``parameters`` of the derivation, checked."""
    from flexred.models.arm.symbols import parameters_spec

    out_exprs = None if outputs is None else {str(k): sp.sympify(v) for k, v in outputs.items()}
    known = {s.name: s for s in (free_T | free_U)}
    if out_exprs:
        for e in out_exprs.values():
            known.update({s.name: s for s in e.free_symbols})
    param_syms, defaults = parameters_spec(parameters, known) if parameters is not None else (None, None)
    energy_symbols = (free_T | free_U) - set(q) - set(qd)
    if gravity is not None:
        from flexred.models.gravity import GRAVITY_SYMBOLS

        energy_symbols -= set(GRAVITY_SYMBOLS)
    if param_syms is None:
        extra = set().union(*(e.free_symbols for e in out_exprs.values())) - set(q) if out_exprs else set()
        param_syms = tuple(sorted(energy_symbols | extra, key=lambda s: s.name))
        parameters_arg = param_syms
    else:
        undeclared = energy_symbols - set(param_syms)
        if undeclared:
            raise FlexredValueError(
                f"T or U depend on {sorted(map(str, undeclared))}, which are neither coordinates, velocities nor parameters"
            )
        parameters_arg = parameters
    if out_exprs is not None:
        allowed = set(q) | set(param_syms)
        for oname, e in out_exprs.items():
            unknown = e.free_symbols - allowed
            if unknown:
                arg = next(k for k, v in (("outputs", kinds["position"]), ("velocity_outputs", kinds["velocity"]),
                                          ("acceleration_outputs", kinds["acceleration"])) if oname in v)  # fmt: skip
                raise FlexredValueError(
                    f"{arg}[{oname!r}] = {e} depends on {sorted(map(str, unknown))}, which are neither coordinates "
                    f"{names} nor parameters {[s.name for s in param_syms]}"
                )

    return out_exprs, param_syms, parameters_arg


def _condensed(M, K, C, out_names, Bmat, q, names, input_names, angle_syms, M_rows=None, keep_rational=False):
    """Massless coordinates condensed out (static condensation), entries simplified; the retained and massless indices.

    ``M_rows``: the matrix whose vanishing rows mark the massless coordinates (default ``M``);
    ``keep_rational``: leave ``M``, ``K``, ``C`` as derived (rational in sin/cos under a gravity preload).
    """
    M_rows = M if M_rows is None else M_rows
    from flexred.models.manipulator.condense import eliminate
    from flexred.models.manipulator.linearize import simplify_trig_rational

    n = len(q)
    massless = [i for i in range(n) if all(_is_zero(M_rows[i, j], angle_syms) for j in range(n))]
    retained = [i for i in range(n) if i not in massless]
    if not retained:
        raise FlexredValueError("every coordinate is massless (M vanishes); the energies describe no dynamics")
    for i in massless:
        if Bmat[i].any():
            bad = [input_names[j] for j in np.flatnonzero(Bmat[i])]
            raise FlexredValueError(
                f"inputs {bad} act on the massless coordinate {names[i]!r}; inputs must act on coordinates with mass"
            )
    if C is None:
        out_names = tuple(names[i] for i in retained)
        C = sp.Matrix.zeros(len(retained), n)
        for r, i in enumerate(retained):
            C[r, i] = 1
    if massless:
        order = retained + massless
        p = C.shape[0]
        G = sp.zeros(n + p, n + p)
        Kp = K.extract(order, order)
        Cp = C.extract(list(range(p)), order)
        G[:n, :n] = Kp
        G[:n, n:] = Cp.T
        G[n:, :n] = Cp
        for idx in range(n - 1, len(retained) - 1, -1):
            G = eliminate(G, idx, angle_syms)
        na = len(retained)
        K_red = G[:na, :na]
        C_red = G[na:, :na].applyfunc(lambda x: simplify_trig_rational(x, angle_syms) if x != 0 else x)
        M_red = M.extract(retained, retained).applyfunc(
            lambda x: simplify_trig_rational(x, angle_syms) if x != 0 else x
        )
    else:
        from flexred.models.manipulator.linearize import reduce_polynomial, from_sin_cos_symbols, to_sin_cos_symbols

        def tidy(x):  # polynomial in sin/cos: reduce modulo sin² + cos² = 1 (cheap, exact)
            if x == 0 or not (x.free_symbols & set(angle_syms)):
                return x
            try:
                y = to_sin_cos_symbols(x, angle_syms)
            except FlexredValueError:  # an angle outside sin/cos: keep the expression as it is
                return x
            if not y.is_polynomial(*y.free_symbols):
                return x
            return from_sin_cos_symbols(reduce_polynomial(y, angle_syms), angle_syms)

        if keep_rational:  # rational in sin/cos (a geometric stiffness from gravity): left as derived
            K_red, C_red, M_red = K, C, M
        else:
            K_red, C_red, M_red = K.applyfunc(tidy), C.applyfunc(tidy), M.applyfunc(tidy)
    return M_red, K_red, C_red, retained, massless, out_names


def _split_by_kind(C_red, kinds, out_exprs):
    """The output rows split into position ``C``, velocity ``C_velocity`` and acceleration ``C_acceleration`` rows."""
    n_pos, n_vel = len(kinds["position"]), len(kinds["velocity"])
    C_vel = C_acc = None
    if out_exprs is not None and (n_vel or len(kinds["acceleration"])):
        rows = C_red.shape[0]
        C_vel = C_red.extract(list(range(n_pos, n_pos + n_vel)), list(range(C_red.shape[1]))) if n_vel else None
        acc_rows = list(range(n_pos + n_vel, rows))
        C_acc = C_red.extract(acc_rows, list(range(C_red.shape[1]))) if acc_rows else None
        C_red = C_red.extract(list(range(n_pos)), list(range(C_red.shape[1]))) if n_pos else sp.zeros(0, C_red.shape[1])
    return C_red, C_vel, C_acc
