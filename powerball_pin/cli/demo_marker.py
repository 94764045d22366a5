"""The mark ``powerball demo`` leaves in its output directory, so that a second run may replace it.

The one output policy (:mod:`powerball_pin.atomic_output`) refuses a non-empty output directory
without ``--force``. ``powerball demo`` is the first command a user runs, usually twice, so it
recognises a directory it wrote itself and replaces it (saying so). Recognised means: the
directory holds the marker file :data:`MARKER_NAME`, a JSON object with ``"written_by":
"powerball demo"`` and the SHA-256 of every file the demo wrote, and the directory holds exactly
those files, unchanged, and nothing else (no added, edited or removed file, no symbolic link).
Anything else keeps the policy: ``--force`` or a new directory.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

MARKER_NAME = ".powerball-demo.json"
WRITTEN_BY = "powerball demo"
MARKER_FORMAT = 1
MAX_MARKER_BYTES = 1 << 20


def _file_digests(directory: Path) -> dict[str, str]:
    """SHA-256 of every regular file under ``directory`` (relative POSIX paths; sub-directories
    as ``name/``), the marker excluded; raises ``ValueError`` at a symbolic link or a special
    file."""
    digests: dict[str, str] = {}
    for root, dirs, files in os.walk(directory):
        for name in dirs + files:
            path = Path(root) / name
            if path.is_symlink():
                raise ValueError(f"{path.relative_to(directory).as_posix()} is a symbolic link")
        for name in dirs:
            digests[(Path(root) / name).relative_to(directory).as_posix() + "/"] = "directory"
        for name in files:
            path = Path(root) / name
            relative = path.relative_to(directory).as_posix()
            if relative == MARKER_NAME:
                continue
            if not path.is_file():
                raise ValueError(f"{relative} is not a regular file")
            digests[relative] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digests


def write_marker(directory: Path) -> None:
    """Mark ``directory`` (complete, still the staging directory) as written by the demo.

    Args:
        directory: the demo's output, every file already written.
    """
    marker = {"written_by": WRITTEN_BY, "format": MARKER_FORMAT,
              "files": _file_digests(directory)}
    (directory / MARKER_NAME).write_text(json.dumps(marker, indent=1, sort_keys=True) + "\n",
                                         encoding="utf-8")


def demo_output_mismatch(directory: Path) -> str | None:
    """Why ``directory`` is not an unchanged output of ``powerball demo``, or None if it is.

    Args:
        directory: an existing, non-empty directory that holds :data:`MARKER_NAME`.

    Returns:
        None when the marker is the demo's and every file it lists is there, unchanged, with
        nothing else beside them; otherwise the first difference found, in a few words.
    """
    marker_path = directory / MARKER_NAME
    if marker_path.is_symlink() or not marker_path.is_file():
        return f"{MARKER_NAME} is not a regular file"
    if marker_path.stat().st_size > MAX_MARKER_BYTES:
        return f"{MARKER_NAME} is larger than {MAX_MARKER_BYTES} bytes"
    try:
        marker = json.loads(marker_path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, ValueError):
        return f"{MARKER_NAME} is not the demo's JSON"
    listed = marker.get("files") if isinstance(marker, dict) else None
    if (
        not isinstance(marker, dict)
        or marker.get("written_by") != WRITTEN_BY
        or marker.get("format") != MARKER_FORMAT
        or not isinstance(listed, dict)
    ):
        return f"{MARKER_NAME} was not written by {WRITTEN_BY}"
    try:
        found = _file_digests(directory)
    except ValueError as error:
        return str(error)
    for name in sorted(set(found) | set(listed)):
        if name not in listed:
            return f"{name} was added"
        if name not in found:
            return f"{name} is missing"
        if found[name] != listed[name]:
            return f"{name} was changed"
    return None
