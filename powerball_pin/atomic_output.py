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
import errno
import glob
import os
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import IO

from .input_files import file_kind, opened_inputs

PathLike = str | os.PathLike[str]


class OutputError(OSError):
    """An output cannot be written where asked (non-empty directory, input in the way, write
    failed)."""


def _resolved(path: PathLike) -> Path:
    return Path(os.path.abspath(os.path.realpath(path)))


def _identity(path: PathLike) -> tuple[int, int] | None:
    """``(st_dev, st_ino)`` of ``path`` after resolving links, or None if it does not exist."""
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return None
    return info.st_dev, info.st_ino


def _input_identities(inputs: Iterable[PathLike | None]) -> dict[tuple[int, int], str]:
    """Device and inode of each explicit input and of every file the command has opened
    (:func:`powerball_pin.input_files.opened_inputs`)."""
    known = dict(opened_inputs())
    for item in inputs:
        if item is not None:
            identity = _identity(item)
            if identity is not None:
                known[identity] = os.fspath(item)
    return known


def check_not_input(output: PathLike, inputs: Iterable[PathLike | None] = ()) -> None:
    """Refuse ``output`` if it is one of the command's inputs or (for a directory) holds one.

    The inputs are ``inputs`` plus every file the running command opened through
    :func:`powerball_pin.input_files.open_input`; they are compared by device and inode after
    resolving links (a hard link or a symbolic link to an input is the input) and, for outputs
    that do not exist yet, by resolved path.

    Args:
        output: the file or directory to be written.
        inputs: further inputs (None entries are skipped).

    Raises:
        OutputError: ``output`` is an input, or a directory that contains one.
    """
    inputs = [item for item in inputs if item is not None]
    target = _resolved(output)
    for item in inputs:
        source = _resolved(item)
        if source == target:
            raise OutputError(f"{output}: refusing to overwrite the input {item} with the output")
        if target in source.parents:
            raise OutputError(
                f"{output}: refusing to replace a directory that holds the input {item}"
            )
    known = _input_identities(inputs)
    identity = _identity(output)
    if identity is None or not known:
        return
    if identity in known:
        raise OutputError(
            f"{output}: refusing to overwrite the input {known[identity]} with the output"
        )
    if os.path.isdir(output):
        for name in known.values():
            if _inside(name, identity):
                raise OutputError(
                    f"{output}: refusing to replace a directory that holds the input {name}"
                )


def _inside(path: str, directory: tuple[int, int]) -> bool:
    """Whether a directory of identity ``directory`` is an ancestor of ``path`` (links
    resolved)."""
    for parent in _resolved(path).parents:
        if _identity(parent) == directory:
            return True
    return False


def check_output_file(path: PathLike, inputs: Iterable[PathLike | None] = ()) -> Path:
    """Refuse an output file name that is not a regular file or is one of the command's inputs.

    A device, FIFO, socket or directory at ``path`` (after resolving links) is refused: an
    atomic rename would replace ``/dev/null`` with a regular file, and opening a FIFO blocks.

    Args:
        path: the output file.
        inputs: further inputs (see :func:`check_not_input`).

    Returns:
        ``path`` as a :class:`Path`.

    Raises:
        OutputError: as above, one line.
    """
    target = Path(path)
    try:
        info = os.stat(target)
    except FileNotFoundError:
        info = None
    except (OSError, ValueError) as error:
        reason = getattr(error, "strerror", None) or error
        raise OutputError(f"{target}: cannot write here ({reason})") from None
    if info is not None and not stat.S_ISREG(info.st_mode):
        raise OutputError(
            f"{target}: is {file_kind(info.st_mode)}; outputs are written only as regular files"
        )
    check_not_input(target, inputs)
    return target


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
    target = check_output_file(path, inputs)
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
    """The checks of :func:`output_directory` alone (run them before any long computation).

    A previous run left aside by a ``--force`` swap that was killed half-way is put back first
    (:func:`recover_swap`).
    """
    target = Path(target)
    with contextlib.suppress(OSError):
        recover_swap(target)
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


def _exchange(first: Path, second: Path) -> bool:
    """Swap two directory entries in one atomic step (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns:
        True if swapped; False where the call does not exist (other systems, old kernels or
        file systems), so the caller falls back to two renames.
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        return False
    at_fdcwd, rename_exchange = -100, 2
    result = function(at_fdcwd, os.fsencode(first), at_fdcwd, os.fsencode(second), rename_exchange)
    if result == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP):
        return False
    raise OSError(code, os.strerror(code), str(second))


def _retired(target: Path) -> list[Path]:
    """Previous runs set aside by an interrupted two-rename swap (``.<name>.*.old``)."""
    parent = target.parent if str(target.parent) else Path(".")
    try:
        return sorted(parent.glob(f".{glob.escape(target.name)}.*.old"),
                      key=lambda path: path.stat().st_mtime)
    except OSError:
        return []


def recover_swap(target: PathLike) -> None:
    """Repair a ``--force`` swap cut off between its two renames (e.g. by SIGKILL).

    If ``target`` is missing and a ``.<name>.*.old`` directory of the previous run is next to it,
    that run is put back; if ``target`` exists, such leftovers are removed (the swap had
    finished). Called by :func:`check_output_directory` before its checks.

    Args:
        target: the output directory.
    """
    target = Path(target)
    leftovers = _retired(target)
    if not leftovers:
        return
    if not os.path.lexists(target):
        os.rename(leftovers.pop(), target)
    for path in leftovers:
        shutil.rmtree(path, ignore_errors=True)


def _swap(temporary: Path, target: Path) -> None:
    """Put ``temporary`` in place of ``target`` (which may exist); the old content is removed
    afterwards.

    One atomic exchange where the system has it; else two renames, the previous run parked
    as ``.<name>.*.old`` in between, which :func:`recover_swap` puts back if the process was
    killed there.
    """
    if not target.exists():
        os.rename(temporary, target)
        return
    if _exchange(temporary, target):
        shutil.rmtree(temporary, ignore_errors=True)  # now the previous run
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
