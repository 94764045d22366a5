"""The one opener of every input file: regular files only, a byte budget counted while reading.

Every reader and loader of the package (model files, ``dataset.json``, ``report.json``, camera and
marker files, joint logs, tracker exports, C3D, ``samples.npz``) opens its file through
:func:`open_input` (or :func:`read_input` for a whole small document), so:

- **only regular files are read.** The file is opened with ``O_NONBLOCK`` (opening a FIFO
  returns at once instead of waiting for a writer), checked with ``fstat`` on the open
  descriptor (no race with a rename) and refused unless it is a regular file: a FIFO, a device
  (``/dev/zero``), a socket or a directory is one line naming the path and what it is. The flag is
  cleared again before reading; on a regular file it never blocks anyway. The explicit name
  ``-`` means standard input only where a caller passes ``allow_stdin=True``.
- **the byte budget is counted while reading**, not taken from ``stat`` (which a growing file,
  ``/proc`` or a FUSE file can misreport): the reader raises :class:`InputFileError` as soon as
  more than ``budget`` bytes came through, and text readers also refuse a line longer than
  ``max_line`` bytes, so a gigabyte of NUL bytes without a newline costs at most ``max_line`` of
  memory instead of the whole file several times over. A NUL byte in a text file is refused
  (naming its line) as it is read.
- **decoding errors are one line** (:class:`InputFileError`, naming the file and the byte), never
  a ``UnicodeDecodeError`` traceback.
- **each command knows its inputs**: inside :func:`command_inputs` (the ``powerball`` command runs
  every sub-command in one) each opened file's device and inode is recorded, and
  :mod:`powerball_pin.atomic_output` refuses to write an output over any of them
  (:func:`opened_inputs`).

Error lines name the file and the limit, never the file's content.
"""

from __future__ import annotations

import codecs
import contextlib
import io
import os
import stat
import sys
import threading
from collections.abc import Callable, Iterator
from typing import IO, Any

from .errors import PowerballError

PathLike = str | os.PathLike[str]

DOCUMENT_BYTES = 64 * 1024 * 1024
"""Budget of a YAML / JSON document (model file, dataset.json, report.json, camera file): 64 MiB."""
TABLE_BYTES = 32 * 1024 * 1024 * 1024
"""Budget of a recording (joint log, tracker export, C3D): 32 GiB, far beyond a day of tracking."""
ARCHIVE_BYTES = 4 * 1024 * 1024 * 1024
"""Budget of ``samples.npz`` read back by ``view calibration``: 4 GiB."""
LINE_BYTES = 1024 * 1024
"""Longest line of a text table (1 MiB; a row of 1,000 markers is about 40 KB)."""

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


ErrorFactory = Callable[[str, str], Exception]
"""Builds the exception an input problem raises, from the file name and the problem."""


class InputFileError(PowerballError, OSError):
    """An input file that is not a regular file, is larger than its budget, or is not UTF-8.

    Args:
        path: the file as named by the caller.
        problem: what is wrong, one line (never the file's content).
    """

    def __init__(self, path: str, problem: str):
        self.path, self.problem = path, problem
        super().__init__(f"{path}: {problem}")

    def __str__(self) -> str:
        return f"{self.path}: {self.problem}"


def file_kind(mode: int) -> str:
    """What a ``st_mode`` is, in words ("a FIFO (named pipe)", "a regular file", ...).

    Args:
        mode: ``os.stat_result.st_mode``.

    Returns:
        The words, with their article.
    """
    for test, name in _KINDS:
        if test(mode):
            return name
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


_registry_lock = threading.Lock()
_registries: list[dict[tuple[int, int], str]] = []


@contextlib.contextmanager
def command_inputs() -> Iterator[dict[tuple[int, int], str]]:
    """Record every file opened through this module until the block ends (one command's inputs).

    Yields:
        The record: ``(st_dev, st_ino) -> path`` of each file opened so far.
    """
    record: dict[tuple[int, int], str] = {}
    with _registry_lock:
        _registries.append(record)
    try:
        yield record
    finally:
        with _registry_lock:
            _registries.remove(record)


def register_input(path: PathLike) -> None:
    """Add ``path`` (if it exists) to the inputs of the running command (see
    :func:`command_inputs`).

    For inputs read by another library (a ROS bag directory); files opened by :func:`open_input`
    are recorded already.

    Args:
        path: a file or directory that the command reads.
    """
    try:
        info = os.stat(path)
    except (OSError, ValueError):
        return
    _record(info, str(path))


def _record(info: os.stat_result, name: str) -> None:
    with _registry_lock:
        for record in _registries:
            record.setdefault((info.st_dev, info.st_ino), name)


def opened_inputs() -> dict[tuple[int, int], str]:
    """The inputs recorded by every active :func:`command_inputs` block.

    Returns:
        ``(st_dev, st_ino) -> path``.
    """
    with _registry_lock:
        merged: dict[tuple[int, int], str] = {}
        for record in _registries:
            merged.update(record)
        return merged


class _BoundedRaw(io.RawIOBase):
    """A file descriptor whose reads raise once more than ``budget`` bytes (or a line longer than
    ``max_line``) came through."""

    def __init__(self, fd: int, name: str, budget: int, max_line: int | None,
                 error: ErrorFactory):
        super().__init__()
        self.error = error
        self._file = io.FileIO(fd, "rb", closefd=True)
        self.name = name
        self.budget = budget
        self.max_line = max_line
        self.count = 0
        self.lines = 1
        self.run = 0  # bytes since the last end of line

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return self._file.seekable()

    def seek(self, offset: int, whence: int = io.SEEK_SET) -> int:
        return self._file.seek(offset, whence)

    def tell(self) -> int:
        return self._file.tell()

    def fileno(self) -> int:
        return self._file.fileno()

    def close(self) -> None:
        self._file.close()
        super().close()

    def readinto(self, buffer: Any) -> int:
        count = self._file.readinto(buffer)
        if not count:
            return count or 0
        self.count += count
        if self.count > self.budget:
            raise self.error(
                self.name,
                f"larger than the {self.budget:,} bytes accepted for this kind of file; nothing "
                "was used",
            )
        if self.max_line is not None:
            chunk = bytes(memoryview(buffer)[:count])
            if b"\0" in chunk:
                line = self.lines + chunk[: chunk.index(b"\0")].count(b"\n")
                raise self.error(
                    self.name, f"line {line}: a NUL byte, so not UTF-8 text (UTF-16, or binary?)"
                )
            end = max(chunk.rfind(b"\n"), chunk.rfind(b"\r"))
            self.run = self.run + count if end < 0 else count - end - 1
            if self.run > self.max_line:
                raise self.error(
                    self.name,
                    f"line {self.lines} is longer than {self.max_line:,} bytes (not a text "
                    "table of this format?)",
                )
            self.lines += chunk.count(b"\n")
        return count


class _Text(io.TextIOWrapper):
    """Text over a bounded file; a decoding error is an :class:`InputFileError` naming the file."""

    error: ErrorFactory = InputFileError

    def _refuse(self, error: UnicodeDecodeError) -> Exception:
        byte = error.object[error.start] if error.start < len(error.object) else 0
        return self.error(
            str(self.name), f"not UTF-8 text (byte 0x{byte:02X}); save the file as UTF-8"
        )

    def read(self, size: int | None = -1) -> str:
        try:
            return super().read(size)
        except UnicodeDecodeError as error:
            raise self._refuse(error) from None

    def readline(self, size: int | None = -1) -> str:  # type: ignore[override]
        try:
            return super().readline(-1 if size is None else size)
        except UnicodeDecodeError as error:
            raise self._refuse(error) from None

    def readlines(self, hint: int | None = -1) -> list[str]:  # type: ignore[override]
        try:
            return super().readlines(-1 if hint is None else hint)
        except UnicodeDecodeError as error:
            raise self._refuse(error) from None

    def __next__(self) -> str:  # type: ignore[override]
        try:
            return super().__next__()
        except UnicodeDecodeError as error:
            raise self._refuse(error) from None


def _open_descriptor(path: PathLike, allow_stdin: bool,
                     error: ErrorFactory = InputFileError) -> tuple[int, str]:
    name = os.fspath(path)
    if allow_stdin and name == "-":
        return os.dup(sys.stdin.fileno()), "<stdin>"
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    flags |= getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(name, flags)
    except OSError as failure:
        raise error(name, f"cannot be read ({failure.strerror or failure})") from None
    except ValueError:  # an embedded NUL character in the name
        raise error(repr(name), "not a valid file name") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise error(name, f"is {file_kind(info.st_mode)}; only regular files are read")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
    except BaseException:
        os.close(fd)
        raise
    _record(info, name)
    return fd, name


def open_input(
    path: PathLike,
    budget: int,
    *,
    text: bool = False,
    max_line: int | None = LINE_BYTES,
    allow_stdin: bool = False,
    error: ErrorFactory = InputFileError,
) -> IO[Any]:
    """Open an input file for reading under the rules of the module docstring.

    Args:
        path: the file (``-`` is standard input only with ``allow_stdin``).
        budget: the most bytes that may be read, counted as they are read.
        text: open as UTF-8 text (a byte-order mark skipped, newlines kept as written:
            ``newline=""``), else binary.
        max_line: text only: the longest line accepted, bytes (None: no limit).
        allow_stdin: accept ``-`` for standard input (only where a command documents it).
        error: builds the exception raised, from the file name and the problem (default
            :class:`InputFileError`; the recording readers raise their ``RecordingError``).

    Returns:
        A file object (binary: buffered and seekable like ``open(path, "rb")``; text: like
        ``open(path, newline="", encoding="utf-8-sig")``).

    Raises:
        InputFileError: missing or unreadable, not a regular file, and later while reading: over
            ``budget``, a line over ``max_line`` or (text) not UTF-8.
    """
    fd, name = _open_descriptor(path, allow_stdin, error)
    raw = _BoundedRaw(fd, name, budget, max_line if text else None, error)
    buffered = io.BufferedReader(raw)
    if not text:
        return buffered
    handle = _Text(buffered, encoding="utf-8-sig", newline="")
    handle.error = error
    return handle


def read_input(path: PathLike, budget: int = DOCUMENT_BYTES, allow_stdin: bool = False) -> bytes:
    """All bytes of a small input file (a document: YAML, JSON), read through :func:`open_input`.

    Args:
        path: the file.
        budget: the most bytes accepted, counted while reading.
        allow_stdin: accept ``-`` for standard input.

    Returns:
        The bytes.

    Raises:
        InputFileError: as :func:`open_input`.
    """
    with open_input(path, budget, allow_stdin=allow_stdin) as handle:
        return handle.read()


def read_input_text(path: PathLike, budget: int = DOCUMENT_BYTES) -> str:
    """A small UTF-8 text file (a byte-order mark dropped) read through :func:`open_input`.

    Args:
        path: the file.
        budget: the most bytes accepted.

    Returns:
        The text.

    Raises:
        InputFileError: as :func:`open_input`, or not UTF-8 (the byte and its offset named).
    """
    data = read_input(path, budget)
    try:
        return codecs.decode(data, "utf-8-sig")
    except UnicodeDecodeError as error:
        raise InputFileError(
            os.fspath(path),
            f"not UTF-8 text (byte 0x{data[error.start]:02X} at offset {error.start}); save the "
            "file as UTF-8",
        ) from None


MAX_TREE_FILES = 10_000
"""Most files :func:`check_input_tree` accepts in one input directory (a ROS 2 bag holds a few)."""


def check_input_tree(path: PathLike, budget: int, error: ErrorFactory = InputFileError) -> int:
    """Check an input that another library opens by name (a ROS 1 ``.bag`` file or a ROS 2 bag
    directory, read by ``rosbags``) under this module's rules, as far as they can be checked
    before that library opens it: the path is a regular file, or a directory whose every entry
    (walked down, symbolic links to files followed) is a regular file; their sizes together are
    within ``budget``. Each file is recorded as an input of the running command.

    The sizes come from ``stat`` here, not from counting while reading (the library reads the
    files itself), so a file that grows after the check is not caught; what is refused for certain
    is what would hang or never end: a FIFO (opening it waits for a writer), a device such as
    ``/dev/zero``, a socket.

    Args:
        path: the file or directory.
        budget: the most bytes that all its files together may hold.
        error: builds the exception raised, from the file name and the problem.

    Returns:
        The total size of its files, bytes.

    Raises:
        InputFileError: (or ``error``'s type) a missing path, an entry that is not a regular file
            or directory, more than :data:`MAX_TREE_FILES` files, or more than ``budget`` bytes.
    """
    name = os.fspath(path)
    files: list[tuple[str, os.stat_result]] = []

    def visit(entry_name: str, info: os.stat_result, depth: int) -> None:
        if stat.S_ISREG(info.st_mode):
            if len(files) >= MAX_TREE_FILES:
                raise error(name, f"holds more than {MAX_TREE_FILES:,} files; nothing was read")
            files.append((entry_name, info))
            return
        if not stat.S_ISDIR(info.st_mode) or (depth > 0 and os.path.islink(entry_name)):
            kind = "a link to a directory" if stat.S_ISDIR(info.st_mode) else file_kind(
                info.st_mode)
            raise error(entry_name, f"is {kind}; only regular files are read")
        try:
            entries = sorted(os.scandir(entry_name), key=lambda item: item.name)
        except OSError as failure:
            raise error(entry_name, f"cannot be read ({failure.strerror or failure})") from None
        for item in entries:
            try:
                info = os.stat(item.path)
            except OSError as failure:  # e.g. a dangling link
                raise error(item.path, f"cannot be read ({failure.strerror or failure})") from None
            visit(item.path, info, depth + 1)

    try:
        top = os.stat(name)
    except OSError as failure:
        raise error(name, f"cannot be read ({failure.strerror or failure})") from None
    except ValueError:  # an embedded NUL character in the name
        raise error(repr(name), "not a valid file name") from None
    visit(name, top, 0)
    total = sum(info.st_size for _, info in files)
    if total > budget:
        raise error(name, f"is {total:,} bytes, larger than the {budget:,} bytes accepted for "
                          "this kind of file; nothing was read")
    _record(top, name)
    for entry_name, info in files:
        _record(info, entry_name)
    return total
