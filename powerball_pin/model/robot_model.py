"""Kinematic model of a 6R arm in standard Denavit-Hartenberg parameters.

Joint ``i`` contributes (thesis eq. 4.1, extended by Hayati's beta)::

    T_{i-1,i} = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i)

``beta_i = 0`` (the default) is plain standard DH, bit for bit. A nonzero
``beta_i`` is the Hayati/modified parameter for nearly parallel consecutive axes
(joint i and joint i+1), where standard DH is singular: it tilts frame i about its
own y axis, the misalignment that ``d`` cannot represent there (see docs/model.md).

and the pose of DH frame 6 (``dh_flange``, the reference of IK, calibration and the model file's
fixed frames) in the world is (eq. 4.2 with a fixed base transform)::

    T_dh_flange_to_world = T_base_to_world T_{0,1} ... T_{5,6}

The ROS-Industrial (REP 199) ``flange`` and ``tool0`` are fixed to it (:data:`ROS_FLANGE_FRAME`,
:data:`ROS_TOOL_FRAME`; docs/model.md, "Frames").

``q`` is the joint (encoder) angle; ``theta_offset`` is added to it. Lengths
are metres, angles radians, velocities rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import ModelError, UnknownNameError
from .transforms import PoseLike, as_transform

if TYPE_CHECKING:  # mesh_references imports model_file_values, which imports this module
    from .mesh_references import MeshReference

DH_PARAMETER_NAMES: tuple[str, ...] = ("theta_offset", "d", "a", "alpha")
"""Column order of :meth:`RobotModel.dh_table`."""

DH_FLANGE_FRAME = "dh_flange"
"""DH frame 6 (z along axis 6, x from the DH table): the one reference frame of IK, calibration
(marker offsets), payloads and the model file's fixed frames. Model files of format 1 called it
``flange`` (:mod:`.model_file` reads them so)."""
FLANGE_FRAME = DH_FLANGE_FRAME
"""The reference frame IK and calibration solve for, DH frame 6 (the same as
:data:`DH_FLANGE_FRAME`; the REP 199 frame *named* ``flange`` is :data:`ROS_FLANGE_FRAME`)."""
WORLD_FRAME = "world"
BASE_LINK_FRAME = "base_link"
"""DH frame 0, the arm's base (``T_base_to_world`` places it in the world)."""
ROS_BASE_FRAME = "base"
"""ROS-Industrial base frame (REP 199): the robot's base, z up, x forward; fixed to ``base_link``.
"""
ROS_TOOL_FRAME = "tool0"
"""ROS-Industrial tool frame (REP 199): the mounting flange, z out of the flange, x that of DH
frame 6 (``dh_flange``, turned half a revolution about x where the DH z points into the arm);
fixed to ``flange`` by ``T_tool0_to_flange = rpy(pi/2, 0, pi/2)``."""
ROS_FLANGE_FRAME = "flange"
"""ROS-Industrial flange frame (REP 199): on the mounting flange, x out of it (tool0's z), y along
tool0's x, z along tool0's y, so ``tool0 = flange * rpy(pi/2, 0, pi/2)``. Until format 2 of the
model file this name meant DH frame 6 (now :data:`DH_FLANGE_FRAME`)."""
LINK_FRAME_PREFIX = "link_"
"""``link_1`` .. ``link_6``: the URDF link each joint moves (joint i's frame at q_i = 0 is DH frame
i-1)."""


def _canonical(value: object) -> object:
    """A hashable, comparable form of a model value: arrays as (shape, entries), dataclasses as
    (type name, canonical fields), tuples element by element (``-0.0 == 0.0``, as for floats)."""
    if isinstance(value, np.ndarray):
        return ("array", value.shape, tuple(value.ravel().tolist()))
    if isinstance(value, tuple):
        return tuple(_canonical(item) for item in value)
    if hasattr(value, "__dataclass_fields__"):
        return (type(value).__name__,
                tuple(_canonical(getattr(value, name)) for name in value.__dataclass_fields__))
    return value


class _ValueEquality:
    """Value equality and a hash for frozen dataclasses with NumPy fields (the generated ``__eq__``
    would compare arrays element-wise, and arrays have no hash): both go through
    :func:`_canonical`, so two models built the same way are equal and hash alike. The canonical
    tuple and the hash are computed once per instance (kept in its ``__dict__``, not fields: models
    are immutable, arrays included)."""

    def _value(self) -> object:
        """The canonical tuple, computed once per instance (the instance is immutable)."""
        value = self.__dict__.get("_canonical_value")
        if value is None:
            value = _canonical(self)
            object.__setattr__(self, "_canonical_value", value)  # frozen: a cache, not a field
        return value

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        assert isinstance(other, _ValueEquality)
        return self is other or self._value() == other._value()

    def __hash__(self) -> int:
        value = self.__dict__.get("_canonical_hash")
        if value is None:
            value = hash(self._value())
            object.__setattr__(self, "_canonical_hash", value)
        return value


@dataclass(frozen=True)
class Inertial:
    """Mass (kg) and centre of mass (m) of a rigid body.

    For a joint, the body is the link that joint moves and ``com`` is expressed in
    that joint's DH frame i (the frame after ``T_{i-1,i}``); for the payload, in the
    DH frame 6 (``dh_flange``). Only mass and centre of mass enter the static gravity torque.
    """

    mass: float
    com: tuple[float, float, float]


@dataclass(frozen=True)
class DHJoint:
    """One revolute joint: DH constants, limits, and its link's physics (SI units).

    ``beta`` (rad) is the Hayati parameter (0 = standard DH); ``compliance`` (rad/Nm)
    is the joint's torsional compliance under load (effective angle ``q - compliance * tau``);
    ``inertial`` is the mass and centre of mass of link i in DH frame i (``None``: massless);
    ``harmonic_sin`` and ``harmonic_cos`` (rad) are the joint-angle harmonic error
    ``s sin(q) + c cos(q)`` added to the angle (:mod:`.joint_harmonics`); ``effort`` (N m) is
    the joint's torque limit (0: unknown, written as URDF ``effort="0"``).
    """

    name: str
    theta_offset: float
    d: float
    a: float
    alpha: float
    lower: float
    upper: float
    velocity: float
    beta: float = 0.0
    compliance: float = 0.0
    inertial: Inertial | None = None
    harmonic_sin: float = 0.0
    harmonic_cos: float = 0.0
    effort: float = 0.0

    def dh(self) -> tuple[float, float, float, float]:
        """The joint's DH row.

        Returns:
            ``(theta_offset, d, a, alpha)``: rad, m, m, rad.
        """
        return (self.theta_offset, self.d, self.a, self.alpha)


@dataclass(frozen=True, eq=False)
class FixedFrame(_ValueEquality):
    """A frame rigidly attached to ``parent`` (``dh_flange``, DH frame 6, or another fixed frame).

    ``transform_frame_to_parent`` maps coordinates in this frame to the parent frame.
    """

    name: str
    parent: str
    transform_frame_to_parent: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class RobotModel(_ValueEquality):
    """A 6R standard-DH arm with a base transform and named frames on DH frame 6 (``dh_flange``).

    Models compare by value (``==`` on every field, arrays entry by entry) and hash alike when
    equal, so a model can be a dict key or a cache key; nothing in it may be mutated (the arrays
    included).
    """

    name: str
    joints: tuple[DHJoint, ...]
    transform_base_to_world: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))
    frames: tuple[FixedFrame, ...] = ()
    payload: Inertial | None = None
    meshes: tuple[MeshReference, ...] = ()
    """Mesh files the links are drawn or collide with (kept from a vendor URDF; the URDF writes
    them in place of the cylinders)."""

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def joint_names(self) -> list[str]:
        """Joint names, base to flange."""
        return [joint.name for joint in self.joints]

    @property
    def frame_names(self) -> list[str]:
        """Every named frame: ``dh_flange`` then the fixed frames in file order."""
        return [DH_FLANGE_FRAME] + [frame.name for frame in self.frames]

    def dh_table(self) -> NDArray[np.float64]:
        """The DH table.

        Returns:
            (dof, 4) array of (theta_offset, d, a, alpha) per joint: rad, m, m, rad.
        """
        return np.array([joint.dh() for joint in self.joints], dtype=float)

    def betas(self) -> NDArray[np.float64]:
        """Hayati betas.

        Returns:
            (dof,) beta per joint, rad (0 where standard DH).
        """
        return np.array([joint.beta for joint in self.joints], dtype=float)

    def compliances(self) -> NDArray[np.float64]:
        """Joint compliances.

        Returns:
            (dof,) rad/Nm, the diagonal of C in ``q_eff = q - C g(q)``.
        """
        return np.array([joint.compliance for joint in self.joints], dtype=float)

    def harmonics(self) -> NDArray[np.float64]:
        """Joint-angle harmonic errors (:mod:`.joint_harmonics`).

        Returns:
            (dof, 2) of (s_j, c_j), rad: joint j's angle is off by ``s_j sin(q_j) + c_j cos(q_j)``.
        """
        return np.array(
            [(joint.harmonic_sin, joint.harmonic_cos) for joint in self.joints], dtype=float
        ).reshape(self.dof, 2)

    @property
    def has_harmonics(self) -> bool:
        """True when any joint has a nonzero harmonic error."""
        return any(joint.harmonic_sin != 0.0 or joint.harmonic_cos != 0.0 for joint in self.joints)

    @property
    def has_inertials(self) -> bool:
        """True when any link or the payload carries mass data."""
        return self.payload is not None or any(joint.inertial is not None for joint in self.joints)

    def joint_limits(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint position limits.

        Returns:
            ``(lower, upper)``, each (dof,), rad.
        """
        lower = np.array([joint.lower for joint in self.joints])
        upper = np.array([joint.upper for joint in self.joints])
        return lower, upper

    def velocity_limits(self) -> NDArray[np.float64]:
        """Joint velocity limits.

        Returns:
            (dof,) rad/s.
        """
        return np.array([joint.velocity for joint in self.joints])

    def within_limits(self, q: ArrayLike, tolerance: float = 0.0) -> NDArray[np.bool_]:
        """True where every joint of ``q`` is inside its position limits.

        Args:
            q: (..., dof) joint angles, rad.
            tolerance: how far outside still counts as inside, rad.

        Returns:
            Booleans of shape ``q.shape[:-1]``.
        """
        q = np.asarray(q, dtype=float)
        lower, upper = self.joint_limits()
        return np.all((q >= lower - tolerance) & (q <= upper + tolerance), axis=-1)

    def frame(self, name: str) -> FixedFrame:
        """The fixed frame named ``name``.

        Args:
            name: a frame of the model file (tool, marker).

        Returns:
            The frame.

        Raises:
            UnknownNameError: no such frame (the message lists the model's frames).
        """
        for frame in self.frames:
            if frame.name == name:
                return frame
        if name == ROS_FLANGE_FRAME:
            raise UnknownNameError(
                f"'{ROS_FLANGE_FRAME}' is REP 199's flange frame, not a fixed frame: fixed frames "
                f"hang on {DH_FLANGE_FRAME} (DH frame 6, which model-file format 1 named "
                f"'{ROS_FLANGE_FRAME}')")
        raise UnknownNameError(
            f"unknown frame {name!r}; the model has {', '.join(self.frame_names)}"
        )

    def transform_frame_to_flange(self, name: str) -> NDArray[np.float64]:
        """Fixed transform of a named frame into DH frame 6 (identity for ``dh_flange``).

        ``flange`` in this method's name is DH frame 6 (``dh_flange``), not the REP 199 frame.

        Args:
            name: ``dh_flange`` or a fixed frame of the model.

        Returns:
            (4, 4) ``T_frame_to_dh_flange``, m.

        Raises:
            UnknownNameError: an unknown frame.
        """
        transform = np.eye(4)
        while name != DH_FLANGE_FRAME:
            frame = self.frame(name)
            transform = frame.transform_frame_to_parent @ transform
            name = frame.parent
        return transform

    def with_dh_table(self, table: ArrayLike) -> RobotModel:
        """Copy of the model with a new DH table, limits and frames unchanged.

        Args:
            table: (dof, 4) of (theta_offset, d, a, alpha): rad, m, m, rad.

        Returns:
            The new model.

        Raises:
            ModelError: a wrong shape or a non-finite value.
        """
        table = np.asarray(table, dtype=float)
        if table.shape != (self.dof, 4):
            raise ModelError(f"DH table must have shape ({self.dof}, 4), got {table.shape}")
        if not np.all(np.isfinite(table)):
            raise ModelError("DH table contains NaN or infinite values")
        joints = tuple(
            replace(joint, theta_offset=row[0], d=row[1], a=row[2], alpha=row[3])
            for joint, row in zip(self.joints, table.tolist(), strict=False)
        )
        return replace(self, joints=joints)

    def with_betas(self, betas: ArrayLike) -> RobotModel:
        """Copy of the model with new Hayati betas.

        Args:
            betas: (dof,) rad.

        Returns:
            The new model.

        Raises:
            ModelError: not dof finite values.
        """
        return replace(
            self,
            joints=tuple(
                replace(joint, beta=value)
                for joint, value in zip(
                    self.joints, _per_joint(betas, self.dof, "betas"), strict=False
                )
            ),
        )

    def with_compliances(self, compliances: ArrayLike) -> RobotModel:
        """Copy of the model with new joint compliances.

        Args:
            compliances: (dof,) rad/Nm.

        Returns:
            The new model.

        Raises:
            ModelError: not dof finite values.
        """
        return replace(
            self,
            joints=tuple(
                replace(joint, compliance=value)
                for joint, value in zip(
                    self.joints, _per_joint(compliances, self.dof, "compliances"), strict=False
                )
            ),
        )

    def with_harmonics(self, harmonics: ArrayLike) -> RobotModel:
        """Copy of the model with new joint-angle harmonic errors.

        Args:
            harmonics: (dof, 2) of (s_j, c_j), rad.

        Returns:
            The new model.

        Raises:
            ModelError: not dof x 2 finite values.
        """
        table = np.asarray(harmonics, dtype=float)
        if table.shape != (self.dof, 2):
            raise ModelError(f"harmonics must have shape ({self.dof}, 2), got {table.shape}")
        values = _per_joint(table.reshape(-1), 2 * self.dof, "harmonics")
        return replace(
            self,
            joints=tuple(
                replace(joint, harmonic_sin=values[2 * i], harmonic_cos=values[2 * i + 1])
                for i, joint in enumerate(self.joints)
            ),
        )

    def with_inertials(self, inertials: tuple[Inertial | None, ...]) -> RobotModel:
        """Copy of the model with one :class:`Inertial` (or ``None``) per joint.

        Args:
            inertials: dof inertials (kg; centre of mass in DH frame i, m) or None for massless.

        Returns:
            The new model.

        Raises:
            ModelError: not dof entries.
        """
        inertials = tuple(inertials)
        if len(inertials) != self.dof:
            raise ModelError(f"expected {self.dof} inertials, got {len(inertials)}")
        return replace(
            self,
            joints=tuple(
                replace(joint, inertial=inertial)
                for joint, inertial in zip(self.joints, inertials, strict=False)
            ),
        )

    def with_payload(self, payload: Inertial | None) -> RobotModel:
        """Copy of the model with a payload or none.

        Args:
            payload: mass (kg) and centre of mass in DH frame 6 (``dh_flange``, m), or None.

        Returns:
            The new model.
        """
        return replace(self, payload=payload)

    def with_base(self, transform_base_to_world: PoseLike) -> RobotModel:
        """Copy of the model with a new base pose.

        Args:
            transform_base_to_world: ``T_base_to_world``, m: a (4, 4) array, ``pin.SE3``, scipy
                ``RigidTransform`` or :class:`~powerball_pin.model.transforms.Pose`
                (:func:`~powerball_pin.model.transforms.as_transform`).

        Returns:
            The new model.

        Raises:
            ModelError: not a pose of one of those forms, or not (4, 4).
        """
        transform = np.array(as_transform(transform_base_to_world, "base pose"), dtype=float)
        if transform.shape != (4, 4):
            raise ModelError(f"base pose must be one 4x4 transform, got shape {transform.shape}")
        return replace(self, transform_base_to_world=transform)

    def with_frames(self, frames: tuple[FixedFrame, ...]) -> RobotModel:
        """Copy of the model with new fixed frames (replacing all of them).

        Args:
            frames: the frames, each after its parent.

        Returns:
            The new model.
        """
        return replace(self, frames=tuple(frames))

    def with_meshes(self, meshes: tuple[MeshReference, ...]) -> RobotModel:
        """Copy of the model with new mesh references (replacing all of them).

        Args:
            meshes: the references (:class:`~.mesh_references.MeshReference`).

        Returns:
            The new model.
        """
        return replace(self, meshes=tuple(meshes))

    def random_configurations(self, count: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Configurations drawn uniformly inside the position limits.

        Args:
            count: how many.
            rng: the random generator.

        Returns:
            (count, dof) joint angles, rad.
        """
        lower, upper = self.joint_limits()
        return rng.uniform(lower, upper, size=(count, self.dof))


def _per_joint(values: ArrayLike, dof: int, what: str) -> list[float]:
    array = np.asarray(values, dtype=float).reshape(-1)
    if array.shape != (dof,):
        raise ModelError(f"{what} must have {dof} values, got {array.size}")
    if not np.all(np.isfinite(array)):
        raise ModelError(f"{what} contain NaN or infinite values")
    return [float(v) for v in array]
