"""The import graph of ``powerball_pin`` follows the layers of docs/architecture.md.

Every module is parsed with :mod:`ast` (nothing is imported or executed); each
``import`` / ``from ... import`` statement, at module level or inside a function,
is an edge, except those under ``if TYPE_CHECKING:`` (annotations only). Checks:

* no subpackage imports one on its own layer or above it (the table below,
  bottom up: model -> motion, ik, export -> measurement -> calibration, can ->
  visualization -> cli; the package ``__init__`` and ``data`` at the bottom);
* no cycle between modules, and none between subpackages;
* every subpackage is in the table and named in docs/architecture.md;
* no module is longer than :data:`MAX_MODULE_LINES`.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "powerball_pin"
SOURCE = ROOT / PACKAGE
ROOT_GROUP = "(root)"  # powerball_pin/__init__.py and other top-level modules
LAYERS: dict[str, int] = {
    ROOT_GROUP: 0,
    "data": 0,
    "model": 1,
    "motion": 2,
    "ik": 2,
    "export": 2,
    "measurement": 3,
    "calibration": 4,
    "can": 4,
    "planning": 5,
    "visualization": 5,
    "service": 6,
    "cli": 7,
}
ENTRY_POINTS = {f"{PACKAGE}.__main__": "cli"}  # `python -m powerball_pin` is the CLI


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES: dict[str, Path] = {_module_name(p): p for p in sorted(SOURCE.rglob("*.py"))}


def _is_package(module: str) -> bool:
    return MODULES[module].name == "__init__.py"


def _is_type_checking_block(node: ast.AST) -> bool:
    test = node.test if isinstance(node, ast.If) else None
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _resolve_from(module: str, node: ast.ImportFrom) -> str:
    """The absolute module name a ``from X import ...`` in ``module`` reads from."""
    if not node.level:
        return node.module or ""
    package = module if _is_package(module) else module.rpartition(".")[0]
    parts = package.split(".")
    return ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))


def _imports(module: str, type_checking: bool = False) -> set[str]:
    """Modules of this package that ``module`` imports (resolved, relative imports included);
    with ``type_checking``, the imports under ``if TYPE_CHECKING:`` count too."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if _is_type_checking_block(node) and not type_checking:
            for child in node.orelse:  # the else branch runs
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _resolve_from(module, node)
            found.add(base)
            found.update(
                f"{base}.{alias.name}" for alias in node.names
            )  # `from . import submodule`
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    return {name for name in found if name in MODULES and name != module}


GRAPH: dict[str, set[str]] = {module: _imports(module) for module in MODULES}
TYPED_GRAPH: dict[str, set[str]] = {module: _imports(module, True) for module in MODULES}
"""GRAPH plus the edges under ``if TYPE_CHECKING:``: a circle hidden there is still a circle."""


def _group(module: str) -> str:
    if module in ENTRY_POINTS:
        return ENTRY_POINTS[module]
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and not _is_package(module)):
        return ROOT_GROUP
    return parts[1]


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` as a list of nodes (first == last), or None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for target in sorted(graph.get(node, ())):
            if state.get(target) == 1:
                return [*path[path.index(target):], target]
            if target not in state:
                cycle = visit(target)
                if cycle:
                    return cycle
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node)
            if cycle:
                return cycle
    return None


def test_the_parser_sees_the_imports_it_should() -> None:
    """Guards the checks below against an import resolver that silently finds nothing."""
    assert (
        f"{PACKAGE}.model.robot_model" in GRAPH[f"{PACKAGE}.model.dh_kinematics"]
    )  # relative, module level
    assert f"{PACKAGE}.cli.arguments" in GRAPH[f"{PACKAGE}.cli.model_commands"]
    assert f"{PACKAGE}.can.arm" in GRAPH[f"{PACKAGE}.cli.arm_command"]  # inside a function
    assert f"{PACKAGE}.cli" in GRAPH[f"{PACKAGE}.__main__"]  # `from .cli import main`
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _find_cycle({"a": {"b"}, "b": set()}) is None


def test_every_subpackage_has_a_layer_and_is_documented() -> None:
    groups = {_group(module) for module in MODULES}
    assert groups - set(LAYERS) == set(), (
        "add the new subpackage to LAYERS here and to docs/architecture.md"
    )
    architecture = (ROOT / "docs" / "architecture.md").read_text()
    missing = [name for name in LAYERS if name != ROOT_GROUP and f"`{name}/`" not in architecture]
    assert missing == [], f"docs/architecture.md does not name {missing}"


def test_imports_go_only_downward() -> None:
    violations = []
    for module, targets in GRAPH.items():
        source = _group(module)
        for target in sorted(targets):
            destination = _group(target)
            if destination != source and LAYERS[destination] >= LAYERS[source]:
                violations.append(f"{module} (layer {LAYERS[source]}, {source}) imports {target} "
                                  f"(layer {LAYERS[destination]}, {destination})")
    assert violations == [], "\n".join(violations)


@pytest.mark.parametrize("graph", [GRAPH, TYPED_GRAPH], ids=["run time", "with TYPE_CHECKING"])
def test_no_import_cycle_between_modules(graph: dict[str, set[str]]) -> None:
    """No circle, not even one that only ``if TYPE_CHECKING:`` hides (the root ``__init__``'s
    lazy re-exports are leaves: no module imports the package root)."""
    assert _find_cycle(graph) is None, " -> ".join(_find_cycle(graph) or [])


def test_no_import_cycle_between_subpackages() -> None:
    groups: dict[str, set[str]] = defaultdict(set)
    for module, targets in GRAPH.items():
        groups[_group(module)].update(_group(t) for t in targets if _group(t) != _group(module))
    assert _find_cycle(groups) is None, " -> ".join(_find_cycle(groups) or [])


@pytest.mark.parametrize("core", ["model", "motion", "ik", "export", "measurement", "calibration"])
def test_core_never_imports_can_or_visualization(core: str) -> None:
    offending = [f"{m} imports {t}" for m, targets in GRAPH.items() if _group(m) == core
                 for t in targets if _group(t) in ("can", "visualization", "cli")]
    assert offending == []



def test_no_private_name_imported_across_subpackages() -> None:
    offending = []
    for module, path in MODULES.items():
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            base = _resolve_from(module, node)
            if base in MODULES and _group(base) != _group(module):
                offending += [f"{module} imports {base}.{a.name}" for a in node.names
                              if a.name.startswith("_") and not a.name.startswith("__")]
    assert offending == []


def _external_module_aliases(tree: ast.AST) -> set[str]:
    """Names bound by ``import x`` of modules outside the package (``argparse`` and the like,
    whose underscore names such as ``argparse._SubParsersAction`` are theirs to publish)."""
    return {alias.asname or alias.name.split(".")[0] for node in ast.walk(tree)
            if isinstance(node, ast.Import) for alias in node.names
            if not alias.name.startswith(PACKAGE)}


def _own_names(tree: ast.AST) -> set[str]:
    """Functions, classes and attributes the module defines itself (``other._value`` in a class's
    ``__eq__`` reads its own module's name)."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Attribute) and isinstance(node.ctx, ast.Store):
            names.add(node.attr)
        elif isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
            names.add(node.id)
    return names


def test_no_module_reads_another_modules_underscore_names() -> None:
    """Issue 31: no ``from .x import _name`` and no ``obj._name`` on anything but ``self`` /
    ``cls`` or the module's own names (``ik/batch_solve`` used to call ``IKSolver._closed_form``
    and friends; export and model modules imported each other's helpers)."""
    offending = []
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text())
        external, own = _external_module_aliases(tree), _own_names(tree)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                offending += [f"{module} imports {a.name}" for a in node.names
                              if a.name.startswith("_") and not a.name.startswith("__")]
            elif (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                  and not node.attr.startswith("__") and node.attr not in own
                  and not (isinstance(node.value, ast.Name)
                           and node.value.id in ("self", "cls", *external))):
                offending.append(f"{module}:{node.lineno} reads {ast.unparse(node)}")
    assert offending == []


def test_the_underscore_check_sees_reads(tmp_path: Path) -> None:
    """Guards the check above on a module of its own shape."""
    tree = ast.parse("import argparse\nfrom .x import _y\nargparse._Sub\nthing._private\n")
    assert _external_module_aliases(tree) == {"argparse"}
    reads = [ast.unparse(n) for n in ast.walk(tree) if isinstance(n, ast.Attribute)]
    assert reads == ["argparse._Sub", "thing._private"]


MAX_MODULE_LINES = 550
"""Issue 12 item 2 asks for no module over about 500 lines; this is the hard ceiling (every module
is at or below 500 after the round-2 splits: the margin is for growth, not for today's files)."""


def _line_count(path: Path) -> int:
    return len(path.read_text().splitlines())


def test_no_module_is_longer_than_the_ceiling() -> None:
    too_long = [f"{module}: {_line_count(path)} lines" for module, path in MODULES.items()
                if _line_count(path) > MAX_MODULE_LINES]
    assert too_long == [], f"split along a concept line (limit {MAX_MODULE_LINES}): {too_long}"


def test_the_line_ceiling_is_measured_on_real_files(tmp_path: Path) -> None:
    """Guards the check above: a file one line over the ceiling counts as over."""
    assert len(MODULES) > 100
    long_file = tmp_path / "long.py"
    long_file.write_text("x = 1\n" * (MAX_MODULE_LINES + 1))
    assert _line_count(long_file) == MAX_MODULE_LINES + 1 > MAX_MODULE_LINES
