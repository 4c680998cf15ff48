"""Translate a :class:`~flexred.models.manipulator.symbolic.SymbolicModel` into numeric code.

Three artefacts are generated from the sympy expressions of ``M(θ, p)`` and ``K(θ, p)``,
never retyped:

* a casadi :class:`casadi.Function` ``<name>_MK(theta[3], p[n_p]) -> (M[n x n], K[n x n])``
  built by :func:`to_casadi_function` (a recursive translator over the sympy expression
  tree into casadi ``SX``, sharing repeated subtrees);
* C source of that function (casadi's ``CodeGenerator``), compiled into a shared library by
  :func:`flexred.codegen.compiler.compile_shared_library` (``gcc -O2 -shared -fPIC``);
* the source text of a vectorized numpy evaluator (:func:`numpy_source`; sympy's
  common-subexpression elimination and its numpy printer), which evaluates ``M`` and ``K``
  over arrays of configurations in one pass.

The ordering of the inputs is recorded by :func:`function_docstring` and, with the rest of
the model's metadata, in the cache manifest (:mod:`flexred.codegen.cache`), because casadi Functions
cannot carry arbitrary metadata.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Mapping

import casadi
import numpy as np
import sympy as sp

from flexred.errors import FlexredTypeError, FlexredValueError

from .version import GENERATOR_VERSION, function_name

__all__ = [
    "GENERATOR_VERSION",
    "SUPPORTED_FUNCTIONS",
    "sympy_to_casadi",
    "to_casadi_function",
    "function_name",
    "function_docstring",
    "numpy_source",
]


#: sympy function classes the translator supports, with their casadi (SX) counterparts.
SUPPORTED_FUNCTIONS: Mapping[type, object] = MappingProxyType(
    {
        sp.sin: casadi.sin,
        sp.cos: casadi.cos,
        sp.tan: casadi.tan,
        sp.exp: casadi.exp,
        sp.log: casadi.log,
        sp.sinh: casadi.sinh,
        sp.cosh: casadi.cosh,
        sp.tanh: casadi.tanh,
        sp.asin: casadi.asin,
        sp.acos: casadi.acos,
        sp.atan: casadi.atan,
        sp.Abs: casadi.fabs,
    }
)


def _constant(expr: sp.Expr) -> float:
    try:
        value = float(expr)  # Integer, Rational, Float, pi, E, ... (exact -> nearest double)
    except TypeError as exc:
        raise FlexredValueError(
            f"expression contains the non-real constant {expr!r}; only real constants are allowed"
        ) from exc
    if not np.isfinite(value):
        raise FlexredValueError(
            f"expression contains the non-finite constant {expr!r}; only finite constants are allowed"
        )
    return value


def sympy_to_casadi(exprs, symbols, sx_symbols) -> list:
    """Translate sympy expressions into casadi ``SX`` expressions.

    The translation walks the expression tree recursively (``Add``, ``Mul``, ``Pow``, the
    functions in :data:`SUPPORTED_FUNCTIONS`, symbols and numeric constants) and memoizes
    every visited subtree, so a subexpression repeated across entries becomes one SX node.

    Parameters
    ----------
    exprs : iterable of sympy.Expr
        The expressions to translate.
    symbols : sequence of sympy.Symbol
        The free symbols allowed in ``exprs``.
    sx_symbols : sequence of casadi.SX
        Scalar SX symbols, one for each entry of ``symbols`` (same order).

    Returns
    -------
    list of casadi.SX
        One scalar SX expression per input expression.

    Raises
    ------
    FlexredTypeError
        An expression contains a node type the translator does not support (the message
        names it and lists what is supported).
    FlexredValueError
        An expression contains a symbol not in ``symbols`` or a non-finite constant.

    Examples
    --------
    >>> import casadi, sympy as sp
    >>> x = sp.Symbol("x"); xs = casadi.SX.sym("x")
    >>> [e] = sympy_to_casadi([sp.cos(x) ** 2 + sp.Rational(1, 2)], [x], [xs])
    >>> float(casadi.Function("f", [xs], [e])(0.0))
    1.5
    """
    if len(symbols) != len(sx_symbols):
        raise FlexredValueError(
            f"symbols has {len(symbols)} entries but sx_symbols has {len(sx_symbols)}; they must pair up one to one"
        )
    memo: dict[sp.Basic, casadi.SX] = {sym: sx for sym, sx in zip(symbols, sx_symbols)}
    allowed = set(symbols)

    def visit(expr: sp.Basic):
        cached = memo.get(expr)
        if cached is not None:
            return cached
        if expr.is_Symbol:
            raise FlexredValueError(
                f"expression contains the symbol {expr} which is not among the inputs {tuple(str(s) for s in allowed)}"
            )
        if expr.is_number:
            result = casadi.SX(_constant(expr))
        elif expr.is_Add:
            terms = [visit(arg) for arg in expr.args]
            result = terms[0]
            for term in terms[1:]:
                result = result + term
        elif expr.is_Mul:
            factors = [visit(arg) for arg in expr.args]
            result = factors[0]
            for factor in factors[1:]:
                result = result * factor
        elif expr.is_Pow:
            base, exponent = expr.args
            result = _power(visit(base), exponent, visit)
        elif type(expr) in SUPPORTED_FUNCTIONS:
            (arg,) = expr.args
            result = SUPPORTED_FUNCTIONS[type(expr)](visit(arg))
        else:
            supported = ", ".join(["Add", "Mul", "Pow", "Symbol", "Number"] + [f.__name__ for f in SUPPORTED_FUNCTIONS])
            raise FlexredTypeError(
                f"expression node {type(expr).__name__} ({expr}) is not supported by the sympy -> casadi "
                f"translator; supported: {supported}"
            )
        memo[expr] = result
        return result

    return [visit(sp.sympify(expr)) for expr in exprs]


def _power(base, exponent: sp.Expr, visit):
    if exponent.is_Integer:
        n = int(exponent)
        if n == 0:
            return casadi.SX(1.0)
        if n == 1:
            return base
        if n == -1:
            return 1.0 / base
        if n < 0:
            return 1.0 / base ** (-n)
        return base**n
    if exponent == sp.Rational(1, 2):
        return casadi.sqrt(base)
    if exponent == sp.Rational(-1, 2):
        return 1.0 / casadi.sqrt(base)
    if exponent.is_number:
        return casadi.constpow(base, casadi.SX(_constant(exponent)))
    return casadi.power(base, visit(exponent))


def function_docstring(model) -> str:
    """Describe the inputs and outputs of the generated function of ``model`` (order of everything)."""
    n = len(model.coordinates)
    return (
        f"{function_name(model.name)}(theta[3], p[{len(model.parameters)}]) -> (M[{n}x{n}], K[{n}x{n}])\n"
        f"theta = ({', '.join(str(a) for a in model.angles)}) [rad]\n"
        f"p = ({', '.join(str(p) for p in model.parameters)})\n"
        f"rows/columns of M and K = generalized coordinates ({', '.join(model.coordinates)})\n"
        f"source_hash = {model.source_hash}, generator version {GENERATOR_VERSION}"
    )


def _check_model(model) -> None:
    n = len(model.coordinates)
    for label, matrix in (("M", model.M), ("K", model.K)):
        if tuple(matrix.shape) != (n, n):
            raise FlexredValueError(
                f"model {model.name!r}: {label} has shape {tuple(matrix.shape)}, expected ({n}, {n}) for its "
                f"{n} coordinates"
            )
    if len(model.angles) != 3:
        raise FlexredValueError(
            f"model {model.name!r}: angles has {len(model.angles)} symbols, expected 3 (θ1, θ2, θ3)"
        )
    inputs = tuple(model.angles) + tuple(model.parameters)
    if len(set(inputs)) != len(inputs):
        raise FlexredValueError(f"model {model.name!r}: the angle and parameter symbols {inputs} are not all distinct")


def to_casadi_function(model) -> casadi.Function:
    """Build the casadi Function ``<name>_MK(theta, p) -> (M, K)`` of a symbolic model.

    Parameters
    ----------
    model : models.manipulator.symbolic.SymbolicModel
        The symbolic model; ``M`` and ``K`` may depend on ``model.angles`` and
        ``model.parameters`` only.

    Returns
    -------
    casadi.Function
        Inputs ``theta`` (3 x 1, radians, in the order of ``model.angles``) and ``p``
        (n_p x 1, in the order of ``model.parameters``); outputs ``M`` and ``K`` (n x n,
        dense, rows and columns in the order of ``model.coordinates``).

    Raises
    ------
    FlexredValueError, FlexredTypeError
        Inconsistent shapes, unknown symbols or unsupported expression nodes (see
        :func:`sympy_to_casadi`).
    """
    _check_model(model)
    n = len(model.coordinates)
    theta = casadi.SX.sym("theta", 3)
    p = casadi.SX.sym("p", len(model.parameters))
    symbols = list(model.angles) + list(model.parameters)
    sx_symbols = [theta[i] for i in range(3)] + [p[i] for i in range(len(model.parameters))]
    entries = [model.M[i, j] for j in range(n) for i in range(n)] + [model.K[i, j] for j in range(n) for i in range(n)]
    translated = sympy_to_casadi(entries, symbols, sx_symbols)
    # column-major order, as casadi stores dense matrices
    M = casadi.reshape(casadi.vertcat(*translated[: n * n]), n, n)
    K = casadi.reshape(casadi.vertcat(*translated[n * n :]), n, n)
    M = casadi.densify(M)
    K = casadi.densify(K)
    return casadi.Function(function_name(model.name), [theta, p], [M, K], ["theta", "p"], ["M", "K"])


def numpy_source(model) -> str:
    """Python source of a vectorized numpy evaluator of ``M`` and ``K``.

    The source defines ``evaluate(theta, p) -> (M, K)`` where ``theta`` is a tuple of three
    arrays of shape (N,) [rad] (one per angle), ``p`` a sequence of floats (in the order of
    ``model.parameters``), and ``M``, ``K`` arrays of shape (N, n, n). Common subexpressions
    are computed once (``sympy.cse``); constant entries are broadcast.

    Parameters
    ----------
    model : models.manipulator.symbolic.SymbolicModel

    Returns
    -------
    str
        Self-contained module source (imports numpy only).
    """
    from sympy.printing.numpy import NumPyPrinter

    _check_model(model)
    n = len(model.coordinates)
    angle_names = [f"_t{i}" for i in range(3)]
    param_names = [f"_p{i}" for i in range(len(model.parameters))]
    substitution = dict(zip(model.angles, sp.symbols(angle_names)))
    substitution.update(zip(model.parameters, sp.symbols(param_names)))
    entries = [sp.sympify(model.M[i, j]) for i in range(n) for j in range(n)]
    entries += [sp.sympify(model.K[i, j]) for i in range(n) for j in range(n)]
    entries = [e.xreplace(substitution) for e in entries]
    replacements, reduced = sp.cse(entries, symbols=sp.numbered_symbols("_x"), optimizations="basic")
    printer = NumPyPrinter({"fully_qualified_modules": True, "allow_unknown_functions": False})
    lines = [
        '"""Generated by codegen.generate.numpy_source; do not edit."""',
        "import numpy",
        "",
        "",
        "def evaluate(theta, p):",
        f"    {', '.join(angle_names)}, = theta",
    ]
    if param_names:
        lines.append(f"    {', '.join(param_names)}, = p")
    lines += [
        "    _N = numpy.shape(_t0)[0]",
        f"    _out = numpy.empty((2, {n * n}, _N))",
    ]
    for symbol, expression in replacements:
        lines.append(f"    {symbol} = {printer.doprint(expression)}")
    for index, expression in enumerate(reduced):
        half, flat = divmod(index, n * n)
        lines.append(f"    _out[{half}, {flat}] = {printer.doprint(expression)}")
    lines += [
        f"    _out = _out.transpose(2, 0, 1).reshape(_N, 2, {n}, {n})",
        "    return _out[:, 0], _out[:, 1]",
        "",
    ]
    source = "\n".join(lines)
    compile(source, f"<numpy evaluator of {model.name}>", "exec")  # fail here, not at load time
    return source
