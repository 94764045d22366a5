"""Predicted marker positions, residuals and the analytic Jacobian (thesis eq. 6.16-6.21).

Marker k at sample n, seen by the tracker::

    y_nk = R_c (T_flange_to_world(q_n; DH) m_k) + t_c,    (R_c, t_c) = T_world_to_camera

Derivatives of the world point p (DH frames j in the world, origin o_j, axes
x_j, z_j; the axis of joint i is z_{i-1})::

    dp/dtheta_offset_i = z_{i-1} x (p - o_{i-1})     dp/dd_i     = z_{i-1}
    dp/da_i            = x_i                         dp/dalpha_i = x_i x (p - o_i)

then ``dy = R_c dp``; ``dy/dt_c = I``; ``dy/dr = -R_c [p]x Jr(r)`` for
``R_c = R_ref Exp(r)``; ``dy/dm_k = R_c R_flange``.

Residual delay delta (parameter space with ``delay=True``): the joint angles
were interpolated at tracker time t - d, so a change delta of d gives
``q = q0 - qdot delta`` (first order) and ``dp/d delta = -sum_i qdot_i dp/dtheta_offset_i``
(the theta-offset column of every joint, fixed or not); samples without a
usable velocity (NaN ``dq``) have qdot = 0 there. The hot path uses the
vectorised NumPy DH frames; :func:`marker_jacobian_pinocchio` assembles the
same columns from Pinocchio's joint placements and frame Jacobians and is the
cross-check used by the tests.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CalibrationError
from ..model.dh_kinematics import dh_transform, joint_frame_transforms
from ..model.kinematics import Kinematics
from ..model.robot_model import FixedFrame, RobotModel
from ..model.transforms import transform_from_rotation_translation
from .observations import MarkerObservations
from .parameters import CalibrationState, ParameterSpace, right_jacobian_so3


class MarkerMeasurementModel:
    """Residuals ``predicted - measured`` over the seen markers and their Jacobian.

    Residual order: for each seen (sample, marker) pair in row-major (n, k)
    order, its x, y, z components.
    """

    def __init__(self, robot: RobotModel, observations: MarkerObservations, space: ParameterSpace) -> None:
        if space.marker_count != observations.marker_count:
            raise CalibrationError(f"parameter space has {space.marker_count} markers, "
                             f"observations have {observations.marker_count}")
        self.robot = robot
        self.observations = observations
        self.space = space
        valid = observations.valid
        self.sample_index, self.marker_index = np.nonzero(valid)
        self.measured = observations.positions[self.sample_index, self.marker_index]  # (V, 3)
        dq = observations.dq
        self.velocities = np.zeros_like(observations.q) if dq is None else np.nan_to_num(dq, nan=0.0)  # (N, 6)
        self._cache_key: bytes | None = None
        self._cache_frames: NDArray[np.float64] | None = None

    @property
    def residual_count(self) -> int:
        return 3 * self.sample_index.size

    def joint_angles(self, state: CalibrationState) -> NDArray[np.float64]:
        """Predicted joint angles q0 - qdot delta (N, 6) (q0 when the space has no delay parameter)."""
        if not self.space.delay or state.delay_s == 0.0:
            return self.observations.q
        return self.observations.q - self.velocities * state.delay_s

    def _frames(self, state: CalibrationState) -> NDArray[np.float64]:
        """DH frames of every sample for the state's DH table and delay (the last frames are cached)."""
        delay = state.delay_s if self.space.delay else 0.0
        key = state.dh_table.tobytes() + np.float64(delay).tobytes()
        if self._cache_key != key:
            self._cache_frames = joint_frame_transforms(self.robot, self.joint_angles(state), state.dh_table)
            self._cache_key = key
        return self._cache_frames

    def predict_world(self, state: CalibrationState, frames: NDArray | None = None) -> NDArray[np.float64]:
        """World positions of the seen markers, (V, 3)."""
        frames = self._frames(state) if frames is None else frames
        flange = frames[self.sample_index, -1]
        offsets = state.marker_offsets[self.marker_index]
        return np.einsum("vij,vj->vi", flange[:, :3, :3], offsets) + flange[:, :3, 3]

    def predict(self, state: CalibrationState) -> NDArray[np.float64]:
        """Camera-frame positions of the seen markers, (V, 3)."""
        camera = state.transform_world_to_camera
        return self.predict_world(state) @ camera[:3, :3].T + camera[:3, 3]

    def errors(self, vector: ArrayLike) -> NDArray[np.float64]:
        """Measured minus predicted, (V, 3) metres."""
        return self.measured - self.predict(self.space.unpack(vector))

    def residuals(self, vector: ArrayLike) -> NDArray[np.float64]:
        """Predicted minus measured, flat (3V,)."""
        return -self.errors(vector).reshape(-1)

    def jacobian(self, vector: ArrayLike, free_only: bool = False) -> NDArray[np.float64]:
        """d residuals / d parameters, (3V, P), or (3V, free count) with ``free_only``.

        Built in camera coordinates (rotating axes and origins first, since
        R (a x b) = Ra x Rb), one contiguous block per parameter.
        """
        vector = np.asarray(vector, dtype=float)
        state = self.space.unpack(vector)
        frames = self._frames(state)
        camera = state.transform_world_to_camera
        R_c, t_c = camera[:3, :3], camera[:3, 3]
        p = self.predict_world(state, frames) @ R_c.T + t_c  # (V, 3) camera frame
        origins = frames[:, :, :3, 3] @ R_c.T + t_c  # (N, 7, 3)
        x_axes = frames[:, :, :3, 0] @ R_c.T
        z_axes = frames[:, :, :3, 2] @ R_c.T
        n = self.sample_index
        V = p.shape[0]
        wanted = self.space.free if free_only else np.ones(self.space.size, dtype=bool)
        JT = np.zeros((self.space.size, V, 3))
        delay = self.space.delay_index
        with_delay = delay is not None and wanted[delay]
        velocities = self.velocities[n]
        for i in range(6):
            if with_delay:  # dp/d delta = -sum_i qdot_i dp/dtheta_offset_i, over all six joints
                theta_column = _cross(z_axes[n, i], p - origins[n, i])
                JT[delay] -= velocities[:, i, None] * theta_column
            if not wanted[4 * i:4 * i + 4].any():
                continue
            z_prev, x_i = z_axes[n, i], x_axes[n, i + 1]
            JT[4 * i] = theta_column if with_delay else _cross(z_prev, p - origins[n, i])
            JT[4 * i + 1] = z_prev
            JT[4 * i + 2] = x_i
            JT[4 * i + 3] = _cross(x_i, p - origins[n, i + 1])
        # camera rotation: d(R_ref Exp(r) p_w)/dr = -R_c [p_w]x Jr(r) = (R_c Jr)[:, c] x (p - t_c)
        rotated = R_c @ right_jacobian_so3(self.space.camera_rotation_vector(vector))
        for c in range(3):
            JT[24 + c] = _cross(rotated[:, c], p - t_c)
            JT[27 + c, :, c] = 1.0
        marker_block = R_c @ frames[:, -1, :3, :3]  # (N, 3, 3)
        for k in range(self.space.marker_count):
            rows = np.flatnonzero(self.marker_index == k)
            for c in range(3):
                JT[30 + 3 * k + c, rows] = marker_block[n[rows], :, c]
        if free_only:
            JT = JT[wanted]
        return JT.reshape(JT.shape[0], 3 * V).T


def _cross(a: NDArray, b: NDArray) -> NDArray:
    """Row-wise cross product of (..., 3) arrays (faster than np.cross for small last axes)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def dh_frames_pinocchio(kinematics: Kinematics, q: ArrayLike) -> NDArray[np.float64]:
    """DH frames 0..6 in the world from Pinocchio's joint placements, (7, 4, 4).

    ``link_i`` is DH frame i-1 rotated by q_i, so frame i-1 = link_i Rz(-q_i), and
    frame 6 is the ``flange`` frame.
    """
    q = np.asarray(q, dtype=float)
    placements = kinematics.joint_placements(q)
    frames = np.empty((7, 4, 4))
    for i in range(6):
        frames[i] = placements[i] @ dh_transform(-q[i], 0.0, 0.0, 0.0)
    frames[6] = kinematics.transform_frame_to_world(q, "flange")
    return frames


def marker_jacobian_pinocchio(robot: RobotModel, q: ArrayLike, marker_offset: ArrayLike) -> NDArray[np.float64]:
    """d p_world / d DH for one configuration, (3, 24), from Pinocchio (reference implementation).

    The theta-offset columns are the joint columns of Pinocchio's frame Jacobian
    (linear part, ``LOCAL_WORLD_ALIGNED``) of a frame at the marker, since the
    offset adds to q; the others use the joint placements' axes and origins.
    """
    marker_frame = FixedFrame("calibration_marker", "flange",
                              transform_from_rotation_translation(np.eye(3), np.asarray(marker_offset, float)))
    kinematics = Kinematics(robot.with_frames((*robot.frames, marker_frame)))
    q = np.asarray(q, dtype=float)
    frames = dh_frames_pinocchio(kinematics, q)
    p = kinematics.transform_frame_to_world(q, "calibration_marker")[:3, 3]
    frame_jacobian = kinematics.frame_jacobian(q, "calibration_marker", "local_world_aligned")
    J = np.empty((3, 24))
    for i in range(6):
        z_prev, x_i, o_i = frames[i][:3, 2], frames[i + 1][:3, 0], frames[i + 1][:3, 3]
        J[:, 4 * i] = frame_jacobian[:3, i]
        J[:, 4 * i + 1] = z_prev
        J[:, 4 * i + 2] = x_i
        J[:, 4 * i + 3] = np.cross(x_i, p - o_i)
    return J
