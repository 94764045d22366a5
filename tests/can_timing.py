"""Timing of the CAN tests on a busy machine: settings and bounds that do not depend on a quiet
host.

Master and simulated drives run as Python threads of the test process. On a loaded 2-core machine
any thread can be late by a large fraction of a second, so:

- the tests that are not about a timeout give every timeout room (:data:`RELAXED`);
- the simulated drives answer each SYNC in their own virtual time (the SYNC's bus time), and the
  master files answers by bus time, so what a recording holds does not depend on scheduling;
- a bound on how fast the arm reacts is the configured limit plus a tolerance that grows with the
  scheduling latency measured while the test ran (:class:`SchedulingProbe`): the chain that stops
  the arm crosses two threads (the master's watchdog or bus thread, the simulation's bus thread),
  each of which can be late by the worst wake-up delay seen.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

BASE_TOLERANCE_S = 0.2
"""Scheduling tolerance of a quiet machine on top of a watchdog limit, s."""

RELAXED = {
    "feedback_limit_s": 2.0,
    "heartbeat_timeout_s": 3.0,
    "consumer_heartbeat_ms": 3000,
    "sync_loss_timeout_ms": 3000,
    "sdo_timeout_s": 10.0,
    "state_timeout_s": 10.0,
    "boot_timeout_s": 10.0,
}
"""Timeouts for what a test does not test: a loaded machine stalls the Python threads for tenths of
a second, which (correctly) trips the defaults (0.1 s feedback, 0.3 s SDO, 0.35 s heartbeats)."""


class SchedulingProbe:
    """A thread that asks to wake every ``period_s`` and records how late it woke (the scheduling
    latency of this process's threads, GIL included) while the ``with`` block runs; given the
    master (:attr:`arm`), also how far its bus thread lags behind the bus (host receive time minus
    the frame's bus time stamp of the newest feedback: the frames queued before a fault's).

    Args:
        period_s: the sleep asked for, s.
    """

    def __init__(self, period_s: float = 0.002):
        self.period_s = period_s
        self.worst_s = 0.0
        self.worst_backlog_s = 0.0
        self.arm = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="scheduling-probe", daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            asked = time.monotonic()
            time.sleep(self.period_s)
            self.worst_s = max(self.worst_s, time.monotonic() - asked - self.period_s)
            for drive in getattr(self.arm, "drives", None) or ():
                feedback = drive.feedback
                if feedback is not None:
                    backlog = (feedback.time_ns - feedback.bus_time_ns) * 1e-9
                    self.worst_backlog_s = max(self.worst_backlog_s, backlog)

    def __enter__(self) -> SchedulingProbe:
        self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._stop.set()
        self._thread.join()

    def tolerance_s(self, hops: int = 2) -> float:
        """The tolerance for a reaction that crosses ``hops`` threads.

        Args:
            hops: threads that must each wake up in turn.

        Returns:
            :data:`BASE_TOLERANCE_S` plus ``hops`` times the worst lateness seen so far plus the
            master's worst bus backlog, s.
        """
        return BASE_TOLERANCE_S + hops * self.worst_s + self.worst_backlog_s

    def __str__(self) -> str:
        return (f"worst thread wake-up delay {self.worst_s:.3f} s, master bus backlog "
                f"{self.worst_backlog_s:.3f} s")


def wait_until(condition: Callable[[], bool], timeout_s: float, step_s: float = 0.01) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` passed (not a timing assertion: the
    caller checks the recorded host times, this only bounds a broken run).

    Args:
        condition: checked every ``step_s``.
        timeout_s: give up after this, s.
        step_s: the polling period, s.

    Returns:
        Whether the condition held.
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(step_s)
    return condition()


def relax_cli_timeouts(monkeypatch: Any) -> None:
    """Make the ``powerball arm`` commands run in this process build their :class:`ArmConfig`
    with :data:`RELAXED` SDO, state, boot and heartbeat timeouts, whatever the command line says
    (only ``--feedback-limit`` is left to it): for CLI tests whose subject is not a timeout.

    Args:
        monkeypatch: pytest's ``monkeypatch`` fixture.
    """
    import powerball_pin.can.arm as can_arm

    relaxed = {key: value for key, value in RELAXED.items() if key != "feedback_limit_s"}
    original = can_arm.ArmConfig

    def config(*args: Any, **kwargs: Any) -> Any:
        return original(*args, **{**kwargs, **relaxed})

    monkeypatch.setattr(can_arm, "ArmConfig", config)


class When:
    """Call ``action`` once, from a daemon thread, as soon as ``condition`` holds (polled every
    ``step_s``; given up after ``timeout_s``): fault injection tied to what the run has done (rows
    recorded, the arm moving), not to how much wall time a busy host took. Use as a context
    manager so that it never fires into a later test.

    Args:
        condition: checked every ``step_s``.
        action: called once.
        timeout_s: give up after this, s (only bounds a broken run).
        step_s: the polling period, s.
    """

    def __init__(self, condition: Callable[[], bool], action: Callable[[], None],
                 timeout_s: float = 60.0, step_s: float = 0.005):
        self.fired_ns: int | None = None
        self._cancel = threading.Event()

        def run() -> None:
            deadline = time.monotonic() + timeout_s
            while not self._cancel.is_set() and time.monotonic() < deadline:
                if condition():
                    self.fired_ns = time.time_ns()
                    action()
                    return
                self._cancel.wait(step_s)

        self._thread = threading.Thread(target=run, name="when", daemon=True)

    def __enter__(self) -> When:
        self._thread.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self._cancel.set()
        self._thread.join(timeout=5.0)
