"""Issue 15, network part: the live view listens on loopback only and its server ends with the
command.

The listening sockets are read from ``/proc/net/tcp`` and ``/proc/net/tcp6``
(Linux); the "remote client" is every local address that is not loopback.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.skipif(
    not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net/tcp"
)
LISTEN = "0A"


def listening_addresses(port: int) -> set[str]:
    """Local addresses (hex as in /proc) with a socket listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not Path(table).exists():
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, port_hex = fields[1].rsplit(":", 1)
            if fields[3] == LISTEN and int(port_hex, 16) == port:
                found.add(address)
    return found


def wait_for_exit(process_id: int, timeout_s: float = 15.0) -> bool:
    """True once ``process_id`` is gone (polled; the bound only keeps a broken build from hanging).
    """
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            os.kill(process_id, 0)
        except ProcessLookupError:
            return True
        try:  # reap it if it is our child
            if os.waitpid(process_id, os.WNOHANG)[0] == process_id:
                return True
        except ChildProcessError:
            pass
        time.sleep(0.05)
    return False


def test_the_live_view_listens_on_ipv4_loopback_only():
    from powerball_pin.visualization.server import start_viewer

    viewer = start_viewer()
    process = viewer.window.server_proc
    try:
        port = int(viewer.url().rsplit(":", 1)[1].split("/")[0])
        assert listening_addresses(port) == {
            "0100007F"
        }  # 127.0.0.1, and nothing on 0.0.0.0 or [::]
    finally:
        process.kill()
        process.wait()


SCRIPT = """
import sys, time
from powerball_pin.visualization.server import start_viewer, serve_until_interrupted
viewer = start_viewer()
print(viewer.window.server_proc.pid, flush=True)
serve_until_interrupted(viewer, open_browser=False, announce=lambda text: None)
"""


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGKILL])
def test_the_server_ends_with_the_command(signum):
    command = subprocess.Popen(
        [sys.executable, "-c", SCRIPT], stdout=subprocess.PIPE, cwd=Path(__file__).parent.parent
    )
    try:
        server_pid = int(command.stdout.readline())
        os.kill(command.pid, signum)
        command.wait(timeout=30)
        assert wait_for_exit(server_pid), "the Meshcat server outlived the command"
    finally:
        if command.poll() is None:
            command.kill()
