"""Output that appears complete or not at all, never over its own inputs: one policy for every
writer.

Files (:func:`write_text_atomic`, :func:`write_bytes_atomic`, :func:`atomic_file`):
written to a hidden temporary file in the same directory, flushed to disk and
renamed over the target only when complete (``os.replace``: atomic on POSIX and
Windows). A crash or a full disk leaves the old file (or none) plus, at worst,
a ``.<name>.*.tmp`` file, never a truncated file under the real name. The rename
replaces a symbolic link at the target instead of writing through it.

Directories (:func:`output_directory`), the policy of every command that writes
a directory (``calibrate``, ``simulate``, ``demo``, ``convert``, ``export ros-package``, ``export dh
DIR``):

- an existing non-empty directory is refused unless ``force``, which replaces it
  *whole*: no file of the previous run survives beside the new ones;
- a directory that holds (or is) one of the command's inputs is refused even with
  ``force`` (``calibrate ds -o ds`` would destroy its own dataset);
- missing parent directories are created;
- everything is written into a fresh temporary directory next to the target,
  which is swapped in only when the command succeeded, so a run's outputs appear
  together or not at all; on failure the temporary directory is removed and the
  previous directory is untouched.

Errors are :class:`OutputError` (an ``OSError``) naming the file or directory.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

PathLike = str | os.PathLike[str]


class OutputError(OSError):
    """An output cannot be written where asked (non-empty directory, input in the way, write
    failed)."""


def _resolved(path: PathLike) -> Path:
    return Path(os.path.abspath(os.path.realpath(path)))


def check_not_input(output: PathLike, inputs: Iterable[PathLike | None]) -> None:
    """Refuse ``output`` if it is one of ``inputs`` or (for a directory) contains one of them."""
    target = _resolved(output)
    for item in inputs:
        if item is None:
            continue
        source = _resolved(item)
        if source == target:
            raise OutputError(f"{output}: refusing to overwrite the input {item} with the output")
        if target in source.parents:
            raise OutputError(
                f"{output}: refusing to replace a directory that holds the input {item}"
            )


def _named(error: OSError, path: PathLike) -> OutputError:
    if isinstance(error, OutputError):
        return error
    reason = error.strerror or str(error)
    where = error.filename if error.filename else path
    named = OutputError(f"{where}: writing failed ({reason}); nothing was written under this name")
    named.errno = error.errno
    return named


@contextlib.contextmanager
def atomic_file(path: PathLike, mode: str = "w", inputs: Iterable[PathLike | None] = (),
                encoding: str | None = "utf-8", newline: str | None = None) -> Iterator[IO]:
    """Open a temporary file next to ``path``; on success it replaces ``path``, on any error it is
    removed."""
    target = Path(path)
    check_not_input(target, inputs)
    if target.is_dir():
        raise OutputError(f"{target}: is a directory, expected a file name")
    parent = target.parent if str(target.parent) else Path(".")
    binary = "b" in mode
    try:
        handle_fd, temporary = tempfile.mkstemp(
            prefix=f".{target.name}.", suffix=".tmp", dir=parent
        )
    except OSError as error:
        raise _named(error, target) from error
    try:
        handle_io = (
            os.fdopen(handle_fd, mode)
            if binary
            else os.fdopen(handle_fd, mode, encoding=encoding, newline=newline)
        )
        with handle_io as handle:
            yield handle
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(temporary, 0o666 & ~_umask())
        os.replace(temporary, target)
    except BaseException as error:
        with contextlib.suppress(OSError):
            os.unlink(temporary)
        if isinstance(error, OSError):
            raise _named(error, target) from error
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_text_atomic(path: PathLike, text: str, inputs: Iterable[PathLike | None] = ()) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns ``path`` as a :class:`Path`."""
    with atomic_file(path, "w", inputs) as handle:
        handle.write(text)
    return Path(path)


def write_bytes_atomic(path: PathLike, data: bytes, inputs: Iterable[PathLike | None] = ()) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path`` as a :class:`Path`."""
    with atomic_file(path, "wb", inputs) as handle:
        handle.write(data)
    return Path(path)


def check_output_directory(
    target: PathLike, force: bool = False, inputs: Iterable[PathLike | None] = ()
) -> Path:
    """The checks of :func:`output_directory` alone (run them before any long computation)."""
    target = Path(target)
    if target.is_symlink():
        raise OutputError(f"{target}: output directory is a symbolic link; give the real directory")
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: exists and is not a directory")
    check_not_input(target, inputs)
    if target.is_dir() and any(target.iterdir()) and not force:
        raise OutputError(
            f"{target}: output directory is not empty; choose a new directory or pass --force "
            "to replace it whole"
        )
    existing = _nearest_existing(target.parent if str(target.parent) else Path("."))
    if not existing.is_dir():
        raise OutputError(f"{target}: {existing} is not a directory")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputError(f"{target}: directory {existing} is not writable")
    return target


def _nearest_existing(path: Path) -> Path:
    """``path`` or its nearest existing ancestor (missing parents of an output directory are
    created)."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


@contextlib.contextmanager
def output_directory(
    target: PathLike, force: bool = False, inputs: Iterable[PathLike | None] = ()
) -> Iterator[Path]:
    """Yield a fresh temporary directory; on success it becomes ``target`` (see the module
    docstring)."""
    inputs = list(inputs)
    target = check_output_directory(target, force, inputs)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=parent))
    except OSError as error:
        raise _named(error, target) from error
    try:
        yield temporary
        check_output_directory(target, force, inputs)  # nothing appeared in the meantime
        os.chmod(temporary, 0o777 & ~_umask())
        _swap(temporary, target)
    except BaseException as error:
        shutil.rmtree(temporary, ignore_errors=True)
        if isinstance(error, OSError):
            raise _named(error, target) from error
        raise


def _swap(temporary: Path, target: Path) -> None:
    """Put ``temporary`` in place of ``target`` (which may exist); the old content is removed
    afterwards."""
    if not target.exists():
        os.rename(temporary, target)
        return
    retired = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old", dir=temporary.parent))
    os.rmdir(retired)
    os.rename(target, retired)
    try:
        os.rename(temporary, target)
    except BaseException:
        os.rename(retired, target)  # put the previous run back
        raise
    shutil.rmtree(retired, ignore_errors=True)
