"""Read and write the YAML model file (format: docs/model.md, "Model file").

Numbers are SI (metres, radians, rad/s). For hand editing a value may also be
a string with a unit, converted here at the edge: ``"305 mm"``, ``"170 deg"``,
``"72 deg/s"``, ``"3.9 kg"``, ``"1e-4 rad/Nm"``, or a multiple of pi such as
``"-pi/2"`` or ``"3*pi/4 rad"``.

Physics (optional): a joint may carry ``beta`` (Hayati angle, default 0),
``compliance`` (rad/Nm, default 0) and ``inertial: {mass, com}`` (kg; centre of mass
in that joint's DH frame i, metres); the model may carry ``payload: {mass, com}``
(com in the flange frame). See docs/model.md.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from ..atomic_output import write_text_atomic
from ..errors import ModelError
from .input_limits import InputLimitError, decode_text, excerpt, load_yaml
from .robot_model import FLANGE_FRAME, WORLD_FRAME, DHJoint, FixedFrame, Inertial, RobotModel
from .transforms import (
    QUATERNION_KEYS,
    is_rigid_transform,
    quaternion_from_rotation,
    quaternion_key,
    quaternion_to_wxyz,
    transform_from_xyz_quaternion,
    transform_from_xyz_rpy,
)

DEFAULT_MODEL_RESOURCE = "powerball_lwa4p.yaml"
JOINT_COUNT = 6

_TOP_KEYS = {"name", "joints", "base", "frames", "payload"}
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
}
_INERTIAL_KEYS = {"mass", "com"}
_LIMIT_KEYS = {"lower", "upper", "velocity"}
_POSE_KEYS = {"xyz", "rpy", "matrix", *QUATERNION_KEYS}
_FRAME_KEYS = _POSE_KEYS | {"parent"}

GENERATED_NAMES = frozenset(
    {WORLD_FRAME, "base", "base_link", "base_joint", FLANGE_FRAME, "flange_joint", "tool0"}
    | {f"link_{i}" for i in range(1, JOINT_COUNT + 1)}
)
"""Names the URDF (and Pinocchio's frame list) generates itself: no joint or frame may take one."""
MAX_NAME_LENGTH = 200
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

_UNIT_SCALE = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "angular_velocity": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "mass": {"kg": 1.0, "g": 1e-3},
    "compliance": {"rad/Nm": 1.0, "mrad/Nm": 1e-3, "urad/Nm": 1e-6, "deg/Nm": math.pi / 180.0},
}
_VALUE_PATTERN = re.compile(
    r"^\s*(?P<sign>[+-])?\s*(?P<number>(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)?\s*\*?\s*"
    r"(?P<pi>pi)?\s*(/\s*(?P<divisor>\d+(\.\d*)?))?\s*(?P<unit>[A-Za-z/]+)?\s*$"
)


_PLAUSIBLE = {
    "length": (20.0, "millimetres", "205 mm"),
    "angle": (2.0 * math.pi + 1e-9, "degrees", "170 deg"),
    "angular_velocity": (20.0, "deg/s", "72 deg/s"),
    "mass": (1000.0, "grams", "3.9 kg"),
    "compliance": (0.1, "a stiffness in Nm/rad rather than a compliance", "1e-4 rad/Nm"),
}
"""Largest magnitude accepted per kind (m, rad, rad/s): beyond it a plain number is a unit mistake
(20 m is far beyond any 6R arm, a joint range beyond +-360 deg or a speed of 20 rad/s is not a
drive's, a link of a tonne is not a 6R arm's, a joint that turns 0.1 rad under 1 Nm holds nothing).
"""


class ModelFileError(ModelError):
    """A model file is malformed; the message names the file, the key and the problem."""

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{source}: {key}: {problem}")


def parse_quantity(value: Any, kind: str, source: str, key: str) -> float:
    """A finite float in SI units from a number or a string such as ``"170 deg"``.

    ``kind`` is ``length``, ``angle``, ``angular_velocity``, ``mass`` or ``compliance``.
    """
    if isinstance(value, bool) or value is None:
        raise ModelFileError(source, key, f"expected a number, got {excerpt(value)}")
    if isinstance(value, int):
        if abs(value) > 10**30:  # float() of a 400-digit integer overflows
            raise ModelFileError(source, key, f"number {excerpt(value)} is far too large")
        number = float(value)
    elif isinstance(value, float):
        number = value
    elif isinstance(value, str):
        match = _VALUE_PATTERN.match(value) if len(value) <= 200 else None
        if match is None or (match["number"] is None and match["pi"] is None):
            raise ModelFileError(source, key, f"expected a number, got {excerpt(value)}")
        number = float(match["number"]) if match["number"] else 1.0
        if match["pi"]:
            number *= math.pi
        if match["divisor"]:
            divisor = float(match["divisor"])
            if divisor == 0.0:
                raise ModelFileError(source, key, f"division by zero in {excerpt(value)}")
            number /= divisor
        if match["sign"] == "-":
            number = -number
        unit = match["unit"]
        if unit is not None:
            scales = _UNIT_SCALE[kind]
            if unit not in scales:
                raise ModelFileError(
                    source,
                    key,
                    f"unit {excerpt(unit)} is not {_article(kind)} unit (use {', '.join(scales)})",
                )
            if match["pi"] and kind != "angle":
                raise ModelFileError(
                    source, key, f"a {kind.replace('_', ' ')} cannot be a multiple of pi"
                )
            number *= scales[unit]
    else:
        raise ModelFileError(source, key, f"expected a number, got {type(value).__name__}")
    if not math.isfinite(number):
        raise ModelFileError(source, key, f"value must be finite, got {excerpt(value)}")
    limit, looks_like, hint = _PLAUSIBLE[kind]
    if abs(number) > limit:
        raise ModelFileError(
            source, key,
            f"{excerpt(value)} is {number!r} in SI units, beyond {limit:g}: this looks like "
            f"{looks_like} "
            f"(write it with its unit, e.g. {hint!r}, or in SI units)",
        )
    return number


def _key_part(name: Any) -> str:
    """A key as it appears in a message: short printable strings as they are, anything else as an
    excerpt."""
    if isinstance(name, str) and len(name) <= 40 and name.isprintable():
        return name
    return excerpt(name, 40)


def _identifier(name: Any, reserved: frozenset[str] | set[str], source: str, key: str) -> str:
    """A joint or frame name: an identifier (letters, digits, _) that the URDF does not generate
    itself."""
    if not isinstance(name, str) or not _IDENTIFIER.fullmatch(name):
        raise ModelFileError(
            source, key, f"expected an identifier (letters, digits, _), got {excerpt(name)}"
        )
    if name in reserved:
        raise ModelFileError(
            source, key, f"name {name!r} is reserved (the URDF or another joint / frame uses it)"
        )
    return name


def _article(kind: str) -> str:
    words = kind.replace("_", " ")
    return f"{'an' if words[0] in 'aeiou' else 'a'} {words}"


def _require_mapping(value: Any, source: str, key: str) -> dict:
    if not isinstance(value, dict):
        raise ModelFileError(source, key, f"expected a mapping, got {type(value).__name__}")
    return value


def _check_keys(
    mapping: dict, allowed: set[str], required: set[str], source: str, key: str
) -> None:
    for name in mapping:
        if name not in allowed:
            raise ModelFileError(
                source, f"{key}.{_key_part(name)}" if key else _key_part(name),
                f"unknown key (allowed: {', '.join(sorted(allowed))})",
            )
    for name in sorted(required):
        if name not in mapping:
            raise ModelFileError(source, f"{key}.{name}" if key else name, "missing")


def _vector(value: Any, length: int, kind: str, source: str, key: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ModelFileError(
            source, key, f"expected a list of {length} numbers, got {excerpt(value)}"
        )
    return np.array([parse_quantity(v, kind, source, f"{key}[{i}]") for i, v in enumerate(value)])


def _inertial(value: Any, source: str, key: str) -> Inertial:
    """``{mass: KG, com: [x, y, z]}`` (com defaults to the frame origin)."""
    mapping = _require_mapping(value, source, key)
    _check_keys(mapping, _INERTIAL_KEYS, {"mass"}, source, key)
    mass = parse_quantity(mapping["mass"], "mass", source, f"{key}.mass")
    if mass < 0.0:
        raise ModelFileError(source, f"{key}.mass", f"must not be negative, got {mass!r} kg")
    com = _vector(mapping.get("com", [0, 0, 0]), 3, "length", source, f"{key}.com")
    return Inertial(mass, (float(com[0]), float(com[1]), float(com[2])))


def _pose(mapping: dict, source: str, key: str) -> np.ndarray:
    """A 4x4 transform from ``xyz`` plus one of ``rpy``, a quaternion or ``matrix``.

    Quaternion keys (:data:`~.transforms.QUATERNION_KEYS`): ``quaternion_wxyz``,
        ``quaternion_xyzw``, or ``quaternion`` meaning w x y z.
    """
    orientations = [name for name in ("rpy", *QUATERNION_KEYS, "matrix") if name in mapping]
    if len(orientations) > 1:
        raise ModelFileError(
            source,
            key,
            f"give only one of rpy, quaternion_wxyz, quaternion_xyzw, matrix (got {orientations})",
        )
    if "matrix" in mapping:
        if "xyz" in mapping:
            raise ModelFileError(source, key, "matrix already holds the translation; drop xyz")
        rows = mapping["matrix"]
        if not isinstance(rows, list) or len(rows) != 4:
            raise ModelFileError(source, f"{key}.matrix", "expected 4 rows of 4 numbers")
        matrix = np.array([
            _vector(row, 4, "length", source, f"{key}.matrix[{i}]") for i, row in enumerate(rows)
        ])
        if not is_rigid_transform(matrix, 1e-6):
            raise ModelFileError(
                source, f"{key}.matrix", "not a rigid transform (R orthonormal, last row 0 0 0 1)"
            )
        return matrix
    xyz = _vector(mapping.get("xyz", [0, 0, 0]), 3, "length", source, f"{key}.xyz")
    quaternion_name = quaternion_key(mapping)
    if quaternion_name is not None:
        order = QUATERNION_KEYS[quaternion_name]
        values = _vector(mapping[quaternion_name], 4, "length", source, f"{key}.{quaternion_name}")
        if abs(np.linalg.norm(values) - 1.0) > 1e-6:
            raise ModelFileError(source, f"{key}.{quaternion_name}",
                                 f"quaternion ({' '.join(order)}) must have unit norm")
        return transform_from_xyz_quaternion(xyz, quaternion_to_wxyz(values, order))
    rpy = _vector(mapping.get("rpy", [0, 0, 0]), 3, "angle", source, f"{key}.rpy")
    return transform_from_xyz_rpy(xyz, rpy)


def model_from_dict(data: Any, source: str = "<model>") -> RobotModel:
    """Validate a parsed model-file mapping and build the :class:`RobotModel`."""
    data = _require_mapping(data, source, "top level")
    _check_keys(data, _TOP_KEYS, {"name", "joints"}, source, "")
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
    joints = []
    for index, entry in enumerate(joint_list):
        key = f"joints[{index}]"
        entry = _require_mapping(entry, source, key)
        _check_keys(entry, _JOINT_KEYS, {"theta_offset", "d", "a", "alpha", "limits"}, source, key)
        limits = _require_mapping(entry["limits"], source, f"{key}.limits")
        _check_keys(limits, _LIMIT_KEYS, _LIMIT_KEYS, source, f"{key}.limits")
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
        joint_name = _identifier(
            entry.get("name", f"joint_{index + 1}"), GENERATED_NAMES, source, f"{key}.name"
        )
        joints.append(
            DHJoint(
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
                beta=parse_quantity(entry.get("beta", 0.0), "angle", source, f"{key}.beta"),
                compliance=parse_quantity(
                    entry.get("compliance", 0.0), "compliance", source, f"{key}.compliance"
                ),
                inertial=None
                if entry.get("inertial") is None
                else _inertial(entry["inertial"], source, f"{key}.inertial"),
            )
        )
    if len({joint.name for joint in joints}) != len(joints):
        raise ModelFileError(source, "joints", "joint names must be unique")

    base = np.eye(4)
    if data.get("base") is not None:
        base_map = _require_mapping(data["base"], source, "base")
        _check_keys(base_map, _POSE_KEYS, set(), source, "base")
        base = _pose(base_map, source, "base")

    frames: list[FixedFrame] = []
    reserved = GENERATED_NAMES | {joint.name for joint in joints}
    frame_map = data.get("frames") or {}
    frame_map = _require_mapping(frame_map, source, "frames")
    known = {
        FLANGE_FRAME
    }  # parents a frame may name: the flange and the frames above it (grows; linear)
    for frame_name, entry in frame_map.items():
        key = f"frames.{_key_part(frame_name)}"
        frame_name = _identifier(frame_name, reserved, source, key)
        if f"{frame_name}_joint" in reserved:  # the URDF joint that carries the frame
            raise ModelFileError(source, key, f"name {frame_name!r} would make the URDF joint "
                                 f"'{frame_name}_joint', which is taken")
        entry = _require_mapping(entry, source, key)
        _check_keys(entry, _FRAME_KEYS, set(), source, key)
        parent = entry.get("parent", FLANGE_FRAME)
        if not isinstance(parent, str) or parent not in known:
            shown = ", ".join(sorted(known)[:8]) + (", ..." if len(known) > 8 else "")
            raise ModelFileError(
                source, f"{key}.parent",
                f"unknown parent {excerpt(parent)} (use flange or a frame defined above: {shown})",
            )
        frames.append(FixedFrame(frame_name, parent, _pose(entry, source, key)))
        known.add(frame_name)
    payload = None if data.get("payload") is None else _inertial(data["payload"], source, "payload")
    return RobotModel(
        name=name.strip(),
        joints=tuple(joints),
        transform_base_to_world=base,
        frames=tuple(frames),
        payload=payload,
    )


def load_model(path: str | Path | None = None) -> RobotModel:
    """Read a model file (YAML with units, format in docs/model.md).

    Args:
        path: the file; ``None`` gives the embedded nominal Powerball LWA 4P.

    Returns:
        The :class:`RobotModel`, in SI units (m, rad, rad/s, kg, rad/Nm).

    Raises:
        ModelFileError: (a ValueError) naming the file, the key and the problem, for an unreadable
            file, invalid YAML, a missing or unknown key, a bad unit or an implausible value.
    """
    if path is None:
        text = resources.files("powerball_pin.data").joinpath(DEFAULT_MODEL_RESOURCE).read_text()
        return model_from_yaml(text, source=f"<embedded {DEFAULT_MODEL_RESOURCE}>")
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as error:
        raise ModelFileError(str(path), "file", f"cannot be read ({error.strerror})") from None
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

    ``beta``, ``compliance`` and ``inertial`` are written only where set (nonzero / present),
    so a purely geometric model reads as before.
    """
    data: dict[str, Any] = {"name": model.name, "joints": []}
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
        if joint.compliance != 0.0:
            entry["compliance"] = float(joint.compliance)
        if joint.inertial is not None:
            entry["inertial"] = _inertial_to_dict(joint.inertial)
        data["joints"].append(entry)
    if model.payload is not None:
        data["payload"] = _inertial_to_dict(model.payload)
    if not np.array_equal(model.transform_base_to_world, np.eye(4)):
        data["base"] = {
            "matrix": [[float(v) for v in row] for row in model.transform_base_to_world]
        }
    if model.frames:
        data["frames"] = {
            frame.name: {"parent": frame.parent, **_pose_to_dict(frame.transform_frame_to_parent)}
            for frame in model.frames
        }
    return data


def model_to_yaml(model: RobotModel, header: str = "") -> str:
    """YAML text of the model; :func:`model_from_yaml` reads it back exactly.

    The base is written as a full matrix so that no rotation round-trip error creeps in.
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
