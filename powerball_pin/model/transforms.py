"""Homogeneous transforms in SE(3), vectorised over leading batch axes.

Conventions: a transform ``T_a_to_b`` (4x4) maps coordinates in frame ``a`` to
frame ``b``: ``p_b = T_a_to_b @ p_a``. Roll-pitch-yaw follows URDF:
``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``. Quaternions are ``(w, x, y, z)`` inside the
package; ROS, scipy and ``pin.Quaternion.coeffs()`` use ``(x, y, z, w)``. Wherever a
quaternion is read or written the order is named, and this module is the one place that
converts: :func:`quaternion_to_wxyz` / :func:`quaternion_from_wxyz` with an order of
:data:`QUATERNION_ORDERS`, and :data:`QUATERNION_KEYS` / :func:`quaternion_key` for the
keys a file may use (``quaternion_wxyz``, ``quaternion_xyzw``; a bare ``quaternion``
means w x y z).

Poses in the API (:func:`as_transform`, the one conversion IK, compensation and the views call): a
4x4 array (or (N, 4, 4)), a ``pin.SE3`` (or a list of them), a scipy ``RigidTransform`` (scipy >=
1.16; single or stacked), or a :class:`Pose`, a position with a quaternion whose order is named by
its keyword. A bare ``(position, quaternion)`` pair is refused: it does not say the order.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError

PoseLike = Any
"""A pose :func:`as_transform` accepts: a 4x4 (or (N, 4, 4)) array-like, ``pin.SE3`` (or a list),
scipy ``RigidTransform``, :class:`Pose` (or a list). ``Any`` to type checkers: Pinocchio ships no
type stubs, and the accepted forms have no common protocol."""

QUATERNION_NORM_TOLERANCE = 1e-3
"""Largest ``| |q| - 1 |`` accepted in a :class:`Pose` (then normalised): a rounded unit quaternion
passes, a scaled or half-typed one does not."""


def rotation_x(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about the x axis.

    Args:
        angle: rad, any shape.

    Returns:
        Shape (..., 3, 3): one rotation matrix per angle.
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.zeros((*angle.shape, 3, 3))
    rotation[..., 0, 0] = 1.0
    rotation[..., 1, 1] = c
    rotation[..., 1, 2] = -s
    rotation[..., 2, 1] = s
    rotation[..., 2, 2] = c
    return rotation


def rotation_y(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about the y axis.

    Args:
        angle: rad, any shape.

    Returns:
        Shape (..., 3, 3): one rotation matrix per angle.
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.zeros((*angle.shape, 3, 3))
    rotation[..., 1, 1] = 1.0
    rotation[..., 0, 0] = c
    rotation[..., 0, 2] = s
    rotation[..., 2, 0] = -s
    rotation[..., 2, 2] = c
    return rotation


def rotation_z(angle: ArrayLike) -> NDArray[np.float64]:
    """Rotation about the z axis.

    Args:
        angle: rad, any shape.

    Returns:
        Shape (..., 3, 3): one rotation matrix per angle.
    """
    angle = np.asarray(angle, dtype=float)
    c, s = np.cos(angle), np.sin(angle)
    rotation = np.zeros((*angle.shape, 3, 3))
    rotation[..., 2, 2] = 1.0
    rotation[..., 0, 0] = c
    rotation[..., 0, 1] = -s
    rotation[..., 1, 0] = s
    rotation[..., 1, 1] = c
    return rotation


def rotation_from_rpy(rpy: ArrayLike) -> NDArray[np.float64]:
    """URDF roll-pitch-yaw to rotation: ``R = Rz(yaw) Ry(pitch) Rx(roll)``.

    Args:
        rpy: (roll, pitch, yaw) in rad, shape (..., 3).

    Returns:
        Shape (..., 3, 3).
    """
    rpy = np.asarray(rpy, dtype=float)
    return rotation_z(rpy[..., 2]) @ rotation_y(rpy[..., 1]) @ rotation_x(rpy[..., 0])


def rpy_from_rotation(rotation: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`rotation_from_rpy`, pitch in [-pi/2, pi/2].

    Yaw comes from the first column, then roll from Rx(roll) = Ry(pitch)^T Rz(yaw)^T R,
    which stays accurate near pitch = +-pi/2 where only roll -/+ yaw is defined
    (yaw is set to 0 exactly at the singularity).

    Args:
        rotation: one 3x3 rotation matrix.

    Returns:
        (roll, pitch, yaw) in rad, shape (3,).
    """
    r = np.asarray(rotation, dtype=float)
    cos_pitch = np.hypot(r[0, 0], r[1, 0])
    pitch = np.arctan2(-r[2, 0], cos_pitch)
    yaw = np.arctan2(r[1, 0], r[0, 0]) if cos_pitch > 1e-15 else 0.0
    remainder = rotation_y(pitch).T @ rotation_z(yaw).T @ r
    roll = np.arctan2(remainder[2, 1], remainder[1, 1])
    return np.array([roll, pitch, yaw])


def rotation_from_quaternion(quaternion_wxyz: ArrayLike) -> NDArray[np.float64]:
    """Quaternion to rotation matrix.

    Args:
        quaternion_wxyz: (w, x, y, z), scalar first, shape (..., 4); normalised here.

    Returns:
        Shape (..., 3, 3).

    Raises:
        ModelError: for a quaternion of (near) zero norm.
    """
    q = np.asarray(quaternion_wxyz, dtype=float)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm < 1e-12):
        raise ModelError("quaternion has zero norm")
    w, x, y, z = np.moveaxis(q / norm, -1, 0)
    rotation = np.empty((*q.shape[:-1], 3, 3))
    rotation[..., 0, 0] = 1 - 2 * (y * y + z * z)
    rotation[..., 0, 1] = 2 * (x * y - w * z)
    rotation[..., 0, 2] = 2 * (x * z + w * y)
    rotation[..., 1, 0] = 2 * (x * y + w * z)
    rotation[..., 1, 1] = 1 - 2 * (x * x + z * z)
    rotation[..., 1, 2] = 2 * (y * z - w * x)
    rotation[..., 2, 0] = 2 * (x * z - w * y)
    rotation[..., 2, 1] = 2 * (y * z + w * x)
    rotation[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return rotation


def quaternion_from_rotation(rotation: ArrayLike) -> NDArray[np.float64]:
    """Rotation matrix to unit quaternion (Shepperd's method).

    Args:
        rotation: one 3x3 rotation matrix.

    Returns:
        (w, x, y, z), scalar first, shape (4,), with w >= 0.
    """
    r = np.asarray(rotation, dtype=float)
    trace = r[0, 0] + r[1, 1] + r[2, 2]
    candidates = np.array([trace, r[0, 0], r[1, 1], r[2, 2]])
    k = int(np.argmax(candidates))
    if k == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif k == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif k == 2:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    quaternion = np.array(q, dtype=float)
    return quaternion if quaternion[0] >= 0 else -quaternion


QUATERNION_ORDERS: tuple[str, ...] = ("wxyz", "xyzw")
"""The two component orders in use: ours (and Eigen's constructor, MuJoCo) and
ROS/scipy/``coeffs()``."""
QUATERNION_KEYS: dict[str, str] = {
    "quaternion_wxyz": "wxyz",
    "quaternion_xyzw": "xyzw",
    "quaternion": "wxyz",
}
"""Keys of a pose mapping in a file that hold a quaternion, and the order each one means."""


def _check_order(order: str) -> None:
    if order not in QUATERNION_ORDERS:
        raise ModelError(
            f"quaternion order must be one of {', '.join(QUATERNION_ORDERS)}, got {order!r}"
        )


def quaternion_to_wxyz(values: ArrayLike, order: str) -> NDArray[np.float64]:
    """Quaternion(s) given in ``order`` as (w, x, y, z).

    Args:
        values: (..., 4) quaternion(s).
        order: ``"wxyz"`` or ``"xyzw"``.

    Returns:
        (..., 4) in (w, x, y, z) order (a copy).

    Raises:
        ModelError: an unknown order.
    """
    _check_order(order)
    q = np.asarray(values, dtype=float)
    return q.copy() if order == "wxyz" else np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def quaternion_from_wxyz(quaternion_wxyz: ArrayLike, order: str) -> NDArray[np.float64]:
    """Quaternion(s) in (w, x, y, z) written in ``order``.

    Args:
        quaternion_wxyz: (..., 4) quaternion(s), w first.
        order: ``"wxyz"`` or ``"xyzw"``.

    Returns:
        (..., 4) in ``order`` (a copy).

    Raises:
        ModelError: an unknown order.
    """
    _check_order(order)
    q = np.asarray(quaternion_wxyz, dtype=float)
    return q.copy() if order == "wxyz" else np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def quaternion_key(mapping: dict) -> str | None:
    """The quaternion key of a pose mapping (one of :data:`QUATERNION_KEYS`).

    Args:
        mapping: a pose mapping read from a file.

    Returns:
        The key, or None if the mapping has none.

    Raises:
        ModelError: more than one quaternion key (a file must name one order).
    """
    keys = [key for key in QUATERNION_KEYS if key in mapping]
    if len(keys) > 1:
        raise ModelError(f"give one quaternion key, not {' and '.join(keys)}")
    return keys[0] if keys else None


def transform_from_rotation_translation(
    rotation: ArrayLike, translation: ArrayLike
) -> NDArray[np.float64]:
    """Assemble ``T = [[R, t], [0, 1]]``, batched over leading axes.

    Args:
        rotation: shape (..., 3, 3).
        translation: metres, shape (..., 3); broadcast against ``rotation``'s leading axes.

    Returns:
        Shape (..., 4, 4).
    """
    rotation = np.asarray(rotation, dtype=float)
    translation = np.asarray(translation, dtype=float)
    shape = np.broadcast_shapes(rotation.shape[:-2], translation.shape[:-1])
    transform = np.zeros((*shape, 4, 4))
    transform[..., :3, :3] = rotation
    transform[..., :3, 3] = translation
    transform[..., 3, 3] = 1.0
    return transform


def transform_from_xyz_rpy(xyz: ArrayLike, rpy: ArrayLike) -> NDArray[np.float64]:
    """URDF ``<origin xyz rpy>`` to a transform.

    Args:
        xyz: translation in metres, shape (..., 3).
        rpy: roll, pitch, yaw in rad, shape (..., 3) (see :func:`rotation_from_rpy`).

    Returns:
        Shape (..., 4, 4).
    """
    return transform_from_rotation_translation(rotation_from_rpy(rpy), xyz)


def transform_from_xyz_quaternion(
    xyz: ArrayLike, quaternion_wxyz: ArrayLike
) -> NDArray[np.float64]:
    """Position and quaternion to a transform.

    Args:
        xyz: translation in metres, shape (..., 3).
        quaternion_wxyz: (w, x, y, z), scalar first, shape (..., 4); normalised here.

    Returns:
        Shape (..., 4, 4).

    Raises:
        ModelError: for a quaternion of (near) zero norm.
    """
    return transform_from_rotation_translation(rotation_from_quaternion(quaternion_wxyz), xyz)


def invert_transform(transform: ArrayLike) -> NDArray[np.float64]:
    """Inverse of a rigid transform, ``T^-1 = [[R^T, -R^T t], [0, 1]]``, batched.

    Args:
        transform: ``T_a_to_b``, shape (..., 4, 4) (assumed rigid; not checked).

    Returns:
        ``T_b_to_a``, shape (..., 4, 4).
    """
    transform = np.asarray(transform, dtype=float)
    rotation_t = np.swapaxes(transform[..., :3, :3], -1, -2)
    translation = -(rotation_t @ transform[..., :3, 3:4])[..., 0]
    return transform_from_rotation_translation(rotation_t, translation)


def is_rigid_transform(transform: ArrayLike, tolerance: float = 1e-9) -> bool:
    """Whether ``transform`` is a rigid 4x4 homogeneous transform.

    Args:
        transform: the candidate.
        tolerance: absolute tolerance on ``R^T R = I``, ``det R = 1`` and the bottom row.

    Returns:
        True for a finite 4x4 matrix with an orthonormal, right-handed R and bottom row (0, 0, 0,
        1).
    """
    transform = np.asarray(transform, dtype=float)
    if transform.shape != (4, 4) or not np.all(np.isfinite(transform)):
        return False
    rotation = transform[:3, :3]
    return (
        np.allclose(rotation.T @ rotation, np.eye(3), atol=tolerance)
        and abs(np.linalg.det(rotation) - 1.0) < tolerance
        and np.allclose(transform[3], [0.0, 0.0, 0.0, 1.0], atol=tolerance)
    )


def rotation_angle_between(rotation_a: ArrayLike, rotation_b: ArrayLike) -> NDArray[np.float64]:
    """Geodesic angle between two rotations, ``|log(Ra^T Rb)|``, batched.

    Args:
        rotation_a: shape (..., 3, 3).
        rotation_b: shape (..., 3, 3).

    Returns:
        Angles in rad, in [0, pi], shape (...).
    """
    ra = np.asarray(rotation_a, dtype=float)
    rb = np.asarray(rotation_b, dtype=float)
    relative = np.swapaxes(ra, -1, -2) @ rb
    cos_angle = (np.trace(relative, axis1=-2, axis2=-1) - 1.0) / 2.0
    skew = relative - np.swapaxes(relative, -1, -2)
    sin_angle = 0.5 * np.linalg.norm(
        np.stack([skew[..., 2, 1], skew[..., 0, 2], skew[..., 1, 0]], axis=-1), axis=-1
    )
    return np.arctan2(sin_angle, cos_angle)


class Pose:
    """A pose given as a position and a unit quaternion whose component order is named.

    ``Pose(p, quaternion_wxyz=(w, x, y, z))`` or ``Pose(p, quaternion_xyzw=(x, y, z, w))`` (ROS,
    scipy ``as_quat()``, ``pin.Quaternion.coeffs()``); exactly one of the two. Batched: position
    (N, 3) with quaternions (N, 4) is N poses.

    Args:
        position: translation, metres, shape (3,) or (N, 3).
        quaternion_wxyz: the rotation, scalar first, shape (4,) or (N, 4).
        quaternion_xyzw: the rotation, scalar last, shape (4,) or (N, 4).

    Raises:
        ModelError: neither or both orders given, wrong shapes, non-finite values, or a quaternion
            whose norm is not 1 within :data:`QUATERNION_NORM_TOLERANCE`.

    Attributes:
        position: (3,) or (N, 3) metres; quaternion_wxyz: (4,) or (N, 4), normalised, w first.
    """

    __slots__ = ("position", "quaternion_wxyz")

    def __init__(self, position: ArrayLike, *, quaternion_wxyz: ArrayLike | None = None,
                 quaternion_xyzw: ArrayLike | None = None) -> None:
        if (quaternion_wxyz is None) == (quaternion_xyzw is None):
            raise ModelError("Pose takes one quaternion: quaternion_wxyz=(w, x, y, z) or "
                             "quaternion_xyzw=(x, y, z, w)")
        order = "wxyz" if quaternion_xyzw is None else "xyzw"
        try:
            xyz = np.array(position, dtype=float)
            quaternion = quaternion_to_wxyz(
                np.asarray(quaternion_wxyz if quaternion_xyzw is None else quaternion_xyzw,
                           dtype=float), order)
        except (TypeError, ValueError):
            raise ModelError(f"Pose: position and quaternion_{order} must be numbers") from None
        if xyz.shape[-1:] != (3,) or quaternion.shape[-1:] != (4,) or xyz.ndim > 2 \
                or xyz.shape[:-1] != quaternion.shape[:-1]:
            raise ModelError(f"Pose: position must have shape (3,) or (N, 3) and quaternion_{order}"
                             f" (4,) or (N, 4), got {xyz.shape} and {quaternion.shape}")
        if not (np.all(np.isfinite(xyz)) and np.all(np.isfinite(quaternion))):
            raise ModelError("Pose: position or quaternion contains NaN or infinite values")
        norm = np.linalg.norm(quaternion, axis=-1, keepdims=True)
        if np.any(np.abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE):
            worst = float(norm.reshape(-1)[np.argmax(np.abs(norm - 1.0))])
            raise ModelError(f"Pose: quaternion_{order} must be a unit quaternion, its norm is "
                             f"{worst:.6g}")
        self.position = xyz
        self.quaternion_wxyz = quaternion / norm

    def transform(self) -> NDArray[np.float64]:
        """The pose as a homogeneous transform.

        Returns:
            (4, 4), or (N, 4, 4) for N poses; metres.
        """
        return transform_from_xyz_quaternion(self.position, self.quaternion_wxyz)

    def __repr__(self) -> str:
        return (f"Pose(position={self.position.tolist()}, "
                f"quaternion_wxyz={self.quaternion_wxyz.tolist()})")


def _single_transform(pose: Any) -> NDArray[np.float64] | None:
    """The 4x4 (or stacked) array of a pose object (Pose, pin.SE3, RigidTransform), else None."""
    if isinstance(pose, Pose):
        return pose.transform()
    homogeneous = getattr(pose, "homogeneous", None)  # pin.SE3 (and pin.SE3 subclasses)
    if homogeneous is not None and not callable(homogeneous):
        return np.array(homogeneous, dtype=float)
    if type(pose).__name__ == "RigidTransform" and callable(getattr(pose, "as_matrix", None)):
        return np.asarray(pose.as_matrix(), dtype=np.float64)
    return None


def as_transform(pose: PoseLike, what: str = "pose") -> NDArray[np.float64]:
    """Any pose the API accepts as a homogeneous transform ``T_frame_to_world`` (4x4 or N stacked).

    Accepted: a (4, 4) or (N, 4, 4) array-like (returned as a float array; a float64 ndarray is
    returned itself, unchecked, for the callers' fast paths); a ``pin.SE3`` or a list of them; a
    scipy ``RigidTransform`` (one or stacked, scipy >= 1.16); a :class:`Pose` (position and a named
    quaternion order) or a list of them. Rigidity is the caller's check (the IK checks every pose).

    Args:
        pose: the pose(s), translation in metres.
        what: how a message names it.

    Returns:
        (4, 4) or (N, 4, 4) float array, metres.

    Raises:
        ModelError: a (position, quaternion) pair (the order is not named: use :class:`Pose`), a
            rotation without a translation, or something that is not numbers.
    """
    if type(pose) is np.ndarray and pose.dtype == np.float64:
        return pose
    single = _single_transform(pose)
    if single is not None:
        return single
    if isinstance(pose, (list, tuple)) and pose:
        stacked = [_single_transform(item) for item in pose]
        if all(item is not None and item.shape == (4, 4) for item in stacked):
            return np.stack(stacked)  # type: ignore[arg-type]
        sizes = [np.size(item) if isinstance(item, (list, tuple, np.ndarray)) else None
                 for item in pose]
        if sizes == [3, 4]:
            raise ModelError(f"{what}: a (position, quaternion) pair does not name the quaternion "
                             "order: pass Pose(position, quaternion_wxyz=...) or "
                             "Pose(position, quaternion_xyzw=...)")
    if type(pose).__name__ == "Rotation":
        raise ModelError(f"{what}: a rotation alone is not a pose (give a RigidTransform, a 4x4 "
                         "transform or a Pose with a position)")
    try:
        return np.asarray(pose, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a 4x4 transform, pin.SE3, RigidTransform or Pose, got "
                         f"{type(pose).__name__}") from None
