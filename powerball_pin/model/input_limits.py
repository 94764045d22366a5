"""Bounded parsing of untrusted input files: YAML and JSON loading with limits, short excerpts for
messages.

A model file or ``dataset.json`` comes from anywhere, so reading it must cost at
most a small multiple of its size and fail with one line naming the file:

- :func:`decode_text`: bytes to text, UTF-8 with or without a byte-order mark;
  anything else is an :class:`InputLimitError` naming the byte offset.
- :func:`load_yaml`: PyYAML's safe loader (on libyaml's parser when PyYAML has it, about
  5x faster) plus four limits. The *expanded* size of
  the document (every alias counted as a full copy of what it refers to) is at most
  ``max(MIN_NODE_BUDGET, NODES_PER_BYTE * bytes)`` nodes, so an "alias bomb" (1.6 KB
  of nested anchors that would expand to billions of nodes) is refused in time
  linear in the file size; nesting is at most :data:`MAX_DEPTH` levels (no
  ``RecursionError``); duplicate keys in one mapping are an error (YAML says keys are
  unique; PyYAML silently keeps the last one); files over :data:`MAX_BYTES` are refused.
- :func:`load_json`: ``json.loads`` with the same size and depth limits and without
  the non-standard ``NaN`` / ``Infinity`` literals.
- :func:`read_document`: a YAML or JSON file read through the one bounded opener
  (:func:`powerball_pin.input_files.open_input`: regular files only, at most
  :data:`MAX_BYTES` counted while reading), decoded and parsed as above.
- :func:`excerpt`: a bounded ``repr`` (at most :data:`EXCERPT_CHARS` characters, at
  most a few items per level), for error messages about values of any size.
"""

from __future__ import annotations

import json
import reprlib
from typing import Any

import yaml
from yaml.composer import Composer
from yaml.constructor import SafeConstructor
from yaml.resolver import Resolver

from ..errors import PowerballError
from ..input_files import DOCUMENT_BYTES, read_input

MAX_BYTES = DOCUMENT_BYTES
"""Largest input file read (64 MiB): far beyond any model file or dataset.json."""
MAX_DEPTH = 64
"""Deepest nesting of lists / mappings accepted (a model file needs 4)."""
MIN_NODE_BUDGET = 100_000
NODES_PER_BYTE = 4
"""Expanded YAML node budget: ``max(MIN_NODE_BUDGET, NODES_PER_BYTE * bytes)`` (a node takes at
least 1 byte)."""
EXCERPT_CHARS = 80

_repr = reprlib.Repr()
_repr.maxlevel = 3
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 4
_repr.maxstring = _repr.maxother = 40
_repr.maxlong = 24


class InputLimitError(PowerballError, ValueError):
    """Input rejected by a limit or a syntax error.

    Args:
        where: the place, e.g. ``line 3`` or ``file``.
        problem: what is wrong, one line.
    """

    def __init__(self, where: str, problem: str):
        self.where, self.problem = where, problem
        super().__init__(f"{where}: {problem}")


def excerpt(value: Any, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters, costing O(limit) for any value.

    Args:
        value: anything (a hostile ``__repr__`` gives ``<type name>``).
        limit: the longest result, characters.

    Returns:
        The excerpt, ending in ``...`` when cut.
    """
    try:
        text = _repr.repr(value)
    except Exception:  # a hostile __repr__ must not replace the real error
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


def decode_text(data: bytes) -> str:
    """UTF-8 text of a file's bytes (a leading byte-order mark is dropped).

    Args:
        data: the bytes.

    Returns:
        The text.

    Raises:
        InputLimitError: more than :data:`MAX_BYTES`, or not UTF-8 (the line is named).
    """
    if len(data) > MAX_BYTES:
        raise InputLimitError("file", f"is {len(data)} bytes, more than the {MAX_BYTES} accepted")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        line = data[: error.start].count(b"\n") + 1
        raise InputLimitError(
            f"line {line}",
            f"not UTF-8 text (byte 0x{data[error.start]:02X} at offset "
            f"{error.start}); save the file as UTF-8",
        ) from None


if getattr(yaml, "__with_libyaml__", False):
    from yaml._yaml import (
        CParser as _EventParser,
    )  # libyaml's scanner and parser: the same events, ~5x faster

    class _SafeBase(Composer, _EventParser, SafeConstructor, Resolver):  # type: ignore[misc]
        """libyaml events, composed and constructed in Python (so the limits below see every node).
        """

        def __init__(self, stream: str):
            _EventParser.__init__(self, stream)
            Composer.__init__(self)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
else:  # pragma: no cover - PyYAML without libyaml
    _SafeBase = yaml.SafeLoader  # type: ignore[misc, assignment]


class _LimitedLoader(_SafeBase):
    """Safe loader that counts expanded nodes, bounds the depth and refuses duplicate keys."""

    def __init__(self, stream: str, budget: int):
        super().__init__(stream)
        self.budget = budget
        self.depth = 0
        self.sizes: dict[
            int, int
        ] = {}  # id(node) -> expanded size; every node stays alive in the tree

    def _refuse(self, mark: Any, problem: str) -> InputLimitError:
        where = f"line {mark.line + 1}" if mark is not None else "file"
        return InputLimitError(where, problem)

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            return super().compose_node(parent, index)  # its size is already known
        self.depth += 1
        if self.depth > MAX_DEPTH:
            raise self._refuse(
                self.peek_event().start_mark, f"nested more than {MAX_DEPTH} levels deep"
            )
        try:
            node = super().compose_node(parent, index)
        finally:
            self.depth -= 1
        if isinstance(node, yaml.SequenceNode):
            size = 1 + sum(self.sizes.get(id(child), 1) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            size = 1 + sum(
                self.sizes.get(id(k), 1) + self.sizes.get(id(v), 1) for k, v in node.value
            )
        else:
            size = 1
        self.sizes[id(node)] = size
        if size > self.budget:
            raise self._refuse(
                node.start_mark,
                f"expands to more than {self.budget} values through anchors and "
                "aliases (&name / *name); write the values out or use fewer aliases",
            )
        return node

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: set[Any] = set()
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    duplicate = key in seen
                    seen.add(key)
                except TypeError:
                    continue  # unhashable: the base class reports it
                if duplicate:
                    raise self._refuse(
                        key_node.start_mark,
                        f"duplicate key {excerpt(key)} (each key may appear once per mapping)",
                    )
        return super().construct_mapping(node, deep)


def load_yaml(text: str) -> Any:
    """Parse YAML text under the limits of the module docstring.

    Args:
        text: the YAML text.

    Returns:
        The parsed value (None for an empty document).

    Raises:
        InputLimitError: over :data:`MAX_BYTES`, over the expanded node budget (aliases count
            in full), a duplicate key, nested deeper than :data:`MAX_DEPTH`, or not valid YAML.
    """
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_BYTES:
        raise InputLimitError("file", f"is {size} bytes, more than the {MAX_BYTES} accepted")
    loader = None
    try:
        loader = _LimitedLoader(
            text, max(MIN_NODE_BUDGET, NODES_PER_BYTE * size)
        )  # checks the characters
        return loader.get_single_data()
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        where = f"line {mark.line + 1}" if mark is not None else "file"
        problem = getattr(error, "problem", None) or getattr(error, "reason", None) or str(error)
        raise InputLimitError(where, f"not valid YAML ({excerpt(problem, 120)})") from None
    except RecursionError:
        raise InputLimitError("file", "nested too deeply") from None
    finally:
        if loader is not None:
            loader.dispose()


def _no_constant(name: str) -> Any:
    raise ValueError(f"{name} is not a JSON number")


def load_json(text: str) -> Any:
    """Strict JSON (no NaN / Infinity) under the size and depth limits.

    Args:
        text: the JSON text.

    Returns:
        The parsed value.

    Raises:
        InputLimitError: too large, nested more than :data:`MAX_DEPTH`, a NaN or infinity, or
            not valid JSON.
    """
    if len(text) > MAX_BYTES:
        raise InputLimitError(
            "file", f"is {len(text)} characters, more than the {MAX_BYTES} accepted"
        )
    depth = deepest = 0
    in_string = escaped = False
    for char in text:  # bracket depth outside strings, before json's recursive parser sees it
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
            if deepest > MAX_DEPTH:
                raise InputLimitError("file", f"nested more than {MAX_DEPTH} levels deep")
        elif char in "]}":
            depth -= 1
    try:
        return json.loads(text, parse_constant=_no_constant)
    except json.JSONDecodeError as error:
        raise InputLimitError(f"line {error.lineno}", f"invalid JSON ({error.msg})") from None
    except ValueError as error:
        raise InputLimitError("file", f"invalid JSON ({excerpt(str(error), 120)})") from None
    except RecursionError:
        raise InputLimitError("file", "nested too deeply") from None


def read_document(path: Any, kind: str = "auto") -> Any:
    """Read, decode and parse a YAML or JSON document under every limit of this module.

    Args:
        path: the file; read through :func:`powerball_pin.input_files.read_input` (regular files
            only, at most :data:`MAX_BYTES` counted while reading).
        kind: "json", "yaml", or "auto" (JSON for a ``.json`` name, else YAML; JSON is YAML's
            subset, but the strict JSON parser refuses ``NaN`` and reports JSON errors).

    Returns:
        The parsed value.

    Raises:
        InputFileError: not a regular file, unreadable, or over the budget (names the file).
        InputLimitError: not UTF-8, over a parsing limit, or not valid (``where`` names the line;
            the caller adds the file name).
    """
    if kind == "auto":
        kind = "json" if str(path).lower().endswith(".json") else "yaml"
    text = decode_text(read_input(path, MAX_BYTES))
    return load_json(text) if kind == "json" else load_yaml(text)
