"""Reflow lines over 100 characters in the given Python files, changing as little else as possible.

    python scripts/reflow_long_lines.py FILE.py ...   # then: ruff check FILE.py

What was used to bring the package to ruff's 100-column limit (docs/development.md).

1. Code: format the file with `ruff format --line-length LIMIT`, then keep only the changed
   chunks whose original lines include one over LIMIT.
2. Prose: full-line comments and plain docstring paragraphs with a line over LIMIT are
   re-wrapped at their indentation.
3. Check: the AST (docstring whitespace normalised) is unchanged, else the file is restored.
Prints what is left over LIMIT.
"""

from __future__ import annotations

import ast
import difflib
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

LIMIT = 100
RUFF = shutil.which("ruff") or str(Path(sys.executable).with_name("ruff"))


def _too_long(lines: list[str]) -> bool:
    return any(len(line.rstrip("\n")) > LIMIT for line in lines)


def format_long_statements(text: str, name: str) -> str:
    done = subprocess.run(
        [RUFF, "format", "--line-length", str(LIMIT), "--stdin-filename", name, "-"],
        input=text,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        return text
    original = text.splitlines(keepends=True)
    formatted = done.stdout.splitlines(keepends=True)
    out: list[str] = []
    for tag, i1, i2, j1, j2 in difflib.SequenceMatcher(
        a=original, b=formatted, autojunk=False
    ).get_opcodes():
        chunk = original[i1:i2]
        out += formatted[j1:j2] if tag != "equal" and _too_long(chunk) else chunk
    result = "".join(out)
    try:
        ast.parse(result)
    except SyntaxError:
        print(f"{name}: partial reformat broke the syntax, whole file formatted")
        return done.stdout
    return result


def _docstring_lines(text: str) -> set[int]:
    lines: set[int] = set()
    tree = ast.parse(text)
    for node in ast.walk(tree):
        for field in ("body", "orelse", "finalbody"):
            stmts = getattr(node, field, None)
            if not isinstance(stmts, list):
                continue
            for index, stmt in enumerate(stmts):
                if (
                    isinstance(stmt, ast.Expr)
                    and isinstance(stmt.value, ast.Constant)
                    and isinstance(stmt.value.value, str)
                ):
                    first = index == 0 and isinstance(
                        node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
                    )
                    after_assign = index > 0 and isinstance(
                        stmts[index - 1], (ast.Assign, ast.AnnAssign)
                    )
                    if first or after_assign:
                        lines.update(
                            range(stmt.lineno + 1, stmt.end_lineno + 1)
                        )  # not the opening line
    return lines


PLAIN = re.compile(r"^[A-Za-z0-9(`'\"]")
ENTRY = re.compile(r"^[A-Za-z_`*][\w.*`, ]*(\s*\([^)]*\))?:(\s|$)")


def _string_lines(text: str) -> set[int]:
    import io
    import tokenize

    inside: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(text).readline):
        if tok.type == tokenize.STRING and tok.start[0] != tok.end[0]:
            inside.update(range(tok.start[0], tok.end[0] + 1))
    return inside


def wrap_prose(text: str) -> str:
    lines = text.split("\n")
    inner = _docstring_lines(text)
    in_strings = _string_lines(text)
    out: list[str] = []
    i = 0
    literal = False
    while i < len(lines):
        line = lines[i]
        stripped = line.strip()
        indent = line[: len(line) - len(line.lstrip())]
        number = i + 1
        if number not in inner:
            literal = False
            if len(line) > LIMIT and stripped.startswith("# ") and "noqa" not in stripped \
                    and number not in in_strings:
                # a comment paragraph: this line and following full-line comments at the same indent
                block = [stripped[2:]]
                j = i + 1
                while (
                    j < len(lines)
                    and lines[j].startswith(indent + "# ")
                    and len(lines[j].strip()) > 2
                ):
                    block.append(lines[j].strip()[2:])
                    j += 1
                out += textwrap.wrap(" ".join(block), LIMIT, initial_indent=indent + "# ",
                                     subsequent_indent=indent + "# ", break_long_words=False,
                                     break_on_hyphens=False)
                i = j
                continue
            out.append(line)
            i += 1
            continue
        if stripped.endswith("::"):
            literal = True
            out.append(line)
            i += 1
            continue
        if literal and (not stripped or len(indent) > len(_last_prose_indent(out))):
            out.append(line)
            i += 1
            continue
        literal = False
        # a paragraph: consecutive plain lines at this indent inside the docstring
        j = i
        block = []
        closing = False
        while j < len(lines) and (j + 1) in inner and lines[j].strip() and \
                lines[j][: len(lines[j]) - len(lines[j].lstrip())] == indent and \
                not lines[j].strip().endswith("::"):
            piece = lines[j].strip()
            if piece.endswith('"""'):
                if piece == '"""' or piece.count('"""') > 1:
                    break
                block.append(piece[:-3])
                closing = True
                j += 1
                break
            if '"""' in piece:
                break
            if block and ENTRY.match(piece):
                break  # a new "name: description" entry (Args / Raises / Returns sections)
            if block and block[-1].endswith(":") and ENTRY.match(block[-1] + " x"):
                break
            block.append(piece)
            j += 1
        bullet = ""
        if block and block[0][:2] in ("- ", "* "):
            bullet = block[0][:2]
            rest_ok = all(b[:2] not in ("- ", "* ") for b in block[1:])
        else:
            rest_ok = True
        if block and len(line) > LIMIT and rest_ok and all("  " not in b for b in block) \
                and all(not b.startswith(("- ", "* ", ">>>", "|", ".. ")) for b in block[1:]) \
                and (bullet or PLAIN.match(block[0])):
            words = " ".join(block)
            if bullet:
                words = words[2:]
                wrapped = textwrap.wrap(words, LIMIT - len(indent) - 2, break_long_words=False,
                                        break_on_hyphens=False)
                out += [indent + bullet + wrapped[0]] + [indent + "  " + w for w in wrapped[1:]]
            elif ENTRY.match(block[0]) and not block[0].endswith(":"):
                wrapped = textwrap.wrap(words, LIMIT - len(indent) - 4, break_long_words=False,
                                        break_on_hyphens=False)
                wrapped = textwrap.wrap(words, LIMIT - len(indent), break_long_words=False,
                                        break_on_hyphens=False, subsequent_indent="    ")
                out += [indent + w for w in wrapped]
            else:
                out += [
                    indent + w
                    for w in textwrap.wrap(
                        words, LIMIT - len(indent), break_long_words=False, break_on_hyphens=False
                    )
                ]
            if closing:
                if len(out[-1]) + 3 <= LIMIT:
                    out[-1] += '"""'
                else:
                    out.append(indent + '"""')
            i = j
            continue
        out.append(line)
        i += 1
    return "\n".join(out)


def _last_prose_indent(out: list[str]) -> str:
    for line in reversed(out):
        if line.strip().endswith("::"):
            return line[: len(line) - len(line.lstrip())]
    return ""


def _docstring_spans(text: str) -> list[tuple[int, int]]:
    spans = []
    for node in ast.walk(ast.parse(text)):
        for field in ("body", "orelse", "finalbody"):
            stmts = getattr(node, field, None)
            if not isinstance(stmts, list):
                continue
            for index, stmt in enumerate(stmts):
                if (
                    isinstance(stmt, ast.Expr)
                    and isinstance(stmt.value, ast.Constant)
                    and isinstance(stmt.value.value, str)
                ):
                    first = index == 0 and isinstance(
                        node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
                    )
                    after_assign = index > 0 and isinstance(
                        stmts[index - 1], (ast.Assign, ast.AnnAssign)
                    )
                    if first or after_assign:
                        spans.append((stmt.lineno, stmt.end_lineno))
    return spans


def wrap_docstring_openings(text: str, name: str = "") -> str:
    lines = text.split("\n")
    for start, end in sorted(_docstring_spans(text), reverse=True):
        if start == 1 and name.startswith("scripts/"):
            continue  # the scripts use __doc__.splitlines()[0] as their --help description
        line = lines[start - 1]
        if len(line) <= LIMIT:
            continue
        stripped = line.lstrip()
        indent = line[: len(line) - len(stripped)]
        if not stripped.startswith('"""'):
            continue
        body = stripped[3:]
        single = start == end and body.endswith('"""')
        if single:
            body = body[:-3]
        if "  " in body.strip():
            continue
        # the rest of the first paragraph joins the rewrap
        extra_lines = 0
        if not single:
            k = start  # index of the next line
            while k < end:
                nxt = lines[k]
                piece = nxt.strip()
                nxt_indent = nxt[: len(nxt) - len(nxt.lstrip())]
                if (
                    not piece
                    or nxt_indent != indent
                    or ENTRY.match(piece)
                    or "  " in piece
                    or piece.startswith(("- ", "* ", ">>>", "|", ".. "))
                    or piece.endswith("::")
                ):
                    break
                if piece.endswith('"""'):
                    if piece == '"""' or piece.count('"""') > 1:
                        break
                    body += " " + piece[:-3]
                    extra_lines += 1
                    single = True
                    break
                if '"""' in piece:
                    break
                body += " " + piece
                extra_lines += 1
                k += 1
        words = body.split()
        first_width = LIMIT - len(indent) - 3
        wrapped = textwrap.wrap(
            " ".join(words), first_width, break_long_words=False, break_on_hyphens=False
        )
        head = wrapped[0]
        rest = textwrap.wrap(" ".join(" ".join(words)[len(head):].split()), LIMIT - len(indent),
                             break_long_words=False, break_on_hyphens=False)
        new = [indent + '"""' + head] + [indent + r for r in rest]
        if single:
            if len(new[-1]) + 3 <= LIMIT:
                new[-1] += '"""'
            else:
                new.append(indent + '"""')
        lines[start - 1:start + extra_lines] = new
    return "\n".join(lines)


def _split_point(body: str, width: int, is_f: bool) -> int | None:
    """Index after a space in ``body`` at most ``width`` long, outside f-string braces."""
    depth = 0
    best = None
    k = 0
    while k < len(body) and k < width:
        c = body[k]
        if is_f and c in "{}":
            if k + 1 < len(body) and body[k + 1] == c and depth == 0:
                k += 2
                continue
            depth += 1 if c == "{" else -1
        elif c == "\\":
            k += 2
            continue
        elif c == " " and depth == 0 and k > 10:
            best = k + 1
        k += 1
    return best


def split_long_strings(text: str) -> str:
    import io
    import tokenize

    for _ in range(4):
        lines = text.split("\n")
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
        depth = 0
        changed = False
        for tok in tokens:
            if tok.type == tokenize.OP and tok.string in "([{":
                depth += 1
            elif tok.type == tokenize.OP and tok.string in ")]}":
                depth -= 1
            if tok.type != tokenize.STRING or tok.start[0] != tok.end[0] or depth == 0:
                continue
            row, col = tok.start
            line = lines[row - 1]
            trailing = line[tok.end[1] :]
            if len(line) <= LIMIT or (
                tok.end[1] <= LIMIT and not re.fullmatch(r"[\s,)\]}]*", trailing)
            ):
                continue
            match = re.match(r"^([rRfFbBuU]{0,2})('|\")", tok.string)
            if match is None or tok.string.startswith(match[0] * 3):
                continue
            prefix, quote = match[1], match[2]
            body = tok.string[len(prefix) + 1:-1]
            room = LIMIT - col - len(prefix) - 2
            cut = _split_point(body, room, "f" in prefix.lower())
            if cut is None or cut >= len(body):
                continue
            first, second = body[:cut], body[cut:]
            second_prefix = (
                prefix
                if ("f" in prefix.lower() and "{" in second)
                or "r" in prefix.lower()
                or "b" in prefix.lower()
                else prefix.replace("f", "").replace("F", "")
            )
            first_prefix = (
                prefix
                if ("f" in prefix.lower() and "{" in first)
                or "r" in prefix.lower()
                or "b" in prefix.lower()
                else prefix.replace("f", "").replace("F", "")
            )
            if (
                "f" in prefix.lower()
                and ("{{" in first or "}}" in first)
                and "{" not in first.replace("{{", "")
            ):
                first_prefix = prefix
            if "f" in prefix.lower() and ("{{" in second or "}}" in second):
                second_prefix = prefix
            new_line = (
                line[:col]
                + first_prefix
                + quote
                + first
                + quote
                + "\n"
                + " " * col
                + second_prefix
                + quote
                + second
                + quote
                + line[tok.end[1] :]
            )
            lines[row - 1] = new_line
            text = "\n".join(lines)
            changed = True
            break
        if not changed:
            break
    return text


class _Normalise(ast.NodeTransformer):
    def visit_Constant(self, node: ast.Constant) -> ast.Constant:
        if isinstance(node.value, str):
            return ast.Constant(" ".join(node.value.split()))
        return node


def _shape(text: str) -> str:
    return ast.dump(_Normalise().visit(ast.parse(text)), include_attributes=False)


def main() -> None:
    for name in sys.argv[1:]:
        path = Path(name)
        before = path.read_text()
        after = wrap_prose(format_long_statements(before, name))
        after = wrap_docstring_openings(after, name)
        for _ in range(20):
            again = split_long_strings(after)
            if again == after:
                break
            after = again
        try:
            same = _shape(after) == _shape(before)
        except SyntaxError:
            same = False
        if not same:
            print(f"{name}: AST changed, left as it was")
            continue
        path.write_text(after)
        left = [i for i, line in enumerate(after.split("\n"), start=1) if len(line) > LIMIT]
        print(
            f"{name}: {sum(len(x) > LIMIT for x in before.split(chr(10)))} -> {len(left)} over "
            f"{LIMIT} {left[:10]}"
        )


if __name__ == "__main__":
    main()
