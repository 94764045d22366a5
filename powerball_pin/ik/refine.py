"""Damped Newton (Levenberg-Marquardt) refinement of IK seeds on Pinocchio's frame Jacobian.

For a model that is not of the exact nominal type (calibrated DH values,
offsets at the wrist), each analytic branch of the nearest nominal-type
geometry is a seed. With the pose error in the frame,
``e = log6(T(q)^-1 T_target)`` (SE(3) logarithm, ``[v; omega]``), and the
LOCAL frame Jacobian ``J``, one step is ``dq = (J^T J + lambda I)^-1 J^T e``
with ``lambda = mu |e|^2`` (damping vanishes at the solution, so the last
steps are Newton steps) and step halving when the error grows.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..model.kinematics import Kinematics

POSITION_TOLERANCE = 1e-10
"""Converged when the frame origin is within this distance (m) of the target ..."""
ROTATION_TOLERANCE = 1e-10
"""... and the rotation error angle is below this (rad)."""
MAX_ITERATIONS = 40
DAMPING = 1e-3


SINGULAR_VALUE_TOLERANCE = 1e-9
"""A refined solution is flagged singular when the Jacobian's smallest singular value is below this."""


class Refinement(NamedTuple):
    q: NDArray[np.float64]
    converged: bool
    iterations: int
    position_error: float  # m
    rotation_error: float  # rad
    smallest_singular_value: float  # of the LOCAL frame Jacobian at q


def pose_error(kinematics: Kinematics, q: NDArray[np.float64], frame: str,
               target: pin.SE3) -> tuple[NDArray[np.float64], float, float]:
    """Local SE(3) error ``log6(T(q)^-1 T_target)``, position error (m) and rotation angle (rad)."""
    current = pin.SE3(kinematics.transform_frame_to_world(q, frame))
    error = pin.log6(current.actInv(target)).vector
    position_error = float(np.linalg.norm(target.translation - current.translation))
    return error, position_error, float(np.linalg.norm(error[3:]))


def refine(kinematics: Kinematics, target: NDArray[np.float64], seed: NDArray[np.float64], frame: str = "flange",
           position_tolerance: float = POSITION_TOLERANCE, rotation_tolerance: float = ROTATION_TOLERANCE,
           max_iterations: int = MAX_ITERATIONS) -> Refinement:
    """Refine ``seed`` until ``T_frame_to_world(q)`` matches ``target`` (4x4) to the tolerances."""
    target_se3 = pin.SE3(np.asarray(target, dtype=float))
    q = np.array(seed, dtype=float)
    error, position_error, rotation_error = pose_error(kinematics, q, frame, target_se3)
    for iteration in range(max_iterations + 1):
        jacobian = kinematics.frame_jacobian(q, frame, reference="local")
        if position_error < position_tolerance and rotation_error < rotation_tolerance:
            return Refinement(q, True, iteration, position_error, rotation_error, _smallest(jacobian))
        if iteration == max_iterations:
            break
        squared = float(error @ error)
        normal = jacobian.T @ jacobian + (DAMPING * squared) * np.eye(q.size)
        step = np.linalg.solve(normal, jacobian.T @ error)
        for _ in range(8):  # halve the step while the error grows
            candidate = q + step
            new_error, new_position, new_rotation = pose_error(kinematics, candidate, frame, target_se3)
            if float(new_error @ new_error) <= squared or not math.isfinite(squared):
                break
            step *= 0.5
        q, error, position_error, rotation_error = candidate, new_error, new_position, new_rotation
    return Refinement(q, False, max_iterations, position_error, rotation_error, _smallest(jacobian))


def _smallest(jacobian: NDArray[np.float64]) -> float:
    return float(np.linalg.svd(jacobian, compute_uv=False)[-1])
