"""No function of the package is longer than a screen (issue 31), compiled kernels excepted.

Every function and method is measured with :mod:`ast` from its ``def`` line to its last line,
docstring included. Compiled kernels are exempt (the compiler sees one body at a time, so a kernel
may keep its stages inline): functions decorated with :func:`powerball_pin.compiled.kernel`, and
functions another module compiles by calling ``kernel(f)`` on them (``ik/nominal_kernel.py``
compiles ``ik/nominal_equations.pose_branches`` that way).
"""

from __future__ import annotations

import ast
from pathlib import Path

SOURCE = Path(__file__).resolve().parent.parent / "powerball_pin"
MAX_FUNCTION_LINES = 100
"""Issue 31: "no function over 100 lines outside compiled kernels"."""


def _is_kernel_decorated(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    return any(
        (isinstance(d, ast.Name) and d.id == "kernel")
        or (isinstance(d, ast.Attribute) and d.attr == "kernel")
        for d in node.decorator_list
    )


def _compiled_by_call(source: Path) -> set[tuple[str, str]]:
    """(module stem, function) of every ``kernel(name)`` call whose name is imported as
    ``from .module import function as name`` (or without ``as``)."""
    compiled = set()
    for path in source.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        aliases = {alias.asname or alias.name: ((node.module or "").rpartition(".")[2], alias.name)
                   for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
                   for alias in node.names}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)
                    and node.func.id == "kernel" and node.args
                    and isinstance(node.args[0], ast.Name) and node.args[0].id in aliases):
                compiled.add(aliases[node.args[0].id])
    return compiled


def long_functions(source: Path, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``path:function (N lines)`` for every function under ``source`` longer than ``limit``."""
    compiled = _compiled_by_call(source)
    found = []
    for path in sorted(source.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if not isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            lines = (node.end_lineno or node.lineno) - node.lineno + 1
            if (lines > limit and not _is_kernel_decorated(node)
                    and (path.stem, node.name) not in compiled):
                found.append(f"{path.relative_to(source)}:{node.name} ({lines} lines)")
    return found


def test_no_function_is_longer_than_the_ceiling() -> None:
    too_long = long_functions(SOURCE)
    assert too_long == [], f"split at its stages (limit {MAX_FUNCTION_LINES} lines): {too_long}"


def test_the_function_ceiling_is_measured_on_real_functions(tmp_path: Path) -> None:
    """Guards the check above: one line over the ceiling counts, a method too; a decorated
    kernel and a function compiled by ``kernel(f)`` elsewhere do not."""
    body = "".join("    x = 1\n" for _ in range(MAX_FUNCTION_LINES))
    method = "".join("        x = 1\n" for _ in range(MAX_FUNCTION_LINES))
    (tmp_path / "m.py").write_text(
        f"def too_long():\n{body}\n\n@kernel\ndef compiled():\n{body}\n\n"
        f"class C:\n    def method(self):\n{method}\n\ndef short():\n    pass\n\n\n"
        f"def equations():\n{body}\n"
    )
    (tmp_path / "k.py").write_text("from .m import equations as _e\nfast = kernel(_e)\n")
    assert long_functions(tmp_path) == [
        f"m.py:too_long ({MAX_FUNCTION_LINES + 1} lines)",
        f"m.py:method ({MAX_FUNCTION_LINES + 1} lines)",
    ]
    assert ("nominal_equations", "pose_branches") in _compiled_by_call(SOURCE)
    assert len(list(SOURCE.rglob("*.py"))) > 100
