"""The gauge-fixed least-squares fit behind ``opw_parameters(model, approximate=True)``.

See :mod:`powerball_pin.export.opw` ("Approximate fit") for why two stages: the OPW lengths
and offsets alone first, with the OPW base at DH frame 0 and the OPW tool at the flange; then
base and tool corrections restricted to the directions OPW cannot hold.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..model.dh_kinematics import forward_kinematics_dh
from ..model.robot_model import RobotModel
from .opw_chain import (
    OPWParameters,
    flange_error,
    flange_poses_from_opw,
    replace_parameters,
    wrap_angle,
)

FIT_CONFIGURATIONS = 300
"""Configurations of the least-squares fits behind ``approximate=True``."""
ORIENTATION_WEIGHT_M = 0.3
"""Metres per radian of orientation error in those fits (about the arm's reach)."""
GAUGE_WEIGHT = 1e-3
"""Weight of the pull of the second fit toward the first (keys-only) solution, per metre or radian.
"""


def approximate_fit(
    model: RobotModel,
    projected: OPWParameters,
    problems: list[str],
    check: NDArray[np.float64],
    fit: NDArray[np.float64],
) -> OPWParameters:
    """The gauge-fixed two-stage fit (module docstring, "Approximate fit").

    Args:
        model: the robot that is not exactly OPW.
        projected: the OPW parameters projected from its geometry (the start).
        problems: why it is not OPW (kept in ``dropped``).
        check: (N, 6) configurations on which the errors are measured, rad.
        fit: (M, 6) configurations of the least-squares fits, rad.

    Returns:
        The candidate (projection, keys fit, keys and corrections fit) with the smallest flange
        error, marked approximate, with what was dropped and both errors (m, rad).
    """
    # keys alone: OPW base = DH frame 0 and OPW tool = flange up to right-angle turns of its axes
    # (identity for the Powerball); the rest of the projected tool rotation and any offset is left
    # to the corrections
    structural_tool = np.eye(4)
    structural_tool[:3, :3] = _right_angle_rotation(projected.transform_flange_to_opw_tool[:3, :3])
    start = replace_parameters(projected, transform_flange_to_opw_tool=structural_tool)
    keys_fit = _fit_to_model(model, start, fit, corrections=False)
    fitted = _fit_to_model(model, keys_fit, fit, corrections=True)
    candidates = [start, keys_fit, fitted]
    errors = [flange_error(model, c, check) for c in candidates]
    keys_errors = [flange_error(model, _keys_only(c, start), check) for c in candidates]
    # the smallest flange error with its corrections (metres, orientation weighted as in the fits)
    best = min(range(3), key=lambda i: (errors[i][0] + ORIENTATION_WEIGHT_M * errors[i][1], -i))
    params = candidates[best]
    dropped = list(problems)
    if best > 0:
        dropped.append(
            "OPW parameters fitted by least squares to the model's flange poses on "
            f"{FIT_CONFIGURATIONS} "
            "random configurations, with the base and tool frames held"
        )
    if best > 1:
        dropped.append(
            "then base and tool corrections fitted in the four directions OPW cannot hold each (x, "
            "y "
            "shift and tilt), with the OPW parameters pulled toward the first fit"
        )
    position, angle = errors[best]
    keys_position, keys_angle = keys_errors[best]
    dropped.append(
        f"flange error of the opw_kinematics_* keys alone on {len(check)} random configurations: "
        f"max {keys_position * 1e3:.6g} mm, {math.degrees(keys_angle):.6g} deg"
    )
    dropped.append(
        f"flange error with transform_opw_base_to_world and transform_flange_to_opw_tool: "
        f"max {position * 1e3:.6g} mm, {math.degrees(angle):.6g} deg"
    )
    return replace_parameters(
        params,
        approximate=True,
        dropped=tuple(dropped),
        error=(position, angle),
        keys_only_error=(keys_position, keys_angle),
    )


def _right_angle_rotation(rotation: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation among the 24 that permute the axes (entries 0, +-1) nearest to ``rotation``."""
    rounded = np.zeros((3, 3))
    remaining = np.abs(rotation).copy()
    for _ in range(3):
        i, j = np.unravel_index(np.argmax(remaining), remaining.shape)
        rounded[i, j] = np.sign(rotation[i, j])
        remaining[i, :] = -1.0
        remaining[:, j] = -1.0
    if (
        np.linalg.det(rounded) < 0
    ):  # pragma: no cover - only for rotations far from any right-angle turn
        rounded[:, np.argmin(np.abs(rotation[np.nonzero(rounded)]))] *= -1.0
    return rounded


def _keys_only(params: OPWParameters, reference: OPWParameters) -> OPWParameters:
    """``params`` with the base and tool frames of ``reference`` (what a reader of the keys alone
    sees)."""
    return replace_parameters(
        params,
        transform_opw_base_to_world=reference.transform_opw_base_to_world,
        transform_flange_to_opw_tool=reference.transform_flange_to_opw_tool,
    )


def _fit_to_model(
    model: RobotModel,
    start: OPWParameters,
    q: NDArray[np.float64],
    corrections: bool,
) -> OPWParameters:
    """Least squares: min sum |p_model - p_opw|^2 + (w |log(R_model^T R_opw)|)^2 over ``q``.

    Free: a1, a2, b, c1..c4 and the six offsets (the sign corrections stay). With ``corrections``
    also the base and tool corrections that OPW cannot express itself: rotation about x, y and shift
    along x, y of the base (DH frame 0) and of the tool; the base z shift is c1, the base yaw offset
    1, the tool z shift c4 and the tool yaw offset 6, so leaving those out fixes the gauge. A small
    pull (:data:`GAUGE_WEIGHT`) toward ``start`` removes any remaining near-flat direction.
    """
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    truth = forward_kinematics_dh(model, q)

    def correction(vector: NDArray[np.float64]) -> NDArray[np.float64]:  # (rx, ry, tx, ty)
        transform = np.eye(4)
        transform[:3, :3] = Rotation.from_rotvec([vector[0], vector[1], 0.0]).as_matrix()
        transform[:2, 3] = vector[2:4]
        return transform

    def unpack(x: NDArray[np.float64]) -> OPWParameters:
        params = replace_parameters(
            start, a1=x[0], a2=x[1], b=x[2], c1=x[3], c2=x[4], c3=x[5], c4=x[6],
            offsets=tuple(float(v) for v in x[7:13]),
        )
        if corrections:
            params = replace_parameters(
                params,
                transform_opw_base_to_world=start.transform_opw_base_to_world
                @ correction(x[13:17]),
                transform_flange_to_opw_tool=correction(x[17:21])
                @ start.transform_flange_to_opw_tool,
            )
        return params

    x_start = np.concatenate(
        [[start.a1, start.a2, start.b, start.c1, start.c2, start.c3, start.c4], start.offsets]
    )
    x0 = np.concatenate([x_start, np.zeros(8)]) if corrections else x_start

    def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
        poses = flange_poses_from_opw(unpack(x), q)
        relative = np.swapaxes(truth[:, :3, :3], 1, 2) @ poses[:, :3, :3]
        rotation_error = Rotation.from_matrix(relative).as_rotvec()
        parts = [
            (poses[:, :3, 3] - truth[:, :3, 3]).ravel(),
            ORIENTATION_WEIGHT_M * rotation_error.ravel(),
        ]
        if corrections:
            parts.append(GAUGE_WEIGHT * (x - x0))
        return np.concatenate(parts)

    solution = least_squares(residual, x0, method="lm")
    params = unpack(solution.x)
    return replace_parameters(params, offsets=tuple(wrap_angle(v) for v in params.offsets))
