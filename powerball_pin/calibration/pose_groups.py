"""Which samples belong together? Poses of static campaigns, time blocks of continuous runs, and the
measured repeatability of repeated readings.

A **pose** is a set of rows whose joint angles agree within :data:`POSE_TOLERANCE` (rad, largest
absolute difference over the joints): consecutive rows within the tolerance of their predecessor
form a run, and runs whose first rows agree within the tolerance (a pose visited again later) are
one pose. A laser tracker's repeated readings of one configuration are therefore one pose: one
group of the cross-validation and of the held-out split (never split between training and test),
and their scatter about their mean is the measured repeatability.

The data are **static** when fewer than half of the samples have a usable non-zero joint velocity
(stop-and-measure: no timestamps, consecutive samples farther apart than the joints can move, or
repeated readings, whose central differences vanish inside a pose), or when the median step between
consecutive poses (:func:`pose_step`) is 0.1 rad or more (a continuous run is sampled far finer);
then the groups are the poses. Otherwise (a continuous run) the groups are contiguous time blocks
of samples, each pose run (a dwell) kept whole in the block of its first sample, because
neighbouring samples of a trajectory share their errors.

Repeatability (pooled over the poses with at least two readings, per tracker axis)::

    s^2 = sum_(pose, marker, reading) |y - mean_(pose, marker) y|^2 / (3 sum (n_(pose, marker) - 1))

metres per axis; the 3D repeatability of one reading is ``sqrt(3) s``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .observations import MarkerObservations

POSE_TOLERANCE = 1e-4
"""rad: rows whose joint angles differ by at most this on every joint are one pose (0.0057 deg,
about ten times the encoder noise of the Powerball's drives and far below any planned step between
poses)."""


def pose_runs(q: NDArray[np.float64], tolerance: float = POSE_TOLERANCE) -> NDArray[np.intp]:
    """Run index of every row: a new run starts where a joint moves by more than ``tolerance``.

    Args:
        q: (N, 6) joint angles in time order, rad.
        tolerance: rad.

    Returns:
        (N,) run indices 0, 1, ... in time order.
    """
    q = np.asarray(q, dtype=float)
    if q.shape[0] == 0:
        return np.zeros(0, dtype=np.intp)
    jumps = np.abs(np.diff(q, axis=0)).max(axis=1) > tolerance
    return np.concatenate([[0], np.cumsum(jumps)]).astype(np.intp)


def pose_step(q: NDArray[np.float64], tolerance: float = POSE_TOLERANCE) -> float:
    """The median step between consecutive pose runs: the largest joint change, rad.

    Args:
        q: (N, 6) joint angles in time order, rad.
        tolerance: rad (steps within it are repeated readings, not steps).

    Returns:
        The median over the steps larger than ``tolerance`` (0 without any).
    """
    q = np.asarray(q, dtype=float)
    if q.shape[0] < 2:
        return 0.0
    steps = np.abs(np.diff(q, axis=0)).max(axis=1)
    steps = steps[steps > tolerance]
    return float(np.median(steps)) if steps.size else 0.0


def pose_index(q: NDArray[np.float64], tolerance: float = POSE_TOLERANCE) -> NDArray[np.intp]:
    """Pose index of every row (module docstring): runs, and the runs that revisit a pose merged.

    Args:
        q: (N, 6) joint angles, rad.
        tolerance: rad (largest absolute joint difference of one pose).

    Returns:
        (N,) pose indices 0..P-1, numbered in the order of their first row.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    runs = pose_runs(q, tolerance)
    if runs.size == 0:
        return runs
    first = np.flatnonzero(np.concatenate([[True], np.diff(runs) > 0]))
    pairs = cKDTree(np.asarray(q, dtype=float)[first]).query_pairs(tolerance, p=np.inf,
                                                                   output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])),
                       shape=(first.size, first.size))
    _, component = connected_components(graph, directed=False)
    # renumber by first appearance, so pose 0 is the first row's
    _, order = np.unique(component, return_index=True)
    rank = np.empty(order.size, dtype=np.intp)
    rank[np.argsort(order)] = np.arange(order.size)
    return rank[component[runs]]


@dataclass(frozen=True)
class Repeatability:
    """The scatter of repeated readings of one pose: pooled standard deviation per tracker axis.

    ``sigma_m`` pools the three axes (m per axis), ``sigma_xyz_m`` each axis, ``degrees_of_freedom``
    is sum (n - 1) over the (pose, marker) sets with readings, ``repeated_poses`` the poses with at
    least two readings; without any, the sigmas are None.
    """

    poses: int
    readings: int
    repeated_poses: int
    degrees_of_freedom: int
    sigma_m: float | None
    sigma_xyz_m: tuple[float, float, float] | None
    tolerance_rad: float = POSE_TOLERANCE

    def to_dict(self) -> dict:
        """The repeatability as JSON types (``report.json`` ``repeatability``).

        Returns:
            ``poses``, ``readings``, ``repeated_poses``, ``degrees_of_freedom``, ``sigma_m`` (per
            axis, pooled), ``sigma_xyz_m``, ``point_rms_m`` (sqrt(3) sigma) and
            ``pose_tolerance_rad``.
        """
        return {
            "poses": self.poses,
            "readings": self.readings,
            "repeated_poses": self.repeated_poses,
            "degrees_of_freedom": self.degrees_of_freedom,
            "sigma_m": self.sigma_m,
            "sigma_xyz_m": None if self.sigma_xyz_m is None else list(self.sigma_xyz_m),
            "point_rms_m": None if self.sigma_m is None else float(np.sqrt(3.0) * self.sigma_m),
            "pose_tolerance_rad": self.tolerance_rad,
        }


def repeatability(observations: MarkerObservations, pose: NDArray[np.intp],
                  tolerance: float = POSE_TOLERANCE) -> Repeatability:
    """The measured repeatability of the repeated readings (module docstring).

    Args:
        observations: the samples (positions NaN where a marker was lost).
        pose: (N,) pose index of every row.
        tolerance: the pose tolerance used (rad), for the report.

    Returns:
        :class:`Repeatability`.
    """
    count = int(pose.max()) + 1 if pose.size else 0
    positions = observations.positions
    seen = observations.valid  # (N, K)
    squares = np.zeros(3)
    dof = 0
    per_pose = np.bincount(pose, minlength=count)
    for k in range(observations.marker_count):
        rows = seen[:, k]
        n = np.bincount(pose[rows], minlength=count).astype(float)
        sums = np.zeros((count, 3))
        np.add.at(sums, pose[rows], positions[rows, k])
        means = sums / np.maximum(n, 1.0)[:, None]
        squares += ((positions[rows, k] - means[pose[rows]]) ** 2).sum(axis=0)
        dof += int(np.sum(np.maximum(n - 1, 0)))
    sigma = None if dof == 0 else float(np.sqrt(squares.sum() / (3 * dof)))
    sigma_xyz = None if dof == 0 else tuple(float(s) for s in np.sqrt(squares / dof))
    return Repeatability(count, int(pose.size), int(np.sum(per_pose > 1)), dof, sigma,
                         sigma_xyz, tolerance)  # type: ignore[arg-type]


def time_block_groups(q: NDArray[np.float64], blocks: int,
                      tolerance: float = POSE_TOLERANCE) -> NDArray[np.intp]:
    """Group of every sample of a continuous run: ``blocks`` contiguous time blocks, each pose run
    (a dwell) whole in the block of its first sample.

    Args:
        q: (N, 6) joint angles in time order, rad.
        blocks: the number of time blocks (at most N).
        tolerance: the pose tolerance, rad.

    Returns:
        (N,) group indices, non-decreasing; groups without samples are skipped (indices 0..G-1).
    """
    n = q.shape[0]
    blocks = max(1, min(blocks, n))
    block = (np.arange(n) * blocks) // max(n, 1)
    runs = pose_runs(q, tolerance)
    first = np.flatnonzero(np.concatenate([[True], np.diff(runs) > 0])) if n else runs
    block = block[first][runs] if n else block
    return np.unique(block, return_inverse=True)[1].astype(np.intp)
