"""The calibration parameter vector: DH values, camera pose, marker offsets.

Layout (all SI)::

    theta_offset_1, d_1, a_1, alpha_1, ..., theta_offset_6, d_6, a_6, alpha_6
                                           (24, absolute DH values)
    camera_rx, camera_ry, camera_rz        rotation vector r: R_world_to_camera = R_ref Exp(r)
    camera_x, camera_y, camera_z           translation of T_world_to_camera (metres)
    marker_<name>_x, _y, _z                marker offset in the flange frame (metres), per marker
                                           (<name>_x when the name starts with "marker")
    beta_1 ... beta_6                      (only with ``beta=True``) Hayati rotation about the
                                           y axis of DH frame i (rad),
                                           T_i = Rz Tz Tx Rx(alpha_i) Ry(beta_i)
    compliance_1 ... compliance_6          (only with ``compliance=True``) joint compliance
                                           c_j (rad/Nm): the joint angles used are q - c_j g_j(q)
    harmonic_sin_1, harmonic_cos_1, ...    (only with ``harmonics=True``) joint-angle harmonic
    ..., harmonic_sin_6, harmonic_cos_6    error (rad): the joint angles used gain
                                           s_j sin(q_j) + c_j cos(q_j) (q the reading)
    delay_residual                         (only with ``delay=True``) residual joint-to-tracker
                                           delay delta (s): the joint angles used are
                                           q0 - qdot delta

``T_world_to_camera`` maps world (robot base) coordinates to tracker
coordinates: ``y_camera = R p_world + t``. The rotation is a local
parameterisation about a reference rotation so the vector stays small and
free of singularities near the solution.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.spatial.transform import Rotation

from ..errors import CalibrationError, UnknownNameError
from ..model.robot_model import DH_PARAMETER_NAMES

CAMERA_PARAMETER_NAMES: tuple[str, ...] = (
    "camera_rx",
    "camera_ry",
    "camera_rz",
    "camera_x",
    "camera_y",
    "camera_z",
)
DH_PARAMETER_COUNT = 24
ANGLE_UNIT = "rad"
LENGTH_UNIT = "m"
TIME_UNIT = "s"
COMPLIANCE_UNIT = "rad/Nm"
DELAY_PARAMETER_NAME = "delay_residual"


def dh_parameter_name(joint_index: int, column: int) -> str:
    """Name of a DH entry, e.g. ``d_3``.

    Args:
        joint_index: 0-based joint.
        column: 0..3 (theta_offset, d, a, alpha).

    Returns:
        ``<column name>_<joint number>``.
    """
    return f"{DH_PARAMETER_NAMES[column]}_{joint_index + 1}"


def rotation_exp(r: ArrayLike) -> NDArray[np.float64]:
    """SO(3) exponential of a rotation vector.

    Args:
        r: (3,) rotation vector, rad (axis times angle).

    Returns:
        (3, 3) rotation matrix.
    """
    return Rotation.from_rotvec(np.asarray(r, dtype=float)).as_matrix()


def rotation_log(R: ArrayLike) -> NDArray[np.float64]:
    """Rotation vector of a rotation matrix (inverse of :func:`rotation_exp`).

    Args:
        R: (3, 3) rotation matrix.

    Returns:
        (3,) rotation vector, rad.
    """
    return Rotation.from_matrix(np.asarray(R, dtype=float)).as_rotvec()


def skew(v: ArrayLike) -> NDArray[np.float64]:
    """[v]x, the cross-product matrix, broadcast over leading dimensions.

    Args:
        v: (..., 3).

    Returns:
        (..., 3, 3) with [v]x w = v x w.
    """
    v = np.asarray(v, dtype=float)
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2] = -v[..., 2], v[..., 1]
    out[..., 1, 0], out[..., 1, 2] = v[..., 2], -v[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -v[..., 1], v[..., 0]
    return out


def right_jacobian_so3(r: ArrayLike) -> NDArray[np.float64]:
    """Right Jacobian of SO(3): Exp(r + dr) ~ Exp(r) Exp(Jr(r) dr).

    Jr = I - (1 - cos t)/t^2 [r]x + (t - sin t)/t^3 [r]x^2, t = |r| (a Taylor series below
    1e-8 rad).

    Args:
        r: (3,) rotation vector, rad.

    Returns:
        (3, 3).
    """
    r = np.asarray(r, dtype=float)
    angle = float(np.linalg.norm(r))
    K = skew(r)
    if angle < 1e-8:
        return np.eye(3) - 0.5 * K + K @ K / 6.0
    return (np.eye(3) - (1 - np.cos(angle)) / angle**2 * K
            + (angle - np.sin(angle)) / angle**3 * K @ K)


@dataclass(frozen=True)
class CalibrationState:
    """A point in parameter space, in physical form.

    ``dh_table`` (6, 4) columns (theta_offset, d, a, alpha); ``transform_world_to_camera``
    (4, 4); ``marker_offsets`` (K, 3), marker positions in the flange frame;
    ``delay_s`` the residual joint-to-tracker delay delta (s), 0 when not estimated;
    ``beta`` (6,) Hayati angles (rad); ``compliance`` (6,) joint compliances (rad/Nm);
    ``harmonics`` (6, 2) joint-angle harmonic errors (s_j, c_j), rad.
    """

    dh_table: NDArray[np.float64]
    transform_world_to_camera: NDArray[np.float64]
    marker_offsets: NDArray[np.float64]
    delay_s: float = 0.0
    beta: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    compliance: NDArray[np.float64] = field(default_factory=lambda: np.zeros(6))
    harmonics: NDArray[np.float64] = field(default_factory=lambda: np.zeros((6, 2)))

    def __post_init__(self) -> None:
        dh = np.asarray(self.dh_table, dtype=float)
        camera = np.asarray(self.transform_world_to_camera, dtype=float)
        markers = np.asarray(self.marker_offsets, dtype=float).reshape(-1, 3)
        if dh.shape != (6, 4):
            raise CalibrationError(f"DH table must have shape (6, 4), got {dh.shape}")
        if camera.shape != (4, 4):
            raise CalibrationError(f"transform_world_to_camera must be 4x4, got {camera.shape}")
        for label, value in (
            ("DH table", dh),
            ("camera transform", camera),
            ("marker offsets", markers),
        ):
            if not np.all(np.isfinite(value)):
                raise CalibrationError(f"{label} contains NaN or infinite values")
        if not np.isfinite(self.delay_s):
            raise CalibrationError(f"residual delay must be finite seconds, got {self.delay_s}")
        for label in ("beta", "compliance"):
            value = (
                np.zeros(6)
                if getattr(self, label) is None
                else np.asarray(getattr(self, label), dtype=float)
            )
            if value.shape != (6,) or not np.all(np.isfinite(value)):
                raise CalibrationError(f"{label} must be 6 finite values, got {value}")
            object.__setattr__(self, label, value)
        harmonics = (
            np.zeros((6, 2)) if self.harmonics is None else np.asarray(self.harmonics, dtype=float)
        )
        if harmonics.shape != (6, 2) or not np.all(np.isfinite(harmonics)):
            raise CalibrationError(f"harmonics must be 6 x 2 finite values, got {harmonics}")
        object.__setattr__(self, "harmonics", harmonics)
        object.__setattr__(self, "delay_s", float(self.delay_s))
        object.__setattr__(self, "dh_table", dh)
        object.__setattr__(self, "transform_world_to_camera", camera)
        object.__setattr__(self, "marker_offsets", markers)


def marker_parameter_names(marker_names: Sequence[str]) -> list[str]:
    """The offset parameter names of the markers: ``marker_<name>_x``, ``_y``, ``_z``, or
    ``<name>_x`` when the name already starts with ``marker`` (``marker_1_x``, not
    ``marker_marker_1_x``); the prefixed form for all when the short one would repeat a name.

    Args:
        marker_names: the tracker's marker names.

    Returns:
        Three names per marker, x, y, z.
    """
    short = [f"{name}_{axis}" if name.startswith("marker") else f"marker_{name}_{axis}"
             for name in marker_names for axis in "xyz"]
    if len(set(short)) == len(short):
        return short
    return [f"marker_{name}_{axis}" for name in marker_names for axis in "xyz"]


class ParameterSpace:
    """Maps :class:`CalibrationState` to and from the flat vector; knows which entries are free.

    The vector is the 24 DH entries (theta offset rad, d m, a m, alpha rad per joint), the camera
    pose, 3 offset entries (m) per marker, then the optional beta (rad), compliance (rad/(N m)),
    harmonic (rad) and delay (s) entries.

    Args:
        reference: the state the vector is measured from (its camera rotation is the reference
            of the rotation-vector entries).
        marker_names: one name per marker offset of ``reference``.
        free: boolean mask of the entries to estimate (default: all).
        delay: include the joint-to-camera time delay entry.
        beta: include the six Hayati angle entries (rad).
        compliance: include the six joint compliance entries.
        harmonics: include the twelve joint-angle harmonic entries (sin, cos per joint; rad).

    Raises:
        CalibrationError: the marker names do not match the reference's offsets, or ``free``
            has the wrong length.
    """

    def __init__(self, reference: CalibrationState, marker_names: Sequence[str],
                 free: ArrayLike | None = None, delay: bool = False, beta: bool = False,
                 compliance: bool = False, harmonics: bool = False) -> None:
        self.reference = reference
        self.marker_names = list(marker_names)
        self.delay = bool(delay)
        self.beta = bool(beta)
        self.compliance = bool(compliance)
        self.harmonics = bool(harmonics)
        if len(self.marker_names) != reference.marker_offsets.shape[0]:
            raise CalibrationError(f"{len(self.marker_names)} marker names for "
                             f"{reference.marker_offsets.shape[0]} marker offsets")
        self.names: list[str] = [dh_parameter_name(i, c) for i in range(6) for c in range(4)]
        self.names += list(CAMERA_PARAMETER_NAMES)
        self.names += marker_parameter_names(self.marker_names)
        if self.beta:
            self.names += [f"beta_{i + 1}" for i in range(6)]
        if self.compliance:
            self.names += [f"compliance_{i + 1}" for i in range(6)]
        if self.harmonics:
            self.names += [f"harmonic_{part}_{i + 1}" for i in range(6) for part in ("sin", "cos")]
        if self.delay:
            self.names.append(DELAY_PARAMETER_NAME)
        self._rotation_reference = reference.transform_world_to_camera[:3, :3].copy()
        self.free = (
            np.ones(self.size, dtype=bool) if free is None else np.asarray(free, dtype=bool).copy()
        )
        if self.free.shape != (self.size,):
            raise CalibrationError(
                f"free mask must have {self.size} entries, got {self.free.shape}"
            )

    @property
    def size(self) -> int:
        """The length of a full parameter vector."""
        return len(self.names)

    @property
    def marker_count(self) -> int:
        """The number of markers (3 offset entries each)."""
        return len(self.marker_names)

    def index(self, name: str) -> int:
        """Index of a parameter.

        Args:
            name: a parameter name, e.g. ``d_3`` or ``compliance_2``.

        Returns:
            Its index in the vector.

        Raises:
            UnknownNameError: no such parameter.
        """
        if name not in self.names and name.startswith("marker_marker_"):
            name = name[len("marker_"):]  # the doubled prefix of earlier reports
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(f"unknown calibration parameter {name!r}") from None

    @property
    def delay_index(self) -> int | None:
        """Index of ``delay_residual`` (the last entry), None without a delay parameter."""
        return self.size - 1 if self.delay else None

    @property
    def _marker_end(self) -> int:
        return DH_PARAMETER_COUNT + 6 + 3 * self.marker_count

    @property
    def beta_slice(self) -> slice | None:
        """Indices of beta_1..beta_6, None without beta parameters."""
        return slice(self._marker_end, self._marker_end + 6) if self.beta else None

    @property
    def compliance_slice(self) -> slice | None:
        """Indices of compliance_1..compliance_6, None without compliance parameters."""
        start = self._marker_end + (6 if self.beta else 0)
        return slice(start, start + 6) if self.compliance else None

    @property
    def harmonic_slice(self) -> slice | None:
        """Indices of harmonic_sin_1, harmonic_cos_1, ..., harmonic_cos_6 (sin and cos of each
        joint in turn), None without harmonic parameters."""
        start = self._marker_end + (6 if self.beta else 0) + (6 if self.compliance else 0)
        return slice(start, start + 12) if self.harmonics else None

    def kind(self, index: int) -> str:
        """The kind of a parameter.

        Args:
            index: its index.

        Returns:
            ``dh``, ``camera_rotation``, ``camera_translation``, ``marker``, ``beta``,
            ``compliance``, ``harmonic`` or ``delay``.
        """
        if self.delay and index == self.size - 1:
            return "delay"
        for kind, part in (("beta", self.beta_slice), ("compliance", self.compliance_slice),
                           ("harmonic", self.harmonic_slice)):
            if part is not None and part.start <= index < part.stop:
                return kind
        if index < DH_PARAMETER_COUNT:
            return "dh"
        if index < DH_PARAMETER_COUNT + 3:
            return "camera_rotation"
        if index < DH_PARAMETER_COUNT + 6:
            return "camera_translation"
        return "marker"

    def unit(self, index: int) -> str:
        """The SI unit of a parameter.

        Args:
            index: its index.

        Returns:
            ``rad`` for angles, ``m`` for lengths, ``s`` for the delay, ``rad/Nm`` for compliances.
        """
        kind = self.kind(index)
        if kind == "delay":
            return TIME_UNIT
        if kind == "compliance":
            return COMPLIANCE_UNIT
        angular = ("camera_rotation", "beta", "harmonic")
        if kind in angular or (kind == "dh" and index % 4 in (0, 3)):
            return ANGLE_UNIT
        return LENGTH_UNIT

    def with_free(self, free: ArrayLike) -> ParameterSpace:
        """The same space with another free set.

        Args:
            free: (size,) bool mask.

        Returns:
            A new :class:`ParameterSpace`.

        Raises:
            CalibrationError: a mask of the wrong length.
        """
        return ParameterSpace(
            self.reference, self.marker_names, free, self.delay, self.beta, self.compliance,
            self.harmonics,
        )

    def rebased(self, state: CalibrationState) -> ParameterSpace:
        """Same free set, reference rotation moved to ``state`` (its camera rotation vector is 0).

        Args:
            state: the new reference.

        Returns:
            A new :class:`ParameterSpace`.
        """
        return ParameterSpace(
            state, self.marker_names, self.free, self.delay, self.beta, self.compliance,
            self.harmonics,
        )

    @property
    def free_indices(self) -> NDArray[np.intp]:
        """Indices of the free parameters."""
        return np.flatnonzero(self.free)

    @property
    def free_names(self) -> list[str]:
        """Names of the free parameters."""
        return [self.names[i] for i in self.free_indices]

    def pack(self, state: CalibrationState) -> NDArray[np.float64]:
        """Full parameter vector of ``state``.

        Args:
            state: a point in physical form.

        Returns:
            (size,): DH values, camera rotation vector (relative to the reference) and translation,
            marker offsets, then beta, compliance, harmonics and delay where the space has them.

        Raises:
            CalibrationError: a state with another number of markers.
        """
        if state.marker_offsets.shape[0] != self.marker_count:
            raise CalibrationError(
                f"state has {state.marker_offsets.shape[0]} markers, expected {self.marker_count}"
            )
        rotation = self._rotation_reference.T @ state.transform_world_to_camera[:3, :3]
        return np.concatenate([
            state.dh_table.reshape(-1),
            rotation_log(rotation),
            state.transform_world_to_camera[:3, 3],
            state.marker_offsets.reshape(-1),
            state.beta if self.beta else [],
            state.compliance if self.compliance else [],
            state.harmonics.reshape(-1) if self.harmonics else [],
            [state.delay_s] if self.delay else [],
        ])

    def unpack(self, vector: ArrayLike) -> CalibrationState:
        """State of a full parameter vector (inverse of :meth:`pack`).

        Args:
            vector: (size,).

        Returns:
            The :class:`CalibrationState`; beta, compliance and harmonics stay at the reference's
            values when the space has no such block.

        Raises:
            CalibrationError: a vector of the wrong length.
        """
        vector = np.asarray(vector, dtype=float)
        if vector.shape != (self.size,):
            raise CalibrationError(
                f"parameter vector must have {self.size} entries, got {vector.shape}"
            )
        camera = np.eye(4)
        camera[:3, :3] = self._rotation_reference @ rotation_exp(vector[24:27])
        camera[:3, 3] = vector[27:30]
        delay = float(vector[-1]) if self.delay else 0.0
        # without their block, beta and compliance stay at the reference's values
        beta = vector[self.beta_slice] if self.beta_slice is not None else self.reference.beta
        compliance = (
            vector[self.compliance_slice]
            if self.compliance_slice is not None
            else self.reference.compliance
        )
        harmonics = (
            vector[self.harmonic_slice].reshape(6, 2)
            if self.harmonic_slice is not None
            else self.reference.harmonics
        )
        return CalibrationState(
            vector[:24].reshape(6, 4),
            camera,
            vector[30 : self._marker_end].reshape(-1, 3),
            delay,
            beta,
            compliance,
            harmonics,
        )

    def camera_rotation_vector(self, vector: ArrayLike) -> NDArray[np.float64]:
        """The camera rotation vector of a parameter vector (relative to the reference), rad.

        Args:
            vector: (size,).

        Returns:
            (3,).
        """
        return np.asarray(vector, dtype=float)[24:27]

    def expand(self, free_values: ArrayLike, base_vector: ArrayLike) -> NDArray[np.float64]:
        """Full vector: ``base_vector`` with the free entries replaced by ``free_values``.

        Args:
            free_values: one value per free parameter.
            base_vector: (size,).

        Returns:
            (size,) a copy.
        """
        full = np.array(base_vector, dtype=float, copy=True)
        full[self.free] = free_values
        return full
