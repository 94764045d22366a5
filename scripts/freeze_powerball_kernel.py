"""Freeze the Powerball kernel's answers as the bitwise reference of tests/test_opw_kernel.py.

Run it once with main (before issue 31's generalised OPW kernel) first on the path::

    PYTHONPATH=/path/to/main python scripts/freeze_powerball_kernel.py \
        tests/data/powerball_kernel_reference.npz

400 poses (FK of random configurations inside the limits; every tenth a stretched elbow, an aligned
wrist, the candle with random q4, q6, or the arm upright with the wrist centre on axis 1; every 50th
out of reach) in five kernel modes (previous, seeding, twins kept), interpreted kernel, phase 0.
The file stores the poses (metres), previous configurations and limits (rad), and per mode the
(400, 48) angles (rad), (400, 8) flags and (400,) statuses.
"""

from __future__ import annotations

import sys

import numpy as np

from powerball_pin import default_model, forward_kinematics_dh
from powerball_pin.ik.analytic import kernel_constants
from powerball_pin.ik.geometry import nominal_geometry
from powerball_pin.ik.nominal_equations import constants_array, pose_branches

VARIANTS = [(False, False, False), (True, False, False), (False, True, False),
            (False, False, True), (True, True, True)]  # (has_previous, seeding, keep_twins)


def main(path: str) -> None:
    """Write the reference to ``path`` (.npz)."""
    model = default_model()
    rng = np.random.default_rng(31)
    count = 400
    q = model.random_configurations(count, rng)
    kind = np.arange(count) % 10
    q[kind == 1, 2] = 0.0
    q[kind == 2, 4] = 0.0
    candle = kind == 3
    q[candle] = 0.0
    q[candle, 3] = rng.uniform(-2.5, 2.5, candle.sum())
    q[candle, 5] = rng.uniform(-2.5, 2.5, candle.sum())
    q[kind == 4, 1:3] = 0.0
    poses = forward_kinematics_dh(model, q)
    poses[::50, :3, 3] *= 3.0
    previous = model.random_configurations(count, rng)
    lower, upper = model.joint_limits()
    c = constants_array(kernel_constants(nominal_geometry(model)), lower, upper).tolist()
    angles = np.zeros((len(VARIANTS), count, 48))
    flags = np.zeros((len(VARIANTS), count, 8), dtype=np.int64)
    status = np.zeros((len(VARIANTS), count), dtype=np.int64)
    for v, (has_previous, seeding, keep_twins) in enumerate(VARIANTS):
        for i in range(count):
            out, bits = [0.0] * 48, [0] * 8
            reference = previous[i].tolist() if has_previous else [0.0] * 6
            status[v, i] = pose_branches(c, poses[i].reshape(16).tolist(), 0, reference,
                                         has_previous, seeding, keep_twins, out, bits,
                                         [0.0] * 57, 1, 0)
            angles[v, i], flags[v, i] = out, bits
    np.savez_compressed(path, poses=poses, previous=previous, variants=np.array(VARIANTS),
                        q=angles, flags=flags, status=status, lower=lower, upper=upper)
    print(f"wrote {path}: {(status == 0).sum()} solved calls")


if __name__ == "__main__":
    main(sys.argv[1])
