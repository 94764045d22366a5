"""OPW parameter sets and their forward kinematics (the closed form of
:mod:`powerball_pin.export.opw`).

The bottom of the OPW export: :mod:`.opw` (extraction, refusal, files) and :mod:`.opw_fit`
(the approximate fit) both build on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.dh_kinematics import forward_kinematics_dh
from ..model.robot_model import RobotModel
from ..model.transforms import rotation_angle_between


@dataclass(frozen=True)
class OPWParameters:
    """opw_kinematics parameters (metres, radians) and the frame mapping to the model."""

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: tuple[float, ...]
    sign_corrections: tuple[int, ...]
    transform_opw_base_to_world: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    transform_flange_to_opw_tool: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    approximate: bool = False
    dropped: tuple[str, ...] = ()
    error: tuple[float, float] = (0.0, 0.0)
    """Max flange error (m, rad) with both transforms, on the check configurations."""
    keys_only_error: tuple[float, float] = (0.0, 0.0)
    """Max flange error (m, rad) of the ``opw_kinematics_*`` keys alone (base and tool frames as
    extracted)."""

    def geometric(self) -> dict[str, float]:
        """The seven geometric parameters by name, as opw_kinematics expects them.

        Returns:
            ``{"a1", "a2", "b", "c1", "c2", "c3", "c4"}`` -> value, m.
        """
        return {
            name: float(getattr(self, name)) for name in ("a1", "a2", "b", "c1", "c2", "c3", "c4")
        }


def opw_forward(params: OPWParameters, q: ArrayLike) -> NDArray[np.float64]:
    """OPW tool pose in the OPW base for robot joint angles (the closed form above).

    Args:
        params: the parameters (``q_opw = sign_correction * q - offset``).
        q: (N, 6) or (6,) robot joint angles, rad.

    Returns:
        (N, 4, 4) or (4, 4) ``T_opw_tool_to_opw_base``, m.
    """
    angles = np.asarray(q, dtype=float)
    single = angles.ndim == 1
    q_opw = np.atleast_2d(angles) * np.asarray(params.sign_corrections, float) - np.asarray(
        params.offsets, float
    )
    q1, q2, q3, q4, q5, q6 = q_opw.T
    psi3 = math.atan2(params.a2, params.c3)
    k = math.hypot(params.a2, params.c3)
    cx1 = params.c2 * np.sin(q2) + k * np.sin(q2 + q3 + psi3) + params.a1
    cz1 = params.c2 * np.cos(q2) + k * np.cos(q2 + q3 + psi3)
    c1, s1 = np.cos(q1), np.sin(q1)
    centre = np.stack(
        [cx1 * c1 - params.b * s1, cx1 * s1 + params.b * c1, cz1 + params.c1], axis=-1
    )
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    zeros = np.zeros_like(q1)
    r_0c = np.stack([
        np.stack([c1 * c23, -s1, c1 * s23], -1),
        np.stack([s1 * c23, c1, s1 * s23], -1),
        np.stack([-s23, zeros, c23], -1),
    ], axis=-2)
    c4, s4, c5, s5, c6, s6 = np.cos(q4), np.sin(q4), np.cos(q5), np.sin(q5), np.cos(q6), np.sin(q6)
    r_ce = np.stack([
        np.stack([c4 * c5 * c6 - s4 * s6, -c4 * c5 * s6 - s4 * c6, c4 * s5], -1),
        np.stack([s4 * c5 * c6 + c4 * s6, -s4 * c5 * s6 + c4 * c6, s4 * s5], -1),
        np.stack([-s5 * c6, s5 * s6, c5], -1),
    ], axis=-2)
    rotation = r_0c @ r_ce
    poses = np.zeros((q_opw.shape[0], 4, 4))
    poses[:, :3, :3] = rotation
    poses[:, :3, 3] = centre + params.c4 * rotation[:, :, 2]
    poses[:, 3, 3] = 1.0
    return poses[0] if single else poses


def flange_poses_from_opw(params: OPWParameters, q: ArrayLike) -> NDArray[np.float64]:
    """``T_flange_to_world`` through the OPW parameters (the frame mapping of the module docstring).

    Args:
        params: the parameters with their base and tool transforms.
        q: (N, 6) or (6,) robot joint angles, rad.

    Returns:
        (N, 4, 4) or (4, 4) poses, m.
    """
    return (
        params.transform_opw_base_to_world
        @ opw_forward(params, q)
        @ params.transform_flange_to_opw_tool
    )


def wrap_angle(angle: float) -> float:
    """An angle in (-pi, pi] (rad).

    Args:
        angle: rad.

    Returns:
        The same direction, rad, with -pi written as pi.
    """
    wrapped = math.remainder(angle, 2 * math.pi)
    return math.pi if wrapped == -math.pi else wrapped


def replace_parameters(params: OPWParameters, **changes) -> OPWParameters:
    """A copy of an OPW parameter set with some fields changed (``dataclasses.replace``).

    Args:
        params: the parameter set.
        **changes: field names and their new values (m, rad, 4x4 transforms).

    Returns:
        The new parameter set.
    """
    return replace(params, **changes)


def flange_error(model: RobotModel, params: OPWParameters, q: ArrayLike) -> tuple[float, float]:
    """Largest flange error of the OPW parameters against the model's DH FK.

    Args:
        model: the robot (the truth).
        params: the parameters.
        q: (N, 6) or (6,) joint angles, rad.

    Returns:
        ``(position, orientation)``: the largest distance (m) and rotation angle (rad).
    """
    truth = forward_kinematics_dh(model, np.atleast_2d(q))
    opw = flange_poses_from_opw(params, np.atleast_2d(q))
    position = float(np.max(np.linalg.norm(truth[:, :3, 3] - opw[:, :3, 3], axis=-1)))
    angle = float(np.max(rotation_angle_between(truth[:, :3, :3], opw[:, :3, :3])))
    return position, angle
