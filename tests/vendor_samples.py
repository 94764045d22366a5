"""The small sample tracker files under ``tests/data/vendor/`` (one per vendor format), made by the
writers of :mod:`vendor_files` from one known log.

    PYTHONPATH=. python tests/vendor_samples.py   # rewrites tests/data/vendor/*

The log: two markers on a 0.5 m arm sweeping 0.3 rad about the vertical in 12 frames at 100 Hz
(camera frame, m), marker ``tip`` lost in frame 6 (index 5); the first frame at
2026-01-01 12:00:00 UTC. ``joints.csv`` has one joint row per frame, so the point list converts
as 12 static poses paired with it. ``tests/test_vendor_samples.py`` converts each file and
compares it with this log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from vendor_files import write_motive, write_points, write_qualisys, write_vicon

from powerball_pin.measurement.logs import JointLog, TrackerLog
from powerball_pin.measurement.writers import write_joint_log

DIRECTORY = Path(__file__).parent / "data" / "vendor"
RATE_HZ = 100
FRAMES = 12
START_NS = 1_767_268_800 * 10**9  # 2026-01-01T12:00:00Z
FILES = {"motive": "motive_take.csv", "vicon": "vicon_trial.csv", "qualisys": "qualisys_run.tsv",
         "points": "laser_points.csv"}


def sample_angles() -> np.ndarray:
    """(FRAMES, 6) joint angles, rad: joint 1 sweeps 0 -> 0.3 rad, the others rest."""
    q = np.zeros((FRAMES, 6))
    q[:, 0] = np.linspace(0.0, 0.3, FRAMES)
    q[:, 1] = 0.5
    return q


def sample_log() -> TrackerLog:
    """The tracker log every sample file holds (m, camera frame, NaN = lost)."""
    angle = sample_angles()[:, 0]
    base = np.array([0.1, -0.2, 1.5])
    positions = np.empty((FRAMES, 2, 3))
    for k, radius in enumerate((0.5, 0.55)):
        positions[:, k] = base + np.c_[radius * np.cos(angle), radius * np.sin(angle),
                                       np.full(FRAMES, 0.02 * k)]
    positions[5, 1] = np.nan
    times = START_NS + np.arange(FRAMES, dtype=np.int64) * (10**9 // RATE_HZ)
    return TrackerLog(times, ["base_marker", "tip"], positions)


def write_samples(directory: Path = DIRECTORY) -> dict[str, Path]:
    """Write the four sample files and ``joints.csv`` into ``directory``.

    Returns:
        Their paths by format (and ``joints``).
    """
    directory.mkdir(parents=True, exist_ok=True)
    log = sample_log()
    paths = {fmt: directory / name for fmt, name in FILES.items()}
    write_motive(paths["motive"], log, RATE_HZ)
    write_vicon(paths["vicon"], log, RATE_HZ)
    write_qualisys(paths["qualisys"], log, RATE_HZ)
    write_points(paths["points"], log)
    paths["joints"] = directory / "joints.csv"
    write_joint_log(paths["joints"], JointLog(log.timestamps_ns, sample_angles()),
                    comment="sample joint log: one row per tracker frame / laser pose")
    return paths


if __name__ == "__main__":
    for path in write_samples().values():
        print(path)
