"""URDF for export: the generated URDF, optionally with the marker frames and a camera frame.

The arm part is :func:`powerball_pin.model.urdf.urdf_from_model` unchanged. The model's fixed
frames (tracker markers, tools) are fixed links under ``dh_flange``, DH frame 6
(``include_frames``); REP 199's ``flange`` and ``tool0`` are always there.
A camera (tracker) frame is a fixed link ``camera`` whose joint origin is
``T_camera_to_parent``, with parent ``world`` (camera fixed in the room) or
``base_link``. A camera pose comes from :func:`camera_from_file` (YAML/JSON pose, a
plain 4x4 matrix, or a calibration report holding ``transform_world_to_camera`` (as
``powerball calibrate`` writes), ``transform_camera_to_world`` or ``transform_camera_to_base``) or
:func:`camera_from_text` (16 numbers, row-major).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..atomic_output import write_text_atomic
from ..errors import ExportError
from ..input_files import InputFileError
from ..model.input_limits import InputLimitError, read_document
from ..model.model_file import GENERATED_NAMES, parse_quantity
from ..model.robot_model import DH_FLANGE_FRAME, FixedFrame, RobotModel
from ..model.transforms import (
    QUATERNION_KEYS,
    invert_transform,
    is_rigid_transform,
    quaternion_key,
    quaternion_to_wxyz,
    rpy_from_rotation,
    transform_from_xyz_quaternion,
    transform_from_xyz_rpy,
)
from ..model.urdf import urdf_from_model
from .harmonic_support import check_representable

CAMERA_PARENTS = ("world", "base_link")
_REPORT_KEYS = {"transform_world_to_camera": "world", "transform_camera_to_world": "world",
                "transform_camera_to_base": "base_link"}
"""Camera keys of a calibration report and the frame they refer to; ``powerball calibrate`` writes
``transform_world_to_camera`` (p_camera = T p_world), which is inverted here."""
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


@dataclass(frozen=True)
class CameraFrame:
    """A camera (tracker) frame fixed to ``parent``: ``transform_camera_to_parent`` maps camera to
    parent."""

    transform_camera_to_parent: NDArray[np.float64]
    parent: str = "world"
    name: str = "camera"

    def __post_init__(self) -> None:
        transform = np.asarray(self.transform_camera_to_parent, dtype=float)
        if transform.shape != (4, 4) or not is_rigid_transform(transform, 1e-6):
            raise ExportError(
                "camera transform must be a rigid 4x4 transform (R orthonormal, last row 0 0 0 1)"
            )
        if self.parent not in CAMERA_PARENTS:
            raise ExportError(
                f"camera parent must be one of {', '.join(CAMERA_PARENTS)}, got {self.parent!r}"
            )
        if not _IDENTIFIER.fullmatch(self.name):
            raise ExportError(f"camera frame name must be an identifier, got {self.name!r}")
        object.__setattr__(self, "transform_camera_to_parent", transform)


def _matrix(value: Any, source: str, key: str) -> NDArray[np.float64]:
    try:
        matrix = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ExportError(f"{source}: {key}: expected a 4x4 matrix of numbers") from None
    if matrix.shape != (4, 4) or not np.all(np.isfinite(matrix)):
        raise ExportError(
            f"{source}: {key}: expected a finite 4x4 matrix, got shape {matrix.shape}"
        )
    if not is_rigid_transform(matrix, 1e-6):
        raise ExportError(
            f"{source}: {key}: not a rigid transform (R orthonormal, last row 0 0 0 1)"
        )
    return matrix


def _find_report_key(data: Any) -> tuple[str, Any] | None:
    """Depth-first search of a calibration report for a camera transform key."""
    if isinstance(data, dict):
        for key in _REPORT_KEYS:
            if key in data:
                return key, data[key]
        for value in data.values():
            found = _find_report_key(value)
            if found is not None:
                return found
    return None


def camera_from_data(data: Any, source: str = "<camera>") -> CameraFrame:
    """A :class:`CameraFrame` from parsed YAML/JSON (see the module docstring for the forms).

    Args:
        data: a 4x4 list, a pose mapping (``matrix`` or ``xyz`` with ``rpy`` / a quaternion,
            optional ``name`` and ``parent``) or a calibration report.
        source: the name error messages give the input.

    Returns:
        The camera frame (a report's ``transform_world_to_camera`` inverted).

    Raises:
        ExportError: any other shape, unknown keys, a transform that is not rigid.
    """
    if isinstance(data, list):
        return CameraFrame(_matrix(data, source, "matrix"))
    if not isinstance(data, dict):
        raise ExportError(
            f"{source}: expected a 4x4 matrix, a pose mapping or a calibration report"
        )
    pose_keys = {"matrix", "xyz", "rpy", *QUATERNION_KEYS}
    found = _find_report_key(data) if not (pose_keys & set(data)) else None
    if found is not None:
        key, value = found
        matrix = _matrix(value, source, key)
        if key == "transform_world_to_camera":
            matrix = invert_transform(matrix)
        return CameraFrame(matrix, parent=_REPORT_KEYS[key])
    allowed = {"name", "parent", *pose_keys}
    unknown = set(data) - allowed
    if unknown:
        raise ExportError(
            f"{source}: unknown keys {sorted(unknown)} (allowed: {', '.join(sorted(allowed))}, "
            f"or a report with {' or '.join(_REPORT_KEYS)})"
        )
    if "matrix" in data:
        if (pose_keys - {"matrix"}) & set(data):
            raise ExportError(f"{source}: give either matrix or xyz with rpy/quaternion, not both")
        transform = _matrix(data["matrix"], source, "matrix")
    else:
        orientations = [key for key in ("rpy", *QUATERNION_KEYS) if key in data]
        if len(orientations) > 1:
            raise ExportError(f"{source}: give only one of {' and '.join(orientations)}")

        def vector(key: str, length: int, kind: str, default: list) -> NDArray[np.float64]:
            value = data.get(key, default)
            if not isinstance(value, list) or len(value) != length:
                raise ExportError(
                    f"{source}: {key}: expected a list of {length} numbers, got {value!r}"
                )
            return np.array(
                [parse_quantity(v, kind, source, f"{key}[{i}]") for i, v in enumerate(value)]
            )

        xyz = vector("xyz", 3, "length", [0, 0, 0])
        quaternion_name = quaternion_key(data)
        if quaternion_name is not None:
            order = QUATERNION_KEYS[quaternion_name]
            quaternion = vector(quaternion_name, 4, "length", [])
            if abs(np.linalg.norm(quaternion) - 1.0) > 1e-6:
                raise ExportError(
                    f"{source}: {quaternion_name} ({' '.join(order)}) must have unit norm"
                )
            transform = transform_from_xyz_quaternion(xyz, quaternion_to_wxyz(quaternion, order))
        else:
            transform = transform_from_xyz_rpy(xyz, vector("rpy", 3, "angle", [0, 0, 0]))
    try:
        return CameraFrame(
            transform, parent=str(data.get("parent", "world")), name=str(data.get("name", "camera"))
        )
    except ValueError as error:
        raise ExportError(f"{source}: {error}") from None


def _read_data_file(path: Path) -> Any:
    """Parsed JSON (``.json``) or YAML (anything else) through the bounded loader
    (:func:`..model.input_limits.read_document`: regular files only, alias, depth and size limits),
    with one-line errors."""
    try:
        return read_document(path)
    except InputFileError as error:
        raise ExportError(str(error)) from None
    except InputLimitError as error:
        raise ExportError(f"{path}: {error}") from None


def camera_from_file(path: str | Path) -> CameraFrame:
    """Read a camera pose from a YAML or JSON file (a calibration ``report.json`` works too).

    Args:
        path: the file.

    Returns:
        The camera frame.

    Raises:
        ExportError: unreadable or unparsable file, or content as :func:`camera_from_data`.
    """
    path = Path(path)
    return camera_from_data(_read_data_file(path), str(path))


MARKER_REPORT_KEY = "marker_offsets_in_flange"
"""Key of the calibration report (``report.json`` of ``powerball calibrate``) holding the estimated
markers."""


def _find_key(data: Any, key: str) -> Any:
    if isinstance(data, dict):
        if key in data:
            return data[key]
        for value in data.values():
            found = _find_key(value, key)
            if found is not None:
                return found
    return None


def marker_frames_from_file(path: str | Path) -> tuple[FixedFrame, ...]:
    """Marker frames from a calibration report's ``marker_offsets_in_flange`` (name -> [x, y, z] m).

    The offsets are in DH frame 6 coordinates (the calibration's reference; the key's "flange" is
    that frame in every report, before and after REP 199 named ``flange`` otherwise), so each
    marker becomes a fixed frame under ``dh_flange`` with that offset and its orientation (a marker
    is a point; the report has no orientation for it).

    Args:
        path: the report (YAML or JSON).

    Returns:
        One frame per marker, in the report's order.

    Raises:
        ExportError: no such mapping, a name that is not an identifier, not 3 lengths.
    """
    path = Path(path)
    offsets = _find_key(_read_data_file(path), MARKER_REPORT_KEY)
    if not isinstance(offsets, dict) or not offsets:
        raise ExportError(f"{path}: no {MARKER_REPORT_KEY} mapping (marker name -> [x, y, z] m); "
                          "the report.json of powerball calibrate has one")
    frames = []
    for name, values in offsets.items():
        where = f"{path}: {MARKER_REPORT_KEY}.{name}"
        if not isinstance(name, str) or not name.isidentifier():
            raise ExportError(f"{where}: marker name must be an identifier")
        if not isinstance(values, list) or len(values) != 3:
            raise ExportError(f"{where}: expected [x, y, z] in metres, got {values!r}")
        transform = np.eye(4)
        transform[:3, 3] = [
            parse_quantity(v, "length", str(path), f"{MARKER_REPORT_KEY}.{name}") for v in values
        ]
        frames.append(FixedFrame(name, DH_FLANGE_FRAME, transform))
    return tuple(frames)


def with_marker_frames(model: RobotModel, markers: tuple[FixedFrame, ...]) -> RobotModel:
    """``model`` with the marker frames added; a model frame of the same name is replaced (the
    report holds the calibrated estimate), unless another frame hangs from it.

    Args:
        model: the robot.
        markers: the marker frames (from :func:`marker_frames_from_file`).

    Returns:
        The model with the frames.

    Raises:
        ExportError: a marker named as a joint or reserved link, or a replaced frame that is
            another frame's parent.
    """
    names = {marker.name for marker in markers}
    reserved = sorted(
        names & (GENERATED_NAMES | set(model.joint_names))
    )
    if reserved:
        raise ExportError(
            f"marker name(s) {', '.join(reserved)} are joint or reserved link names of {model.name}"
        )
    children = sorted(
        f"{frame.name} (parent {frame.parent})" for frame in model.frames if frame.parent in names
    )
    if children:
        raise ExportError(
            f"cannot replace the model's marker frames: {', '.join(children)} hang(s) from them"
        )
    kept = tuple(frame for frame in model.frames if frame.name not in names)
    return model.with_frames((*kept, *markers))


def camera_from_text(text: str, parent: str = "world") -> CameraFrame:
    """A camera from 16 numbers (row-major ``T_camera_to_parent``, metres), separated by spaces or
    commas.

    Args:
        text: the numbers.
        parent: ``world`` or ``base_link``.

    Returns:
        The camera frame.

    Raises:
        ExportError: not 16 numbers, or not a rigid transform.
    """
    parts = [p for p in re.split(r"[\s,;]+", text.strip()) if p]
    if len(parts) != 16:
        raise ExportError(f"camera matrix: expected 16 numbers (row-major 4x4), got {len(parts)}")
    try:
        numbers = [float(p) for p in parts]
    except ValueError:
        raise ExportError(f"camera matrix: expected 16 numbers, got {text!r}") from None
    return CameraFrame(
        _matrix(np.reshape(numbers, (4, 4)), "camera matrix", "matrix"), parent=parent
    )


def camera_from_argument(value: str) -> CameraFrame:
    """``--with-camera``: an existing file, otherwise 16 inline numbers.

    Args:
        value: the argument.

    Returns:
        The camera frame.

    Raises:
        ExportError: neither a file nor 16 numbers, or bad content.
    """
    try:
        is_file = Path(value).is_file()
    except OSError:  # e.g. a name too long for the file system: 16 inline numbers
        is_file = False
    if is_file:
        return camera_from_file(value)
    if re.fullmatch(r"[\s,;0-9eE.+-]+", value):
        return camera_from_text(value)
    raise ExportError(f"--with-camera: {value!r} is neither a file nor 16 numbers")


def _num(value: float) -> str:
    value = float(value)
    return "0.0" if value == 0.0 else repr(value)


def camera_urdf_elements(camera: CameraFrame) -> str:
    """URDF ``<link>`` and fixed ``<joint>`` of the camera frame.

    Args:
        camera: the camera frame.

    Returns:
        The XML of both elements (origin xyz in m, rpy in rad).
    """
    transform = camera.transform_camera_to_parent
    xyz = " ".join(_num(v) for v in transform[:3, 3])
    rpy = " ".join(_num(v) for v in rpy_from_rotation(transform[:3, :3]))
    return (
        f'  <link name="{camera.name}">\n'
        '    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><box size="0.08 0.04 '
        '0.04"/></geometry>'
        '<material name="frame_marker"/></visual>\n'
        "  </link>\n"
        f'  <joint name="{camera.name}_joint" type="fixed"><parent link="{camera.parent}"/>'
        f'<child link="{camera.name}"/><origin xyz="{xyz}" rpy="{rpy}"/></joint>\n'
    )


def urdf_for_export(
    model: RobotModel, include_frames: bool = True, camera: CameraFrame | None = None,
    meshes: bool = True,
) -> str:
    """URDF text: the generated arm, the fixed frames when ``include_frames``, and the camera link.

    Args:
        model: the robot.
        include_frames: add the model's fixed frames (tools, markers) as links.
        camera: an extra camera (tracker) link, or None.
        meshes: write the model's mesh references (False: cylinders only, for MuJoCo).

    Returns:
        The URDF text.

    Raises:
        ExportError: a camera named as a link or joint of the model, or a model with joint-angle
            harmonic errors (a URDF cannot hold them; see :mod:`.harmonic_support`).
    """
    check_representable(model, "a URDF (nor MJCF or a ROS package built from it)")
    if camera is not None:
        taken = {*GENERATED_NAMES, *(f"link_{i + 1}" for i in range(model.dof)),
                 *model.frame_names, *model.joint_names}
        if camera.name in taken:
            raise ExportError(
                f"camera frame name {camera.name!r} is already a link or joint of the model"
            )
    text = urdf_from_model(model if include_frames else model.with_frames(()), meshes=meshes)
    if camera is None:
        return text
    closing = text.rindex("</robot>")
    return text[:closing] + camera_urdf_elements(camera) + text[closing:]


def write_urdf(model: RobotModel, path: str | Path, include_frames: bool = True,
               camera: CameraFrame | None = None) -> Path:
    """Write :func:`urdf_for_export` to ``path`` atomically.

    Args:
        model: the robot.
        path: the file to write.
        include_frames: add the model's fixed frames (tools, markers) as links.
        camera: an extra camera (tracker) link, or None.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        ExportError: as :func:`urdf_for_export`.
        OSError: the file cannot be written.
    """
    path = Path(path)
    write_text_atomic(path, urdf_for_export(model, include_frames, camera))
    return path


def camera_transform_to_world(model: RobotModel, camera: CameraFrame) -> NDArray[np.float64]:
    """``T_camera_to_world`` of a camera frame (through the base when its parent is ``base_link``).

    Args:
        model: the robot (its base transform).
        camera: the camera frame.

    Returns:
        (4, 4) transform, m.
    """
    if camera.parent == "base_link":
        return model.transform_base_to_world @ camera.transform_camera_to_parent
    return camera.transform_camera_to_parent.copy()


def as_camera(transform: ArrayLike, parent: str = "world", name: str = "camera") -> CameraFrame:
    """Convenience: a :class:`CameraFrame` from a 4x4 ``T_camera_to_parent``.

    Args:
        transform: (4, 4) rigid transform, m.
        parent: ``world`` or ``base_link``.
        name: the frame's link name.

    Returns:
        The camera frame.

    Raises:
        ExportError: not rigid, an unknown parent, a name that is not an identifier.
    """
    return CameraFrame(np.asarray(transform, dtype=float), parent, name)
