"""Every thesis citation in the code and docs ("eq. 6.11", "Table 4.3", "section 6.1", ...)
has an entry under the same number in docs/method.md (the thesis is not in the repository)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
METHOD = ROOT / "docs" / "method.md"
SOURCES = sorted(
    {
        *ROOT.glob("powerball_pin/**/*.py"),
        *ROOT.glob("powerball_pin/**/*.yaml"),
        *ROOT.glob("docs/*.md"),
        ROOT / "README.md",
        *ROOT.glob("tests/*.py"),
        *ROOT.glob("scripts/*.py"),
    }
    - {METHOD, Path(__file__)}
)

NUMBER = r"\(?(\d+)\.(\d+)\)?"
RANGE = rf"{NUMBER}(?:\s*(?:-|–|to)\s*{NUMBER})?"
PATTERNS = {
    "eq": re.compile(rf"\b(?:eqs?\.|equations?)\s*{RANGE}", re.IGNORECASE),
    "table": re.compile(rf"\btables?\s+{RANGE}", re.IGNORECASE),
    "figure": re.compile(rf"\b(?:figs?\.|figures?)\s*{RANGE}", re.IGNORECASE),
}
SECTION = re.compile(r"\b(?:sections?|chapters?)\s+(\d+)(?:\.(\d+))?\b", re.IGNORECASE)
APPENDIX = re.compile(r"\b(?i:appendix|appendices)\s+([A-D])\b")


def _expand(match: re.Match[str]) -> list[tuple[int, int]]:
    chapter, first = int(match[1]), int(match[2])
    if match[3] is None:
        return [(chapter, first)]
    assert int(match[3]) == chapter, f"range across chapters: {match[0]!r}"
    return [(chapter, minor) for minor in range(first, int(match[4]) + 1)]


def _citations() -> dict[str, dict[str, set[str]]]:
    """kind -> cited key -> files citing it."""
    found: dict[str, dict[str, set[str]]] = {
        kind: {} for kind in (*PATTERNS, "section", "appendix")
    }
    for path in SOURCES:
        text = path.read_text()
        where = str(path.relative_to(ROOT))
        for kind, pattern in PATTERNS.items():
            for match in pattern.finditer(text):
                for chapter, minor in _expand(match):
                    found[kind].setdefault(f"{chapter}.{minor}", set()).add(where)
        for match in SECTION.finditer(text):
            key = match[1] if match[2] is None else f"{match[1]}.{match[2]}"
            found["section"].setdefault(key, set()).add(where)
        for match in APPENDIX.finditer(text):
            found["appendix"].setdefault(match[1], set()).add(where)
    return found


def _documented() -> dict[str, set[str]]:
    text = METHOD.read_text()
    documented: dict[str, set[str]] = {
        "eq": set(),
        "table": set(),
        "figure": set(),
        "section": set(),
        "appendix": set(),
    }
    for match in re.finditer(
        r"\*\*\((\d+)\.(\d+)\)(?:-\((\d+)\.(\d+)\))?\*\*", text
    ):  # **(6.2)** or **(6.2)-(6.4)**
        documented["eq"].update(f"{c}.{m}" for c, m in _expand(match))
    for kind, word in (("table", "Tables?"), ("figure", "Figures?")):
        for match in re.finditer(rf"\*\*{word} (\d+)\.(\d+)(?:-(\d+)\.(\d+))?\*\*", text):
            documented[kind].update(f"{c}.{m}" for c, m in _expand(match))
    for line in text.splitlines():
        if heading := re.match(r"#{2,3} (?:Chapter (\d+)|(\d+)\.(\d+) )", line):
            documented["section"].add(heading[1] or f"{heading[2]}.{heading[3]}")
    documented["appendix"].update(re.findall(r"\*\*Appendix ([A-D])\*\*", text))
    return documented


def test_the_scanner_finds_citations() -> None:
    found = _citations()
    assert {"4.1", "5.1", "6.11", "6.12", "6.14"} <= set(
        found["eq"]
    )  # 6.14 from the range "eq. 6.13-6.15"
    assert "4.3" in found["table"] and "6.1" in found["section"] and "A" in found["appendix"]
    assert {"4.1", "4.9", "6.23"} <= _documented()["eq"]


def test_every_citation_resolves_in_method_md() -> None:
    documented = _documented()
    missing = [f"{kind} {key} (cited in {', '.join(sorted(files))})"
               for kind, cited in _citations().items() for key, files in sorted(cited.items())
               if key not in documented[kind]]
    assert missing == [], "add these to docs/method.md:\n" + "\n".join(missing)
