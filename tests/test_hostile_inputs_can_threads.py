"""Issue 25, item 6 and the EMCY item: python-can's threads never print a traceback under bus-off
(either side) or a lost interface, and a damaged (1-byte) EMCY frame stops the arm.

One run of each fault here (``scripts/hostile_can_faults.py`` runs 50 of each, one process per
run); stderr is captured whole (``capsys``: what ``threading.excepthook`` prints goes there).
"""

from __future__ import annotations

import itertools
import threading
import time

import can
import pytest
from can_faults import FAULTS, command, install

from powerball_pin.can.arm import Arm, ArmConfig
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.cli import main

_channels = itertools.count()


def _library_threads() -> list[str]:
    return [t.name for t in threading.enumerate()
            if t.name.startswith(("Cyclic send task", "Notifier for bus"))]


@pytest.mark.parametrize("fault", FAULTS)
def test_no_traceback_from_any_thread_under_a_bus_fault(fault, capsys, monkeypatch):
    # Python's own hook, as outside pytest (pytest's turns thread exceptions into warnings)
    monkeypatch.setattr(threading, "excepthook", threading.__excepthook__)
    install(fault, monkeypatch.setattr)
    code = main(command(f"hostile-threads-{next(_channels)}-{time.monotonic_ns()}"))
    deadline = time.monotonic() + 5.0  # python-can's threads end on their own after the fault
    while _library_threads() and time.monotonic() < deadline:
        time.sleep(0.05)
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err and "Exception in thread" not in err, err
    finals = [line for line in err.splitlines() if line.startswith("powerball arm: error")]
    assert len(finals) == 1, err


def test_a_one_byte_emcy_frame_stops_the_arm(monkeypatch):
    channel = f"hostile-emcy-{time.monotonic_ns()}"
    config = ArmConfig(interface="virtual", channel=channel, feedback_limit_s=0.5,
                       heartbeat_timeout_s=1.0, consumer_heartbeat_ms=1000,
                       sync_loss_timeout_ms=1000, sdo_timeout_s=2.0)
    from powerball_pin import default_model

    with SimulatedArm(channel=channel), Arm(default_model(), config) as arm:
        node = config.node_ids[0]
        with can.Bus(interface="virtual", channel=channel) as bus:
            bus.send(can.Message(arbitration_id=0x80 + node, data=b"\x10",
                                 is_extended_id=False))
        deadline = time.monotonic() + 5.0
        while arm.supervisor.fault is None and time.monotonic() < deadline:
            time.sleep(0.01)
        assert arm.supervisor.fault is not None
        assert "1 bytes" in arm.supervisor.fault.message and f"node {node}" in \
            arm.supervisor.fault.message
