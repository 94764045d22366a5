"""The public API of the finished packages has pink-style docstrings (issue 12, item 6).

Every module of the packages in :data:`DOCUMENTED_PACKAGES` is parsed with :mod:`ast` (nothing is
imported). Its public API is every top-level function and class whose name does not start with
``_`` (so every name of an ``__all__`` or the docs, in the module that defines it), and every
public method and property of a public class. For each:

* there is a docstring;
* a function or method that takes arguments (besides ``self`` / ``cls``) has an ``Args:``
  section, and every argument it names in its signature appears there as ``name:`` (``*args`` /
  ``**kwargs`` as ``args:`` / ``kwargs:``; ``*name:`` is accepted too);
* one that returns a value (a return annotation other than ``None`` / ``NoReturn``, or without
  annotation a ``return`` with a value) has a ``Returns:`` (or, for a generator, ``Yields:``)
  section;
* a class whose ``__init__`` takes arguments documents them in an ``Args:`` section of the class
  or of ``__init__`` (pink's style puts them on the class).

Properties need only a docstring (they read as attributes). Dunder methods other than
``__init__``, ``@overload`` stubs and functions nested in functions are not public API.
Add a package to :data:`DOCUMENTED_PACKAGES` when its docstrings are done, or a single module to
:data:`DOCUMENTED_MODULES` while the rest of its package is still being written.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "powerball_pin"

DOCUMENTED_PACKAGES: tuple[str, ...] = (
    "model", "motion", "export", "can", "visualization", "calibration", "measurement", "ik",
    "planning",
    "service",
)
"""Subpackages whose public API is held to the rules above; extend it as packages are finished
(every subpackage of the Python API is in now). ``cli`` is left out on purpose: it is the
command layer (documented by ``powerball --help``), not a Python API."""

DOCUMENTED_MODULES: tuple[str, ...] = ()
"""Single modules (paths under ``powerball_pin/``) held to the rules before their whole package
is (empty now: every package is listed)."""

FunctionNode = ast.FunctionDef | ast.AsyncFunctionDef
_SECTION = re.compile(r"^\s*(Args|Arguments|Returns|Yields|Raises|Attributes|Example|Examples|"
                      r"Note|Notes):\s*$")


def _modules() -> list[Path]:
    paths = {path for package in DOCUMENTED_PACKAGES for path in (PACKAGE / package).rglob("*.py")}
    paths.update(PACKAGE / module for module in DOCUMENTED_MODULES)
    return sorted(paths)


def _decorator_names(node: FunctionNode) -> set[str]:
    names = set()
    for decorator in node.decorator_list:
        target = decorator.func if isinstance(decorator, ast.Call) else decorator
        if isinstance(target, ast.Name):
            names.add(target.id)
        elif isinstance(target, ast.Attribute):
            names.add(target.attr)
    return names


def _sections(docstring: str) -> dict[str, str]:
    """Section name -> its indented body (the lines under ``Args:`` ...)."""
    sections: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in docstring.splitlines():
        match = _SECTION.match(line)
        if match:
            current = sections.setdefault(match[1].replace("Arguments", "Args"), [])
        elif current is not None:
            current.append(line)
    return {name: "\n".join(lines) for name, lines in sections.items()}


def _arguments(node: FunctionNode, is_method: bool) -> list[str]:
    arguments = node.args
    names = [a.arg for a in (*arguments.posonlyargs, *arguments.args, *arguments.kwonlyargs)]
    if is_method and names and names[0] in ("self", "cls") and "staticmethod" not in (
        _decorator_names(node)
    ):
        names = names[1:]
    names += [a.arg for a in (arguments.vararg, arguments.kwarg) if a is not None]
    return names


def _own_nodes(node: FunctionNode) -> list[ast.AST]:
    """The nodes of a function body, not descending into nested functions, classes, lambdas."""
    found: list[ast.AST] = []
    stack: list[ast.AST] = list(node.body)
    while stack:
        child = stack.pop()
        found.append(child)
        if not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef,
                                  ast.Lambda)):
            stack.extend(ast.iter_child_nodes(child))
    return found


def _returns_value(node: FunctionNode) -> bool:
    annotation = node.returns
    if annotation is not None:
        text = ast.unparse(annotation).strip("'\"")
        return text not in ("None", "NoReturn", "Never", "typing.NoReturn")
    return any(
        isinstance(child, ast.Return) and child.value is not None
        and not (isinstance(child.value, ast.Constant) and child.value.value is None)
        for child in _own_nodes(node)
    )


def _is_generator(node: FunctionNode) -> bool:
    return any(isinstance(child, (ast.Yield, ast.YieldFrom)) for child in _own_nodes(node))


def _check_function(node: FunctionNode, where: str, is_method: bool) -> list[str]:
    docstring = ast.get_docstring(node)
    if not docstring:
        return [f"{where}: no docstring"]
    problems = []
    sections = _sections(docstring)
    arguments = _arguments(node, is_method)
    if arguments:
        if "Args" not in sections:
            problems.append(f"{where}: takes {', '.join(arguments)} but has no Args: section")
        else:
            body = sections["Args"]
            missing = [
                name for name in arguments
                if not re.search(rf"^\s*\**{re.escape(name)}\s*(\(.*\))?:", body, re.MULTILINE)
            ]
            if missing:
                problems.append(f"{where}: Args: does not describe {', '.join(missing)}")
    if _returns_value(node):
        wanted = "Yields" if _is_generator(node) else "Returns"
        if wanted not in sections and "Returns" not in sections:
            problems.append(f"{where}: returns a value but has no {wanted}: section")
    return problems


def _check_class(node: ast.ClassDef, where: str) -> list[str]:
    docstring = ast.get_docstring(node) or ""
    problems = [] if docstring else [f"{where}: no docstring"]
    for child in node.body:
        if not isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        decorators = _decorator_names(child)
        name = f"{where}.{child.name}"
        if "overload" in decorators or "setter" in decorators or "deleter" in decorators:
            continue
        if child.name == "__init__":
            arguments = _arguments(child, is_method=True)
            init_doc = ast.get_docstring(child) or ""
            if arguments and "Args" not in _sections(docstring) and "Args" not in _sections(
                init_doc
            ):
                problems.append(f"{where}: __init__ takes {', '.join(arguments)} but neither the "
                                "class nor __init__ has an Args: section")
            continue
        if child.name.startswith("_"):
            continue
        if decorators & {"property", "cached_property", "lazy_field"}:  # lazy_field: ik/result
            if not ast.get_docstring(child):
                problems.append(f"{name}: property without a docstring")
            continue
        problems += _check_function(child, name, is_method=True)
    return problems


def problems_of(path: Path) -> list[str]:
    """Every docstring problem of one module's public API, one line each."""
    tree = ast.parse(path.read_text(), filename=str(path))
    module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
    problems = []
    for node in tree.body:
        if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            continue
        if node.name.startswith("_"):
            continue
        where = f"{module}.{node.name}"
        if isinstance(node, ast.ClassDef):
            problems += _check_class(node, where)
        elif "overload" not in _decorator_names(node):
            problems += _check_function(node, where, is_method=False)
    return problems


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_public_api_has_pink_style_docstrings(path):
    problems = problems_of(path)
    assert not problems, "\n".join(problems)


def test_the_checker_finds_what_it_must():
    """The rules catch a missing section, an undocumented argument and a missing Returns."""
    source = '''
def good(length: float, *, scale: int = 1) -> float:
    """Scaled.

    Args:
        length: metres.
        scale: factor.

    Returns:
        Metres.
    """
    return length * scale

def no_args(length):
    """Text only."""

def missing_one(a, b):
    """Text.

    Args:
        a: one.
    """

def no_returns(a) -> int:
    """Text.

    Args:
        a: one.
    """
    return a

def none_returns(a) -> None:
    """Text.

    Args:
        a: one.
    """

class Thing:
    """A thing."""

    def __init__(self, size):
        self.size = size

    @property
    def area(self) -> float:
        return 1.0

    def grow(self) -> None:
        """Grow in place."""
'''
    tree = ast.parse(source)
    problems: list[str] = []
    for node in tree.body:
        where = node.name
        if isinstance(node, ast.ClassDef):
            problems += _check_class(node, where)
        else:
            problems += _check_function(node, where, is_method=False)
    assert problems == [
        "no_args: takes length but has no Args: section",
        "missing_one: Args: does not describe b",
        "no_returns: returns a value but has no Returns: section",
        "Thing: __init__ takes size but neither the class nor __init__ has an Args: section",
        "Thing.area: property without a docstring",
    ]


def test_documented_packages_exist():
    for package in DOCUMENTED_PACKAGES:
        assert (PACKAGE / package / "__init__.py").is_file(), package


def test_documented_modules_exist():
    for module in DOCUMENTED_MODULES:
        assert (PACKAGE / module).is_file(), module
