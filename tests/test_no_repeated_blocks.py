"""No block of six or more code lines is repeated inside the package (issue 12: one implementation
per concept). Lines are compared stripped; blank lines, comments, docstring quotes, closing brackets
and lines that are only a name (import lists, ``__all__``) do not count toward a block."""

from __future__ import annotations

import re
from collections import defaultdict
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "powerball_pin"
BLOCK = 6
NAME_ONLY = re.compile(r'"?[A-Za-z_][A-Za-z0-9_.]*"?,?')


def _counts(line: str) -> bool:
    return len(line) > 3 and not line.startswith(("#", '"""', ")", "]", "}", "from ", "import ")) \
        and not NAME_ONLY.fullmatch(line)


def repeated_blocks(files: dict[str, list[str]]) -> dict[tuple[str, ...], list[str]]:
    """Windows of BLOCK consecutive counting lines that occur in more than one place."""
    seen: dict[tuple[str, ...], list[str]] = defaultdict(list)
    for name, lines in files.items():
        stripped = [line.strip() for line in lines]
        for start in range(len(stripped) - BLOCK + 1):
            window = tuple(stripped[start:start + BLOCK])
            if all(_counts(line) for line in window):
                seen[window].append(f"{name}:{start + 1}")
    return {window: places for window, places in seen.items() if len(places) > 1}


def test_the_detector_finds_a_copied_block() -> None:
    body = [f"value_{i} = compute({i}) + offset" for i in range(BLOCK)]
    found = repeated_blocks({"a.py": ["def f():", *body], "b.py": ["x = 1", *body, "y = 2"]})
    assert list(found.values()) == [["a.py:2", "b.py:2"]]
    assert repeated_blocks({"a.py": body[:-1], "b.py": body[:-1]}) == {}  # five lines are allowed


def test_no_block_of_six_lines_is_repeated_in_the_package() -> None:
    files = {str(path.relative_to(PACKAGE.parent)): path.read_text().splitlines()
             for path in sorted(PACKAGE.rglob("*.py"))}
    found = repeated_blocks(files)
    report = "\n".join(
        f"{', '.join(places)}:\n    " + "\n    ".join(window) for window, places in found.items()
    )
    assert found == {}, "repeated blocks (move them into one function):\n" + report
