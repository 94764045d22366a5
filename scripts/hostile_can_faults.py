"""Issue 25, item 6: N runs of each injected CAN fault, each in its own process, stderr checked.

    PYTHONPATH=$PWD python scripts/hostile_can_faults.py [--runs 50] [--fault NAME ...]

Each run is ``powerball arm run-sequence --interface virtual`` on its own virtual channel with one
fault of ``tests/can_faults.py`` injected (bus-off after enable, bus-off right after connect,
bus-off on both sides, lost interface). A run passes when it exits 2, prints exactly one
``powerball arm: error`` line and no ``Traceback`` / ``Exception in thread`` anywhere on stderr.
Prints one line per fault: runs, passes, and the first failing stderr if any.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from can_faults import FAULTS, command, install  # noqa: E402


def one_run(fault: str, channel: str) -> int:
    """Inside the child process: inject ``fault`` and run the command; returns its exit status."""
    from powerball_pin.cli import main

    install(fault, setattr)
    code = main(command(channel))
    deadline = time.monotonic() + 5.0  # let python-can's threads end (and print, if they would)
    import threading

    while time.monotonic() < deadline and any(
        t.name.startswith(("Cyclic send task", "Notifier for bus")) for t in threading.enumerate()
    ):
        time.sleep(0.05)
    return code


def judge(code: int, err: str) -> bool:
    finals = [line for line in err.splitlines() if line.startswith("powerball arm: error")]
    return code == 2 and len(finals) == 1 and "Traceback" not in err \
        and "Exception in thread" not in err


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--fault", action="append", choices=FAULTS)
    parser.add_argument("--child", nargs=2, metavar=("FAULT", "CHANNEL"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        return one_run(*args.child)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT),
                                                                     os.environ.get("PYTHONPATH")]))}
    failed = 0
    for fault in args.fault or FAULTS:
        passes, first_bad = 0, None
        for run in range(args.runs):
            channel = f"faults-{os.getpid()}-{fault.replace(' ', '-')}-{run}"
            child = subprocess.run([sys.executable, __file__, "--child", fault, channel],
                                   capture_output=True, text=True, env=env, timeout=300)
            if judge(child.returncode, child.stderr):
                passes += 1
            elif first_bad is None:
                first_bad = f"exit {child.returncode}: {child.stderr[-2000:]}"
        failed += args.runs - passes
        print(f"{fault}: {passes}/{args.runs} runs without a traceback, one error line, exit 2",
              flush=True)
        if first_bad:
            print(f"  first failure: {first_bad}", flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
