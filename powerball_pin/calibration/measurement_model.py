"""Predicted marker positions, residuals and the analytic Jacobian (thesis eq. 6.16-6.21).

Marker k at sample n, seen by the tracker::

    y_nk = R_c (T_flange_to_world(q_eff,n; DH, beta) m_k) + t_c,    (R_c, t_c) = T_world_to_camera

with the effective joint angles (joint compliance under gravity, joint-angle harmonic errors,
residual delay)::

    q_eff = q - qdot delta - C g(q) + h(q),    C = diag(compliance_1..6) rad/Nm,
    h_j(q) = s_j sin(q_j) + c_j cos(q_j)       (rad; :mod:`powerball_pin.model.joint_harmonics`)

where q is the recorded joint angle: the harmonic, like the torque, is a function of the
reading (not of the delay-corrected angle; the difference is second order).

where g(q) (N m) is the gravity torque that holds the arm still, given to the
model (:mod:`powerball_pin.model.gravity`, Pinocchio's generalized gravity on
the model's inertials, or the lumped-mass estimate) and kept fixed during a
solve: the compliance is small, so the torque change of the estimated geometry
is second order; the pipeline recomputes it at the estimate between solves
(:mod:`.final_fit`).

Derivatives of the tracker-frame point y: the DH and beta columns are those of
:mod:`powerball_pin.model.dh_jacobian` evaluated with the chain expressed in the
tracker frame (base ``T_world_to_camera T_base_to_world``), so no rotation of
columns is needed; ``dy/dt_c = I``; ``dy/dr = -R_c [p]x Jr(r)`` for
``R_c = R_ref Exp(r)``; ``dy/dm_k = R_c R_flange``;
``dy/dc_j = -g_j(q) dy/dtheta_offset_j`` (c_j the compliance); harmonics
``dy/d harmonic_sin_j = sin(q_j) dy/dtheta_offset_j`` and
``dy/d harmonic_cos_j = cos(q_j) dy/dtheta_offset_j``; residual delay (``delay=True``):
``dy/d delta = -sum_i qdot_i dy/dtheta_offset_i`` (the theta-offset column of
every joint, fixed or not); samples without a usable velocity (NaN ``dq``)
have qdot = 0 there.

Evaluation runs over chunks of ``chunk_size`` (sample, marker) pairs with
frame and Jacobian buffers allocated once, and the solver asks for the normal
equations ``J^T W J`` and ``J^T W r`` (:meth:`normal_equations`), so the tall
Jacobian is never held in memory: 100,000 samples need a few megabytes of
buffers. :meth:`jacobian` assembles the full matrix (tests, small problems).
:func:`marker_jacobian_pinocchio` assembles the DH columns from Pinocchio's
joint placements and frame Jacobians and is the cross-check used by the tests.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CalibrationError
from ..model.dh_jacobian import DH_COLUMN_COUNT, DHFrames, cross_into, position_jacobian_into
from ..model.dh_kinematics import dh_transform
from ..model.robot_model import DH_FLANGE_FRAME, FixedFrame, RobotModel
from ..model.transforms import transform_from_rotation_translation
from .observations import MarkerObservations
from .parameters import DH_PARAMETER_COUNT, CalibrationState, ParameterSpace, right_jacobian_so3

if TYPE_CHECKING:  # Pinocchio is loaded by the cross-checks only, not by a calibration
    from ..model.kinematics import Kinematics

CHUNK_SIZE = 8192
"""(sample, marker) pairs per evaluation chunk: the buffers stay in cache, the loop overhead small.
"""


def mass_model_for(robot: RobotModel) -> RobotModel:
    """The model whose inertials give g(q).

    Args:
        robot: a model.

    Returns:
        ``robot`` if it carries inertial data, else with the lumped-mass estimate from its DH
        lengths (:func:`powerball_pin.model.gravity.with_lumped_mass_inertials`).
    """
    from ..model.gravity import with_lumped_mass_inertials

    return robot if robot.has_inertials else with_lumped_mass_inertials(robot)


def gravity_torques_for(
    robot: RobotModel, q: NDArray[np.float64], chunk: int = 50_000
) -> NDArray[np.float64]:
    """g(q), the torque that holds the arm still, on ``robot`` (its inertials, else the lumped-mass
    estimate; see :mod:`powerball_pin.model.gravity`).

    Evaluated ``chunk`` configurations at a time: the torque pass keeps every DH frame of its batch.

    Args:
        robot: the model.
        q: (N, 6) joint angles, rad.
        chunk: configurations per batch.

    Returns:
        (N, 6) N m.
    """
    from ..model.gravity import gravity_torques

    masses = mass_model_for(robot)
    q = np.asarray(q, dtype=float)
    out = np.empty(q.shape)
    for start in range(0, q.shape[0], chunk):
        out[start:start + chunk] = gravity_torques(masses, q[start:start + chunk])
    return out


class MarkerMeasurementModel:
    """Residuals ``predicted - measured`` over the seen markers and their Jacobian.

    Residual order: for each seen (sample, marker) pair in row-major (n, k)
    order, its x, y, z components. ``torques`` (N, 6) N m: g(q) of the samples
    for the compliance columns (default: computed on ``robot`` the first time a
    compliance column or a nonzero compliance needs them). Without joint
    velocities (``dq`` None) the delay column is zero; neither array is then
    held, so a model costs only its seen-marker arrays and the chunk buffers.

    Args:
        robot: the nominal robot whose dynamics give g(q) for the compliance columns.
        observations: the samples: joint angles (N, 6) rad, marker positions (N, k, 3) m in
            the camera frame with NaN where a marker was not seen, optional velocities.
        space: the parameter space mapping the flat vector to the calibration state.
        torques: (N, 6) N m gravity torques g(q) of the samples, or None to compute them on
            first use.
        chunk_size: seen (sample, marker) pairs evaluated per block (bounds the buffers).

    Raises:
        CalibrationError: the space and the observations disagree on the marker count, or
            ``torques`` does not have the shape of the joint angles.
    """

    def __init__(self, robot: RobotModel, observations: MarkerObservations, space: ParameterSpace,
                 torques: ArrayLike | None = None, chunk_size: int = CHUNK_SIZE) -> None:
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
        self.velocities = None if dq is None else np.nan_to_num(dq, nan=0.0)  # (N, 6) rad/s
        self._torques = None if torques is None else np.asarray(torques, dtype=float)
        if self._torques is not None and self._torques.shape != observations.q.shape:
            raise CalibrationError(
                f"gravity torques must have shape {observations.q.shape}, got {self._torques.shape}"
            )
        V = self.sample_index.size
        self.chunk_size = int(max(1, min(chunk_size, V)))
        self._chunks = [(v0, min(v0 + self.chunk_size, V)) for v0 in range(0, V, self.chunk_size)]
        self._frames = DHFrames(self.chunk_size)
        self._buffer: NDArray[np.float64] | None = None
        self._theta_columns = np.empty((6, 3, self.chunk_size))
        self._harmonic_basis: NDArray[np.float64] | None = None

    @property
    def torques(self) -> NDArray[np.float64]:
        """g(q) (N, 6) N m of the samples (computed on ``robot`` on first use when not given)."""
        if self._torques is None:
            self._torques = gravity_torques_for(self.robot, self.observations.q)
        return self._torques

    @property
    def harmonic_basis(self) -> NDArray[np.float64]:
        """(N, 6, 2) ``sin(q_j)``, ``cos(q_j)`` of the recorded angles (computed on first use)."""
        if self._harmonic_basis is None:
            q = self.observations.q
            self._harmonic_basis = np.stack([np.sin(q), np.cos(q)], axis=-1)
        return self._harmonic_basis

    @property
    def residual_count(self) -> int:
        """3V, the number of residuals (x, y, z of each seen marker)."""
        return 3 * self.sample_index.size

    def joint_angles(self, state: CalibrationState) -> NDArray[np.float64]:
        """Effective joint angles q - qdot delta - C g(q) + h(q) (q when delay, compliance and
        harmonics are zero).

        Args:
            state: the parameters (residual delay s, compliances rad/Nm, harmonics rad).

        Returns:
            (N, 6) rad.
        """
        q = self.observations.q
        if self.space.delay and state.delay_s != 0.0 and self.velocities is not None:
            q = q - self.velocities * state.delay_s
        if np.any(state.compliance != 0.0):
            q = q - self.torques * state.compliance
        if np.any(state.harmonics != 0.0):
            q = q + np.einsum("njk,jk->nj", self.harmonic_basis, state.harmonics)
        return q

    def _compute_frames(
        self, state: CalibrationState, theta: NDArray, v0: int, v1: int, camera: bool
    ) -> None:
        base = self.robot.transform_base_to_world
        if camera:
            base = state.transform_world_to_camera @ base
        pairs = theta[:, self.sample_index[v0:v1]]
        self._frames.compute(pairs, state.dh_table, state.beta, base)

    def _theta(self, state: CalibrationState) -> NDArray[np.float64]:
        return np.ascontiguousarray(self.joint_angles(state).T + state.dh_table[:, :1])

    def _points(self, state: CalibrationState, camera: bool) -> NDArray[np.float64]:
        theta = self._theta(state)
        out = np.empty((self.sample_index.size, 3))
        for v0, v1 in self._chunks:
            self._compute_frames(state, theta, v0, v1, camera)
            out[v0:v1] = self._frames.points(state.marker_offsets[self.marker_index[v0:v1]].T).T
        return out

    def predict_world(self, state: CalibrationState) -> NDArray[np.float64]:
        """World positions of the seen markers.

        Args:
            state: the parameters.

        Returns:
            (V, 3) m, in residual order.
        """
        return self._points(state, camera=False)

    def predict(self, state: CalibrationState) -> NDArray[np.float64]:
        """Tracker-frame positions of the seen markers, y = R_c (T_flange m_k) + t_c.

        Args:
            state: the parameters.

        Returns:
            (V, 3) m, in residual order.
        """
        return self._points(state, camera=True)

    def errors(self, vector: ArrayLike) -> NDArray[np.float64]:
        """Measured minus predicted positions.

        Args:
            vector: a parameter vector of the model's space.

        Returns:
            (V, 3) m.
        """
        return self.measured - self.predict(self.space.unpack(vector))

    def residuals(self, vector: ArrayLike) -> NDArray[np.float64]:
        """Predicted minus measured positions, flat.

        Args:
            vector: a parameter vector of the model's space.

        Returns:
            (3V,) m: x, y, z of each seen (sample, marker) pair in row-major (n, k) order.
        """
        return -self.errors(vector).reshape(-1)

    def _columns(self, vector: NDArray, wanted: NDArray[np.bool_]):
        """Yield (v0, v1, block) with block (W, 3, m) the wanted Jacobian columns of pairs v0..v1
        (component-major).

        The block is a view of a buffer reused by the next chunk.
        """
        space = self.space
        state = space.unpack(vector)
        rows_of = np.full(space.size, -1, dtype=np.intp)
        rows_of[wanted] = np.arange(int(wanted.sum()))
        W = int(wanted.sum())
        if self._buffer is None or self._buffer.shape[0] < W:
            self._buffer = np.empty((W, 3 * self.chunk_size))
        dh_rows = np.full((6, DH_COLUMN_COUNT), -1, dtype=np.intp)
        dh_rows[:, :4] = rows_of[:DH_PARAMETER_COUNT].reshape(6, 4)
        if space.beta_slice is not None:
            dh_rows[:, 4] = rows_of[space.beta_slice]
        compliance_rows = (
            rows_of[space.compliance_slice]
            if space.compliance_slice is not None
            else np.full(6, -1)
        )
        harmonic_rows = (
            rows_of[space.harmonic_slice].reshape(6, 2)
            if space.harmonic_slice is not None
            else np.full((6, 2), -1)
        )
        delay_row = rows_of[space.delay_index] if space.delay_index is not None else -1
        need_theta = (
            delay_row >= 0 or bool(np.any(compliance_rows >= 0)) or bool(np.any(harmonic_rows >= 0))
        )
        camera = state.transform_world_to_camera
        t_c = camera[:3, 3, None]
        rotated = camera[:3, :3] @ right_jacobian_so3(space.camera_rotation_vector(vector))
        theta = self._theta(state)
        for v0, v1 in self._chunks:
            m = v1 - v0
            block = self._buffer[:W, :3 * m].reshape(W, 3, m)
            self._compute_frames(state, theta, v0, v1, camera=True)
            frames = self._frames
            markers = self.marker_index[v0:v1]
            points = frames.points(state.marker_offsets[markers].T)
            position_jacobian_into(
                frames,
                points,
                block,
                dh_rows,
                self._theta_columns[:, :, :m] if need_theta else None,
            )
            relative = points - t_c
            for c in range(3):
                row = rows_of[24 + c]
                if row >= 0:
                    cross_into(rotated[:, c, None], relative, block[row])
                row = rows_of[27 + c]
                if row >= 0:
                    block[row] = 0.0
                    block[row, c] = 1.0
            last = frames.axes[
                -1, :, :, :m
            ]  # axes of the flange in the tracker frame: R_c R_flange
            for k in range(space.marker_count):
                seen = markers == k
                for c in range(3):
                    row = rows_of[30 + 3 * k + c]
                    if row >= 0:
                        np.multiply(last[c], seen, out=block[row])
            if need_theta:
                samples = self.sample_index[v0:v1]
                theta_columns = self._theta_columns[:, :, :m]
                for j in range(6):
                    if compliance_rows[j] >= 0:
                        np.multiply(
                            theta_columns[j],
                            -self.torques[samples, j],
                            out=block[compliance_rows[j]],
                        )
                    for part in range(2):
                        if harmonic_rows[j, part] >= 0:
                            np.multiply(
                                theta_columns[j],
                                self.harmonic_basis[samples, j, part],
                                out=block[harmonic_rows[j, part]],
                            )
                if delay_row >= 0 and self.velocities is None:
                    block[delay_row] = 0.0  # no joint velocity: a delay does not move the points
                elif delay_row >= 0:
                    assert self.velocities is not None
                    velocities = self.velocities[samples].T
                    out = block[delay_row]
                    np.multiply(theta_columns[0], -velocities[0], out=out)
                    for i in range(1, 6):
                        out -= velocities[i] * theta_columns[i]
            yield v0, v1, block

    def jacobian(self, vector: ArrayLike, free_only: bool = False) -> NDArray[np.float64]:
        """d residuals / d parameters, assembled whole (tests and small problems).

        Args:
            vector: a parameter vector of the model's space.
            free_only: only the free parameters' columns.

        Returns:
            (3V, P) or (3V, free count), m per parameter unit.
        """
        vector = np.asarray(vector, dtype=float)
        wanted = self.space.free if free_only else np.ones(self.space.size, dtype=bool)
        V = self.sample_index.size
        J = np.empty((V, 3, int(wanted.sum())))
        for v0, v1, block in self._columns(vector, wanted):
            J[v0:v1] = block.transpose(2, 1, 0)
        return J.reshape(3 * V, -1)

    def normal_equations(self, vector: ArrayLike, residuals: NDArray[np.float64] | None = None,
                         weights: NDArray[np.float64] | None = None, free_only: bool = True,
                         ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None]:
        """(J^T W J, J^T W r) over the free (or all) parameters, accumulated chunk by chunk (the
        tall Jacobian never exists).

        Args:
            vector: a parameter vector of the model's space.
            residuals: flat (3V,) residuals in residual order (m), or None for no gradient.
            weights: flat (3V,) weights W (diagonal), or None for W = I.
            free_only: only the free parameters.

        Returns:
            (normal matrix (P, P), gradient (P,) or None).
        """
        vector = np.asarray(vector, dtype=float)
        wanted = self.space.free if free_only else np.ones(self.space.size, dtype=bool)
        W = int(wanted.sum())
        A = np.zeros((W, W))
        g = None if residuals is None else np.zeros(W)
        r3 = None if residuals is None else np.asarray(residuals, dtype=float).reshape(-1, 3)
        w3 = None if weights is None else np.asarray(weights, dtype=float).reshape(-1, 3)
        for v0, v1, block in self._columns(vector, wanted):
            M = block.reshape(W, -1)
            root = None if w3 is None else np.sqrt(w3[v0:v1].T.reshape(-1))
            if root is not None:
                M = M * root
            A += M @ M.T  # X @ X.T: NumPy's symmetric rank-k update
            if r3 is not None:
                r = r3[v0:v1].T.reshape(-1)
                g += M @ (r if root is None else r * root)
        return A, g


def dh_frames_pinocchio(kinematics: Kinematics, q: ArrayLike) -> NDArray[np.float64]:
    """DH frames 0..6 in the world from Pinocchio's joint placements (test reference).

    ``link_i`` is DH frame i-1 rotated by q_i, so frame i-1 = link_i Rz(-q_i), and
    frame 6 is ``dh_flange``.

    Args:
        kinematics: the Pinocchio kinematics of the model.
        q: (6,) joint angles, rad.

    Returns:
        (7, 4, 4) homogeneous transforms, m.
    """
    q = np.asarray(q, dtype=float)
    placements = kinematics.joint_placements(q)
    frames = np.empty((7, 4, 4))
    for i in range(6):
        frames[i] = placements[i] @ dh_transform(-q[i], 0.0, 0.0, 0.0)
    frames[6] = kinematics.transform_frame_to_world(q, DH_FLANGE_FRAME)
    return frames


def marker_jacobian_pinocchio(
    robot: RobotModel, q: ArrayLike, marker_offset: ArrayLike
) -> NDArray[np.float64]:
    """d p_world / d DH for one configuration, from Pinocchio (reference implementation).

    The theta-offset columns are the joint columns of Pinocchio's frame Jacobian
    (linear part, ``LOCAL_WORLD_ALIGNED``) of a frame at the marker, since the
    offset adds to q; the others use the joint placements' axes and origins.

    Args:
        robot: the model.
        q: (6,) joint angles, rad.
        marker_offset: (3,) marker offset in DH frame 6 (``dh_flange``), m.

    Returns:
        (3, 24): per joint the columns of theta offset, d, a, alpha (m/rad, m/m).
    """
    marker_frame = FixedFrame(
        "calibration_marker",
        DH_FLANGE_FRAME,
        transform_from_rotation_translation(np.eye(3), np.asarray(marker_offset, float)),
    )
    from ..model.kinematics import Kinematics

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
