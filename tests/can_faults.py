"""Injected CAN faults for ``powerball arm run-sequence --interface virtual`` (issue 25, item 6).

Shared by ``tests/test_hostile_inputs_can_threads.py`` (a few runs) and
``scripts/hostile_can_faults.py`` (50 runs of each, one process per run):

- ``bus-off``: 0.4 s after enable, the host's ``bus.send`` raises (SYNC, RPDOs and the host
  heartbeat's cyclic send task all fail);
- ``bus-off at connect``: 0.05 s after the bus opened, before the drives are enabled;
- ``bus-off both``: as ``bus-off``, and the simulated drives' bus fails as well;
- ``lost interface``: 0.4 s after enable, ``send`` and ``recv`` of the host's bus raise (the
  notifier thread's receive fails, as when a USB adapter is pulled).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import can

from powerball_pin.can.arm import Arm
from powerball_pin.can.simulated_arm import SimulatedArm

FAULTS = ("bus-off", "bus-off at connect", "bus-off both", "lost interface")


def _failing(message: str) -> Callable[..., Any]:
    def fail(*args: Any, **kwargs: Any) -> Any:
        raise can.CanOperationError(message)

    return fail


def install(fault: str, patch: Callable[[Any, str, Any], None]) -> None:
    """Patch :class:`Arm` (and :class:`SimulatedArm`) so that ``fault`` happens during a run.

    Args:
        fault: one of :data:`FAULTS`.
        patch: ``setattr``-like (``monkeypatch.setattr`` in tests, ``setattr`` in the script).
    """
    simulated: list[SimulatedArm] = []
    original_start, original_open, original_enable = SimulatedArm.start, Arm.open, Arm.enable

    def start(self):
        simulated.append(self)
        return original_start(self)

    def later(delay_s: float, action: Callable[[], None]) -> None:
        timer = threading.Timer(delay_s, action)
        timer.daemon = True
        timer.start()

    def break_host(arm: Arm, lost: bool) -> None:
        bus = arm.network.bus
        bus.send = _failing("bus-off (injected)" if not lost else "interface lost (injected)")
        if lost:
            bus.recv = _failing("interface lost (injected)")

    def open_(self):
        result = original_open(self)
        if fault == "bus-off at connect":
            later(0.05, lambda: break_host(self, False))
        return result

    def enable(self, recover=False):
        original_enable(self, recover)

        def act() -> None:
            break_host(self, fault == "lost interface")
            if fault == "bus-off both" and simulated:
                simulated[-1].network.bus.send = _failing("bus-off (injected, drive side)")

        if fault != "bus-off at connect":
            later(0.4, act)

    patch(SimulatedArm, "start", start)
    patch(Arm, "open", open_)
    patch(Arm, "enable", enable)


def command(channel: str) -> list[str]:
    """The run-sequence arguments of one faulted run on the virtual bus ``channel``."""
    return ["arm", "run-sequence", "--interface", "virtual", "--channel", channel,
            "--feedback-limit", "0.5", "--dwell", "0.3", "--sdo-timeout", "5"]
