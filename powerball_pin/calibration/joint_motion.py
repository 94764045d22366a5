"""Which joints moved when: runs of samples with one set of moving joints, and their labels.

The plots and the calibration view label every stretch of a recording with the joint(s) that
moved in it (``J2``, ``J2+J3``), so an error hump can be read as "joint 2's sweep".

A joint moves on a step larger than ``step_tolerance`` or 8 x the median absolute step over all
joints (the rule of :func:`.circle_point_analysis.find_joint_segments`, so resting joints'
encoder noise does not split a run). Runs shorter than ``min_samples`` samples are left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from .circle_point_analysis import DEFAULT_STEP_TOLERANCE

MIN_RUN_SAMPLES = 5


@dataclass(frozen=True)
class MotionRun:
    """Samples ``start:stop`` during which exactly the (0-based) ``joints`` moved."""

    joints: tuple[int, ...]
    start: int
    stop: int

    @property
    def label(self) -> str:
        """``J2`` or ``J2+J3`` (1-based joint numbers), ``J1-J6`` for all six."""
        return joints_label(self.joints)


def joints_label(joints: tuple[int, ...]) -> str:
    """``J2``, ``J2+J3``, or ``J1-J6`` for all six (0-based joints in, 1-based numbers out).

    Args:
        joints: 0-based joint indices, increasing.

    Returns:
        The label.
    """
    if len(joints) == 6 and joints == tuple(range(6)):
        return "J1-J6"
    return "+".join(f"J{j + 1}" for j in joints)


def moving_joint_runs(q: ArrayLike, step_tolerance: float = DEFAULT_STEP_TOLERANCE,
                      min_samples: int = MIN_RUN_SAMPLES) -> list[MotionRun]:
    """Runs of samples with the same non-empty set of moving joints, in time order.

    Sample n belongs to a run when the step from n - 1 to n or from n to n + 1 moves the
    run's joints (and no other); rests are not runs. Two runs of the same joints less than
    ``min_samples`` apart (a blip of another set between them) are one.

    Args:
        q: (N, J) joint angles, rad.
        step_tolerance: the smallest step that counts as motion, rad.
        min_samples: the fewest samples of a run that is kept.

    Returns:
        :class:`MotionRun` per run.
    """
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[0] < 2:
        return []
    steps = np.abs(np.diff(q, axis=0))
    finite = steps[np.isfinite(steps)]
    threshold = max(step_tolerance, 8.0 * float(np.median(finite)) if finite.size else 0.0)
    moving = steps > threshold
    code = moving @ (1 << np.arange(q.shape[1]))  # bit j set: joint j moved on that step
    edges = np.flatnonzero(np.diff(code)) + 1
    starts = np.r_[0, edges]
    stops = np.r_[edges, code.size]
    runs: list[MotionRun] = []
    for begin, end in zip(starts, stops, strict=True):  # steps begin..end-1: samples begin..end
        mask = int(code[begin])
        if mask and end + 1 - begin >= min_samples:
            joints = tuple(j for j in range(q.shape[1]) if mask >> j & 1)
            if runs and runs[-1].joints == joints and begin - runs[-1].stop < min_samples:
                runs[-1] = MotionRun(joints, runs[-1].start, int(end + 1))  # across a blip
            else:
                runs.append(MotionRun(joints, int(begin), int(end + 1)))
    return runs
