"""Draw a calibration's PNG plots in worker processes, beside the writing of the other outputs
(issue 26: ``powerball calibrate`` of 10,000 samples, plots included, in a few seconds).

Matplotlib draws in one thread, and its import and the six figures cost a few seconds of CPU.
:func:`start_plots` forks up to two workers (POSIX ``fork``: the calibration result is shared by
copy-on-write, nothing is pickled), each importing Matplotlib and drawing a share of the plots
with ``plots.write_plots``, and returns at once; the caller writes the model files and the report
meanwhile and then calls :meth:`PlotJob.wait`. The shares follow the data they need: the plots of
the error series (``plot_names.SERIES_PLOTS``, which share one prediction of every marker
position) in one worker, those of the fit's history and the circle-point analysis
(``plot_names.FIT_PLOTS``) in the other.

The plots are drawn in this process instead, one after the other, when only one CPU is
available to it, when ``fork`` is not available or not safe (Windows, macOS), when another
thread is running (forking a threaded process can deadlock the child) or with ``workers=1``.
A worker that fails passes its error back: an ``OSError`` is raised again as ``OSError`` (the
CLI prints it as one line), anything else as :class:`~powerball_pin.errors.CalibrationError`
naming the plot; a worker killed by a signal is reported the same way. Interrupted, the workers
are terminated and nothing is returned; the files they wrote stay in the (staging) directory the
caller discards.
"""

from __future__ import annotations

import multiprocessing
import os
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


def _draw(result: CalibrationResult, directory: Path, names: list[str], pipe: Connection) -> None:
    """A worker's body: draw ``names``, send ``("ok", {name: path})`` or the error, and exit."""
    try:
        from .plots import write_plots

        paths = write_plots(result, directory, names)
        pipe.send(("ok", {name: str(path) for name, path in paths.items()}))
    except OSError as error:
        pipe.send(("OSError", str(error)))
    except BaseException as error:  # passed to the parent, which raises it
        last = traceback.extract_tb(error.__traceback__)[-1]
        pipe.send(("error", f"{type(error).__name__}: {error} ({Path(last.filename).name}:"
                            f"{last.lineno})"))
    finally:
        pipe.close()


class PlotJob:
    """Plots being drawn; :meth:`wait` returns their paths.

    Args:
        result: the calibration.
        directory: an existing directory the PNG files are written into.
        names: the plots to draw.
        workers: worker processes (0: draw in this process when :meth:`wait` is called).
    """

    def __init__(self, result: CalibrationResult, directory: Path, names: list[str],
                 workers: int) -> None:
        self.result, self.directory, self.names = result, directory, names
        self._running: list[tuple[list[str], Any, Connection]] = []
        if workers < 1:
            return
        context = multiprocessing.get_context("fork")
        sys.stdout.flush()  # a worker flushes its copy of these buffers when it exits
        sys.stderr.flush()
        for share in _shares(names, workers):
            receive, send = context.Pipe(duplex=False)
            process = context.Process(target=_draw, args=(result, directory, share, send),
                                      name=f"plots-{share[0]}", daemon=True)
            process.start()
            send.close()
            self._running.append((share, process, receive))

    def wait(self) -> dict[str, Path]:
        """Wait for the plots (drawing them here if no worker was started).

        Returns:
            Their paths by name, in :func:`.plot_names.plot_names` order.

        Raises:
            OSError: a file could not be written.
            CalibrationError: a worker failed or died.
        """
        if not self._running:
            from .plots import write_plots

            return write_plots(self.result, self.directory, self.names)
        drawn: dict[str, Path] = {}
        try:
            for share, process, receive in self._running:
                drawn.update(self._collect(share, process, receive))
        finally:
            self._stop()
        return {name: drawn[name] for name in self.names}

    @staticmethod
    def _collect(share: list[str], process: Any, receive: Connection) -> dict[str, Path]:
        """One worker's paths, or its error raised here."""
        try:
            kind, payload = receive.recv()
        except EOFError:  # it died before it could answer
            process.join()
            raise CalibrationError(
                f"the worker drawing {', '.join(share)} ended with exit status "
                f"{process.exitcode} before it finished") from None
        finally:
            receive.close()
        process.join()
        if kind == "OSError":
            raise OSError(payload)
        if kind != "ok":
            raise CalibrationError(f"drawing the plots {', '.join(share)} failed: {payload}")
        return {name: Path(path) for name, path in payload.items()}

    def _stop(self) -> None:
        """Terminate the workers still running (after an error or an interruption)."""
        for _, process, _ in self._running:
            if process.is_alive():
                process.terminate()
                process.join()
        self._running = []


def start_plots(result: CalibrationResult, directory: str | Path,
                workers: int | None = None) -> PlotJob:
    """Start drawing the PNG plots of ``result`` into ``directory`` (see the module docstring).

    Args:
        result: the calibration.
        directory: an existing directory.
        workers: worker processes; None: :data:`MAX_WORKERS` when at least two CPUs are available
            and ``fork`` is, else none (the plots are drawn by :meth:`PlotJob.wait` in this
            process); 1 or 0: none.

    Returns:
        The job; call :meth:`PlotJob.wait` for the paths.
    """
    if workers is None:
        workers = min(MAX_WORKERS, available_cpus())
    forkable = (sys.platform != "darwin" and "fork" in multiprocessing.get_all_start_methods()
                and threading.active_count() == 1)
    return PlotJob(result, Path(directory), plot_names(result),
                   workers if workers > 1 and forkable else 0)
