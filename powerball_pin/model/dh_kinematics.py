"""Pure-NumPy standard-DH forward kinematics, vectorised over N configurations.

This is the independent reference for the Pinocchio model and the fast batch
path. Each joint is eq. 4.1, ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with
``theta = q + theta_offset``, followed by Hayati's ``Ry(beta)`` where the joint
has a nonzero beta (skipped when beta is 0, so standard DH stays bit for bit),
chained as eq. 4.2.

``dh_table`` overrides the model's (6, 4) table and ``beta`` its (6,) betas
(calibration evaluates candidate parameters this way).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError
from .robot_model import RobotModel


def dh_transform(
    theta: ArrayLike, d: ArrayLike, a: ArrayLike, alpha: ArrayLike, beta: ArrayLike | None = None
) -> NDArray[np.float64]:
    """One DH link transform, eq. 4.1 ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``, times ``Ry(beta)`` if
    given.

    Args:
        theta: joint angle plus offset (rad).
        d: offset along the previous z axis (m).
        a: length along the new x axis (m).
        alpha: twist about the new x axis (rad).
        beta: optional Hayati twist about the new y axis (rad).

    All arguments broadcast against each other (scalars or arrays).

    Returns:
        Shape (..., 4, 4), the broadcast shape followed by the 4x4 transform (metres).
    """
    if beta is not None:
        transform = dh_transform(theta, d, a, alpha)
        beta = np.asarray(beta, dtype=float)
        cb, sb = np.cos(beta), np.sin(beta)
        x, z = transform[..., :3, 0].copy(), transform[..., :3, 2].copy()
        transform[..., :3, 0] = cb[..., None] * x - sb[..., None] * z
        transform[..., :3, 2] = sb[..., None] * x + cb[..., None] * z
        return transform
    theta, d, a, alpha = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (theta, d, a, alpha))
    )
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    transform = np.zeros((*theta.shape, 4, 4))
    transform[..., 0, 0] = ct
    transform[..., 0, 1] = -st * ca
    transform[..., 0, 2] = st * sa
    transform[..., 0, 3] = a * ct
    transform[..., 1, 0] = st
    transform[..., 1, 1] = ct * ca
    transform[..., 1, 2] = -ct * sa
    transform[..., 1, 3] = a * st
    transform[..., 2, 1] = sa
    transform[..., 2, 2] = ca
    transform[..., 2, 3] = d
    transform[..., 3, 3] = 1.0
    return transform


def _as_configurations(q: ArrayLike, dof: int) -> tuple[NDArray[np.float64], bool]:
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = np.atleast_2d(q)
    if q.ndim != 2 or q.shape[1] != dof:
        raise ModelError(
            f"configurations must have shape (N, {dof}) or ({dof},), got {np.shape(q)}"
        )
    if not np.all(np.isfinite(q)):
        raise ModelError("configurations contain NaN or infinite joint angles")
    return q, single


def _chain_columns(
    model: RobotModel, q: NDArray[np.float64], dh_table: ArrayLike | None, keep_frames: bool,
    beta: ArrayLike | None = None,
):
    """Eq. 4.2 on rotation columns: the fast batch path (no 4x4 products).

    With frame i-1 axes (x, y, z) and origin p, frame i is
    x' = c x + s y,  w = -s x + c y,  y' = ca w + sa z,  z' = ca z - sa w,  p' = p + a x' + d z
    where (c, s) = (cos, sin)(q_i + theta_offset_i) and (ca, sa) = (cos, sin)(alpha_i);
    a nonzero beta_i then turns (x', z') about y': x'' = cb x' - sb z', z'' = sb x' + cb z'.
    """
    table = model.dh_table() if dh_table is None else np.asarray(dh_table, dtype=float)
    betas = model.betas() if beta is None else np.asarray(beta, dtype=float).reshape(-1)
    theta = np.ascontiguousarray(q.T + table[:, :1])  # (6, N): rows are contiguous
    cos_theta, sin_theta = np.cos(theta), np.sin(theta)
    base = model.transform_base_to_world
    n = q.shape[0]
    # columns are kept as (3, N) arrays so every product runs over contiguous memory
    x = np.broadcast_to(base[:3, 0:1], (3, n))
    y = np.broadcast_to(base[:3, 1:2], (3, n))
    z = np.broadcast_to(base[:3, 2:3], (3, n))
    p = np.broadcast_to(base[:3, 3:4], (3, n))
    frames = [(x, y, z, p)]
    for i in range(model.dof):
        c, s = cos_theta[i], sin_theta[i]
        ca, sa = np.cos(table[i, 3]), np.sin(table[i, 3])
        x, w = c * x + s * y, c * y - s * x
        p = p + table[i, 2] * x + table[i, 1] * z
        y, z = ca * w + sa * z, ca * z - sa * w
        if betas[i] != 0.0:
            cb, sb = np.cos(betas[i]), np.sin(betas[i])
            x, z = cb * x - sb * z, sb * x + cb * z
        if keep_frames:
            frames.append((x, y, z, p))
    return frames if keep_frames else [(x, y, z, p)]


def _assemble(columns) -> NDArray[np.float64]:
    x, y, z, p = columns
    transform = np.zeros((x.shape[1], 4, 4))
    transform[:, :3, 0] = x.T
    transform[:, :3, 1] = y.T
    transform[:, :3, 2] = z.T
    transform[:, :3, 3] = p.T
    transform[:, 3, 3] = 1.0
    return transform


def joint_frame_transforms(
    model: RobotModel,
    q: ArrayLike,
    dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """DH frames 0..6 in the world for each configuration (eq. 4.2, keeping every partial product).

    Frame 0 is the base (``T_base_to_world``); frame i is attached after joint i,
    so the axis of joint i is the z axis of frame i-1.

    Args:
        model: the robot.
        q: joint angles (rad), shape (N, dof) or (dof,).
        dh_table: optional (dof, 4) table (theta_offset, d, a, alpha; m, rad) used instead of the
            model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        Shape (N, dof + 1, 4, 4), metres (N = 1 for a single configuration).

    Raises:
        ModelError: for a wrong shape or a non-finite angle.
    """
    q, _ = _as_configurations(q, model.dof)
    frames = _chain_columns(model, q, dh_table, keep_frames=True, beta=beta)
    return np.stack([_assemble(columns) for columns in frames], axis=1)


def forward_kinematics_dh(
    model: RobotModel, q: ArrayLike, frame: str = "flange", dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Pose ``T_frame_to_world`` of a named frame, in pure NumPy (eq. 4.1, 4.2), vectorised over N.

    The fast path for many configurations and the independent reference for
    :class:`powerball_pin.model.kinematics.Kinematics` (Pinocchio); the two agree to 1e-12.

    Args:
        model: the robot.
        q: joint angles (rad), shape (dof,) or (N, dof).
        frame: ``flange`` or a fixed frame of the model (tool, marker).
        dh_table: optional (dof, 4) table (theta_offset, d, a, alpha; m, rad) used instead of the
            model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        Shape (4, 4) for one configuration, (N, 4, 4) for N; translation in metres.

    Raises:
        ModelError: for a wrong shape or a non-finite angle.
        UnknownNameError: for an unknown frame.
    """
    q_array, single = _as_configurations(q, model.dof)
    pose = _assemble(_chain_columns(model, q_array, dh_table, keep_frames=False, beta=beta)[0])
    if frame != "flange":
        pose = pose @ model.transform_frame_to_flange(frame)
    return pose[0] if single else pose


def positions_dh(
    model: RobotModel, q: ArrayLike, point_in_flange: ArrayLike, dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """World position of a point fixed on the flange (e.g. a marker), vectorised over N.

    Args:
        model: the robot.
        q: joint angles (rad), shape (N, dof) or (dof,).
        point_in_flange: the point in flange coordinates (m), shape (3,).
        dh_table: optional (dof, 4) table used instead of the model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        Shape (N, 3), metres.

    Raises:
        ModelError: for a wrong shape or a non-finite angle.
    """
    q_array, _ = _as_configurations(q, model.dof)
    x, y, z, p = _chain_columns(model, q_array, dh_table, keep_frames=False, beta=beta)[0]
    point = np.asarray(point_in_flange, dtype=float)
    return (p + point[0] * x + point[1] * y + point[2] * z).T
