"""The method registry answers what callers need to know (MethodInfo); control code asks it, not the name."""

from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

from flexred.errors import FlexredTypeError, FlexredValueError
from flexred.reduction.reductors.methods import METHOD_INFO, METHODS, SECOND_ORDER_METHODS, method_info

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("name", sorted(METHODS))
def test_every_registered_method_has_its_info_and_it_matches_the_function(name):
    info = method_info(name)
    assert info.name == name and name in METHOD_INFO
    assert info.dc_correction == ("dc_correction" in inspect.signature(METHODS[name]).parameters)
    assert info.even_orders == (name in SECOND_ORDER_METHODS)
    assert not info.needs_weights


def test_lqg_bt_is_known_to_the_registry_without_being_registered():
    info = method_info("lqg_bt")
    assert info.needs_weights and not info.needs_second_order_model
    from flexred.reduction.reductors.lqg_bt import lqg_balanced_truncation

    assert "weights" in inspect.signature(lqg_balanced_truncation).parameters


def test_rigid_modes_and_damped_forms():
    assert (
        method_info("structure_bt").preserves_rigid_modes and not method_info("structure_bt_free").preserves_rigid_modes
    )
    assert {n for n, i in METHOD_INFO.items() if i.damped_galerkin} == {"structure_bt", "structure_bt_free"}


def test_unknown_and_bad_names_are_refused():
    with pytest.raises(FlexredValueError, match="unknown reduction method 'nope'; known methods: .*'lqg_bt'"):
        method_info("nope")
    with pytest.raises(FlexredTypeError, match="method name must be a str"):
        method_info(3)


def _method_name_comparisons(path: Path):
    """``x == "shifted_bt"``, ``x in ("structure_bt", ...)`` etc. with a known method name."""
    names = set(METHOD_INFO)
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Compare):
            for operand in [node.left, *node.comparators]:
                values = operand.elts if isinstance(operand, (ast.Tuple, ast.List, ast.Set)) else [operand]
                if any(isinstance(v, ast.Constant) and v.value in names for v in values):
                    yield node.lineno, ast.unparse(node)


def test_control_code_asks_the_registry_instead_of_comparing_method_names():
    found = [
        (path.relative_to(ROOT).as_posix(), line, text)
        for path in sorted((ROOT / "reduction" / "control").glob("*.py"))
        for line, text in _method_name_comparisons(path)
    ]
    assert not found, f"compare method names here, ask flexred.reduction.reductors.methods.method_info instead: {found}"
