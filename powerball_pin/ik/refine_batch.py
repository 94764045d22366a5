"""Vectorised damped Newton refinement of N x 8 IK seeds (calibrated models, batch path).

The per-pose refinement (:mod:`powerball_pin.ik.refine`) calls Pinocchio once
per iteration and pose; for a batch the same iteration runs in NumPy over
every still-unconverged seed at once, on the DH forward kinematics of
:mod:`powerball_pin.model.dh_kinematics` (the independent reference that agrees
with Pinocchio to round-off) and the geometric Jacobian built from the joint
frames: column i is ``[z_i x (p - o_i); z_i]`` (world axes, at the frame origin).
Error ``[p_target - p; log(R_target R^T)]``; step
``dq = (J^T J + lambda I)^-1 J^T e``, ``lambda = mu |e|^2 + 1e-14``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.dh_kinematics import joint_frame_transforms
from ..model.robot_model import RobotModel
from .refine import DAMPING, POSITION_TOLERANCE, ROTATION_TOLERANCE, SINGULAR_VALUE_TOLERANCE

MAX_ITERATIONS = 30


def rotation_vectors(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Axis-angle vectors of rotations (M, 3, 3) with angle < pi (log map of SO(3))."""
    trace = rotations[:, 0, 0] + rotations[:, 1, 1] + rotations[:, 2, 2]
    skew = np.stack([rotations[:, 2, 1] - rotations[:, 1, 2], rotations[:, 0, 2] - rotations[:, 2, 0],
                     rotations[:, 1, 0] - rotations[:, 0, 1]], axis=1)
    sine = 0.5 * np.linalg.norm(skew, axis=1)
    angle = np.arctan2(sine, 0.5 * (trace - 1.0))
    factor = np.where(sine > 1e-12, angle / (2.0 * np.maximum(sine, 1e-300)), 0.5)
    return factor[:, None] * skew


def refine_batch(model: RobotModel, targets: NDArray[np.float64], seeds: NDArray[np.float64], frame: str,
                 position_tolerance: float = POSITION_TOLERANCE, rotation_tolerance: float = ROTATION_TOLERANCE,
                 max_iterations: int = MAX_ITERATIONS
                 ) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Refine seeds (N, 8, 6) towards targets (N, 4, 4) of ``frame``.

    Returns q (N, 8, 6), converged (N, 8) and singular (N, 8): converged with the
    Jacobian's smallest singular value below ``SINGULAR_VALUE_TOLERANCE``.
    """
    n, branches, dof = seeds.shape
    q = seeds.reshape(n * branches, dof).copy()
    target = np.repeat(targets, branches, axis=0)
    tool = model.transform_frame_to_flange(frame)
    converged = np.zeros(n * branches, dtype=bool)
    active = np.arange(n * branches)
    eye = np.eye(dof)
    for iteration in range(max_iterations + 1):
        if active.size == 0:
            break
        frames = joint_frame_transforms(model, q[active])
        pose = frames[:, -1] @ tool
        position_error = target[active, :3, 3] - pose[:, :3, 3]
        rotation_error = rotation_vectors(target[active, :3, :3] @ np.swapaxes(pose[:, :3, :3], 1, 2))
        done = ((np.linalg.norm(position_error, axis=1) < position_tolerance)
                & (np.linalg.norm(rotation_error, axis=1) < rotation_tolerance))
        converged[active[done]] = True
        keep = ~done
        if iteration == max_iterations or not keep.any():
            break
        jacobian = _jacobian(frames[keep], pose[keep, :3, 3])
        error = np.concatenate([position_error[keep], rotation_error[keep]], axis=1)
        damping = DAMPING * np.einsum("ij,ij->i", error, error) + 1e-14
        normal = np.swapaxes(jacobian, 1, 2) @ jacobian + damping[:, None, None] * eye
        gradient = np.einsum("mji,mj->mi", jacobian, error)
        step = np.linalg.solve(normal, gradient[..., None])[..., 0]
        active = active[keep]
        q[active] += step
        finite = np.isfinite(q[active]).all(axis=1)
        if not finite.all():
            q[active[~finite]] = 0.0
            active = active[finite]
    singular = np.zeros(n * branches, dtype=bool)
    done = np.flatnonzero(converged)
    for start in range(0, done.size, 65536):
        index = done[start:start + 65536]
        frames = joint_frame_transforms(model, q[index])
        smallest = np.linalg.svd(_jacobian(frames, (frames[:, -1] @ tool)[:, :3, 3]), compute_uv=False)[:, -1]
        singular[index] = smallest < SINGULAR_VALUE_TOLERANCE
    return q.reshape(n, branches, dof), converged.reshape(n, branches), singular.reshape(n, branches)


def _jacobian(frames: NDArray[np.float64], point: NDArray[np.float64]) -> NDArray[np.float64]:
    """Geometric Jacobians (m, 6, 6), rows [v; omega], at ``point`` (m, 3) from DH frames (m, 7, 4, 4)."""
    axes = frames[:, :-1, :3, 2]
    origins = frames[:, :-1, :3, 3]
    jacobian = np.concatenate([np.cross(axes, point[:, None, :] - origins), axes], axis=2)  # (m, joint, 6)
    return np.swapaxes(jacobian, 1, 2)
