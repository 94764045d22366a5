"""Candidate static poses of a campaign: inside the joint limits less a margin, inside an optional
workspace box, every marker inside the tracker's view cone.

Conventions (SI, world frame = the robot's world, ``T_base_to_world`` applied):

* the margin (rad) is kept on both sides of every joint's range: ``lower + margin <= q <= upper -
  margin``;
* the workspace box is axis-aligned in the world frame, ``(x_min, y_min, z_min, x_max, y_max,
  z_max)`` metres, and must hold every marker and the flange origin;
* the tracker sits at ``position`` (m, world) and looks at ``look_at`` (m, world); a marker is
  visible when the angle between that optical axis and the line of sight to the marker is at most
  ``cone_half_angle`` (rad) and the marker is at least ``min_range`` metres away. Occlusion by the
  arm's own links and the markers' acceptance angle are not modelled (review the plan in
  ``powerball view plan``).

:func:`pose_violations` states, per pose, which of these a configuration breaks (the tests and the
``plan`` command use it on the chosen poses); :func:`sample_candidates` draws uniform
configurations in the reduced joint box and keeps those that pass.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.synthetic import DEFAULT_MARKER_OFFSETS, SyntheticTruth, marker_positions
from ..errors import PlanningError
from ..model.dh_kinematics import forward_kinematics_dh
from ..model.robot_model import RobotModel
from ..model.transforms import invert_transform

DEFAULT_MARGIN = math.radians(5.0)
"""Distance (rad) kept from each joint limit (the margin of the motion sequences)."""
MAX_DRAW_ROUNDS = 200
"""Rounds of uniform draws :func:`sample_candidates` makes before it reports too few feasible
(it gives up after :data:`EMPTY_ROUNDS` rounds when none at all was feasible)."""
EMPTY_ROUNDS = 10


@dataclass(frozen=True)
class Tracker:
    """A tracker at ``position`` (3,) m in the world, looking at ``look_at`` (3,) m, seeing the
    markers within ``cone_half_angle`` rad of its optical axis and at least ``min_range`` m away.
    """

    position: NDArray[np.float64]
    look_at: NDArray[np.float64]
    cone_half_angle: float
    min_range: float = 0.3

    def __post_init__(self) -> None:
        position = np.asarray(self.position, dtype=float).reshape(-1)
        look_at = np.asarray(self.look_at, dtype=float).reshape(-1)
        if position.shape != (3,) or look_at.shape != (3,):
            raise PlanningError("tracker position and look-at point must be 3 values (m) each")
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(look_at))):
            raise PlanningError("tracker position and look-at point must be finite metres")
        if np.linalg.norm(look_at - position) < 1e-6:
            raise PlanningError("the tracker cannot look at its own position")
        if not 0.0 < self.cone_half_angle < math.pi:
            raise PlanningError(
                f"view cone half-angle must be in (0, 180) deg, got "
                f"{math.degrees(self.cone_half_angle):g} deg"
            )
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "look_at", look_at)

    @property
    def axis(self) -> NDArray[np.float64]:
        """Unit optical axis in the world, from the tracker to its look-at point."""
        direction = self.look_at - self.position
        return direction / np.linalg.norm(direction)

    @property
    def transform_world_to_camera(self) -> NDArray[np.float64]:
        """T_world_to_camera (4, 4): camera z along the optical axis, x horizontal (the world's
        x axis when the tracker looks straight down or up)."""
        z = self.axis
        x = np.cross(z, [0.0, 0.0, 1.0])
        if np.linalg.norm(x) < 1e-6:
            x = np.array([1.0, 0.0, 0.0]) - z[0] * z
        x /= np.linalg.norm(x)
        camera_to_world = np.eye(4)
        camera_to_world[:3, :3] = np.column_stack([x, np.cross(z, x), z])
        camera_to_world[:3, 3] = self.position
        return invert_transform(camera_to_world)

    def visible(self, points_world: ArrayLike) -> NDArray[np.bool_]:
        """Which points the tracker sees.

        Args:
            points_world: (..., 3) m in the world.

        Returns:
            (...) booleans: within the cone half-angle of the axis and at least ``min_range`` away.
        """
        sight = np.asarray(points_world, dtype=float) - self.position
        distance = np.linalg.norm(sight, axis=-1)
        cosine = (sight @ self.axis) / np.maximum(distance, 1e-12)
        return (distance >= self.min_range) & (cosine >= math.cos(self.cone_half_angle))


def marker_layout(count: int) -> NDArray[np.float64]:
    """Marker offsets on the flange (m) for ``count`` markers.

    Up to three: the first rows of the calibration's synthetic layout
    (:data:`powerball_pin.calibration.synthetic.DEFAULT_MARKER_OFFSETS`); beyond, the rest on a
    ring of radius 0.07 m, 0.06 m in front of the flange.

    Args:
        count: K, 1..12.

    Returns:
        (K, 3) m in the flange frame.

    Raises:
        PlanningError: ``count`` outside 1..12.
    """
    if not 1 <= count <= 12:
        raise PlanningError(f"marker count must be 1..12, got {count}")
    if count <= DEFAULT_MARKER_OFFSETS.shape[0]:
        return DEFAULT_MARKER_OFFSETS[:count].copy()
    extra = count - DEFAULT_MARKER_OFFSETS.shape[0]
    angles = 2 * math.pi * (np.arange(extra) + 0.5) / extra
    ring = np.column_stack([0.07 * np.cos(angles), 0.07 * np.sin(angles), np.full(extra, 0.06)])
    return np.vstack([DEFAULT_MARKER_OFFSETS, ring])


def checked_box(workspace: ArrayLike | None) -> NDArray[np.float64] | None:
    """The workspace box as (6,) metres (x_min, y_min, z_min, x_max, y_max, z_max), or None.

    Args:
        workspace: six values in that order, or None.

    Returns:
        (6,) floats, or None.

    Raises:
        PlanningError: not six finite values, or a minimum not below its maximum.
    """
    if workspace is None:
        return None
    box = np.asarray(workspace, dtype=float).reshape(-1)
    if box.shape != (6,) or not np.all(np.isfinite(box)):
        raise PlanningError("workspace box must be six finite values: x_min,y_min,z_min,"
                            "x_max,y_max,z_max (m)")
    for axis, name in enumerate("xyz"):
        if not box[axis] < box[axis + 3]:
            raise PlanningError(f"workspace box: {name}_min {box[axis]:g} m is not below "
                                f"{name}_max {box[axis + 3]:g} m")
    return box


def marker_positions_world(model: RobotModel, q: ArrayLike, marker_offsets: ArrayLike,
                           ) -> NDArray[np.float64]:
    """World positions of flange-mounted markers (the calibration's synthetic tracker model with
    the identity as ``T_world_to_camera``, no noise).

    Args:
        model: the robot (its DH table, betas, base).
        q: (N, 6) joint angles, rad.
        marker_offsets: (K, 3) m in the flange frame.

    Returns:
        (N, K, 3) m.
    """
    truth = SyntheticTruth(model, np.eye(4), np.asarray(marker_offsets, dtype=float), 0.0)
    return marker_positions(truth, q)


def pose_violations(model: RobotModel, q: ArrayLike, marker_offsets: ArrayLike,
                    margin: float = DEFAULT_MARGIN, workspace: ArrayLike | None = None,
                    tracker: Tracker | None = None) -> list[list[str]]:
    """What each configuration breaks: joint limits less the margin, the box, the visibility.

    Args:
        model: the robot.
        q: (N, 6) joint angles, rad.
        marker_offsets: (K, 3) m in the flange frame.
        margin: distance from each joint limit, rad.
        workspace: the box (see :func:`checked_box`), or None.
        tracker: the tracker, or None (no visibility check).

    Returns:
        One list per configuration of short statements (empty when the pose is feasible).
    """
    q = np.atleast_2d(np.asarray(q, dtype=float))
    ok_joints, ok_box, ok_view = _feasibility(model, q, marker_offsets, margin,
                                              checked_box(workspace), tracker)
    out: list[list[str]] = []
    lower, upper = model.joint_limits()
    for n in range(q.shape[0]):
        problems = [f"joint {j + 1} at {math.degrees(q[n, j]):.2f} deg is within "
                    f"{math.degrees(margin):g} deg of its limits [{math.degrees(lower[j]):.1f}, "
                    f"{math.degrees(upper[j]):.1f}]" for j in np.flatnonzero(~ok_joints[n])]
        if not ok_box[n]:
            problems.append("a marker or the flange is outside the workspace box")
        problems += [f"marker {k + 1} is outside the tracker's view" for k in
                     np.flatnonzero(~ok_view[n])]
        out.append(problems)
    return out


def _feasibility(model: RobotModel, q: NDArray[np.float64], marker_offsets: ArrayLike,
                 margin: float, box: NDArray[np.float64] | None, tracker: Tracker | None,
                 ) -> tuple[NDArray[np.bool_], NDArray[np.bool_], NDArray[np.bool_]]:
    """(N, 6) joints inside limits less margin, (N,) inside the box, (N, K) markers visible."""
    lower, upper = model.joint_limits()
    ok_joints = (q >= lower + margin) & (q <= upper - margin)
    markers = np.asarray(marker_offsets, dtype=float).reshape(-1, 3)
    ok_box = np.ones(q.shape[0], dtype=bool)
    ok_view = np.ones((q.shape[0], markers.shape[0]), dtype=bool)
    if box is None and tracker is None:
        return ok_joints, ok_box, ok_view
    points = marker_positions_world(model, q, markers)
    if box is not None:
        flange = forward_kinematics_dh(model, q)[:, None, :3, 3]
        every = np.concatenate([points, flange], axis=1)
        ok_box = np.all((every >= box[:3]) & (every <= box[3:]), axis=(1, 2))
    if tracker is not None:
        ok_view = tracker.visible(points)
    return ok_joints, ok_box, ok_view


def sample_candidates(model: RobotModel, count: int, rng: np.random.Generator,
                      marker_offsets: ArrayLike, margin: float = DEFAULT_MARGIN,
                      workspace: ArrayLike | None = None, tracker: Tracker | None = None,
                      range_fraction: float = 1.0) -> NDArray[np.float64]:
    """``count`` feasible configurations, uniform in the joint box less the margin, then filtered
    by the workspace box and the tracker's view.

    With ``range_fraction`` < 1 the draw is that of
    :func:`powerball_pin.motion.sequences.static_pose_sequence`'s random poses: the central
    fraction of each joint's range, less the margin.

    Args:
        model: the robot.
        count: how many.
        rng: the random generator.
        marker_offsets: (K, 3) m in the flange frame.
        margin: distance from each joint limit, rad.
        workspace: the box (see :func:`checked_box`), or None.
        tracker: the tracker, or None.
        range_fraction: central part of each joint range drawn from, in (0, 1].

    Returns:
        (count, 6) rad.

    Raises:
        PlanningError: a margin that leaves no range, or fewer than ``count`` feasible poses after
            :data:`MAX_DRAW_ROUNDS` rounds of draws (names the share that passed).
    """
    if count < 1:
        raise PlanningError(f"need at least one candidate pose, got {count}")
    lower, upper = model.joint_limits()
    centre, half = 0.5 * (lower + upper), 0.5 * (upper - lower) * range_fraction - margin
    low, high = centre - half, centre + half
    if not 0.0 < range_fraction <= 1.0:
        raise PlanningError(f"range fraction must be in (0, 1], got {range_fraction}")
    if np.any(low >= high):
        joint = int(np.argmax(low >= high))
        raise PlanningError(f"a margin of {math.degrees(margin):g} deg leaves joint {joint + 1} no "
                            "range inside its limits")
    box = checked_box(workspace)
    kept: list[NDArray[np.float64]] = []
    found = drawn = 0
    batch = max(1000, count)
    for rounds in range(MAX_DRAW_ROUNDS):
        if rounds == EMPTY_ROUNDS and found == 0:
            break
        q = rng.uniform(low, high, size=(batch, model.dof))
        _, ok_box, ok_view = _feasibility(model, q, marker_offsets, margin, box, tracker)
        good = q[ok_box & ok_view.all(axis=1)]
        kept.append(good)
        found += good.shape[0]
        drawn += batch
        if found >= count:
            return np.concatenate(kept)[:count]
    raise PlanningError(f"only {found} of {drawn} random poses inside the joint limits are inside "
                        f"the workspace box with every marker in the tracker's view "
                        f"({100.0 * found / drawn:.3f} %): widen the box or the view cone, or "
                        "move the tracker")
