"""Deflection compensation: the commanded joint angles whose pose UNDER GRAVITY is the target.

A compliant arm at commanded angles ``q_cmd`` stands at ``q_eff = q_cmd + h(q_cmd) - C g(q_cmd)``
(:mod:`powerball_pin.model.gravity`; ``h_j(q) = s_j sin q_j + c_j cos q_j`` the joint-angle
harmonic errors of :mod:`powerball_pin.model.joint_harmonics`). To reach a pose, solve the rigid
IK for ``q_eff`` (any solver: its pose is the target) and then invert the effective-angle map,

    find q_cmd  with  q_cmd + h(q_cmd) - C g(q_cmd) = q_eff,

by the fixed-point iteration ``q_cmd <- q_eff - h(q_cmd) + C g(q_cmd)``. It contracts with rate
``|dh/dq - C dg/dq|`` (about 1e-3 for harmonic-drive stiffness of 1e4 Nm/rad on a 1 m arm, and
at most the harmonic amplitude ``sqrt(s_j^2 + c_j^2)``, a few mrad, for the harmonics), so a
handful of steps reach round-off; a model whose compliance is so large that it does not
contract (the arm would buckle) is refused with the reason.

:func:`solve_ik_compensated` does both for a pose: the rigid solutions from the public
:func:`powerball_pin.ik.solve_ik`, each polished by Newton steps on Pinocchio's FK (so a
Hayati ``beta`` the closed form does not know is honoured), then compensated. Uses only the
public IK API; the joint limits are checked on the COMMANDED angles (those the drives see).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..errors import IKError
from ..model.gravity import deflected_configuration
from ..model.kinematics import Kinematics
from ..model.robot_model import FLANGE_FRAME, RobotModel
from ..model.transforms import PoseLike, as_transform
from . import solve_ik  # the public API (the package is initialised before this module)

JOINT_TOLERANCE = 1e-14
"""Fixed point reached when ``|q_cmd + h(q_cmd) - C g(q_cmd) - q_eff|`` is below this (rad) on every
joint."""
MAX_ITERATIONS = 50
POSE_TOLERANCE = 1e-12
"""Newton polish of a rigid IK solution: position (m) and rotation (rad) error below this."""


def compensate_deflection(
    model: RobotModel,
    q_effective: ArrayLike,
    tolerance: float = JOINT_TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
) -> NDArray[np.float64]:
    """Commanded angles whose effective configuration is ``q_effective``.

    Solves ``q_cmd + h(q_cmd) - C g(q_cmd) = q_eff`` by the fixed-point iteration
    ``q_cmd <- q_eff - h(q_cmd) + C g(q_cmd)`` (C the diagonal joint compliances, rad/(N m); g(q)
    the gravity torques, N m; h the joint-angle harmonic errors, rad), started at
    ``q_eff - h(q_eff) + C g(q_eff)``. A model without compliance and harmonics returns a copy.

    Args:
        model: the arm with its joint compliances, harmonic errors and inertial parameters.
        q_effective: where the arm must stand (e.g. a rigid IK solution of the target), (6,) or
            (N, 6), rad.
        tolerance: the fixed point is reached when the residual is below this on every joint, rad.
        max_iterations: iterations at most.

    Returns:
        The commanded angles, the shape of ``q_effective``, rad.

    Raises:
        IKError: ``q_effective`` has the wrong shape or is not finite, or the iteration does not
            converge (the compliance is too large for the gravity load).
    """
    q_effective = np.asarray(q_effective, dtype=float)
    if q_effective.shape[-1:] != (model.dof,) or q_effective.ndim > 2:
        raise IKError(
            f"configurations must have shape (N, {model.dof}) or ({model.dof},), got "
            f"{q_effective.shape}"
        )
    if not np.all(np.isfinite(q_effective)):
        raise IKError("configurations contain NaN or infinite joint angles")
    if not np.any(model.compliances()) and not model.has_harmonics:
        return q_effective.copy()
    q_commanded = 2.0 * q_effective - deflected_configuration(model, q_effective)
    residual = np.inf
    for _ in range(max_iterations):
        residual_vector = deflected_configuration(model, q_commanded) - q_effective
        residual = float(np.max(np.abs(residual_vector)))
        if residual < tolerance:
            return q_commanded
        q_commanded = q_commanded - residual_vector
    raise IKError(
        f"deflection compensation did not converge in {max_iterations} iterations (residual "
        f"{residual:.1e} rad): "
        "the joint compliances are too large for the gravity load (or the harmonic errors for "
        "their joints)"
    )


@dataclass(frozen=True)
class CompensatedSolution:
    """One IK branch under load: command ``q_commanded`` and the arm stands at ``q_effective``.

    Attributes:
        topology: the branch's topology code (of the rigid solution it comes from).
        q_commanded: (6,) the angles to command, rad.
        q_effective: (6,) the deflected angles the arm stands at, rad (the rigid IK solution).
        within_limits: ``q_commanded`` is inside the joint limits.
        position_error: the deflected pose's position error to the target, m.
        rotation_error: its rotation error (angle of ``R_reached^T R_target``), rad.
    """

    topology: str
    q_commanded: NDArray[np.float64]
    q_effective: NDArray[np.float64]
    within_limits: bool  # of q_commanded
    position_error: float  # m, deflected pose vs target
    rotation_error: float  # rad


def _polish(kinematics: Kinematics, q: NDArray[np.float64], frame: str, target: pin.SE3,
            iterations: int = 8) -> tuple[NDArray[np.float64], float, float]:
    """Newton steps on the rigid FK (``log6`` error, LOCAL Jacobian) from an IK solution."""
    position_error = rotation_error = np.inf
    for _ in range(iterations):
        current = pin.SE3(kinematics.transform_frame_to_world(q, frame))
        error = pin.log6(current.actInv(target)).vector
        position_error = float(np.linalg.norm(target.translation - current.translation))
        rotation_error = float(np.linalg.norm(error[3:]))
        if position_error < POSE_TOLERANCE and rotation_error < POSE_TOLERANCE:
            break
        q = (
            q
            + np.linalg.lstsq(
                kinematics.frame_jacobian(q, frame, reference="local"), error, rcond=None
            )[0]
        )
    return q, position_error, rotation_error


def solve_ik_compensated(
    model: RobotModel,
    transform_frame_to_world: PoseLike,
    frame: str = FLANGE_FRAME,
    previous: ArrayLike | None = None,
    respect_limits: bool = True,
    kinematics: Kinematics | None = None,
) -> list[CompensatedSolution]:
    """IK under load: every branch's commanded angles whose DEFLECTED pose of ``frame`` is the
    target.

    Each rigid solution of :func:`powerball_pin.ik.solve_ik` is polished by Newton steps on the
    rigid FK (to :data:`POSE_TOLERANCE`) and compensated (:func:`compensate_deflection`). Sorted as
    ``solve_ik`` sorts them, then nearest ``previous`` first (Euclidean joint distance).

    Args:
        model: the compliant arm.
        transform_frame_to_world: the target pose of ``frame``, metres: a 4x4 array, ``pin.SE3``,
            scipy ``RigidTransform`` or :class:`~powerball_pin.model.transforms.Pose`.
        frame: the frame to place (default the flange).
        previous: the current configuration (6,), rad, or None.
        respect_limits: keep only branches whose COMMANDED angles are inside the limits.
        kinematics: the model's :class:`~powerball_pin.model.kinematics.Kinematics` when the
            caller has one (None builds it).

    Returns:
        The compensated branches, each with the deflected pose's errors (m, rad).

    Raises:
        IKError: the target is malformed (as :func:`powerball_pin.ik.solve_ik`), or a
            compensation does not converge.
    """
    kinematics = kinematics if kinematics is not None else Kinematics(model)
    target = np.array(as_transform(transform_frame_to_world, "target pose"), dtype=float)
    result = solve_ik(model, target, frame, previous, respect_limits=False)
    target_se3 = pin.SE3(target)
    solutions = []
    for solution in result.all_solutions:
        q_effective, _, _ = _polish(
            kinematics, np.array(solution.q, dtype=float), frame, target_se3
        )
        q_commanded = compensate_deflection(model, q_effective)
        reached = pin.SE3(kinematics.transform_frame_to_world(q_commanded, frame, deflected=True))
        inside = bool(model.within_limits(q_commanded))
        if respect_limits and not inside:
            continue
        solutions.append(CompensatedSolution(
            solution.topology, q_commanded, q_effective, inside,
            float(np.linalg.norm(reached.translation - target_se3.translation)),
            float(np.linalg.norm(pin.log3(reached.rotation.T @ target_se3.rotation))),
        ))
    if previous is not None:
        reference = np.asarray(previous, dtype=float)
        solutions.sort(key=lambda s: float(np.linalg.norm(s.q_commanded - reference)))
    return solutions


__all__ = ["CompensatedSolution", "compensate_deflection", "solve_ik_compensated"]
