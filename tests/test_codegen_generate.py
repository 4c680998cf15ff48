"""Tests of the sympy -> casadi / numpy translation (codegen.generate)."""

from __future__ import annotations

import dataclasses

import casadi
import numpy as np
import pytest
import sympy as sp

from flexred.codegen.generate import (
    SUPPORTED_FUNCTIONS,
    function_docstring,
    function_name,
    numpy_source,
    sympy_to_casadi,
    to_casadi_function,
)
from flexred.codegen.toy import TOY_PARAMETER_NAMES, toy_model
from flexred.errors import FlexredTypeError, FlexredValueError

x, y = sp.symbols("x y", real=True)
XS, YS = casadi.SX.sym("x"), casadi.SX.sym("y")
#: relative tolerance of a single translated expression against sympy's 30-digit evaluation
REL_TOL = 1e-13


def _evaluate(expr, at: dict) -> float:
    [sx] = sympy_to_casadi([expr], [x, y], [XS, YS])
    return float(casadi.Function("f", [XS, YS], [sx])(at[x], at[y]))


def _reference(expr, at: dict) -> float:
    return float(sp.N(expr.subs({s: sp.Float(v, 30) for s, v in at.items()}), 30))


# arguments inside each function's domain (asin/acos need |arg| <= 1, log needs arg > 0)
FUNCTION_CASES = [(f, f(x / 3 + y / 5) if f not in (sp.log,) else f(x**2 + y**2 + 1)) for f in SUPPORTED_FUNCTIONS]


@pytest.mark.parametrize("func, expr", FUNCTION_CASES, ids=[f.__name__ for f in SUPPORTED_FUNCTIONS])
def test_each_supported_function_matches_sympy(func, expr):
    rng = np.random.default_rng(1)
    for _ in range(5):
        at = {x: rng.uniform(-1, 1), y: rng.uniform(-1, 1)}
        reference = _reference(expr, at)
        assert _evaluate(expr, at) == pytest.approx(reference, rel=REL_TOL, abs=1e-15)


@pytest.mark.parametrize(
    "expr",
    [
        x**2,
        x**3,
        x**-1,
        x**-3,
        sp.sqrt(x),
        1 / sp.sqrt(x),
        x ** sp.Rational(3, 2),
        x ** sp.Rational(-5, 3),
        x**y,
        x**0.5,
        sp.Rational(1, 3) * x + sp.pi * y - sp.E,
        sp.Float("1.25") * x * y**2 - sp.Integer(7),
        sp.cos(x) ** 2 * sp.sin(x + y) / (3 + sp.cos(y)),
    ],
    ids=str,
)
def test_powers_and_constants_match_sympy(expr):
    rng = np.random.default_rng(2)
    for _ in range(5):
        at = {x: rng.uniform(0.1, 2.0), y: rng.uniform(-1.5, 1.5)}
        assert _evaluate(expr, at) == pytest.approx(_reference(expr, at), rel=REL_TOL)


def _count_ops(function: casadi.Function, op: int) -> int:
    return sum(function.instruction_id(k) == op for k in range(function.n_instructions()))


def test_repeated_subexpression_becomes_one_node():
    shared = sp.cos(x + y) ** 2 * sp.sin(x) + sp.sqrt(1 + x**2)
    outputs = sympy_to_casadi([shared + y, 2 * shared, shared], [x, y], [XS, YS])
    f = casadi.Function("three", [XS, YS], outputs)
    # one cos, one sin and one sqrt although ``shared`` occurs in three outputs
    assert [_count_ops(f, op) for op in (casadi.OP_COS, casadi.OP_SIN, casadi.OP_SQRT)] == [1, 1, 1]
    assert [float(v) for v in f(0.3, 0.4)] == pytest.approx(
        [_reference(e, {x: 0.3, y: 0.4}) for e in (shared + y, 2 * shared, shared)], rel=REL_TOL
    )


@pytest.mark.parametrize(
    "expr, node",
    [
        (sp.Heaviside(x), "Heaviside"),
        (sp.Function("g")(x), "g"),
        (sp.Piecewise((x, x > 0), (0, True)), "Piecewise"),
        (sp.atan2(x, y), "atan2"),
    ],
    ids=["Heaviside", "undefined", "Piecewise", "atan2"],
)
def test_unsupported_node_raises_naming_it(expr, node):
    with pytest.raises(FlexredTypeError, match=f"{node}.*not supported.*supported: Add, Mul, Pow"):
        sympy_to_casadi([expr], [x, y], [XS, YS])


def test_unknown_symbol_raises():
    z = sp.Symbol("z")
    with pytest.raises(FlexredValueError, match=r"symbol z which is not among the inputs"):
        sympy_to_casadi([x + z], [x, y], [XS, YS])


@pytest.mark.parametrize("constant", [sp.oo, sp.zoo, sp.nan], ids=str)
def test_non_finite_constant_raises(constant):
    with pytest.raises(FlexredValueError, match="non-finite constant|non-real constant"):
        sympy_to_casadi([x + constant], [x, y], [XS, YS])


def test_symbol_lists_must_pair_up():
    with pytest.raises(FlexredValueError, match="symbols has 2 entries but sx_symbols has 1"):
        sympy_to_casadi([x], [x, y], [XS])


def test_function_has_named_inputs_outputs_and_sizes():
    model = toy_model()
    f = to_casadi_function(model)
    assert f.name() == "toy_MK" == function_name("toy")
    assert f.name_in() == ["theta", "p"] and f.name_out() == ["M", "K"]
    assert f.size_in(0) == (3, 1) and f.size_in(1) == (len(TOY_PARAMETER_NAMES), 1)
    assert f.size_out(0) == (5, 5) and f.size_out(1) == (5, 5)
    doc = function_docstring(model)
    assert "theta = (theta1, theta2, theta3) [rad]" in doc
    assert "p = (J1, J2, J3, m2, m3, l2, l3, k2, k3, kc)" in doc
    assert "(theta1, theta2, v2, theta3, v3)" in doc


def test_function_layout_matches_sympy_entries():
    """Row/column order: entry (i, j) of the casadi output is entry (i, j) of the sympy matrix."""
    model = toy_model()
    f = to_casadi_function(model)
    theta = np.array([0.3, -0.7, 1.1])
    p = np.linspace(1.0, 2.0, len(TOY_PARAMETER_NAMES))
    subs = dict(zip(model.angles, theta)) | dict(zip(model.parameters, p))
    M_ref = np.array(model.M.subs(subs).evalf(30), dtype=float)
    K_ref = np.array(model.K.subs(subs).evalf(30), dtype=float)
    M, K = (np.array(v) for v in f(theta, p))
    assert np.max(np.abs(M - M_ref)) <= 1e-13 * np.max(np.abs(M_ref))
    assert np.max(np.abs(K - K_ref)) <= 1e-13 * np.max(np.abs(K_ref))
    assert K_ref[2, 4] != K_ref[4, 2] or K_ref[2, 4] != 0  # K couples v2 and v3: an off-diagonal layout check


def test_numpy_source_matches_casadi_and_broadcasts_constants():
    model = toy_model()
    namespace: dict = {}
    exec(numpy_source(model), namespace)
    rng = np.random.default_rng(3)
    angles = rng.uniform(-np.pi, np.pi, size=(7, 3))
    p = rng.uniform(0.5, 2.0, size=len(TOY_PARAMETER_NAMES))
    M, K = namespace["evaluate"](tuple(angles.T), tuple(p))
    assert M.shape == K.shape == (7, 5, 5)
    f = to_casadi_function(model)
    for k in range(7):
        Mc, Kc = (np.array(v) for v in f(angles[k], p))
        assert np.max(np.abs(M[k] - Mc)) <= 1e-13 * np.max(np.abs(Mc))
        assert np.max(np.abs(K[k] - Kc)) <= 1e-13 * np.max(np.abs(Kc))
    assert np.all(K[:, 0, :] == 0.0)  # constant (zero) entries broadcast over N


def test_inconsistent_models_are_rejected():
    model = toy_model()
    with pytest.raises(FlexredValueError, match=r"M has shape \(4, 4\), expected \(5, 5\)"):
        to_casadi_function(dataclasses.replace(model, M=model.M[:4, :4]))
    with pytest.raises(FlexredValueError, match="angles has 2 symbols, expected 3"):
        to_casadi_function(dataclasses.replace(model, angles=model.angles[:2]))
    with pytest.raises(FlexredValueError, match="not all distinct"):
        to_casadi_function(dataclasses.replace(model, parameters=model.parameters + model.angles[:1]))
    with pytest.raises(FlexredValueError, match="not a valid identifier"):
        to_casadi_function(dataclasses.replace(model, name="two words"))
