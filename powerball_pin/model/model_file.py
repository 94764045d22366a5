"""Read and write the YAML model file (format: docs/model.md, "Model file").

Numbers are SI (metres, radians, rad/s). For hand editing a value may also be
a string with a unit, converted at the edge: ``"305 mm"``, ``"170 deg"``,
``"72 deg/s"``, ``"3.9 kg"``, ``"1e-4 rad/Nm"``, or a multiple of pi such as
``"-pi/2"`` or ``"3*pi/4 rad"`` (:func:`~.model_file_values.parse_quantity`; the
checks of each field's value are in :mod:`.model_file_values`).

Physics (optional): a joint may carry ``beta`` (Hayati angle, default 0),
``compliance`` (rad/Nm, default 0), ``harmonic_sin`` and ``harmonic_cos`` (the joint-angle
harmonic error ``s sin q + c cos q``, rad, default 0; :mod:`.joint_harmonics`) and
``inertial: {mass, com}`` (kg; centre of mass in that joint's DH frame i, metres); the model may
carry ``payload: {mass, com}`` (com in DH frame 6, ``dh_flange``). A joint's ``limits`` may carry
``effort`` (the torque limit, N m, default 0 = unknown). See docs/model.md.

Format versions (key ``format``; a file without it is format 1): format 2 names DH frame 6
``dh_flange`` and leaves ``flange`` to REP 199 (x out of the flange). In a format-1 file the fixed
frames' parent ``flange`` (written or by default) is DH frame 6, so it is read as ``dh_flange``
and the frames stay where they were; a format-2 file that hangs a frame on ``flange`` or
``tool0`` is refused in one line naming ``dh_flange``. :func:`model_to_dict` writes format 2.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..atomic_output import write_text_atomic
from ..data import bundled_models
from ..input_files import InputFileError, read_input
from .input_limits import InputLimitError, decode_text, excerpt, load_yaml
from .joint_harmonics import HARMONIC_KEYS
from .model_file_values import (
    ModelFileError,
    check_keys,
    key_part,
    meshes_from_list,
    meshes_to_list,
    parse_identifier,
    parse_inertial,
    parse_pose,
    parse_quantity,
    require_mapping,
)
from .robot_model import (
    DH_FLANGE_FRAME,
    ROS_FLANGE_FRAME,
    ROS_TOOL_FRAME,
    WORLD_FRAME,
    DHJoint,
    FixedFrame,
    Inertial,
    RobotModel,
)
from .transforms import QUATERNION_KEYS, quaternion_from_rotation

DEFAULT_MODEL_RESOURCE = "powerball_lwa4p.yaml"
JOINT_COUNT = 6

MAX_FRAMES = 100_000
"""Most fixed frames a model file may hold (a tracked tool has a few; 64,000 load in seconds)."""
MAX_FRAME_DEPTH = 32
"""Longest chain of fixed frames below the flange (a deep chain overflowed the URDF parsers' stack:
4,000 frames each on the previous one crashed ``fk`` with a segmentation fault)."""
_TOP_KEYS = {"format", "name", "joints", "base", "frames", "payload", "meshes"}
FORMAT_VERSION = 2
"""The model-file format :func:`model_to_dict` writes (1: no ``format`` key, DH frame 6 named
``flange``; 2: DH frame 6 named ``dh_flange``, ``flange`` and ``tool0`` REP 199's)."""
_JOINT_KEYS = {
    "name",
    "theta_offset",
    "d",
    "a",
    "alpha",
    "limits",
    "beta",
    "compliance",
    "inertial",
    *HARMONIC_KEYS,
}
_LIMIT_KEYS = {"lower", "upper", "velocity", "effort"}
_REQUIRED_LIMIT_KEYS = {"lower", "upper", "velocity"}
_POSE_KEYS = {"xyz", "rpy", "matrix", *QUATERNION_KEYS}
_FRAME_KEYS = _POSE_KEYS | {"parent"}

GENERATED_NAMES = frozenset(
    {WORLD_FRAME, "base", "base_link", "base_joint", DH_FLANGE_FRAME, f"{DH_FLANGE_FRAME}_joint",
     ROS_FLANGE_FRAME, "flange_joint", ROS_TOOL_FRAME}
    | {f"link_{i}" for i in range(1, JOINT_COUNT + 1)}
)
"""Names the URDF (and Pinocchio's frame list) generates itself: no joint or frame may take one."""
MAX_NAME_LENGTH = 200


def model_from_dict(data: Any, source: str = "<model>") -> RobotModel:
    """Validate a parsed model-file mapping and build the :class:`RobotModel`.

    Args:
        data: the parsed file (format: docs/model.md), values SI or strings with units.
        source: the name error messages give the input.

    Returns:
        The model, in SI units.

    Raises:
        ModelFileError: a missing or unknown key, a bad value or unit, a reserved or duplicate
            name, a frame with an unknown parent (the message names the key).
    """
    data = require_mapping(data, source, "top level")
    check_keys(data, _TOP_KEYS, {"name", "joints"}, source, "")
    version = data.get("format", 1)
    if type(version) is not int or not 1 <= version <= FORMAT_VERSION:
        raise ModelFileError(source, "format", f"expected 1 or {FORMAT_VERSION} (the model-file "
                             f"formats this version reads), got {excerpt(version)}")
    name = data["name"]
    if not isinstance(name, str) or not name.strip():
        raise ModelFileError(source, "name", "expected a non-empty string")
    if len(name) > MAX_NAME_LENGTH or any(not char.isprintable() for char in name):
        raise ModelFileError(
            source,
            "name",
            f"expected one line of at most {MAX_NAME_LENGTH} printable characters, "
            f"got {excerpt(name)}",
        )
    joint_list = data["joints"]
    if not isinstance(joint_list, list):
        raise ModelFileError(source, "joints", "expected a list of joints")
    if len(joint_list) != JOINT_COUNT:
        raise ModelFileError(
            source, "joints", f"expected {JOINT_COUNT} joints, got {len(joint_list)}"
        )
    joints = [_joint(entry, index, source) for index, entry in enumerate(joint_list)]
    if len({joint.name for joint in joints}) != len(joints):
        raise ModelFileError(source, "joints", "joint names must be unique")

    base = np.eye(4)
    if data.get("base") is not None:
        base_map = require_mapping(data["base"], source, "base")
        check_keys(base_map, _POSE_KEYS, set(), source, "base")
        base = parse_pose(base_map, source, "base")

    reserved = GENERATED_NAMES | {joint.name for joint in joints}
    frames = _frames(data.get("frames") or {}, reserved, source, version)
    payload = (
        None if data.get("payload") is None
        else parse_inertial(data["payload"], source, "payload")
    )
    meshes = () if data.get("meshes") is None else meshes_from_list(data["meshes"], len(joints),
                                                                       source)
    return RobotModel(
        name=name.strip(),
        joints=tuple(joints),
        transform_base_to_world=base,
        frames=tuple(frames),
        payload=payload,
        meshes=meshes,
    )


def _joint(entry: Any, index: int, source: str) -> DHJoint:
    """Joint ``index`` of the file: DH values, limits (rad, rad/s, N m), physics."""
    key = f"joints[{index}]"
    entry = require_mapping(entry, source, key)
    check_keys(entry, _JOINT_KEYS, {"theta_offset", "d", "a", "alpha", "limits"}, source, key)
    limits = require_mapping(entry["limits"], source, f"{key}.limits")
    check_keys(limits, _LIMIT_KEYS, _REQUIRED_LIMIT_KEYS, source, f"{key}.limits")
    effort = parse_quantity(limits.get("effort", 0.0), "torque", source, f"{key}.limits.effort")
    if effort < 0:
        raise ModelFileError(
            source, f"{key}.limits.effort", f"must not be negative, got {effort!r} Nm"
        )
    lower = parse_quantity(limits["lower"], "angle", source, f"{key}.limits.lower")
    upper = parse_quantity(limits["upper"], "angle", source, f"{key}.limits.upper")
    velocity = parse_quantity(
        limits["velocity"], "angular_velocity", source, f"{key}.limits.velocity"
    )
    if lower > upper:
        raise ModelFileError(
            source, f"{key}.limits", f"lower ({lower!r} rad) > upper ({upper!r} rad)"
        )
    if velocity <= 0:
        raise ModelFileError(
            source, f"{key}.limits.velocity", f"must be positive, got {velocity!r} rad/s"
        )
    joint_name = parse_identifier(
        entry.get("name", f"joint_{index + 1}"), GENERATED_NAMES, source, f"{key}.name"
    )
    return DHJoint(
        name=joint_name,
        theta_offset=parse_quantity(
            entry["theta_offset"], "angle", source, f"{key}.theta_offset"
        ),
        d=parse_quantity(entry["d"], "length", source, f"{key}.d"),
        a=parse_quantity(entry["a"], "length", source, f"{key}.a"),
        alpha=parse_quantity(entry["alpha"], "angle", source, f"{key}.alpha"),
        lower=lower,
        upper=upper,
        velocity=velocity,
        effort=effort,
        beta=parse_quantity(entry.get("beta", 0.0), "angle", source, f"{key}.beta"),
        compliance=_compliance(entry, source, key),
        inertial=None
        if entry.get("inertial") is None
        else parse_inertial(entry["inertial"], source, f"{key}.inertial"),
        harmonic_sin=parse_quantity(
            entry.get("harmonic_sin", 0.0), "harmonic", source, f"{key}.harmonic_sin"
        ),
        harmonic_cos=parse_quantity(
            entry.get("harmonic_cos", 0.0), "harmonic", source, f"{key}.harmonic_cos"
        ),
    )


def _compliance(entry: dict, source: str, key: str) -> float:
    """A joint's compliance (rad/Nm), not negative: a joint does not stiffen under load."""
    compliance = parse_quantity(entry.get("compliance", 0.0), "compliance", source,
                                f"{key}.compliance")
    if compliance < 0:
        raise ModelFileError(source, f"{key}.compliance", f"must not be negative, got "
                             f"{compliance!r} rad/Nm (a joint does not stiffen under load)")
    return compliance


def _frames(
    frame_map: Any, reserved: frozenset[str] | set[str], source: str, version: int
) -> list[FixedFrame]:
    """The fixed frames of the file, in file order, each on ``dh_flange`` or a frame above it
    (a format-1 file's ``flange`` is ``dh_flange``)."""
    frames: list[FixedFrame] = []
    frame_map = require_mapping(frame_map, source, "frames")
    if len(frame_map) > MAX_FRAMES:
        raise ModelFileError(source, "frames", f"{len(frame_map)} frames, more than the "
                             f"{MAX_FRAMES} accepted")
    known = {
        DH_FLANGE_FRAME: 0
    }  # parents a frame may name and their depth below the flange (grows; linear)
    old_name = ROS_FLANGE_FRAME if version == 1 else None  # format 1's name of DH frame 6
    for frame_name, entry in frame_map.items():
        key = f"frames.{key_part(frame_name)}"
        frame_name = parse_identifier(frame_name, reserved, source, key)
        if f"{frame_name}_joint" in reserved:  # the URDF joint that carries the frame
            raise ModelFileError(source, key, f"name {frame_name!r} would make the URDF joint "
                                 f"'{frame_name}_joint', which is taken")
        entry = require_mapping(entry, source, key)
        check_keys(entry, _FRAME_KEYS, set(), source, key)
        parent = entry.get("parent", DH_FLANGE_FRAME)
        if parent == old_name:
            parent = DH_FLANGE_FRAME
        elif parent in (ROS_FLANGE_FRAME, ROS_TOOL_FRAME):
            raise ModelFileError(
                source, f"{key}.parent",
                f"{parent!r} is REP 199's frame since model-file format 2 (flange: x out of the "
                f"flange); hang fixed frames on {DH_FLANGE_FRAME} (DH frame 6, format 1's "
                "'flange') or on a frame defined above",
            )
        if not isinstance(parent, str) or parent not in known:
            shown = ", ".join(sorted(known)[:8]) + (", ..." if len(known) > 8 else "")
            raise ModelFileError(
                source, f"{key}.parent",
                f"unknown parent {excerpt(parent)} (use {DH_FLANGE_FRAME} or a frame defined "
                f"above: {shown})",
            )
        depth = known[parent] + 1
        if depth > MAX_FRAME_DEPTH:
            raise ModelFileError(
                source, f"{key}.parent", f"frame chain {depth} frames below the flange, more "
                f"than the {MAX_FRAME_DEPTH} accepted (parent each tool frame on one nearer the "
                "flange)",
            )
        frames.append(FixedFrame(frame_name, parent, parse_pose(entry, source, key)))
        known[frame_name] = depth
    return frames


def load_model(path: str | Path | None = None) -> RobotModel:
    """Read a model file (YAML with units, format in docs/model.md).

    Args:
        path: the file; or the name of a bundled model (``"ur5"``, ``"ur10"``, ``"abb_irb120"``,
            ``"kuka_kr6"``, ``"powerball_lwa4p"``: :func:`powerball_pin.data.bundled_models`),
            used when no file of that name exists; ``None`` gives the embedded nominal
            Powerball LWA 4P.

    Returns:
        The :class:`RobotModel`, in SI units (m, rad, rad/s, kg, rad/Nm).

    Raises:
        ModelFileError: (a ValueError) naming the file, the key and the problem, for an unreadable
            file, invalid YAML, a missing or unknown key, a bad unit or an implausible value.
    """
    if path is None:
        text = resources.files("powerball_pin.data").joinpath(DEFAULT_MODEL_RESOURCE).read_text()
        return model_from_yaml(text, source=f"<embedded {DEFAULT_MODEL_RESOURCE}>")
    bundled = bundled_models()
    if str(path) in bundled and not Path(path).exists():
        path = bundled[str(path)]
    path = Path(path)
    try:
        data = read_input(path)  # regular files only, bounded while reading
    except OSError as error:  # InputFileError (not a regular file, too large) or the OS's own
        hint = f"; bundled models: {', '.join(sorted(bundled))}" if not path.suffix else ""
        problem = error.problem if isinstance(error, InputFileError) else (
            f"cannot be read ({error.strerror})")
        raise ModelFileError(str(path), "file", problem + hint) from None
    try:
        text = decode_text(data)
    except InputLimitError as error:
        raise ModelFileError(str(path), error.where, error.problem) from None
    return model_from_yaml(text, source=str(path))


def default_model() -> RobotModel:
    """The embedded nominal Schunk Powerball LWA 4P (thesis Table 4.1, appendix A limits).

    Returns:
        The :class:`RobotModel` of ``powerball_pin/data/powerball_lwa4p.yaml``.
    """
    return load_model(None)


def model_from_yaml(text: str, source: str = "<model>") -> RobotModel:
    """Parse model-file text (bounded: see :mod:`.input_limits`) and build the :class:`RobotModel`.

    Args:
        text: the YAML text.
        source: the name error messages give the input.

    Returns:
        The model, in SI units.

    Raises:
        ModelFileError: an empty or invalid file, or content as :func:`model_from_dict`.
    """
    try:
        data = load_yaml(text)
    except InputLimitError as error:
        raise ModelFileError(source, error.where, error.problem) from None
    if data is None:
        raise ModelFileError(source, "file", "is empty")
    return model_from_dict(data, source)


def _pose_to_dict(transform: np.ndarray) -> dict:
    return {
        "xyz": [float(v) for v in transform[:3, 3]],
        "quaternion_wxyz": [float(v) for v in quaternion_from_rotation(transform[:3, :3])],
    }


def _inertial_to_dict(inertial: Inertial) -> dict:
    return {"mass": float(inertial.mass), "com": [float(v) for v in inertial.com]}


def model_to_dict(model: RobotModel) -> dict:
    """Plain mapping of the model in SI units (floats at full precision).

    ``beta``, ``compliance``, the harmonics and ``inertial`` are written only where set (nonzero
    / present), so a purely geometric model reads as before.

    Args:
        model: the robot.

    Returns:
        The mapping :func:`model_from_dict` reads back to an equal model.
    """
    data: dict[str, Any] = {"format": FORMAT_VERSION, "name": model.name, "joints": []}
    for joint in model.joints:
        entry: dict[str, Any] = {
            "name": joint.name,
            "theta_offset": float(joint.theta_offset),
            "d": float(joint.d),
            "a": float(joint.a),
            "alpha": float(joint.alpha),
        }
        if joint.beta != 0.0:
            entry["beta"] = float(joint.beta)
        entry["limits"] = {
            "lower": float(joint.lower),
            "upper": float(joint.upper),
            "velocity": float(joint.velocity),
        }
        if joint.effort != 0.0:
            entry["limits"]["effort"] = float(joint.effort)
        if joint.compliance != 0.0:
            entry["compliance"] = float(joint.compliance)
        if joint.harmonic_sin != 0.0 or joint.harmonic_cos != 0.0:
            entry["harmonic_sin"] = float(joint.harmonic_sin)
            entry["harmonic_cos"] = float(joint.harmonic_cos)
        if joint.inertial is not None:
            entry["inertial"] = _inertial_to_dict(joint.inertial)
        data["joints"].append(entry)
    if model.payload is not None:
        data["payload"] = _inertial_to_dict(model.payload)
    if not np.array_equal(model.transform_base_to_world, np.eye(4)):
        data["base"] = {
            "matrix": [[float(v) for v in row] for row in model.transform_base_to_world]
        }
    if model.meshes:
        data["meshes"] = meshes_to_list(model.meshes)
    if model.frames:
        data["frames"] = {
            frame.name: {"parent": frame.parent, **_pose_to_dict(frame.transform_frame_to_parent)}
            for frame in model.frames
        }
    return data


def model_to_yaml(model: RobotModel, header: str = "") -> str:
    """YAML text of the model; :func:`model_from_yaml` reads it back exactly.

    The base is written as a full matrix so that no rotation round-trip error creeps in.

    Args:
        model: the robot.
        header: text written as ``#`` comment lines at the top.

    Returns:
        The YAML text.
    """
    body = yaml.safe_dump(model_to_dict(model), sort_keys=False, default_flow_style=None, width=120)
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    return (
        comment
        + "# SI units: metres, radians, rad/s, kg, rad/Nm. Quaternions: quaternion_wxyz = w x y "
          "z.\n"
        + body
    )


def save_model(model: RobotModel, path: str | Path, header: str = "") -> None:
    """Write ``model`` as a model file that :func:`load_model` reads back exactly.

    The file is replaced atomically (written beside it, then renamed), so a crash never leaves
    half a model file.

    Args:
        model: the robot.
        path: the file to write (replaced if it exists).
        header: text written as ``#`` comment lines at the top.

    Raises:
        OSError: if the file cannot be written.
    """
    write_text_atomic(path, model_to_yaml(model, header))


__all__ = [
    "ModelFileError",
    "default_model",
    "load_model",
    "model_from_dict",
    "model_from_yaml",
    "model_to_dict",
    "model_to_yaml",
    "parse_quantity",
    "save_model",
]
