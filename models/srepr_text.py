"""sympy expressions from their ``sympy.srepr`` text, rebuilt without ``eval`` (used by saved arms).

``sympy.sympify`` of a string runs Python's ``eval``; :func:`expression_from_srepr` instead parses
the text with :mod:`ast` and builds the expression from a closed set of nodes only: calls of
sympy classes (``Symbol``, ``Add``, ``cos``, ``ImmutableDenseMatrix``, ...), sympy singletons
(``pi``, ``E``), integers, lists and tuples, string literals only as the name of a ``Symbol`` /
``Dummy`` / ``Function`` or the digits of a ``Float``, and constant keyword arguments
(``real=True``, ``precision=53``). Every other construct (attribute access, operators other than
a sign on an integer, names that are not sympy classes, strings passed to other constructors,
which sympy would ``sympify``) is refused. The rebuilt expression must print back to exactly
the given text, so what is loaded is what was saved.

Examples
--------
>>> import sympy as sp
>>> x = sp.Symbol("x", positive=True)
>>> e = expression_from_srepr(sp.srepr(sp.cos(x) / 2 + sp.Float(0.1)))
>>> e == sp.cos(x) / 2 + sp.Float(0.1), sp.srepr(e) == sp.srepr(sp.cos(x) / 2 + sp.Float(0.1))
(True, True)
"""

from __future__ import annotations

import ast

import sympy as sp
from sympy.functions.elementary.piecewise import ExprCondPair  # printed by srepr, not exported by sympy

from flexred.errors import FlexredValueError

__all__ = ["expression_from_srepr"]

#: constructors that take a string literal (a name or the digits of a number; never sympified)
_STRING_CONSTRUCTORS = frozenset({"Symbol", "Dummy", "Wild", "Function", "Float", "Str"})
#: keyword values allowed in calls (assumptions, precision, dummy index)
_CONSTANT_KEYWORD_TYPES = (bool, int, type(None))


def _sympy_name(name: str):
    value = getattr(sp, name, None) if name != "ExprCondPair" else ExprCondPair
    if isinstance(value, type) and issubclass(value, sp.Basic):
        return value
    if isinstance(value, sp.Basic):  # singletons: pi, E, I, oo, zoo, nan, true, false
        return value
    raise FlexredValueError(f"{name!r} is not a sympy class or constant")


def _is_int_literal(node) -> bool:
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        node = node.operand
    return isinstance(node, ast.Constant) and type(node.value) is int


def _build(node):
    if _is_int_literal(node):
        return ast.literal_eval(node)
    if isinstance(node, ast.Name):
        return _sympy_name(node.id)
    if isinstance(node, (ast.List, ast.Tuple)):
        items = [_build(e) for e in node.elts]
        return items if isinstance(node, ast.List) else tuple(items)
    if isinstance(node, ast.Call):
        return _call(node)
    raise FlexredValueError(f"unsupported construct {ast.dump(node)[:80]!r}")


def _call(node: ast.Call):
    name = node.func.id if isinstance(node.func, ast.Name) else None
    function = _build(node.func)
    if not (isinstance(function, type) and issubclass(function, sp.Basic)):
        raise FlexredValueError(f"a call of {ast.dump(node.func)[:80]!r}, which is not a sympy class")
    args = []
    for position, arg in enumerate(node.args):
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            if name not in _STRING_CONSTRUCTORS or position != 0:
                raise FlexredValueError(
                    f"a string argument of {name or 'an applied function'}; only {sorted(_STRING_CONSTRUCTORS)} take one"
                )
            args.append(arg.value)
        else:
            args.append(_build(arg))
    kwargs = {}
    for keyword in node.keywords:
        value = keyword.value
        if keyword.arg is None or not (
            isinstance(value, ast.Constant) and isinstance(value.value, _CONSTANT_KEYWORD_TYPES)
        ):
            raise FlexredValueError(f"a keyword argument of {name} that is not a constant (bool, int, None)")
        kwargs[keyword.arg] = value.value
    return function(*args, **kwargs)


def expression_from_srepr(text: str):
    """The sympy object whose :func:`sympy.srepr` is ``text``, built without ``eval``.

    Parameters
    ----------
    text : str
        ``sympy.srepr`` of an expression, a symbol or a matrix.

    Returns
    -------
    sympy.Basic
        An object ``e`` with ``sympy.srepr(e) == text``.

    Raises
    ------
    FlexredValueError
        Text that is not Python syntax, uses constructs outside the allowed set (see the module
        docstring), or does not print back to itself.
    """
    if not isinstance(text, str):
        raise FlexredValueError(f"an expression must be srepr text (str), got {type(text).__name__}")
    try:
        tree = ast.parse(text, mode="eval")
    except SyntaxError as exc:
        raise FlexredValueError(f"expression text is not valid srepr syntax ({exc.msg})") from None
    try:
        value = _build(tree.body)
    except FlexredValueError as exc:
        raise FlexredValueError(f"expression text {text[:60]!r}...: {exc}") from None
    except (TypeError, ValueError, AttributeError, sp.SympifyError) as exc:
        raise FlexredValueError(
            f"expression text {text[:60]!r}... cannot be built: {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(value, sp.Basic) or sp.srepr(value) != text:
        raise FlexredValueError(f"expression text {text[:60]!r}... does not rebuild to itself")
    return value
