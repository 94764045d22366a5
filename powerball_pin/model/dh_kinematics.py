"""Pure-NumPy standard-DH forward kinematics, vectorised over N configurations.

This is the independent reference for the Pinocchio model and the fast batch
path. Each joint is eq. 4.1, ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` with
``theta = q + theta_offset``, followed by Hayati's ``Ry(beta)`` where the joint
has a nonzero beta (skipped when beta is 0, so standard DH stays bit for bit),
chained as eq. 4.2.

``dh_table`` overrides the model's (6, 4) table and ``beta`` its (6,) betas
(calibration evaluates candidate parameters this way).

Named frames (:func:`frame_attachment`, the one frame resolution of the package): every frame the
URDF and so :class:`powerball_pin.model.kinematics.Kinematics` has is a DH frame ``k`` (0 = the
base, 6 = ``dh_flange``; ``-1`` stands for the world) times a fixed transform::

    world                      k = -1   identity
    base_link, base            k = 0    identity (REP 199 ``base`` is DH frame 0 here)
    link_i  (i = 1..6)         k = i    A_i(q_i = 0)^-1, since DH frame i = link_i A_i(0)
    dh_flange                  k = 6    identity
    tool0                      k = 6    identity or diag(1, -1, -1, 1) (z out of the flange)
    flange                     k = 6    T_tool0_to_dh_flange rpy(pi/2, 0, pi/2)^-1 (REP 199: x out
                                        of the flange, tool0 = flange rpy(pi/2, 0, pi/2))
    fixed frames of the file   k = 6    T_frame_to_dh_flange (chained through their parents)

IK places frames with ``k = 6`` only (rigid to the flange); the others move with fewer joints
and are refused by :func:`transform_frame_to_flange`. In this module's function names and
arguments, "flange" without a prefix is DH frame 6 (``dh_flange``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, UnknownNameError
from .robot_model import (
    BASE_LINK_FRAME,
    DH_FLANGE_FRAME,
    LINK_FRAME_PREFIX,
    ROS_BASE_FRAME,
    ROS_FLANGE_FRAME,
    ROS_TOOL_FRAME,
    WORLD_FRAME,
    RobotModel,
)
from .transforms import invert_transform

TRANSFORM_ROS_FLANGE_TO_TOOL0 = np.array(
    [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
"""REP 199's ``T_flange_to_tool0`` (exact): the inverse of ``rpy(pi/2, 0, pi/2)``, the rotation of
``tool0`` in ``flange`` (tool0 x = flange y, tool0 y = flange z, tool0 z = flange x)."""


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


def as_configurations(q: ArrayLike, dof: int) -> tuple[NDArray[np.float64], bool]:
    """Joint configurations as an (N, dof) float array, checked.

    Args:
        q: (dof,) or (N, dof) joint angles, rad.
        dof: the model's joint count.

    Returns:
        ``(Q, single)``: the (N, dof) array and whether one configuration was given.

    Raises:
        ModelError: a wrong shape, NaN or infinite angles.
    """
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


def chain_columns(
    model: RobotModel, q: NDArray[np.float64], dh_table: ArrayLike | None, keep_frames: bool,
    beta: ArrayLike | None = None,
):
    """Eq. 4.2 on rotation columns: the fast batch path (no 4x4 products).

    With frame i-1 axes (x, y, z) and origin p, frame i is
    x' = c x + s y,  w = -s x + c y,  y' = ca w + sa z,  z' = ca z - sa w,  p' = p + a x' + d z
    where (c, s) = (cos, sin)(q_i + theta_offset_i) and (ca, sa) = (cos, sin)(alpha_i);
    a nonzero beta_i then turns (x', z') about y': x'' = cb x' - sb z', z'' = sb x' + cb z'.

    Args:
        model: the robot (base transform; DH table and betas unless overridden).
        q: (N, dof) joint angles, rad.
        dh_table: (dof, 4) table overriding the model's, or None.
        keep_frames: also return the columns of every intermediate frame.
        beta: (dof,) betas overriding the model's, rad, or None.

    Returns:
        A list of ``(x, y, z, p)`` column tuples in the world frame, each (3, N) (p in m): the
        base and every DH frame with ``keep_frames``, else only the last frame.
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
    q, _ = as_configurations(q, model.dof)
    frames = chain_columns(model, q, dh_table, keep_frames=True, beta=beta)
    return np.stack([_assemble(columns) for columns in frames], axis=1)


def forward_kinematics_dh(
    model: RobotModel, q: ArrayLike, frame: str = DH_FLANGE_FRAME,
    dh_table: ArrayLike | None = None, beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Pose ``T_frame_to_world`` of a named frame, in pure NumPy (eq. 4.1, 4.2), vectorised over N.

    The fast path for many configurations and the independent reference for
    :class:`powerball_pin.model.kinematics.Kinematics` (Pinocchio); the two agree to 1e-12.

    Args:
        model: the robot.
        q: joint angles (rad), shape (dof,) or (N, dof).
        frame: any frame of :func:`frame_names` (``dh_flange``, the default, is DH frame 6;
            ``flange`` and ``tool0`` are REP 199's; ``base``, ``link_3``, a fixed frame of the
            model; :func:`frame_attachment`).
        dh_table: optional (dof, 4) table (theta_offset, d, a, alpha; m, rad) used instead of the
            model's (link frames then use its values too).
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        Shape (4, 4) for one configuration, (N, 4, 4) for N; translation in metres.

    Raises:
        ModelError: for a wrong shape or a non-finite angle.
        UnknownNameError: for an unknown frame.
    """
    q_array, single = as_configurations(q, model.dof)
    if frame == DH_FLANGE_FRAME:
        pose = _assemble(chain_columns(model, q_array, dh_table, keep_frames=False, beta=beta)[0])
        return pose[0] if single else pose
    chain = model
    if dh_table is not None or beta is not None:  # link frames and tool0 follow the table used
        chain = model if dh_table is None else model.with_dh_table(dh_table)
        chain = chain if beta is None else chain.with_betas(beta)
    k, transform = frame_attachment(chain, frame)
    if k == model.dof:
        pose = _assemble(chain_columns(model, q_array, dh_table, keep_frames=False, beta=beta)[0])
    elif k < 0:
        pose = np.broadcast_to(np.eye(4), (q_array.shape[0], 4, 4))
    else:
        frames = chain_columns(model, q_array, dh_table, keep_frames=True, beta=beta)
        pose = _assemble(frames[k])
    pose = pose @ transform
    return pose[0] if single else pose


def positions_dh(
    model: RobotModel, q: ArrayLike, point_in_flange: ArrayLike, dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """World position of a point fixed on the flange (e.g. a marker), vectorised over N.

    Args:
        model: the robot.
        q: joint angles (rad), shape (N, dof) or (dof,).
        point_in_flange: the point in DH frame 6 (``dh_flange``) coordinates (m), shape (3,).
        dh_table: optional (dof, 4) table used instead of the model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        Shape (N, 3), metres.

    Raises:
        ModelError: for a wrong shape or a non-finite angle.
    """
    q_array, _ = as_configurations(q, model.dof)
    x, y, z, p = chain_columns(model, q_array, dh_table, keep_frames=False, beta=beta)[0]
    point = np.asarray(point_in_flange, dtype=float)
    return (p + point[0] * x + point[1] * y + point[2] * z).T


def transform_tool0_to_flange(model: RobotModel) -> NDArray[np.float64]:
    """ROS-Industrial ``tool0`` in DH frame 6: ``dh_flange``, turned half a revolution about x if
    the DH z axis points into the arm instead of out of the flange (so z always points out of the
    flange; x stays DH frame 6's).

    Args:
        model: the robot.

    Returns:
        (4, 4) ``T_tool0_to_dh_flange``: the identity or ``diag(1, -1, -1, 1)``.
    """
    last = model.joints[-1]
    transform = dh_transform(*last.dh(), last.beta)  # DH frame 5 -> flange
    outward = float(transform[:3, 3] @ transform[:3, 2])  # flange origin beyond the wrist, along z?
    return np.diag([1.0, 1.0, 1.0, 1.0]) if outward >= 0.0 else np.diag([1.0, -1.0, -1.0, 1.0])


def transform_ros_flange_to_dh_flange(model: RobotModel) -> NDArray[np.float64]:
    """REP 199 ``flange`` in DH frame 6: ``T_tool0_to_dh_flange T_flange_to_tool0``.

    REP 199 defines ``tool0 = flange * rpy(pi/2, 0, pi/2)``, so the flange's x is tool0's z (out of
    the flange), its y tool0's x and its z tool0's y.

    Args:
        model: the robot.

    Returns:
        (4, 4) ``T_flange_to_dh_flange`` (a pure rotation, exact entries 0 and +-1).
    """
    return transform_tool0_to_flange(model) @ TRANSFORM_ROS_FLANGE_TO_TOOL0


def frame_names(model: RobotModel) -> list[str]:
    """Every frame name :func:`frame_attachment` resolves (those of the URDF and of ``Kinematics``).

    Args:
        model: the robot.

    Returns:
        ``world``, ``base_link``, ``base``, ``link_1`` .. ``link_<dof>``, ``dh_flange``,
        ``flange``, ``tool0``, then the model's fixed frames in file order.
    """
    links = [f"{LINK_FRAME_PREFIX}{i + 1}" for i in range(model.dof)]
    return [WORLD_FRAME, BASE_LINK_FRAME, ROS_BASE_FRAME, *links, DH_FLANGE_FRAME,
            ROS_FLANGE_FRAME, ROS_TOOL_FRAME, *(frame.name for frame in model.frames)]


def frame_attachment(model: RobotModel, frame: str) -> tuple[int, NDArray[np.float64]]:
    """Where a named frame sits on the chain: DH frame ``k`` and the fixed ``T_frame_to_dh_k``.

    ``T_frame_to_world(q) = T_dh_k_to_world(q) T_frame_to_dh_k`` (see the module docstring for
    each frame); the one frame resolution that NumPy FK, IK and the command line call.

    Args:
        model: the robot.
        frame: a name of :func:`frame_names`.

    Returns:
        ``(k, transform)``: ``k`` in -1 (the world), 0 (the base) .. dof (DH frame 6), and the
        (4, 4) fixed transform of the frame into DH frame ``k`` (metres), a new array.

    Raises:
        UnknownNameError: (a KeyError) an unknown frame, the message listing the known ones.
    """
    if frame == DH_FLANGE_FRAME:
        return model.dof, np.eye(4)
    if frame == ROS_TOOL_FRAME:
        return model.dof, transform_tool0_to_flange(model)
    if frame == ROS_FLANGE_FRAME:
        return model.dof, transform_ros_flange_to_dh_flange(model)
    if frame == WORLD_FRAME:
        return -1, np.eye(4)
    if frame in (BASE_LINK_FRAME, ROS_BASE_FRAME):
        return 0, np.eye(4)
    if frame.startswith(LINK_FRAME_PREFIX) and frame[len(LINK_FRAME_PREFIX):].isdigit():
        i = int(frame[len(LINK_FRAME_PREFIX):])
        if 1 <= i <= model.dof and frame == f"{LINK_FRAME_PREFIX}{i}":
            joint = model.joints[i - 1]
            return i, invert_transform(dh_transform(*joint.dh(), joint.beta))
    if any(fixed.name == frame for fixed in model.frames):
        return model.dof, model.transform_frame_to_flange(frame)
    known = ", ".join(frame_names(model))
    raise UnknownNameError(f"unknown frame {frame!r}; known frames: {known}")


def transform_frame_to_flange(model: RobotModel, frame: str) -> NDArray[np.float64]:
    """The fixed ``T_frame_to_dh_flange`` of a frame rigid to the flange, the frames IK can place.

    IK solves for DH frame 6 (``dh_flange``) and maps a target of ``frame`` through this
    transform: ``T_dh_flange_to_world = T_frame_to_world T_frame_to_dh_flange^-1``.

    Args:
        model: the robot.
        frame: ``dh_flange``, ``flange``, ``tool0``, ``link_<dof>`` or a fixed frame of the model.

    Returns:
        (4, 4) ``T_frame_to_dh_flange`` (metres), a new array.

    Raises:
        UnknownNameError: an unknown frame.
        ModelError: a frame that moves with fewer than all joints (``world``, ``base``, ``link_1``
            .. ``link_<dof-1>``): one line naming it and the frames accepted.
    """
    k, transform = frame_attachment(model, frame)
    if k != model.dof:
        rigid = [name for name in frame_names(model)
                 if name in (ROS_TOOL_FRAME, ROS_FLANGE_FRAME, DH_FLANGE_FRAME)
                 or name == f"{LINK_FRAME_PREFIX}{model.dof}"
                 or any(fixed.name == name for fixed in model.frames)]
        moved = "no joint" if k <= 0 else f"joints 1-{k} only"
        raise ModelError(
            f"frame {frame!r} moves with {moved}: a pose target must be rigid to the flange "
            f"(downstream of joint {model.dof}): {', '.join(rigid)}"
        )
    return transform
