"""Newton refinement of IK seeds (damped near singularities): the one refiner of the IK.

Used for a single pose (M = its eight seeds) as for a batch (M = 8 N): calibrated models seeded by
the closed form of the nearest ideal geometry, polishing of closed-form branches and the seeds of
the general-6R search. :func:`refine` hands all seeds to one compiled kernel
(:func:`powerball_pin.ik.refine_kernel.refine_seeds`, interpreted without Numba), which converges
each seed in scalar loops on the model's DH chain (base, DH rows with Hayati's beta, tool) by
Newton steps ``dq = J^-1 e`` (Levenberg-Marquardt ``(J^T J + lambda I)^-1 J^T e`` where J is
nearly singular), ``e = [p_target - p; log(R_target R^T)]`` (m, rad), and reports convergence,
errors, the Jacobian's smallest singular value and which seeds of a pose merged (the method and
its constants: :mod:`powerball_pin.ik.refine_kernel`). :class:`ChainKinematics` is the same chain
on (M, 6) NumPy arrays (FK, frames, Jacobian) for the callers that need poses rather than
solutions, and packs the chain for the kernel.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel

POSITION_TOLERANCE = 1e-10
"""Converged when the frame origin is within this distance (m) of the target ..."""
ROTATION_TOLERANCE = 1e-10
"""... and the rotation error angle is below this (rad)."""
POLISH_TOLERANCE = 1e-13
"""Closed-form and search solutions are polished (Newton steps) until within this (m, rad), if they
can be."""
MAX_ITERATIONS = 30
STALL_ITERATIONS = 8
"""A seed stops (not converged) after this many iterations in a row that kept more than a quarter
of the squared error: it sits at a least-squares minimum short of the target (Newton steps near a
solution cut the error by orders of magnitude)."""
SMALL_BATCH = 64
"""Up to this many configurations :meth:`ChainKinematics.pose` multiplies the stacked joint
transforms (fewest NumPy calls); beyond, the column-wise chain of
:mod:`powerball_pin.model.dh_kinematics` is faster.
"""
SINGULAR_VALUE_TOLERANCE = 1e-9
"""A refined solution is flagged singular when the Jacobian's smallest singular value is below this.
"""


POSITION, ROTATION, SIGMA = 6, 7, 8
"""Columns of :attr:`Refinement.values` after q (0-5): position error, rotation error, sigma_min
(as :mod:`powerball_pin.ik.refine_kernel` writes them; tests/test_ik_refine.py checks both agree).
"""
ITERATIONS, CONVERGED, MERGED = 0, 1, 2
"""Columns of :attr:`Refinement.counts`: iterations, converged (0/1), merged into (-1 or k)."""


@dataclass
class Refinement:
    """The refiner's output for M seeds: ``values`` (M, 9) and ``counts`` (M, 3) (the kernel's
    arrays; see the column constants), read through the fields below.

    ``q`` (M, 6) refined angles in [-pi, pi] (rad), ``converged``, ``iterations``,
    ``position_error`` (m), ``rotation_error`` (rad; both infinite where the iteration left finite
    numbers), ``smallest_singular_value`` (of the 6x6 geometric Jacobian: exact below 1e-6, above
    it the lower bound ``|det J| / |J|_F^5``) and ``merged_with`` (-1, or the index within its
    target's seeds of the earlier converged seed it coincides with)."""

    values: NDArray[np.float64]
    counts: NDArray[np.intp]

    @cached_property
    def q(self) -> NDArray[np.float64]:
        """(M, 6) refined joint angles in [-pi, pi] (rad)."""
        return self.values[:, :6]

    @cached_property
    def converged(self) -> NDArray[np.bool_]:
        """(M,) whether each seed reached its target within the tolerances."""
        return self.counts[:, CONVERGED].astype(bool)

    @cached_property
    def iterations(self) -> NDArray[np.intp]:
        """(M,) Newton steps taken."""
        return self.counts[:, ITERATIONS]

    @cached_property
    def position_error(self) -> NDArray[np.float64]:
        """(M,) final position error (m; infinite where not finite)."""
        return self.values[:, POSITION]

    @cached_property
    def rotation_error(self) -> NDArray[np.float64]:
        """(M,) final rotation error angle (rad; infinite where not finite)."""
        return self.values[:, ROTATION]

    @cached_property
    def smallest_singular_value(self) -> NDArray[np.float64]:
        """(M,) sigma_min of the Jacobian at the final point."""
        return self.values[:, SIGMA]

    @cached_property
    def merged_with(self) -> NDArray[np.intp]:
        """(M,) -1, or the index within its group of the seed it merged into."""
        return self.counts[:, MERGED]


class ChainKinematics:
    """FK and geometric Jacobian of a model's DH chain on (M, 6) configurations (world frame, with a
    tool).

    Args:
        model: the robot model (its base transform, DH table, Hayati betas).
        transform_frame_to_flange: the tool (4, 4) (metres), or None for the flange.
    """

    def __init__(
        self, model: RobotModel, transform_frame_to_flange: NDArray[np.float64] | None = None
    ) -> None:
        from ..model.dh_kinematics import joint_frame_transforms

        self.model = model
        frames = joint_frame_transforms(model, np.zeros((1, model.dof)))[0]
        offsets = np.ascontiguousarray(model.dh_table()[:, 0], dtype=np.float64)
        self.offsets = offsets
        self.base = frames[0]
        constants = []
        for i in range(model.dof):
            step = np.linalg.solve(frames[i], frames[i + 1])  # Rz(o_i) C_i
            c, s = np.cos(offsets[i]), np.sin(offsets[i])
            unturn = np.array([[c, s, 0, 0], [-s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            constants.append(unturn @ step)
        self.constants = np.array(constants)  # (6, 4, 4)
        self.tool = (
            np.eye(4)
            if transform_frame_to_flange is None
            else np.asarray(transform_frame_to_flange, float)
        )
        self._identity_tool = bool(np.array_equal(self.tool, np.eye(4)))
        # the refine kernel's chain: (T_base, T_tool) and per joint (d, a, cos, sin alpha and beta)
        table, betas = model.dh_table(), model.betas()
        self.end_frames = np.ascontiguousarray(np.stack([self.base, self.tool]))
        self.dh_rows = np.ascontiguousarray(np.column_stack(
            [table[:, 1], table[:, 2], np.cos(table[:, 3]), np.sin(table[:, 3]), np.cos(betas),
             np.sin(betas)]))

    def frames(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Frames 0..5 (M, 6, 4, 4) (the joint axes are their z columns) and the tool pose (M, 4,
        4).

        ``Rz(theta_i) C_i`` for all joints at once (two rows of ``C_i`` mixed by cos and sin), then
        six stacked 4x4 products (~30 ns per product in NumPy, for one configuration as for 10^5).

        Args:
            q: (M, 6) joint angles (rad).

        Returns:
            ``(frames, pose)``: (M, 6, 4, 4) and (M, 4, 4), metres.
        """
        m = q.shape[0]
        theta = (q + self.offsets)[:, :, None]
        cos, sin = np.cos(theta), np.sin(theta)
        constants = self.constants
        local = np.empty((m, 6, 4, 4))  # Rz(theta_i) C_i for all joints at once
        local[:, :, 0] = cos * constants[:, 0] - sin * constants[:, 1]
        local[:, :, 1] = sin * constants[:, 0] + cos * constants[:, 1]
        local[:, :, 2:] = constants[:, 2:]
        chain = np.empty((m, 7, 4, 4))
        chain[:, 0] = self.base
        for i in range(6):
            np.matmul(chain[:, i], local[:, i], out=chain[:, i + 1])
        pose = chain[:, 6] if self._identity_tool else chain[:, 6] @ self.tool
        return chain[:, :6], pose

    def pose(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tool poses (M, 4, 4) in the world (beyond :data:`SMALL_BATCH` the column-wise chain of
        :mod:`powerball_pin.model.dh_kinematics`, faster when the frames are not needed).

        Args:
            q: (M, 6) joint angles (rad).

        Returns:
            (M, 4, 4) tool poses (metres).
        """
        if q.shape[0] > SMALL_BATCH:
            from ..model.dh_kinematics import forward_kinematics_dh

            pose = forward_kinematics_dh(self.model, q)
            return pose if self._identity_tool else pose @ self.tool
        return self.frames(q)[1]

    @staticmethod
    def jacobian(frames: NDArray[np.float64], point: NDArray[np.float64]) -> NDArray[np.float64]:
        """Geometric Jacobians (M, 6, 6), rows [v; omega] in the world, at ``point`` (M, 3), from
        frames 0..5.

        Args:
            frames: (M, 6, 4, 4) frames 0..5 of :meth:`frames`.
            point: (M, 3) the reference point (m, world).

        Returns:
            (M, 6, 6) Jacobians.
        """
        return np.swapaxes(ChainKinematics.jacobian_columns(frames, point), 1, 2)

    @staticmethod
    def jacobian_columns(
        frames: NDArray[np.float64], point: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The transposed Jacobians (M, 6, 6), contiguous: row i is column i, ``[z_i x (p - o_i);
        z_i]``.

        Args:
            frames: (M, 6, 4, 4) frames 0..5 of :meth:`frames`.
            point: (M, 3) the reference point (m, world).

        Returns:
            (M, 6, 6) transposed Jacobians.
        """
        m = frames.shape[0]
        axes = frames[:, :, :3, 2]
        lever = point[:, None, :] - frames[:, :, :3, 3]  # (M, 6, 3)
        columns = np.empty((m, 6, 6))
        ax, ay, az = axes[..., 0], axes[..., 1], axes[..., 2]
        rx, ry, rz = lever[..., 0], lever[..., 1], lever[..., 2]
        np.subtract(ay * rz, az * ry, out=columns[:, :, 0])
        np.subtract(az * rx, ax * rz, out=columns[:, :, 1])
        np.subtract(ax * ry, ay * rx, out=columns[:, :, 2])
        columns[:, :, 3:] = axes
        return columns


def rotation_vectors(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Axis-angle vectors of rotations (M, 3, 3) with angle < pi (log map of SO(3)).

    Args:
        rotations: (M, 3, 3) rotation matrices.

    Returns:
        (M, 3) rotation vectors ``angle * axis`` (rad).
    """
    trace = rotations[:, 0, 0] + rotations[:, 1, 1] + rotations[:, 2, 2]
    skew = np.empty((rotations.shape[0], 3))
    np.subtract(rotations[:, 2, 1], rotations[:, 1, 2], out=skew[:, 0])
    np.subtract(rotations[:, 0, 2], rotations[:, 2, 0], out=skew[:, 1])
    np.subtract(rotations[:, 1, 0], rotations[:, 0, 1], out=skew[:, 2])
    sine = 0.5 * np.sqrt((skew * skew).sum(axis=1))
    angle = np.arctan2(sine, 0.5 * (trace - 1.0))
    factor = np.where(sine > 1e-12, angle / (2.0 * np.maximum(sine, 1e-300)), 0.5)
    skew *= factor[:, None]
    return skew


def pose_errors(pose: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6) errors ``[p_target - p; log(R_target R^T)]`` of poses against targets, both (M, 4, 4).

    Args:
        pose: (M, 4, 4) poses reached (metres).
        target: (M, 4, 4) target poses.

    Returns:
        (M, 6) errors (m, rad).
    """
    error = np.empty((pose.shape[0], 6))
    np.subtract(target[:, :3, 3], pose[:, :3, 3], out=error[:, :3])
    error[:, 3:] = rotation_vectors(target[:, :3, :3] @ np.swapaxes(pose[:, :3, :3], 1, 2))
    return error


def newton_polish(kinematics: ChainKinematics, targets: NDArray[np.float64],
                  q: NDArray[np.float64], tolerance: float, iterations: int
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Newton steps in NumPy, without the compiled kernel: the polish of a few rough closed-form
    branches in a process that has not loaded Numba (loading it mid-process is a 0.6 s stall).

    ``dq = J^+ e`` (least squares, ``numpy.linalg.lstsq``) with ``e = [p_target - p;
    log(R_target R^T)]`` (m, rad) and the geometric Jacobian J at the tool point, until every
    component of ``e`` is below ``tolerance`` or after ``iterations`` steps; each configuration
    keeps its best iterate.

    Args:
        kinematics: the chain (world frame, with its tool).
        targets: (M, 4, 4) one target pose per configuration (metres).
        q: (M, 6) starting joint angles (rad).
        tolerance: stop below this error (m, rad).
        iterations: Newton steps at most.

    Returns:
        ``(q, error)``: (M, 6) the best angles (rad, not wrapped) and (M,) their largest absolute
        error component (m or rad).
    """
    best = np.array(q, dtype=np.float64)
    current = best.copy()
    frames, pose = kinematics.frames(current)
    best_error = np.abs(pose_errors(pose, targets)).max(axis=1)
    for _ in range(iterations):
        if best_error.max(initial=0.0) < tolerance:
            break
        error = pose_errors(pose, targets)
        jacobian = ChainKinematics.jacobian(frames, pose[:, :3, 3])
        for i in range(current.shape[0]):
            current[i] += np.linalg.lstsq(jacobian[i], error[i], rcond=None)[0]
        frames, pose = kinematics.frames(current)
        size = np.abs(pose_errors(pose, targets)).max(axis=1)
        better = size < best_error
        best[better], best_error[better] = current[better], size[better]
    return best, best_error


@cache
def _kernel() -> Callable[..., tuple[NDArray[np.float64], NDArray[np.intp]]]:
    """:func:`powerball_pin.ik.refine_kernel.run`, imported (with Numba) by the first refinement."""
    from .refine_kernel import run

    return run


def refine(
    kinematics: ChainKinematics,
    targets: NDArray[np.float64],
    seeds: NDArray[np.float64],
    position_tolerance: float = POSITION_TOLERANCE,
    rotation_tolerance: float = ROTATION_TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
    stall_iterations: int = STALL_ITERATIONS,
    merge_tolerance: float = 0.0,
) -> Refinement:
    """Refine seeds until the tool poses match their targets to the tolerances.

    Args:
        kinematics: the chain (world frame, with its tool).
        targets: (T, 4, 4) poses (metres); the M seeds form T groups of M / T consecutive seeds,
            group t aiming at target t (T = 1: all at one pose; T = M: one seed each).
        seeds: (M, 6) joint angles (rad).
        position_tolerance: converged below this distance (m) ...
        rotation_tolerance: ... and this rotation angle (rad).
        max_iterations: Newton steps at most.
        stall_iterations: a seed stops unconverged after this many steps in a row that kept more
            than a quarter of its squared error.
        merge_tolerance: above 0, a converged seed within this (rad, every joint, modulo 2 pi) of
            an earlier converged seed of its group gets ``merged_with`` set to that seed's index.

    Returns:
        The :class:`Refinement`.

    Raises:
        ValueError: when M is not a multiple of T.
    """
    q = np.ascontiguousarray(seeds, dtype=np.float64)
    if q.ndim != 2:
        q = q.reshape(-1, 6)
    targets = np.ascontiguousarray(targets, dtype=np.float64)
    if targets.ndim != 3:
        targets = targets.reshape(-1, 4, 4)
    if q.shape[1] != 6 or targets.shape[1:] != (4, 4):
        raise ValueError(f"seeds must be (M, 6) and targets (T, 4, 4), got {q.shape}, "
                         f"{targets.shape}")
    if targets.shape[0] == 0 or q.shape[0] % targets.shape[0]:
        raise ValueError(
            f"{q.shape[0]} seeds cannot be split evenly over {targets.shape[0]} targets"
        )
    values, counts = _kernel()(
        kinematics.end_frames,
        kinematics.dh_rows,
        kinematics.offsets,
        targets,
        q,
        (position_tolerance, rotation_tolerance, merge_tolerance),
        (max_iterations, stall_iterations),
    )
    return Refinement(values, counts)
