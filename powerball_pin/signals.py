"""Signals as the commands need them: SIGTERM / SIGHUP end a command like Ctrl-C, and clean-up
cannot be cut short.

- :func:`interrupt_on_termination`: inside it, SIGTERM and SIGHUP raise
  :class:`TerminationRequest` (a ``KeyboardInterrupt``), so every ``finally`` and
  ``__exit__`` runs exactly as for Ctrl-C (the arm quick-stops, recordings close,
  servers stop). The CLI exits with status ``128 + signal number`` (143, 129).
- :func:`deferred_interrupts`: inside it, SIGINT, SIGTERM and SIGHUP are held back
  (e.g. a second Ctrl-C 10 ms after the first while ``Arm.close()`` runs) and
  delivered when it ends.

Both act only in the main thread (Python delivers signals there); elsewhere they do nothing.
"""

from __future__ import annotations

import logging
import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

logger = logging.getLogger(__name__)

TERMINATION_SIGNALS: tuple[signal.Signals, ...] = tuple(
    getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))
INTERRUPT_SIGNALS: tuple[signal.Signals, ...] = (signal.SIGINT, *TERMINATION_SIGNALS)


class TerminationRequest(KeyboardInterrupt):
    """SIGTERM or SIGHUP arrived; handled like Ctrl-C. ``exit_status`` = 128 + signal number."""

    def __init__(self, signum: int):
        super().__init__(f"terminated by {signal.Signals(signum).name}")
        self.signum = signum
        self.exit_status = 128 + signum


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_termination(signum: int, frame: FrameType | None) -> None:
    raise TerminationRequest(signum)


@contextmanager
def interrupt_on_termination() -> Iterator[None]:
    """SIGTERM and SIGHUP raise :class:`TerminationRequest` in the main thread while inside."""
    if not _in_main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _raise_termination) for sig in TERMINATION_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


@contextmanager
def deferred_interrupts(deliver: bool = True) -> Iterator[list[int]]:
    """Hold back SIGINT, SIGTERM and SIGHUP while inside; yields the list of held signal numbers.

    On leaving, the previous handlers come back and, if ``deliver``, the first held
    signal is delivered to them (so a Ctrl-C during clean-up still ends the program
    once the clean-up is complete). With ``deliver=False`` a signal that Python code
    handles is only logged (use it while an exception is already on its way out); one
    with the default action (e.g. SIGTERM outside the CLI) is still delivered.
    """
    pending: list[int] = []
    if not _in_main_thread():
        yield pending
        return

    def hold(signum: int, frame: FrameType | None) -> None:
        pending.append(signum)
        logger.warning(
            "%s during clean-up: finishing the clean-up first", signal.Signals(signum).name
        )

    previous = {sig: signal.signal(sig, hold) for sig in INTERRUPT_SIGNALS}
    try:
        yield pending
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)
        if pending and (deliver or not callable(previous[signal.Signals(pending[0])])):
            signal.raise_signal(pending[0])  # a default action (terminate) is never dropped
