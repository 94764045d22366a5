"""Progress of the long commands on stderr: stage lines, and a bar while something runs for a known
time.

* :meth:`Progress.stage` prints ``<command>: <message>`` on stderr (stages of
  ``powerball demo``, the solver's iterations in ``powerball calibrate``);
* :meth:`Progress.timed` runs a background thread that redraws a one-line
  bar (``\\r``) with the current step and the time left while a task of known
  duration runs (``powerball arm run-sequence``: the sequence runs open loop
  in real time, so its elapsed time is the trajectory's time).

* :class:`LoggedProgress` keeps every line of a long computation for a log
  file (``calibrate.log`` of ``powerball calibrate``: the per-iteration lines)
  and shows only the latest as one line redrawn in place (``\r``) on a
  terminal; on a file or pipe it writes nothing.

``--quiet`` silences all three. A bar is drawn only when stderr is a terminal
(the convention of progress bars: logs and pipes stay clean); stage lines
are plain text and are written to a file or pipe as well.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import TextIO

BAR_WIDTH = 24
REDRAW_PERIOD_S = 0.2


def format_duration(seconds: float) -> str:
    """``1:05`` for 65 s, ``12 s`` below a minute."""
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f} s"
    return f"{int(seconds // 60)}:{int(seconds % 60):02d}"


def bar_line(fraction: float, text: str, elapsed_s: float, total_s: float) -> str:
    """``[#########...........]  42 %  step text  27 s left`` (fraction clipped to 0..1)."""
    fraction = min(1.0, max(0.0, fraction))
    filled = round(fraction * BAR_WIDTH)
    return (f"[{'#' * filled}{'.' * (BAR_WIDTH - filled)}] {100 * fraction:3.0f} %  {text}  "
            f"{format_duration(total_s - elapsed_s)} left")


class Progress:
    """Progress reporting of one command (``name`` prefixes the lines)."""

    def __init__(self, name: str, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.name = name
        self.quiet = quiet
        self.stream = stream if stream is not None else sys.stderr

    @property
    def draws_bars(self) -> bool:
        """A bar only on a terminal, and not with ``--quiet``."""
        isatty = getattr(self.stream, "isatty", None)
        return not self.quiet and bool(isatty and isatty())

    def stage(self, message: str) -> None:
        """One line ``name: message`` unless quiet."""
        if not self.quiet:
            print(f"{self.name}: {message}", file=self.stream, flush=True)

    def __call__(self, message: str) -> None:  # usable as a ``progress`` callback
        self.stage(message)

    @contextlib.contextmanager
    def timed(self, total_s: float, describe: Callable[[float], str]) -> Iterator[None]:
        """While the body runs, redraw a bar every :data:`REDRAW_PERIOD_S`: ``describe(t)`` names
        the step at ``t`` seconds since the start, out of ``total_s``. The bar line is cleared at
        the end."""
        if not self.draws_bars or total_s <= 0:
            yield
            return
        done = threading.Event()
        began = time.monotonic()
        width = [0]

        def draw() -> None:
            while not done.wait(REDRAW_PERIOD_S):
                elapsed = time.monotonic() - began
                line = f"{self.name}: " + bar_line(
                    elapsed / total_s, describe(elapsed), elapsed, total_s
                )
                self.stream.write("\r" + line.ljust(width[0]))
                self.stream.flush()
                width[0] = len(line)

        thread = threading.Thread(target=draw, name=f"{self.name}-progress", daemon=True)
        thread.start()
        try:
            yield
        finally:
            done.set()
            thread.join()
            if width[0]:
                self.stream.write("\r" + " " * width[0] + "\r")
                self.stream.flush()


class LoggedProgress:
    """Every progress line kept for a log file, the latest shown in place on a terminal.

    Called with a message (a ``progress`` callback): the line ``[  12.3 s] message`` (seconds
    since the start) is kept in :attr:`lines`; on a terminal, unless quiet, ``name: message``
    replaces the previous one on the same line, cut to the terminal's width. Nothing is written
    to a stream that is not a terminal. :meth:`close` wipes the line.
    """

    def __init__(self, name: str, quiet: bool = False, stream: TextIO | None = None) -> None:
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        isatty = getattr(self.stream, "isatty", None)
        self.in_place = not quiet and bool(isatty and isatty())
        self.lines: list[str] = []
        self._began = time.monotonic()
        self._width = 0

    def __call__(self, message: str) -> None:
        self.lines.append(f"[{time.monotonic() - self._began:7.1f} s] {message}")
        if self.in_place:
            columns = shutil.get_terminal_size((80, 24)).columns
            line = f"{self.name}: {message}"[: max(columns - 1, 10)]
            self.stream.write("\r" + line.ljust(self._width))
            self.stream.flush()
            self._width = len(line)

    def add(self, lines: Sequence[str]) -> None:
        """Keep ``lines`` (e.g. the printed summary) in the log as they are, not shown."""
        self.lines.extend(lines)

    def close(self) -> None:
        """Wipe the in-place line (a no-op off a terminal)."""
        if self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self.stream.flush()
            self._width = 0

    def write(self, path: str | Path) -> Path:
        """Write the kept lines, one per line, to ``path`` (UTF-8).

        Args:
            path: the log file, e.g. inside an output directory's staging directory.

        Returns:
            The path.

        Raises:
            OSError: the file cannot be written.
        """
        path = Path(path)
        path.write_text("\n".join(self.lines) + "\n", encoding="utf-8")
        return path
