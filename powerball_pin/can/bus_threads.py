"""python-can's own threads end on a bus fault with one log line, never a traceback on stderr.

python-can runs two kinds of threads for us: a *cyclic send task* per periodic
message (canopen's ``send_periodic``: the host heartbeat, 0x700 + node id) and
the *notifier* that receives every frame. When the bus goes off or the interface
disappears, ``bus.send`` / ``bus.recv`` raise inside those threads; python-can
logs the exception with its traceback (``log.exception``) and lets it end the
thread, so Python's ``threading.excepthook`` printed "Exception in thread Cyclic
send task for 0x701" (or "Notifier for bus ...") with a traceback before the
command's own one-line error. The fault itself is detected and handled by the
supervisor (the SYNC loop fails, the quick stop is attempted, the command prints
one line naming the bus); these threads only add noise.

:func:`quiet_library_threads` (called by :class:`~powerball_pin.can.arm.Arm` and the simulated
arm when they connect) installs, once per process:

- a ``threading.excepthook`` that, for those two thread kinds only, logs one WARNING line
  (``<thread name> stopped: <error>``) and hands every other thread's exception to the hook that
  was installed before;
- a filter on python-can's ``can.bcm`` and ``can.Notifier`` loggers that drops the traceback from
  their records (the message stays, on one line).
"""

from __future__ import annotations

import logging
import threading
from typing import Any

LIBRARY_THREAD_PREFIXES = ("Cyclic send task for ", "Notifier for bus ")
"""Names python-can gives its threads (``ThreadBasedCyclicSendTask``, ``Notifier``)."""
LIBRARY_LOGGERS = ("can.bcm", "can.Notifier")
"""python-can loggers whose records lose their traceback."""

_log = logging.getLogger(__name__)
_lock = threading.Lock()
_previous_hook: Any = None


class _WithoutTraceback(logging.Filter):
    """Keeps the record, drops its exception and stack text (one line)."""

    def filter(self, record: logging.LogRecord) -> bool:
        record.exc_info = None
        record.exc_text = record.stack_info = None
        return True


_FILTER = _WithoutTraceback()


def _hook(args: threading.ExceptHookArgs) -> None:
    name = args.thread.name if args.thread is not None else ""
    if name.startswith(LIBRARY_THREAD_PREFIXES) and isinstance(args.exc_value, Exception):
        text = " ".join(str(args.exc_value).split()) or type(args.exc_value).__name__
        _log.warning("%s stopped: %s", name, text)
        return
    (_previous_hook or threading.__excepthook__)(args)


def quiet_library_threads() -> None:
    """Install the hook and the log filter of the module docstring (idempotent, thread-safe)."""
    global _previous_hook
    with _lock:
        if threading.excepthook is not _hook:
            _previous_hook = threading.excepthook
            threading.excepthook = _hook
        for name in LIBRARY_LOGGERS:
            logger = logging.getLogger(name)
            if _FILTER not in logger.filters:
                logger.addFilter(_FILTER)
