"""The package's layout, read from the source with ``ast`` (nothing imported):

* no import cycle between flexred modules -- imports inside function bodies count, they are
  imports all the same (package ``__init__`` files, which only re-export lazily, are left out);
* no module imports another module's private name (``from flexred.x import _y``);
* every exception class is defined in :mod:`flexred.errors`;
* no module keeps its own "copy and set writeable False" helper (:func:`flexred.arrays.read_only_copy`).
"""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> import name (pyproject.toml's package-dir mapping)
PACKAGE_ROOTS = {
    "src/flexred": "flexred",
    "models": "flexred.models",
    "codegen": "flexred.codegen",
    "reduction": "flexred.reduction",
}

# Empty since the merge of the parallel branches (issue 15); an entry here would need its reason.
ALLOWED_CYCLES: set = set()
# (importing file, imported module, name)
ALLOWED_PRIVATE_IMPORTS: set = set()
ALLOWED_READ_ONLY_COPIES: set = set()


def package_modules(root: Path = ROOT) -> dict[str, tuple[Path, bool]]:
    """Module name -> (file, is package ``__init__``) for every module of the package."""
    mods = {}
    for folder, package in PACKAGE_ROOTS.items():
        base = root / folder
        for path in sorted(base.rglob("*.py")):
            parts = list(path.relative_to(base).with_suffix("").parts)
            is_init = parts[-1] == "__init__"
            if is_init:
                parts = parts[:-1]
            mods[".".join([package, *parts])] = (path, is_init)
    return mods


def imports_of(module: str, is_init: bool, tree: ast.AST):
    """``(line, imported module or package, name or None)`` of every import statement, anywhere in the file."""
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name, None
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = module.split(".") if is_init else module.split(".")[:-1]
                parts = parts[: len(parts) - (node.level - 1)]
                base = ".".join(parts + ([base] if base else []))
            for alias in node.names:
                yield node.lineno, base, alias.name


def import_graph(mods):
    """Edges module -> imported module (package ``__init__`` files left out) and private-name imports."""
    graph = {m: set() for m in mods}
    private = []
    for mod, (path, is_init) in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for line, base, name in imports_of(mod, is_init, tree):
            target = f"{base}.{name}" if name and f"{base}.{name}" in mods else base
            while target and target not in mods:
                target = target.rpartition(".")[0]
            if not target or target == mod:
                continue
            if not is_init and not mods[target][1]:
                graph[mod].add(target)
            if name and name.startswith("_") and not name.startswith("__") and f"{base}.{name}" not in mods:
                private.append((path.relative_to(ROOT).as_posix(), line, base, name))
    return graph, private


def cycles(graph) -> list[frozenset]:
    """The strongly connected components with more than one module (Tarjan, iterative)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = 0
    for start in graph:
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = set()
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.add(w)
                    if w == v:
                        break
                if len(component) > 1:
                    out.append(frozenset(component))
    return out


@pytest.fixture(scope="module")
def graph_and_private():
    return import_graph(package_modules())


def test_the_scan_sees_the_whole_package():
    mods = package_modules()
    assert {
        "flexred.errors",
        "flexred.models.arm",
        "flexred.codegen.affine",
        "flexred.reduction.reductors.large",
        "flexred.reduction.parametric.rom",
        "flexred.reduction.cli.sweep",
    } <= set(mods)
    assert len(mods) > 100


def test_cycle_finder_finds_function_level_and_long_cycles(tmp_path):
    """The checker itself: a cycle through an import inside a function, and a three-module ring."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [frozenset({"a", "b", "c"})]
    pkg = tmp_path / "models"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "one.py").write_text("from flexred.models.two import f\n")
    (pkg / "two.py").write_text(
        "def f():\n    from flexred.models import one\n    from flexred.models.one import _hidden\n"
    )
    mods = {name: value for name, value in package_modules(tmp_path).items() if name.startswith("flexred.models")}
    global ROOT
    saved, ROOT = ROOT, tmp_path
    try:
        graph, private = import_graph(mods)
    finally:
        ROOT = saved
    assert cycles(graph) == [frozenset({"flexred.models.one", "flexred.models.two"})]
    assert private == [("models/two.py", 3, "flexred.models.one", "_hidden")]


def test_no_import_cycles(graph_and_private):
    graph, _ = graph_and_private
    found = set(cycles(graph))
    unexpected = found - ALLOWED_CYCLES
    assert not unexpected, f"import cycles (function-level imports count): {[sorted(c) for c in unexpected]}"
    stale = ALLOWED_CYCLES - found
    assert not stale, f"allowed cycles that no longer exist (remove them from ALLOWED_CYCLES): {stale}"


def test_no_imports_of_private_names(graph_and_private):
    _, private = graph_and_private
    found = {(path, base, name) for path, _, base, name in private}
    unexpected = sorted(found - ALLOWED_PRIVATE_IMPORTS)
    assert not unexpected, f"imports of another module's private names (make them public or move them): {unexpected}"
    stale = sorted(ALLOWED_PRIVATE_IMPORTS - found)
    assert not stale, f"allowed private imports that no longer exist (remove them): {stale}"


def _exception_classes(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            bases = [ast.unparse(b) for b in node.bases]
            if any(b.endswith(("Error", "Exception", "SweepFailed")) for b in bases):
                yield node.name


def test_every_exception_class_is_defined_in_flexred_errors():
    import flexred.errors as errors

    defined = {}
    for mod, (path, _) in package_modules().items():
        for name in _exception_classes(ast.parse(path.read_text(encoding="utf-8"))):
            defined.setdefault(name, []).append(mod)
    elsewhere = {name: mods for name, mods in defined.items() if mods != ["flexred.errors"]}
    assert not elsewhere, f"exception classes outside flexred.errors (or defined twice): {elsewhere}"
    assert set(defined) == set(errors.__all__)


def test_the_old_names_are_the_same_classes():
    """What users catch keeps working, as the very same classes."""
    import flexred
    import flexred.errors as errors
    import flexred.models.errors as model_errors
    from flexred.codegen.compiler import CompilerUnavailableError
    from flexred.output import OutputBusyError, OutputError
    from flexred.reduction.reductors.large import ModesNotCertifiedError
    from flexred.reduction.parametric.build import ToleranceNotMetError
    from flexred.reduction.sweep.output import SweepBusyError
    from flexred.reduction.sweep.store import DamagedChunkError

    for name in model_errors.__all__:
        assert getattr(model_errors, name) is getattr(errors, name)
    assert flexred.FlexredValueError is errors.FlexredValueError and flexred.IntegrationError is errors.IntegrationError
    assert (
        OutputError,
        OutputBusyError,
        SweepBusyError,
        DamagedChunkError,
        ToleranceNotMetError,
        ModesNotCertifiedError,
        CompilerUnavailableError,
    ) == (
        errors.OutputError,
        errors.OutputBusyError,
        errors.SweepBusyError,
        errors.DamagedChunkError,
        errors.ToleranceNotMetError,
        errors.ModesNotCertifiedError,
        errors.CompilerUnavailableError,
    )


@pytest.mark.parametrize(
    "name, builtin",
    [
        ("FlexredValueError", ValueError),
        ("FlexredTypeError", TypeError),
        ("ParameterError", ValueError),
        ("DimensionError", ValueError),
        ("CacheError", RuntimeError),
        ("CompilerUnavailableError", RuntimeError),
        ("IntegrationError", RuntimeError),
        ("OutputError", OSError),
        ("SweepBusyError", RuntimeError),
        ("DamagedChunkError", RuntimeError),
        ("ToleranceNotMetError", ValueError),
        ("ModesNotCertifiedError", ValueError),
        ("SweepMismatchError", ValueError),
        ("SweepFailed", RuntimeError),
    ],
)
def test_hierarchy(name, builtin):
    import flexred.errors as errors

    cls = getattr(errors, name)
    assert issubclass(cls, errors.FlexredError) and issubclass(cls, builtin)


def _is_read_only_copy_helper(node: ast.FunctionDef) -> bool:
    """A small function whose job is 'copy, set writeable False, return'."""
    body = [s for s in node.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
    if not body or len(body) > 3 or not isinstance(body[-1], ast.Return):
        return False
    text = "\n".join(ast.unparse(s) for s in body)
    return "setflags(write=False)" in text or "writeable = False" in text


def test_one_read_only_copy_helper():
    found = set()
    for mod, (path, _) in package_modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and _is_read_only_copy_helper(node):
                found.add((path.relative_to(ROOT).as_posix(), node.name))
    assert found - ALLOWED_READ_ONLY_COPIES == {("src/flexred/arrays.py", "read_only_copy")}
    assert ALLOWED_READ_ONLY_COPIES <= found, "stale entries in ALLOWED_READ_ONLY_COPIES"


def test_read_only_copy_owns_its_memory():
    from flexred.arrays import read_only_copy

    source = np.arange(6.0).reshape(2, 3).T  # not C-contiguous
    out = read_only_copy(source)
    assert not out.flags.writeable and out.flags.c_contiguous and not np.shares_memory(out, source)
    assert np.array_equal(out, source) and out.dtype == np.float64
    source[0, 0] = 99.0
    assert out[0, 0] == 0.0
    with pytest.raises(ValueError):
        out[0, 0] = 1.0
    assert read_only_copy([1, 2], dtype=np.int64).dtype == np.int64


#: longest function, in lines of code (docstring, blank and comment-only lines not counted)
MAX_FUNCTION_LINES = 80
#: (file, function) -> why it is still longer; each entry must still be too long (else remove it)
ALLOWED_LONG_FUNCTIONS: dict = {}


def function_lengths(path: Path):
    """``(name, first line, lines of code)`` of every function and method in ``path``."""
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines()
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (
                isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)
            ):
                body = body[1:]
            if not body:
                continue
            code = [
                line
                for line in lines[body[0].lineno - 1 : node.end_lineno]
                if line.strip() and not line.strip().startswith("#")
            ]
            yield node.name, node.lineno, len(code)


def test_function_length_counter(tmp_path):
    path = tmp_path / "probe.py"
    path.write_text('def f():\n    """doc\n\n    more doc"""\n    # a comment\n    x = 1\n\n    return x\n')
    assert list(function_lengths(path)) == [("f", 1, 2)]


def test_no_function_longer_than_the_limit():
    files = [path for path, _ in package_modules().values()] + sorted((ROOT / "benchmarks").glob("*.py"))
    found = {}
    for path in files:
        for name, line, count in function_lengths(path):
            if count > MAX_FUNCTION_LINES:
                found[(path.relative_to(ROOT).as_posix(), name)] = (line, count)
    unexpected = {key: value for key, value in found.items() if key not in ALLOWED_LONG_FUNCTIONS}
    assert not unexpected, (
        f"functions longer than {MAX_FUNCTION_LINES} lines of code (split them into helpers): {unexpected}"
    )
    stale = set(ALLOWED_LONG_FUNCTIONS) - set(found)
    assert not stale, f"allowed long functions that are no longer too long (remove them): {stale}"
