"""Draw a calibration's PNG plots in worker processes, beside the calibration and the writing of
the other outputs (issue 26: ``powerball calibrate`` of 10,000 samples, plots included, in a few
seconds).

Matplotlib draws in one thread; its import costs about a second of CPU and the six figures a few
more. :class:`PlotWorkers` forks one worker (POSIX ``fork``) when the command starts; it imports
Matplotlib while the caller calibrates (one BLAS thread: the second core is free). When the
result is ready, :meth:`PlotWorkers.start` sends it (pickled, a few MB) and returns at once; the
caller writes the model files and the report meanwhile and then calls :meth:`PlotJob.wait`. The
worker forks once more, Matplotlib already imported, and the two draw a share each: the plots of
the error series (``plot_names.SERIES_PLOTS``, which share one prediction of every marker
position) and those of the fit's history and the circle-point analysis (``plot_names.FIT_PLOTS``).
So Matplotlib is imported once, and on two cores the import and half of the drawing overlap the
rest of the command.

The plots are drawn in this process instead, one after the other, when only one CPU is
available to it, when ``fork`` is not available or not safe (Windows, macOS), when another
thread is running (forking a threaded process can deadlock the child) or with ``workers=1``.
A worker that fails passes its error back: an ``OSError`` is raised again as ``OSError`` (the
CLI prints it as one line), anything else as :class:`~powerball_pin.errors.CalibrationError`;
a worker that dies is reported the same way. Interrupted, the worker is terminated and nothing
is returned; the files it wrote stay in the (staging) directory the caller discards.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import threading
import traceback
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from ..errors import CalibrationError
from .plot_names import FIT_PLOTS, SERIES_PLOTS, plot_names
from .result import CalibrationResult

MAX_WORKERS = 2
"""Worker processes at most: the plots fall into two shares of similar cost (see the module
docstring); a third would only split the error-series plots and compute their series twice."""


def available_cpus() -> int:
    """CPUs this process may run on (its affinity where the platform tells it, else the count).

    Returns:
        At least 1.
    """
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # not Linux
        return max(1, os.cpu_count() or 1)


def _shares(names: Sequence[str], workers: int) -> list[list[str]]:
    """The plots of each worker: the error-series plots, then the fit's plots (one share when
    ``workers`` is 1); empty shares are dropped."""
    if workers <= 1:
        return [list(names)]
    shares = [[n for n in names if n in SERIES_PLOTS], [n for n in names if n in FIT_PLOTS]]
    return [share for share in shares if share]


def _draw(result: CalibrationResult, directory: Path, names: list[str]) -> tuple[str, Any]:
    """Draw ``names``: ``("ok", {name: path})``, ``("OSError", message)`` or ``("error", ...)``."""
    try:
        from .plots import write_plots

        paths = write_plots(result, directory, names)
        return "ok", {name: str(path) for name, path in paths.items()}
    except OSError as error:
        return "OSError", str(error)
    except Exception as error:  # passed to the parent, which raises it
        last = traceback.extract_tb(error.__traceback__)[-1]
        return "error", (f"{type(error).__name__}: {error} ({Path(last.filename).name}:"
                         f"{last.lineno})")


def _draw_forked(result: CalibrationResult, directory: Path,
                 names: list[str]) -> tuple[int, Connection]:
    """Fork a process (Matplotlib already imported) that draws ``names``: its pid and the
    connection it sends the answer of :func:`_draw` on."""
    receive, send = multiprocessing.Pipe(duplex=False)
    pid = os.fork()
    if pid == 0:  # the child: draw, answer, leave without running the parent's clean-up
        code = 1
        try:
            receive.close()
            send.send(_draw(result, directory, names))
            code = 0
        finally:
            os._exit(code)
    send.close()
    return pid, receive


_SIGNALS = tuple(getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP")
                 if hasattr(signal, name))


def _serve(connection: Connection, callers_end: Connection, workers: int) -> None:
    """The worker: import Matplotlib at once, then draw the one request it is sent, its shares
    split with a child forked from it, and send the combined answer. Interrupts and termination
    end it quietly (the CLI's handlers, inherited, would raise and print a traceback): the
    caller reports them."""
    for number in _SIGNALS:  # blocked by the caller around the fork: none is lost meanwhile
        signal.signal(number, signal.SIG_DFL)
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)
    callers_end.close()  # so that the caller closing its end ends the recv below
    from . import plots  # noqa: F401 - imported while the caller still calibrates

    try:
        request = connection.recv()
    except EOFError:  # the caller closed without plots
        return
    if request is None:
        return
    result, directory, names = request
    shares = _shares(names, workers)
    children = [_draw_forked(result, directory, share) for share in shares[1:]]
    answers = [_draw(result, directory, shares[0])]
    for (pid, child), share in zip(children, shares[1:], strict=True):
        try:
            answers.append(child.recv())
        except EOFError:
            answers.append(("error", f"the process drawing {', '.join(share)} ended before it "
                                      "finished"))
        child.close()
        os.waitpid(pid, 0)
    failed = [answer for answer in answers if answer[0] != "ok"]
    connection.send(failed[0] if failed else ("ok", {k: v for _, paths in answers
                                                     for k, v in paths.items()}))


def _end(process: Any) -> None:
    """Terminate ``process`` if it still runs, kill it if that does not end it, and reap it."""
    if process.is_alive():
        process.terminate()
        process.join(timeout=2.0)
    if process.is_alive():
        process.kill()
    process.join()


class PlotWorkers:
    """A worker process forked now, importing Matplotlib while the caller goes on (calibrates),
    that later draws one calibration's plots (:meth:`start`) in up to ``workers`` processes.

    Use as a context manager, or call :meth:`close`: a worker never sent a request is ended.

    Args:
        workers: processes drawing; None: :data:`MAX_WORKERS` when at least two CPUs are
            available; 1 or 0, no ``fork``, or another thread running: none (the plots are
            drawn in this process by :meth:`PlotJob.wait`).
    """

    def __init__(self, workers: int | None = None) -> None:
        count = min(MAX_WORKERS, available_cpus()) if workers is None else workers
        forkable = (sys.platform != "darwin" and "fork" in multiprocessing.get_all_start_methods()
                    and threading.active_count() == 1)
        self.count = count if count > 1 and forkable else 0
        self._process: Any = None
        self._connection: Connection | None = None
        if self.count:
            sys.stdout.flush()  # a worker flushes its copy of these buffers when it exits
            sys.stderr.flush()
            context = multiprocessing.get_context("fork")
            self._connection, theirs = context.Pipe()
            self._process = context.Process(target=_serve,
                                            args=(theirs, self._connection, self.count),
                                            name="calibration-plots", daemon=True)
            # the worker inherits the caller's handlers (the CLI's raise); it sets its own with
            # these signals blocked, so a SIGTERM sent right after the fork is not swallowed
            blocked = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            try:
                self._process.start()
            finally:
                signal.pthread_sigmask(signal.SIG_SETMASK, blocked)
            theirs.close()

    def start(self, result: CalibrationResult, directory: str | Path) -> PlotJob:
        """Send the worker the plots of ``result`` to draw into ``directory``.

        Args:
            result: the calibration (pickled to the worker).
            directory: an existing directory.

        Returns:
            The job; :meth:`PlotJob.wait` gives the paths.

        Raises:
            CalibrationError: :meth:`start` was called twice.
        """
        names = plot_names(result)
        if self._connection is None:
            if self.count:
                raise CalibrationError("these plot workers have drawn once already")
            return PlotJob(result, Path(directory), names, None)
        connection, self._connection = self._connection, None
        try:
            connection.send((result, Path(directory), names))
        except (BrokenPipeError, EOFError):  # the worker died while waiting
            connection.close()
            return PlotJob(result, Path(directory), names, None)
        return PlotJob(result, Path(directory), names, (self._process, connection))

    def close(self) -> None:
        """End a worker that was never sent a request (at once: it may still be importing)."""
        if self._connection is not None:
            self._connection.close()
            self._connection = None
            _end(self._process)

    def __enter__(self) -> PlotWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class PlotJob:
    """Plots being drawn; :meth:`wait` returns their paths.

    Args:
        result: the calibration.
        directory: an existing directory the PNG files are written into.
        names: the plots.
        worker: the worker process and its connection, or None: :meth:`wait` draws here.
    """

    def __init__(self, result: CalibrationResult, directory: Path, names: list[str],
                 worker: tuple[Any, Connection] | None) -> None:
        self.result, self.directory, self.names = result, directory, names
        self.worker = worker

    def wait(self) -> dict[str, Path]:
        """Wait for the plots (drawing them here if no worker was started).

        Returns:
            Their paths by name, in :func:`.plot_names.plot_names` order.

        Raises:
            OSError: a file could not be written.
            CalibrationError: a worker failed or died.
        """
        if self.worker is None:
            from .plots import write_plots

            return write_plots(self.result, self.directory, self.names)
        process, connection = self.worker
        self.worker = None
        try:
            kind, payload = connection.recv()
        except EOFError:  # it died before it could answer
            process.join()
            raise CalibrationError(f"the plot worker ended with exit status {process.exitcode} "
                                   "before it finished") from None
        finally:
            connection.close()
            process.join(timeout=5.0)  # it exits once it has answered
            _end(process)  # interrupted, or it hangs
        if kind == "OSError":
            raise OSError(payload)
        if kind != "ok":
            raise CalibrationError(f"drawing the plots failed: {payload}")
        return {name: Path(payload[name]) for name in self.names}


def start_plots(result: CalibrationResult, directory: str | Path,
                workers: int | PlotWorkers | None = None) -> PlotJob:
    """Start drawing the PNG plots of ``result`` into ``directory`` (see the module docstring).

    Args:
        result: the calibration.
        directory: an existing directory.
        workers: :class:`PlotWorkers` started earlier (their Matplotlib import already done or
            under way), or their count for new ones (see :class:`PlotWorkers`).

    Returns:
        The job; call :meth:`PlotJob.wait` for the paths.
    """
    pool = workers if isinstance(workers, PlotWorkers) else PlotWorkers(workers)
    return pool.start(result, directory)
