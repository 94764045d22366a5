"""Forward kinematics, frame Jacobians and gravity through Pinocchio, from the generated URDF.

Frame names: ``world``, ``base_link``, ``link_1`` .. ``link_6`` (the moving
joint frames), ``dh_flange`` (DH frame 6, the default), the REP 199 ``base``, ``flange`` (x out of
the flange) and ``tool0`` (z out of it), and every fixed frame of the model file.
Jacobians map joint velocities to the frame's spatial velocity ``[v; omega]``,
expressed in the frame (``"local"``, ``pin.LOCAL``), at the frame origin with world axes
(``"local_world_aligned"``, ``pin.LOCAL_WORLD_ALIGNED``, the default) or in the world frame
(``"world"``, ``pin.WORLD``). ``"world"`` is Pinocchio's WORLD: the spatial velocity at the world
origin, so ``v`` is the velocity of the point of the moving body that is momentarily at the world
origin, ``v_world = v_frame_origin - omega x p_frame``; ``omega`` is the same as in
LOCAL_WORLD_ALIGNED. For the velocity of the frame origin take ``"local_world_aligned"``.

Under load (``deflected=True``) the arm is at the effective angles
``q_eff = q + h(q) - C g(q)`` (``C = diag(compliance)``, ``g`` Pinocchio's generalized gravity
on the URDF's inertials, gravity along -z of the world; see :mod:`.gravity`; ``h`` the
joint-angle harmonic errors ``s_j sin q_j + c_j cos q_j``, :mod:`.joint_harmonics`), and the
Jacobian is that of the deflected pose with respect to the commanded ``q``:
``J(q_eff) (I + dh/dq - C dg/dq)``. The rigid path (``deflected=False``) is the DH chain at
``q`` itself: the URDF holds neither compliance nor harmonics.

The fixed frames of the model file (tools, markers) are not Pinocchio frames: each is held as its
constant ``T_frame_to_flange`` (into ``dh_flange``, DH frame 6; composed once, in file order, so
building costs time linear in the number of frames: Pinocchio's ``addFrame`` searches every
existing frame, quadratic, 79 s for 64,000 frames) and its pose and Jacobian are the flange's
composed with it:
``T_frame = T_flange T_frame_to_flange``, ``v_frame = v_flange + omega x (p_frame - p_flange)``.
The ``*_reference`` methods use a second Pinocchio model built from the full URDF (frames as
Pinocchio frames), the independent check of that composition.

Single calls are kept thin (issue 14): frame ids are cached, the configuration is checked
with one dot product (the sum of the angles is finite iff each is; exact fallback), and only the
frame asked for is updated (``forwardKinematics`` + ``updateFramePlacement``,
``computeFrameJacobian``).
"""

from __future__ import annotations

import math
from typing import Literal, TypeAlias

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, UnknownNameError
from .joint_harmonics import harmonic_error, harmonic_error_derivative
from .robot_model import DH_FLANGE_FRAME, RobotModel
from .urdf import urdf_from_model

ReferenceFrame: TypeAlias = 'Literal["local_world_aligned", "local", "world"] | pin.ReferenceFrame'
"""A Jacobian's reference: one of the names or a ``pin.ReferenceFrame`` value."""
_FLOAT64 = np.dtype(np.float64)

_REFERENCE = {
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "local": pin.ReferenceFrame.LOCAL,
    "world": pin.ReferenceFrame.WORLD,
}


def _reference_frame(reference: ReferenceFrame) -> pin.ReferenceFrame:
    """The ``pin.ReferenceFrame`` of a name or of a ``pin.ReferenceFrame``; ModelError otherwise."""
    if isinstance(reference, pin.ReferenceFrame):
        return reference
    reference_frame = _REFERENCE.get(reference) if isinstance(reference, str) else None
    if reference_frame is None:
        raise ModelError(
            f"reference must be one of {', '.join(sorted(_REFERENCE))} or a pin.ReferenceFrame, "
            f"got {reference!r}"
        )
    return reference_frame


class Kinematics:
    """Pinocchio model and data of a :class:`RobotModel`, built from its URDF.

    Args:
        model: the robot (DH table, base, fixed frames, limits, compliances, inertials).

    Raises:
        ModelError: if the generated URDF does not give one Pinocchio joint per DH joint.

    Attributes:
        robot_model: the :class:`RobotModel` it was built from.
        urdf: the URDF text the Pinocchio model is built from
            (:func:`powerball_pin.model.urdf.urdf_from_model` of the model without its fixed
            frames; :attr:`full_urdf` has them).
        model, data: the Pinocchio ``Model`` and ``Data``, for callers that use Pinocchio directly
            (pass configurations through :meth:`configuration`).
        compliance: joint compliances (rad/Nm), shape (dof,).
        harmonics: joint-angle harmonic errors (s_j, c_j), rad, shape (dof, 2), or None without
            them.
        flange_frame_id: Pinocchio frame index of ``dh_flange`` (DH frame 6).

    A ``Kinematics`` holds one Pinocchio ``Data``: use one instance per thread.
    """

    def __init__(self, model: RobotModel) -> None:
        self.robot_model = model
        self.urdf = urdf_from_model(model.with_frames(()), meshes=False)
        self.model = pin.buildModelFromXML(self.urdf)
        self._offsets = _frames_to_flange(model)
        self._reference_pair: tuple[pin.Model, pin.Data] | None = None
        self._full_urdf: str | None = None
        self.data = self.model.createData()
        if self.model.nq != model.dof:
            raise ModelError(f"URDF gives {self.model.nq} joints, the DH model has {model.dof}")
        self._frame_ids: dict[str, int] = {}
        for index, frame in enumerate(self.model.frames):
            self._frame_ids.setdefault(frame.name, index)  # first match, as Model.getFrameId
        self._nq = self.model.nq
        self._ones = np.ones(self._nq)
        self._shape = (self._nq,)
        self.compliance = model.compliances()
        self.harmonics = model.harmonics() if model.has_harmonics else None
        self.flange_frame_id = self.frame_id(DH_FLANGE_FRAME)
        for name in self._offsets:
            self._frame_ids.setdefault(name, self.flange_frame_id)

    def _target(self, frame: str) -> tuple[int, NDArray[np.float64] | None]:
        """Pinocchio frame index and, for a fixed frame of the model file, its
        ``T_frame_to_flange``."""
        frame_id = self._frame_ids.get(frame)
        if frame_id is None:
            frame_id = self.frame_id(frame)
        return frame_id, self._offsets.get(frame)

    @property
    def full_urdf(self) -> str:
        """The URDF of the whole model, fixed frames included (``urdf`` leaves them out)."""
        if self._full_urdf is None:
            self._full_urdf = urdf_from_model(self.robot_model, meshes=False)
        return self._full_urdf

    def full_model(self) -> tuple[pin.Model, pin.Data]:
        """Pinocchio model and data of :attr:`full_urdf`, built on first use (fixed frames as
        Pinocchio frames; quadratic in their number): the reference paths and the views use it.

        Returns:
            ``(model, data)``; the same pair on every call.
        """
        if self._reference_pair is None:
            full = pin.buildModelFromXML(self.full_urdf)
            self._reference_pair = full, full.createData()
        return self._reference_pair

    def _reference(self) -> tuple[pin.Model, pin.Data]:
        return self.full_model()

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of a link or fixed frame.

        Args:
            name: frame name (``world``, ``base_link``, ``link_1`` .. ``link_6``, ``dh_flange``,
                REP 199's ``base``, ``flange``, ``tool0``, or a fixed frame of the model file).

        Returns:
            The index into ``self.model.frames`` (for a fixed frame of the model file, that of
            ``dh_flange``, the Pinocchio frame it is fixed to).

        Raises:
            UnknownNameError: (a KeyError) naming the unknown frame and listing the known ones.
        """
        frame_id = self._frame_ids.get(name)
        if frame_id is None:
            known = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
            known += list(self._offsets)[:20]
            raise UnknownNameError(f"unknown frame {name!r}; known frames: {', '.join(known)}")
        return frame_id

    def configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        """``q`` as Pinocchio's configuration vector, checked (for callers that use Pinocchio
        directly).

        Args:
            q: joint angles q1..q6, radians (any array-like of ``model.nq`` numbers).

        Returns:
            A float array of shape (nq,).

        Raises:
            ModelError: (a ValueError) for a wrong number of angles or a NaN / infinite angle.
        """
        return self._configuration(q)

    def _configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != self._shape:
            q = np.asarray(q, dtype=float).reshape(-1)
            if q.shape != (self._nq,):
                raise ModelError(f"configuration must have {self._nq} joint angles, got {q.size}")
        # the sum is finite iff every angle is (NaN and inf propagate); it overflows only past 1e307
        if not math.isfinite(q.dot(self._ones)) and not np.all(np.isfinite(q)):
            raise ModelError("configuration contains NaN or infinite joint angles")
        return q

    def _deflect(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        q_eff = q - self.compliance * pin.computeGeneralizedGravity(self.model, self.data, q)
        if self.harmonics is not None:
            q_eff += harmonic_error(self.harmonics, q)
        return q_eff

    def gravity_torques(self, q: ArrayLike) -> NDArray[np.float64]:
        """Pinocchio's generalized gravity ``g(q)``: the joint torques that hold the arm still.

        Args:
            q: joint angles (rad), shape (dof,).

        Returns:
            Torques (Nm), shape (dof,), from the URDF's inertials, gravity along -z of the world.

        Raises:
            ModelError: for a wrong number of angles or a non-finite angle.
        """
        return pin.computeGeneralizedGravity(self.model, self.data, self._configuration(q)).copy()

    def deflected_configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        """Effective joint angles of the arm as it stands, ``q + h(q) - C g(q)``.

        Args:
            q: commanded joint angles (rad), shape (dof,).

        Returns:
            The effective angles (rad), shape (dof,); equal to ``q`` for a rigid model without
            harmonics (C = 0, h = 0).

        Raises:
            ModelError: for a wrong number of angles or a non-finite angle.
        """
        return self._deflect(self._configuration(q))

    def transform_frame_to_world(
        self, q: ArrayLike, frame: str = DH_FLANGE_FRAME, deflected: bool = False
    ) -> NDArray[np.float64]:
        """Pose of ``frame`` in the world, ``T_frame_to_world`` (eq. 4.2 with base and fixed
        frames).

        Args:
            q: joint angles (rad), shape (dof,).
            frame: frame name (see :meth:`frame_id`).
            deflected: evaluate at the effective angles ``q + h(q) - C g(q)`` (the arm under
                gravity, with its joint-angle harmonic errors).

        Returns:
            A 4x4 homogeneous transform, translation in metres; a new array on each call.

        Raises:
            ModelError: for a wrong number of angles or a non-finite angle.
            UnknownNameError: for an unknown frame.
        """
        frame_id, offset = self._target(frame)
        # _configuration inlined for the common case (a finite float64 (6,) array): this is the hot
        # path
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != self._shape \
                or not math.isfinite(q.dot(self._ones)):
            q = self._configuration(q)
        if deflected:
            q = self._deflect(q)
        pin.forwardKinematics(self.model, self.data, q)
        pose = pin.updateFramePlacement(self.model, self.data, frame_id).homogeneous
        return pose if offset is None else pose @ offset

    def _jacobian(self, q: NDArray[np.float64], frame_id: int, offset: NDArray[np.float64] | None,
                  reference_frame: pin.ReferenceFrame) -> NDArray[np.float64]:
        """Pinocchio's frame Jacobian, shifted to a fixed frame (``offset``) when there is one.

        WORLD needs no shift: it is the body's spatial velocity at the world origin, the same for
        every frame fixed to the body."""
        if offset is None or reference_frame == pin.ReferenceFrame.WORLD:
            return pin.computeFrameJacobian(self.model, self.data, q, frame_id, reference_frame)
        jacobian = pin.computeFrameJacobian(
            self.model, self.data, q, frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )
        flange = self.data.oMf[frame_id].homogeneous
        pose = flange @ offset
        lever = pose[:3, 3] - flange[:3, 3]
        linear = jacobian[:3] + np.cross(jacobian[3:].T, lever).T  # v + omega x r
        if reference_frame == pin.ReferenceFrame.LOCAL:
            rotation = pose[:3, :3].T
            return np.vstack([rotation @ linear, rotation @ jacobian[3:]])
        return np.vstack([linear, jacobian[3:]])

    def frame_jacobian(
        self,
        q: ArrayLike,
        frame: str = DH_FLANGE_FRAME,
        reference: ReferenceFrame = "local_world_aligned",
        deflected: bool = False,
    ) -> NDArray[np.float64]:
        """Frame Jacobian: the frame's spatial velocity ``[v; omega] = J dq``.

        Args:
            q: joint angles (rad), shape (dof,).
            frame: frame name (see :meth:`frame_id`).
            reference: ``"local_world_aligned"`` (at the frame origin, world axes), ``"local"``
                (frame axes), ``"world"`` (Pinocchio's WORLD: at the world origin, world axes; not
                LOCAL_WORLD_ALIGNED, see the module) or a ``pin.ReferenceFrame`` value.
            deflected: the Jacobian of the deflected pose with respect to the commanded angles,
                ``J(q_eff) (I + dh/dq - C dg/dq)``.

        Returns:
            A (6, dof) array: rows ``v`` (m/s per rad/s) then ``omega`` (rad/s per rad/s).

        Raises:
            ModelError: for an unknown ``reference`` (one line listing the accepted ones), a wrong
                number of angles or a non-finite angle.
            UnknownNameError: for an unknown frame.
        """
        reference_frame = _reference_frame(reference)
        frame_id, offset = self._target(frame)
        if type(q) is not np.ndarray or q.dtype is not _FLOAT64 or q.shape != self._shape \
                or not math.isfinite(q.dot(self._ones)):
            q = self._configuration(q)
        if not deflected:
            return self._jacobian(q, frame_id, offset, reference_frame)
        gravity_derivative = pin.computeGeneralizedGravityDerivatives(self.model, self.data, q)
        chain = np.eye(self._nq) - self.compliance[:, None] * gravity_derivative
        if self.harmonics is not None:
            chain += np.diag(harmonic_error_derivative(self.harmonics, q))
        q_eff = self._deflect(q)
        jacobian = self._jacobian(q_eff, frame_id, offset, reference_frame)
        return jacobian @ chain

    def frame_jacobian_reference(
        self, q: ArrayLike, frame: str = DH_FLANGE_FRAME,
        reference: ReferenceFrame = "local_world_aligned",
    ) -> NDArray[np.float64]:
        """The all-joints path (``computeJointJacobians`` + ``updateFramePlacements`` +
        ``getFrameJacobian``).

        Kept as the reference the thin :meth:`frame_jacobian` is tested against.

        Args:
            q: (dof,) joint angles, rad.
            frame: a frame name.
            reference: ``local``, ``world``, ``local_world_aligned`` or a ``pin.ReferenceFrame``.

        Returns:
            (6, dof) Jacobian, rows ``[v; omega]`` (m/s and rad/s per rad/s).

        Raises:
            ModelError: an unknown reference or a bad configuration.
            UnknownNameError: an unknown frame.
        """
        reference_frame = _reference_frame(reference)
        q = self._configuration(q)
        self.frame_id(frame)  # an unknown name is an UnknownNameError
        model, data = self._reference()
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        frame_id = model.getFrameId(frame)
        return pin.getFrameJacobian(model, data, frame_id, reference_frame).copy()

    def transform_frame_to_world_reference(
        self, q: ArrayLike, frame: str = DH_FLANGE_FRAME
    ) -> NDArray[np.float64]:
        """The all-frames path (``framesForwardKinematics``), the reference for
        :meth:`transform_frame_to_world`.

        Args:
            q: (dof,) joint angles, rad.
            frame: a frame name.

        Returns:
            (4, 4) ``T_frame_to_world``, m.

        Raises:
            ModelError: not dof finite angles.
            UnknownNameError: an unknown frame.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self._nq,) or not np.all(np.isfinite(q)):
            raise ModelError(f"configuration must be {self._nq} finite joint angles")
        self.frame_id(frame)  # an unknown name is an UnknownNameError
        model, data = self._reference()
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[model.getFrameId(frame)].homogeneous.copy()

    def joint_placements(self, q: ArrayLike) -> NDArray[np.float64]:
        """World poses of the moving joint frames ``link_1`` .. ``link_6``.

        Args:
            q: joint angles (rad), shape (dof,).

        Returns:
            Shape (dof, 4, 4), metres; the z axis of ``link_i`` is the axis of joint i.

        Raises:
            ModelError: for a wrong number of angles or a non-finite angle.
        """
        pin.forwardKinematics(self.model, self.data, self._configuration(q))
        return np.array([self.data.oMi[i].homogeneous for i in range(1, self.model.njoints)])

    def transforms_frame_to_world(
        self, q: ArrayLike, frame: str = DH_FLANGE_FRAME, deflected: bool = False
    ) -> NDArray[np.float64]:
        """:meth:`transform_frame_to_world` for N configurations (a Pinocchio loop).

        For large N without Pinocchio,
        :func:`powerball_pin.model.dh_kinematics.forward_kinematics_dh` is the vectorised path.

        Args:
            q: joint angles (rad), shape (N, dof) (or (dof,) for one).
            frame: frame name (see :meth:`frame_id`).
            deflected: evaluate each configuration at its effective angles (gravity, harmonics).

        Returns:
            Shape (N, 4, 4), metres.

        Raises:
            ModelError: for a wrong shape or a non-finite angle.
            UnknownNameError: for an unknown frame.
        """
        frame_id, offset = self._target(frame)
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if q.ndim != 2 or q.shape[1] != self._nq:
            raise ModelError(f"configurations must have shape (N, {self._nq}), got {q.shape}")
        if not np.all(np.isfinite(q)):
            raise ModelError("configurations contain NaN or infinite joint angles")
        poses = np.empty((q.shape[0], 4, 4))
        model, data = self.model, self.data
        for k, qk in enumerate(q):
            if deflected:
                qk = self._deflect(qk)
            pin.forwardKinematics(model, data, qk)
            poses[k] = pin.updateFramePlacement(model, data, frame_id).homogeneous
        return poses if offset is None else poses @ offset


def _frames_to_flange(model: RobotModel) -> dict[str, NDArray[np.float64]]:
    """``T_frame_to_flange`` of every fixed frame, composed in file order (each parent comes first),
    so in time linear in the number of frames.

    Args:
        model: the robot.

    Returns:
        Frame name -> (4, 4) transform, m.
    """
    offsets: dict[str, NDArray[np.float64]] = {}
    for frame in model.frames:
        local = np.asarray(frame.transform_frame_to_parent, dtype=float)
        if frame.parent == DH_FLANGE_FRAME:
            offsets[frame.name] = local.copy()
        elif frame.parent in offsets:
            offsets[frame.name] = offsets[frame.parent] @ local
        else:  # a parent listed after its child (models built in code): walk the chain
            offsets[frame.name] = model.transform_frame_to_flange(frame.name)
    return offsets
