"""Scale check of the recording readers: 2 M joint rows + 1 M tracker frames (issue 15 item 12).

    python scripts/scale_readers.py [--joint-rows 2000000] [--tracker-frames 1000000] [--markers 3]

Writes a joint log (q and dq, 13 columns) and a tracker log (3 markers) with the project's
writers into a temporary directory, then reads each in a fresh subprocess and prints the wall
and CPU time and the child's peak resident memory (VmHWM, Linux) next to the size of the arrays the
log keeps. As a baseline in the same run it reads the same files with a whole-file ``numpy.loadtxt``
(what a reader that does not chunk costs), and prints the ratios.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHILD = r"""
import sys, time
kind, path = sys.argv[1], sys.argv[2]
start, cpu = time.perf_counter(), time.process_time()
if kind == "joints":
    from powerball_pin.measurement.readers.project_csv import read_joint_log
    log = read_joint_log(path)
    kept = log.q.nbytes + log.dq.nbytes + log.timestamps_ns.nbytes
elif kind == "tracker":
    from powerball_pin.measurement.readers.project_csv import read_tracker_log
    log = read_tracker_log(path)
    kept = log.positions.nbytes + log.timestamps_ns.nbytes
else:
    import numpy as np
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    kept = data.nbytes
elapsed, cpu = time.perf_counter() - start, time.process_time() - cpu
# VmHWM: the peak resident set of this process image
# (ru_maxrss would include the parent's before exec)
status = open("/proc/self/status").read().splitlines()
peak = next(int(line.split()[1]) * 1024 for line in status if line.startswith("VmHWM:"))
print(elapsed, cpu, peak, kept)
"""


def _child(kind: str, path: Path) -> tuple[float, float, int, int]:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, kind, str(path)],
        check=True,
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    elapsed, cpu, peak, kept = out.stdout.split()
    return float(elapsed), float(cpu), int(peak), int(kept)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--joint-rows", type=int, default=2_000_000)
    parser.add_argument("--tracker-frames", type=int, default=1_000_000)
    parser.add_argument("--markers", type=int, default=3)
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from powerball_pin.measurement.logs import JointLog, TrackerLog
    from powerball_pin.measurement.writers import write_joint_log, write_tracker_log

    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as directory:
        joints, tracker = Path(directory) / "joints.csv", Path(directory) / "tracker.csv"
        start = time.perf_counter()
        n = args.joint_rows
        stamps = 1_700_000_000_000_000_000 + np.arange(n, dtype=np.int64) * 4_000_000
        write_joint_log(
            joints, JointLog(stamps, rng.uniform(-3, 3, (n, 6)), rng.uniform(-1, 1, (n, 6)))
        )
        m = args.tracker_frames
        positions = rng.uniform(-2, 2, (m, args.markers, 3))
        positions[rng.random((m, args.markers)) < 0.02] = np.nan
        stamps = 1_700_000_000_000_000_000 + np.arange(m, dtype=np.int64) * 8_333_333
        write_tracker_log(
            tracker, TrackerLog(stamps, [f"m{k}" for k in range(args.markers)], positions)
        )
        print(
            f"wrote {n:,} joint rows ({joints.stat().st_size / 2**20:.0f} MiB) and {m:,} tracker "
            "frames "
            f"({tracker.stat().st_size / 2**20:.0f} MiB) in {time.perf_counter() - start:.1f} s"
        )
        for kind, path in (("joints", joints), ("tracker", tracker)):
            elapsed, cpu, peak, kept = _child(kind, path)
            print(
                f"read_{kind[:-1] if kind == 'joints' else kind}_log: {elapsed:.1f} s wall, "
                f"{cpu:.1f} s CPU, peak RSS "
                f"{peak / 2**20:.0f} MiB, arrays kept {kept / 2**20:.0f} MiB"
            )
        elapsed, cpu, peak, kept = _child("loadtxt", joints)
        print(
            "baseline whole-file numpy.loadtxt of the joint log (all floats, so not exact ns): "
            f"{elapsed:.1f} s "
            f"wall, {cpu:.1f} s CPU, peak RSS {peak / 2**20:.0f} MiB"
        )


if __name__ == "__main__":
    main()
