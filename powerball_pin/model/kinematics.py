"""Forward kinematics and frame Jacobians through Pinocchio, from the generated URDF.

Frame names: ``world``, ``base_link``, ``link_1`` .. ``link_6`` (the moving
joint frames), ``flange`` (DH frame 6) and every fixed frame of the model file.
Jacobians map joint velocities to the frame's spatial velocity ``[v; omega]``,
expressed either in the frame (``LOCAL``) or at the frame origin with world axes
(``LOCAL_WORLD_ALIGNED``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from .robot_model import RobotModel
from .urdf import urdf_from_model

ReferenceFrame = Literal["local_world_aligned", "local"]

_REFERENCE = {
    "local_world_aligned": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    "local": pin.ReferenceFrame.LOCAL,
}


class Kinematics:
    """Pinocchio model and data of a :class:`RobotModel`, built from its URDF."""

    def __init__(self, model: RobotModel) -> None:
        self.robot_model = model
        self.urdf = urdf_from_model(model)
        self.model = pin.buildModelFromXML(self.urdf)
        self.data = self.model.createData()
        if self.model.nq != model.dof:
            raise ValueError(f"URDF gives {self.model.nq} joints, the DH model has {model.dof}")
        self.flange_frame_id = self.frame_id("flange")

    def frame_id(self, name: str) -> int:
        """Pinocchio frame index of a link or fixed frame, with a clear error if unknown."""
        if not self.model.existFrame(name):
            known = [f.name for f in self.model.frames if f.type == pin.FrameType.BODY]
            raise KeyError(f"unknown frame {name!r}; known frames: {', '.join(known)}")
        return self.model.getFrameId(name)

    def configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        """``q`` as Pinocchio's configuration vector, checked (for callers that use Pinocchio directly).

        Args:
            q: joint angles q1..q6, radians (any array-like of ``model.nq`` numbers).

        Returns:
            A float array of shape (nq,).

        Raises:
            ValueError: for a wrong number of angles or a NaN / infinite angle.
        """
        return self._configuration(q)

    def _configuration(self, q: ArrayLike) -> NDArray[np.float64]:
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape != (self.model.nq,):
            raise ValueError(f"configuration must have {self.model.nq} joint angles, got {q.size}")
        if not np.all(np.isfinite(q)):
            raise ValueError("configuration contains NaN or infinite joint angles")
        return q

    def transform_frame_to_world(self, q: ArrayLike, frame: str = "flange") -> NDArray[np.float64]:
        """4x4 pose of ``frame`` in the world at configuration ``q``."""
        frame_id = self.frame_id(frame)
        pin.framesForwardKinematics(self.model, self.data, self._configuration(q))
        return self.data.oMf[frame_id].homogeneous.copy()

    def frame_jacobian(
        self, q: ArrayLike, frame: str = "flange", reference: ReferenceFrame = "local_world_aligned"
    ) -> NDArray[np.float64]:
        """6x6 frame Jacobian ``[v; omega] = J dq`` in the chosen reference frame."""
        if reference not in _REFERENCE:
            raise ValueError(f"reference must be one of {sorted(_REFERENCE)}, got {reference!r}")
        frame_id = self.frame_id(frame)
        q = self._configuration(q)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        return pin.getFrameJacobian(self.model, self.data, frame_id, _REFERENCE[reference]).copy()

    def joint_placements(self, q: ArrayLike) -> NDArray[np.float64]:
        """World poses of the moving joint frames ``link_1..link_6``, shape (6, 4, 4).

        The z axis of ``link_i`` is the axis of joint i.
        """
        pin.forwardKinematics(self.model, self.data, self._configuration(q))
        return np.array([self.data.oMi[i].homogeneous for i in range(1, self.model.njoints)])

    def transforms_frame_to_world(self, q: ArrayLike, frame: str = "flange") -> NDArray[np.float64]:
        """Loop of :meth:`transform_frame_to_world` over N configurations, (N, 4, 4)."""
        frame_id = self.frame_id(frame)
        q = np.atleast_2d(np.asarray(q, dtype=float))
        poses = np.empty((q.shape[0], 4, 4))
        for k, qk in enumerate(q):
            pin.framesForwardKinematics(self.model, self.data, self._configuration(qk))
            poses[k] = self.data.oMf[frame_id].homogeneous
        return poses
