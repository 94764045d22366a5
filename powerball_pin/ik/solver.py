"""Inverse kinematics of a Powerball-type 6R arm: input/output objects and the solver.

``solve_ik(model, T)`` returns an :class:`IKResult` with every solution
(:class:`IKSolution`: joint angles, topology code of thesis Table 4.3,
singular flag, joint-limit flag, distance to the previous configuration),
the nearest one and the topologies dropped with their reason. Targets are the
pose of the flange or of a named fixed frame (tool) in the world.

Two paths, named in ``IKResult.method``:

* ``"analytic"``: the model is of the exact nominal type
  (:mod:`powerball_pin.ik.geometry`); the closed form of thesis section 4.2
  is exact.
* ``"refined"``: any other model (calibrated DH table, wrist offsets); the
  analytic branches of the nearest nominal-type geometry seed a damped Newton
  refinement on Pinocchio's frame Jacobian to 1e-10 m and 1e-10 rad
  (:mod:`powerball_pin.ik.refine`); branches that do not converge are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from operator import attrgetter
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import IKError
from ..model.robot_model import FLANGE_FRAME, RobotModel
from .analytic import AnalyticSolution, kernel_constants, solve_analytic, solve_branches
from .batch import BatchIKResult, analytic_poses
from .geometry import NominalGeometry, nearest_nominal_geometry, nominal_geometry
from .limits import (
    LIMIT_TOLERANCE,
    MAX_ROUNDOFF_TOLERANCE,
    TWO_PI,
    roundoff_tolerance,
    within_limits_with_roundoff,
    wrap_angle,
    wrap_angles,
)
from .refine import SINGULAR_VALUE_TOLERANCE, refine
from .refine_batch import refine_batch
from .topology import TOPOLOGIES

ROTATION_TOLERANCE_INPUT = 1e-6
"""Largest |R^T R - I| entry accepted in a target pose (a rotation given to ~6 decimals)."""

DUPLICATE_TOLERANCE = 1e-7
"""Refined branches closer than this (rad, every joint) are the same configuration."""

_HUGE = 1e300
"""Translations beyond this take the detailed check (which tells infinite from finite)."""

_by_distance = attrgetter("distance_to_previous")


@dataclass(slots=True, eq=False)
class IKSolution:
    """One configuration reaching the target.

    ``q`` joint angles (rad, wrapped into the joint range where possible);
    ``topology`` the code of Table 4.3 (wrist, elbow, shoulder bits);
    ``singular`` True at an elbow, shoulder or wrist singularity (``singularity`` says which);
    ``distance_to_previous`` Euclidean joint distance (rad) to the previous configuration, if given;
    ``iterations``, ``position_error`` (m), ``rotation_error`` (rad): refinement figures
    (0 and None on the analytic path, which is exact to round-off).
    """

    q: NDArray[np.float64]
    topology: str
    singular: bool
    within_limits: bool
    distance_to_previous: float | None = None
    singularity: str = ""
    iterations: int = 0
    position_error: float | None = None
    rotation_error: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "q": [float(x) for x in self.q], "topology": self.topology, "singular": self.singular,
            "singularity": self.singularity, "within_limits": self.within_limits,
            "distance_to_previous": self.distance_to_previous, "iterations": self.iterations,
            "position_error": self.position_error, "rotation_error": self.rotation_error,
        }


@dataclass(frozen=True)
class IKResult:
    """All IK solutions of one target pose.

    ``solutions``: the usable ones (inside the joint limits when ``respect_limits``),
    sorted by distance to ``previous`` when given, else in Table 4.3 order.
    ``all_solutions``: every distinct branch that reaches the pose, limits
    ignored, in Table 4.3 order (each with its ``within_limits`` flag).
    ``dropped``: topology -> reason for each code not in ``solutions``
    ("unreachable: ...", "outside joint limits: ...", "same configuration as
    ...", "did not converge ..."). ``reason``: why ``solutions`` is empty.
    On the analytic path the "outside joint limits" reasons are formatted when
    ``dropped`` is first read (it is a property over the stored entries).
    """

    solutions: list[IKSolution]
    all_solutions: list[IKSolution]
    dropped: dict[str, str]
    method: str
    frame: str
    previous: NDArray[np.float64] | None = None
    reason: str | None = None
    geometry: NominalGeometry | None = field(default=None, repr=False)

    @property
    def found(self) -> bool:
        return bool(self.solutions)

    @property
    def nearest(self) -> IKSolution | None:
        """The usable solution nearest ``previous`` (None without a previous configuration)."""
        if self.previous is None or not self.solutions:
            return None
        return self.solutions[0]

    def by_topology(self, topology: str) -> IKSolution | None:
        """The solution with this topology code among ``all_solutions``, or None."""
        for solution in self.all_solutions:
            if solution.topology == topology:
                return solution
        return None

    def to_dict(self) -> dict[str, Any]:
        nearest = self.nearest
        return {
            "method": self.method, "frame": self.frame,
            "units": {"angle": "rad", "length": "m"},
            "solutions": [s.to_dict() for s in self.solutions],
            "nearest": None if nearest is None else nearest.to_dict(),
            "dropped": dict(self.dropped), "reason": self.reason,
        }


def _check_pose(transform: ArrayLike, what: str = "target pose") -> list[list[float]]:
    """Rows of a finite rigid 4x4 transform, or ValueError naming the problem (pure Python: fast).

    The common case (a float64 4x4 array, last row exactly [0, 0, 0, 1], |R^T R - I| within the
    tolerance, det > 0, finite translation) is accepted with one chain of comparisons; anything
    else takes the detailed checks below, which raise with the reason (NaN fails every comparison).
    """
    if type(transform) is np.ndarray and transform.dtype == np.float64 and transform.shape == (4, 4):
        rows = transform.tolist()
        (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), (l0, l1, l2, l3) = rows
        t = ROTATION_TOLERANCE_INPUT
        if (-t <= r00 * r00 + r10 * r10 + r20 * r20 - 1.0 <= t and -t <= r01 * r01 + r11 * r11 + r21 * r21 - 1.0 <= t
                and -t <= r02 * r02 + r12 * r12 + r22 * r22 - 1.0 <= t and -t <= r00 * r01 + r10 * r11 + r20 * r21 <= t
                and -t <= r00 * r02 + r10 * r12 + r20 * r22 <= t and -t <= r01 * r02 + r11 * r12 + r21 * r22 <= t
                and (r10 * r21 - r20 * r11) * r02 + (r20 * r01 - r00 * r21) * r12 + (r00 * r11 - r10 * r01) * r22 > 0.0
                and -_HUGE < x < _HUGE and -_HUGE < y < _HUGE and -_HUGE < z < _HUGE
                and l0 == 0.0 and l1 == 0.0 and l2 == 0.0 and l3 == 1.0):
            return rows
    try:
        matrix = np.asarray(transform, dtype=float)
    except (TypeError, ValueError):
        raise IKError(f"{what} must be a 4x4 matrix of numbers") from None
    if matrix.shape != (4, 4):
        raise IKError(f"{what} must be a 4x4 homogeneous transform, got shape {matrix.shape}")
    rows = matrix.tolist()
    (r00, r01, r02, x), (r10, r11, r12, y), (r20, r21, r22, z), last = rows
    if not all(map(math.isfinite, (r00, r01, r02, x, r10, r11, r12, y, r20, r21, r22, z, *last))):
        raise IKError(f"{what} contains NaN or infinite values")
    if abs(last[0]) + abs(last[1]) + abs(last[2]) + abs(last[3] - 1.0) > 1e-9:
        raise IKError(f"{what}: last row must be [0, 0, 0, 1], got {last}")
    deviation = max(abs(r00 * r00 + r10 * r10 + r20 * r20 - 1.0), abs(r01 * r01 + r11 * r11 + r21 * r21 - 1.0),
                    abs(r02 * r02 + r12 * r12 + r22 * r22 - 1.0), abs(r00 * r01 + r10 * r11 + r20 * r21),
                    abs(r00 * r02 + r10 * r12 + r20 * r22), abs(r01 * r02 + r11 * r12 + r21 * r22))
    if deviation > ROTATION_TOLERANCE_INPUT:
        raise IKError(f"{what}: the 3x3 block is not a rotation (|R^T R - I| = {deviation:.2e} > "
                         f"{ROTATION_TOLERANCE_INPUT:g})")
    if (r10 * r21 - r20 * r11) * r02 + (r20 * r01 - r00 * r21) * r12 + (r00 * r11 - r10 * r01) * r22 < 0.0:
        raise IKError(f"{what}: the 3x3 block is a reflection (det = -1), not a rotation")
    return rows


def _pose_array(transforms: ArrayLike) -> NDArray[np.float64]:
    """(N, 4, 4) C-contiguous float64 array of the transforms (a single 4x4 is N = 1); shape checked only."""
    poses = np.ascontiguousarray(transforms, dtype=float)
    if poses.ndim == 2:
        poses = poses[None]
    if poses.ndim != 3 or poses.shape[1:] != (4, 4):
        raise IKError(f"target poses must be 4x4 transforms, shape (N, 4, 4), got {np.shape(transforms)}")
    return poses


class _BlockCheck:
    """The checks of :func:`_check_poses` on one (16, m) block of pose entries (rows = the 16 entries of
    the 4x4, row-major) as booleans; a failing block runs the full check, which raises naming the pose."""

    def __init__(self, poses: NDArray[np.float64]) -> None:
        self.poses = poses

    def __call__(self, block: NDArray[np.float64], start: int) -> None:
        if not _block_is_rigid(block):
            _check_poses(self.poses)


def _block_is_rigid(block: NDArray[np.float64]) -> bool:
    """True if all poses of the block pass :func:`_check_poses` (NaN fails every comparison here)."""
    if not np.isfinite(block[3:12:4]).all():  # the translations; NaN or inf in R fail the comparisons below
        return False
    last = np.abs(block[12])
    last += np.abs(block[13])
    last += np.abs(block[14])
    last += np.abs(block[15] - 1.0)
    if not last.max(initial=0.0) <= 1e-9:
        return False
    m = block.shape[1]
    rotation = block[:12].reshape(3, 4, m)
    columns = [rotation[:, j] for j in range(3)]  # (3, m) each
    tolerance = ROTATION_TOLERANCE_INPUT
    for j, k in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)):
        product = columns[j] * columns[k]
        entry = product[0] + product[1]
        entry += product[2]  # entry (j, k) of R^T R
        if j == k:
            entry -= 1.0
        if not (entry.min(initial=0.0) >= -tolerance and entry.max(initial=0.0) <= tolerance):
            return False
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = ([block[4 * i + j] for j in range(3)] for i in range(3))
    determinant = (r10 * r21 - r20 * r11) * r02
    determinant += (r20 * r01 - r00 * r21) * r12
    determinant += (r00 * r11 - r10 * r01) * r22
    return bool(determinant.min(initial=1.0) >= 0.0)


def _check_poses(transforms: ArrayLike) -> NDArray[np.float64]:
    """(N, 4, 4) finite rigid transforms, or ValueError naming the first bad pose."""
    poses = _pose_array(transforms)
    if not np.isfinite(poses).all():
        bad = ~np.isfinite(poses).all(axis=(1, 2))
        raise IKError(f"target pose {int(np.argmax(bad))} contains NaN or infinite values")
    last = np.abs(poses[:, 3, :3]).sum(axis=1) + np.abs(poses[:, 3, 3] - 1.0)
    if last.max(initial=0.0) > 1e-9:
        raise IKError(f"target pose {int(np.argmax(last > 1e-9))}: last row must be [0, 0, 0, 1]")
    # |R^T R - I| from the nine entries as (N,) vectors (fast: no small-axis reductions)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = [[poses[:, i, j] for j in range(3)] for i in range(3)]
    deviation = np.abs(r00 * r00 + r10 * r10 + r20 * r20 - 1.0)
    for value in (r01 * r01 + r11 * r11 + r21 * r21 - 1.0, r02 * r02 + r12 * r12 + r22 * r22 - 1.0,
                  r00 * r01 + r10 * r11 + r20 * r21, r00 * r02 + r10 * r12 + r20 * r22,
                  r01 * r02 + r11 * r12 + r21 * r22):
        np.maximum(deviation, np.abs(value), out=deviation)
    bad = deviation > ROTATION_TOLERANCE_INPUT
    if bad.any():
        k = int(np.argmax(bad))
        raise IKError(f"target pose {k}: the 3x3 block is not a rotation (|R^T R - I| = {deviation[k]:.2e})")
    determinant = (r10 * r21 - r20 * r11) * r02 + (r20 * r01 - r00 * r21) * r12 + (r00 * r11 - r10 * r01) * r22
    if (determinant < 0.0).any():
        raise IKError(f"target pose {int(np.argmax(determinant < 0.0))}: the 3x3 block is a reflection "
                         "(det = -1)")
    return poses


def _check_previous(previous: ArrayLike | None, dof: int) -> tuple[float, ...] | None:
    if previous is None:
        return None
    try:
        if type(previous) is np.ndarray and previous.dtype == np.float64 and previous.ndim == 1:
            q = tuple(previous.tolist())
        else:
            q = tuple(np.asarray(previous, dtype=float).reshape(-1).tolist())
    except (TypeError, ValueError):
        raise IKError("previous configuration must be joint angles (numbers, rad)") from None
    if len(q) != dof:
        raise IKError(f"previous configuration must have {dof} joint angles, got {len(q)}")
    if not all(map(math.isfinite, q)):
        raise IKError("previous configuration contains NaN or infinite joint angles")
    return q


def _invert(transform: NDArray[np.float64]) -> NDArray[np.float64]:
    inverse = np.eye(4)
    inverse[:3, :3] = transform[:3, :3].T
    inverse[:3, 3] = -transform[:3, :3].T @ transform[:3, 3]
    return inverse


class IKSolver:
    """IK for one :class:`RobotModel`; construct once and call :meth:`solve` or :meth:`solve_batch`."""

    def __init__(self, model: RobotModel) -> None:
        exact = nominal_geometry(model)
        self.model = model
        self.method = "analytic" if exact is not None else "refined"
        self.geometry: NominalGeometry = exact if exact is not None else nearest_nominal_geometry(model)
        lower, upper = model.joint_limits()
        self._lower, self._upper = lower.tolist(), upper.tolist()
        self._names = model.joint_names
        self._low = [x - LIMIT_TOLERANCE for x in self._lower]
        self._high = [x + LIMIT_TOLERANCE for x in self._upper]
        # beyond these (MAX_ROUNDOFF_TOLERANCE outside a limit) a joint is outside without the round-off recheck
        self._low_roundoff = [x - MAX_ROUNDOFF_TOLERANCE for x in self._lower]
        self._high_roundoff = [x + MAX_ROUNDOFF_TOLERANCE for x in self._upper]
        self._limit_text = [f" rad not in [{low:.4f}, {high:.4f}]" for low, high in zip(
            self._lower, self._upper, strict=True)]
        # joints whose range reaches past +-pi: there the 2 pi-equivalent inside the limits may not be principal
        self._wide_joints = [i for i in range(6) if self._lower[i] < -math.pi or self._upper[i] > math.pi]
        base = np.asarray(model.transform_base_to_world, dtype=float)
        self._base_inverse = None if np.array_equal(base, np.eye(4)) else _invert(base)
        self._tool_inverse: dict[str, NDArray[np.float64] | None] = {FLANGE_FRAME: None}
        self._kinematics = None
        self._constants = kernel_constants(self.geometry)

    @property
    def kinematics(self):
        """Pinocchio kinematics of the model (built on first use, for refinement)."""
        if self._kinematics is None:
            from ..model.kinematics import Kinematics

            self._kinematics = Kinematics(self.model)
        return self._kinematics

    def _tool(self, frame: str) -> NDArray[np.float64] | None:
        if frame not in self._tool_inverse:
            self._tool_inverse[frame] = _invert(self.model.transform_frame_to_flange(frame))
        return self._tool_inverse[frame]

    def flange_in_base(self, transform_frame_to_world: NDArray[np.float64], frame: str) -> NDArray[np.float64]:
        """``T_base^-1 T_frame_to_world T_frame_to_flange^-1``: the flange pose the chain must reach."""
        pose = np.asarray(transform_frame_to_world, dtype=float)
        tool = self._tool(frame)
        if tool is not None:
            pose = pose @ tool
        if self._base_inverse is not None:
            pose = self._base_inverse @ pose
        return pose

    # ---------------------------------------------------------------- one pose
    def solve(self, transform_frame_to_world: ArrayLike, frame: str = FLANGE_FRAME,
              previous: ArrayLike | None = None, respect_limits: bool = True) -> IKResult:
        """All solutions for the pose of ``frame`` (4x4, metres) in the world.

        ``previous`` (6 joint angles, rad): solutions are sorted by distance to it,
        ``nearest`` is the first, and it fixes theta1/theta4 at singularities.
        """
        rows = _check_pose(transform_frame_to_world)
        previous_tuple = None if previous is None else _check_previous(previous, 6)
        if (frame != FLANGE_FRAME or self._base_inverse is not None) and (
                self._base_inverse is not None or self._tool(frame) is not None):
            rows = self.flange_in_base(np.array(rows), frame).tolist()
        if self.method == "analytic":
            return self._solve_analytic(rows, previous_tuple, frame, respect_limits)
        rotation = (rows[0][:3], rows[1][:3], rows[2][:3])
        position = (rows[0][3], rows[1][3], rows[2][3])
        analytic = solve_analytic(self.geometry, rotation, position, previous_tuple, seeding=True)
        candidates, dropped = self._refined_candidates(analytic, transform_frame_to_world, frame, previous_tuple)
        return self._result(candidates, dropped, previous_tuple, frame, respect_limits)

    def wrap(self, q: list[float] | tuple[float, ...], previous: tuple[float, ...] | None = None) -> list[float]:
        """Each angle to its 2 pi-equivalent nearest ``previous`` (else 0), moved inside the limits if one is.

        Angles of joints whose limits lie within [-pi, pi] are taken in [-pi, pi]
        (the only candidate inside the limits).
        """
        out = [math.remainder(angle, TWO_PI) for angle in q]
        for i in self._wide_joints:
            out[i] = wrap_angle(q[i], self._lower[i], self._upper[i], previous[i] if previous is not None else 0.0)
        return out

    def _violation(self, q: list[float]) -> str:
        """"" when inside the limits, else which joints are outside."""
        return "" if self._inside(q) else self._outside_text(q)

    def _inside(self, q: list[float] | tuple[float, ...]) -> bool:
        """Inside ``[lower, upper]`` within LIMIT_TOLERANCE, or just outside (at most MAX_ROUNDOFF_TOLERANCE)
        but within the conditioning-aware round-off tolerance (near a singularity)."""
        lo, hi = self._low, self._high
        if all(lo[i] <= q[i] <= hi[i] for i in range(6)):
            return True
        low, high = self._low_roundoff, self._high_roundoff
        return all(low[i] <= q[i] <= high[i] for i in range(6)) and self._within_roundoff(q)

    def _within_roundoff(self, q: list[float] | tuple[float, ...]) -> bool:
        """For q just outside a limit: near a singularity round-off grows as eps / sigma_min(J), recheck with that."""
        lower, upper = self._lower, self._upper
        excess = max(max(lower[i] - q[i], q[i] - upper[i]) for i in range(6))
        return excess <= float(roundoff_tolerance(self.model, np.array([q]))[0])

    def _outside_text(self, q: list[float] | tuple[float, ...]) -> str:
        """Which joints of q are outside their limits, e.g. "joint_5 = 2.5000 rad not in [-2.4435, 2.4435]"."""
        lo, hi = self._low, self._high
        return "; ".join([f"{self._names[i]} = {q[i]:.4f}{self._limit_text[i]}" for i in range(6)
                          if not lo[i] <= q[i] <= hi[i]])

    def _solve_analytic(self, rows: list[list[float]], previous: tuple[float, ...] | None, frame: str,
                        respect_limits: bool) -> IKResult:
        """The analytic path of :meth:`solve` in plain floats: kernel, wrapping, limit check, one (m, 6) array.

        The "outside joint limits" reasons are formatted when ``dropped`` is first read.
        """
        qs, notes, duplicates = solve_branches(self._constants, rows, previous)
        reference = None if previous is None else np.array(previous)
        if qs is None:  # unreachable: notes is the reason
            return _new_result([], [], dict.fromkeys(TOPOLOGIES, notes), "analytic", frame, reference, notes,
                               self.geometry)
        lo0, lo1, lo2, lo3, lo4, lo5 = self._low
        hi0, hi1, hi2, hi3, hi4, hi5 = self._high
        low0, low1, low2, low3, low4, low5 = self._low_roundoff
        high0, high1, high2, high3, high4, high5 = self._high_roundoff
        wide = self._wide_joints
        new = object.__new__
        dropped = []  # (code, reason or q outside the limits), in Table 4.3 order
        all_solutions = []
        solutions = []
        flat: list[float] = []
        topologies = TOPOLOGIES
        dist = math.dist
        for k, q in enumerate(qs):
            if duplicates is not None and duplicates[k] >= 0:
                dropped.append((topologies[k], f"same configuration as {topologies[duplicates[k]]} "
                                               f"(singular: {notes[k]})"))
                continue
            if wide:
                q = self.wrap(q, previous)
            a, b, c, d, e, f = q
            if lo0 <= a <= hi0 and lo1 <= b <= hi1 and lo2 <= c <= hi2 and lo3 <= d <= hi3 and lo4 <= e <= hi4 \
                    and lo5 <= f <= hi5:
                inside = True
            else:  # just outside (rare): the round-off recheck
                inside = (low0 <= a <= high0 and low1 <= b <= high1 and low2 <= c <= high2 and low3 <= d <= high3
                          and low4 <= e <= high4 and low5 <= f <= high5 and self._within_roundoff(q))
            # the IKSolution fields without its __init__ call (q set below from one array)
            solution = new(IKSolution)
            solution.topology = topologies[k]
            if notes is None:
                solution.singular = False
                solution.singularity = ""
            else:
                solution.singularity = notes[k]
                solution.singular = notes[k] != ""
            solution.within_limits = inside
            solution.distance_to_previous = None if previous is None else dist(q, previous)
            solution.iterations = 0
            solution.position_error = solution.rotation_error = None
            all_solutions.append(solution)
            flat += q
            if inside or not respect_limits:
                solutions.append(solution)
            else:
                dropped.append((topologies[k], q))
        for solution, q_array in zip(all_solutions, np.fromiter(flat, dtype=float, count=len(flat)).reshape(
                len(all_solutions), 6), strict=True):
            solution.q = q_array
        if previous is not None:
            solutions.sort(key=_by_distance)
        reason = None if solutions else f"all {len(all_solutions)} solutions are outside the joint limits"
        return _new_result(solutions, all_solutions, _PendingReasons(self._outside_text, dropped) if dropped else {},
                           "analytic", frame, reference, reason, self.geometry)

    def _refined_candidates(self, analytic: AnalyticSolution, target: ArrayLike, frame: str,
                            previous: tuple[float, ...] | None):
        dropped: dict[str, str] = {}
        candidates = []
        kinematics = self.kinematics
        target = np.asarray(target, dtype=float)
        accepted: list[tuple[int, list[float]]] = []
        for k, branch in enumerate(analytic.branches):
            result = refine(kinematics, target, np.array(branch.q), frame)
            if not result.converged:
                dropped[TOPOLOGIES[k]] = (f"did not converge in {result.iterations} iterations (position error "
                                          f"{result.position_error:.1e} m, rotation error "
                                          f"{result.rotation_error:.1e} rad)")
                continue
            q = self.wrap(result.q.tolist(), previous)
            duplicate = next((code for code, other in accepted
                              if max(abs(math.remainder(a - b, TWO_PI)) for a, b in zip(q, other, strict=True))
                              < DUPLICATE_TOLERANCE), None)
            if duplicate is not None:
                dropped[TOPOLOGIES[k]] = f"converged to the same configuration as {TOPOLOGIES[duplicate]}"
                continue
            accepted.append((k, q))
            singular = result.smallest_singular_value < SINGULAR_VALUE_TOLERANCE
            note = f"Jacobian smallest singular value {result.smallest_singular_value:.1e}" if singular else ""
            candidates.append((k, q, note, result.iterations, result.position_error, result.rotation_error))
        return candidates, dropped

    def _result(self, candidates, dropped, previous, frame, respect_limits) -> IKResult:
        all_solutions = []
        solutions = []
        joint_angles = np.array([candidate[1] for candidate in candidates]) if candidates else ()
        for (k, q, singular_note, iterations, position_error, rotation_error), q_array in zip(
                candidates, joint_angles, strict=False):
            violation = self._violation(q)
            distance = None if previous is None else math.dist(q, previous)
            solution = IKSolution(q_array, TOPOLOGIES[k], bool(singular_note), not violation, distance,
                                  singular_note, iterations, position_error, rotation_error)
            all_solutions.append(solution)
            if violation and respect_limits:
                dropped[TOPOLOGIES[k]] = f"outside joint limits: {violation}"
            else:
                solutions.append(solution)
        if previous is not None:
            solutions.sort(key=_by_distance)
        reason = None
        if not solutions:
            if all_solutions:
                reason = f"all {len(all_solutions)} solutions are outside the joint limits"
            else:
                reasons = set(dropped.values())
                reason = reasons.pop() if len(reasons) == 1 else "; ".join(
                    f"{code}: {dropped[code]}" for code in TOPOLOGIES if code in dropped)
        if len(dropped) > 1:
            dropped = {code: dropped[code] for code in TOPOLOGIES if code in dropped}
        reference = None if previous is None else np.array(previous)
        return IKResult(solutions, all_solutions, dropped, self.method, frame, reference, reason, self.geometry)

    # ---------------------------------------------------------------- N poses
    def solve_batch(self, transforms_frame_to_world: ArrayLike, frame: str = FLANGE_FRAME,
                    previous: ArrayLike | None = None) -> BatchIKResult:
        """All eight branches for N poses (N, 4, 4) of ``frame`` in the world, vectorised."""
        poses = _pose_array(transforms_frame_to_world)
        n = poses.shape[0]
        reference = None
        if previous is not None:
            reference = np.asarray(previous, dtype=float)
            if reference.shape not in ((6,), (n, 6)) or not np.all(np.isfinite(reference)):
                raise IKError(f"previous must be 6 finite joint angles or an (N, 6) array, got shape "
                                 f"{reference.shape}")
        tool = self._tool(frame)
        refined = self.method == "refined"
        if tool is None and self._base_inverse is None and not refined:
            # the kernel checks each block of poses as it copies it (the full check names a bad pose)
            targets, flange, check = poses, poses, _BlockCheck(poses)
        else:
            targets = _check_poses(poses)
            flange, check = targets, None
            if tool is not None:
                flange = flange @ tool
            if self._base_inverse is not None:
                flange = self._base_inverse @ flange
        limits = (np.array(self._lower), np.array(self._upper))
        # joint ranges inside [-pi, pi]: the principal angles from the kernel are the only candidates
        fast_limits = not self._wide_joints and not refined
        q, valid, singular, within, recheck = analytic_poses(
            self._constants, flange, reference, refined, limits if fast_limits else None, check)
        if refined:
            q, valid, singular = refine_batch(self.model, targets, q, frame)
        if not fast_limits:
            q = wrap_angles(q, limits[0], limits[1], 0.0 if reference is None else
                            np.broadcast_to(reference, (n, 6))[:, None, :])
            q[~valid] = 0.0
            within = valid & self.model.within_limits(q, LIMIT_TOLERANCE)
            outside = np.flatnonzero(valid & ~within)
            q_outside = q.reshape(-1, 6)[outside]
            excess = np.maximum(limits[0] - q_outside, q_outside - limits[1]).max(axis=-1, initial=-np.inf)
            recheck = outside[excess <= MAX_ROUNDOFF_TOLERANCE]
        # just outside a limit (rare): near a singularity round-off exceeds LIMIT_TOLERANCE
        if recheck.size:
            within.reshape(-1)[recheck] = within_limits_with_roundoff(self.model, q.reshape(-1, 6)[recheck])
        return BatchIKResult(q, valid, within, singular, TOPOLOGIES, self.method)


class _PendingReasons:
    """Entries of :attr:`IKResult.dropped` not formatted yet: (code, reason) or (code, q outside the limits)."""

    __slots__ = ("entries", "outside_text")

    def __init__(self, outside_text, entries: list[tuple[str, str | list[float] | tuple[float, ...]]]) -> None:
        self.outside_text = outside_text
        self.entries = entries

    def format(self) -> dict[str, str]:
        return {code: reason if isinstance(reason, str) else f"outside joint limits: {self.outside_text(reason)}"
                for code, reason in self.entries}

    def __reduce__(self):  # pickles as the formatted dict
        return dict, (self.format(),)


def _get_dropped(result: IKResult) -> dict[str, str]:
    value = result.__dict__["_dropped"]
    if type(value) is _PendingReasons:
        value = result.__dict__["_dropped"] = value.format()
    return value


def _set_dropped(result: IKResult, value) -> None:  # only the dataclass __init__ (object.__setattr__) gets here
    result.__dict__["_dropped"] = value


IKResult.dropped = property(_get_dropped, _set_dropped, doc="topology -> reason for each code not in ``solutions``")


def _new_result(solutions: list[IKSolution], all_solutions: list[IKSolution], dropped, method: str, frame: str,
                previous: NDArray[np.float64] | None, reason: str | None, geometry: NominalGeometry) -> IKResult:
    """An :class:`IKResult` without the frozen-dataclass ``__init__`` (eight ``object.__setattr__`` calls)."""
    result = object.__new__(IKResult)
    result.__dict__.update(solutions=solutions, all_solutions=all_solutions, _dropped=dropped, method=method,
                           frame=frame, previous=previous, reason=reason, geometry=geometry)
    return result


_SOLVERS: dict[int, tuple[RobotModel, IKSolver]] = {}


def solver_for(model: RobotModel) -> IKSolver:
    """A cached :class:`IKSolver` for this model object."""
    entry = _SOLVERS.get(id(model))
    if entry is None or entry[0] is not model:
        if len(_SOLVERS) >= 16:
            _SOLVERS.clear()
        entry = (model, IKSolver(model))
        _SOLVERS[id(model)] = entry
    return entry[1]


def solve_ik(model: RobotModel, transform_frame_to_world: ArrayLike, frame: str = FLANGE_FRAME,
             previous: ArrayLike | None = None, respect_limits: bool = True) -> IKResult:
    """All IK solutions for the pose of ``frame`` in the world (see :class:`IKResult`)."""
    return solver_for(model).solve(transform_frame_to_world, frame, previous, respect_limits)


def solve_ik_batch(model: RobotModel, transforms_frame_to_world: ArrayLike, frame: str = FLANGE_FRAME,
                   previous: ArrayLike | None = None) -> BatchIKResult:
    """Eight branches for each of N poses (N, 4, 4): see :class:`BatchIKResult`."""
    return solver_for(model).solve_batch(transforms_frame_to_world, frame, previous)
