"""The values a model file holds, checked and converted to SI at the edge.

:func:`parse_quantity` reads a number or a string with a unit (``"305 mm"``, ``"170 deg"``,
``"72 deg/s"``, ``"3.9 kg"``, ``"1e-4 rad/Nm"``, or a multiple of pi such as ``"-pi/2"`` or
``"3*pi/4 rad"``) and refuses a plain number too large to be meant in SI units. The private
helpers read the composite fields of :mod:`.model_file` (vectors, poses from ``xyz`` plus
``rpy`` / a quaternion / ``matrix``, inertials, joint and frame names, mappings with their allowed
keys). Every problem is a :class:`ModelFileError` naming the file, the key and the problem.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from ..errors import ModelError
from .input_limits import excerpt
from .mesh_references import MESH_ROLES, MeshReference, mesh_links
from .robot_model import Inertial
from .transforms import (
    QUATERNION_KEYS,
    is_rigid_transform,
    quaternion_from_rotation,
    quaternion_key,
    quaternion_to_wxyz,
    transform_from_xyz_quaternion,
    transform_from_xyz_rpy,
)

_INERTIAL_KEYS = {"mass", "com"}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

_UNIT_SCALE = {
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "angular_velocity": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "mass": {"kg": 1.0, "g": 1e-3},
    "torque": {"Nm": 1.0, "mNm": 1e-3, "kNm": 1e3},
    "compliance": {"rad/Nm": 1.0, "mrad/Nm": 1e-3, "urad/Nm": 1e-6, "deg/Nm": math.pi / 180.0},
    "harmonic": {
        "rad": 1.0, "mrad": 1e-3, "urad": 1e-6, "deg": math.pi / 180.0,
        "arcmin": math.pi / 10800.0, "arcsec": math.pi / 648000.0,
    },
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
    "torque": (100000.0, "N mm", "370 Nm"),
    "compliance": (0.1, "a stiffness in Nm/rad rather than a compliance", "1e-4 rad/Nm"),
    "harmonic": (0.1, "degrees", "0.02 deg"),
}
"""Largest magnitude accepted per kind (m, rad, rad/s): beyond it a plain number is a unit mistake
(20 m is far beyond any 6R arm, a joint range beyond +-360 deg or a speed of 20 rad/s is not a
drive's, a link of a tonne is not a 6R arm's, a joint that turns 0.1 rad under 1 Nm holds nothing,
a once-per-revolution joint-angle error of 0.1 rad (5.7 deg) is a broken gear, not an eccentric
one).
"""


class ModelFileError(ModelError):
    """A model file is malformed; the message names the file, the key and the problem.

    Args:
        source: the file (or ``<model>`` for text).
        key: the key path, e.g. ``joints[2].limits.lower``.
        problem: what is wrong, one line.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source, self.key, self.problem = source, key, problem
        super().__init__(f"{source}: {key}: {problem}")


def parse_quantity(value: Any, kind: str, source: str, key: str) -> float:
    """A finite float in SI units from a number or a string such as ``"170 deg"``.

    Args:
        value: a number (SI), or a string with a unit or a multiple of pi.
        kind: ``length``, ``angle``, ``angular_velocity``, ``mass``, ``torque`` (N m),
            ``compliance`` or ``harmonic`` (a joint-angle harmonic error, rad).
        source: the file, for the message.
        key: the key, for the message.

    Returns:
        The value in m, rad, rad/s, kg, N m or rad/Nm.

    Raises:
        ModelFileError: not a number, an unknown unit, a non-finite value, or a magnitude
            beyond what the kind plausibly has in SI units (a unit mistake).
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


def key_part(name: Any) -> str:
    """A key as it appears in a message: short printable strings as they are, anything else as an
    excerpt.

    Args:
        name: the key as the file gives it.

    Returns:
        Text for the message (at most 40 characters of an odd key).
    """
    if isinstance(name, str) and len(name) <= 40 and name.isprintable():
        return name
    return excerpt(name, 40)


def parse_identifier(name: Any, reserved: frozenset[str] | set[str], source: str, key: str) -> str:
    """A joint or frame name: an identifier (letters, digits, _) that the URDF does not generate
    itself.

    Args:
        name: the name as the file gives it.
        reserved: names already taken (generated by the URDF, or by another joint or frame).
        source: the file, for the message.
        key: the key, for the message.

    Returns:
        The name.

    Raises:
        ModelFileError: not an identifier, or reserved.
    """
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


def require_mapping(value: Any, source: str, key: str) -> dict:
    """A mapping value of the model file.

    Args:
        value: the value.
        source: the file, for the message.
        key: the key, for the message.

    Returns:
        The value, a dict.

    Raises:
        ModelFileError: not a mapping.
    """
    if not isinstance(value, dict):
        raise ModelFileError(source, key, f"expected a mapping, got {type(value).__name__}")
    return value


def check_keys(
    mapping: dict, allowed: set[str], required: set[str], source: str, key: str
) -> None:
    """Every key of ``mapping`` allowed and every required one present.

    Args:
        mapping: the mapping of the file.
        allowed: the keys it may have.
        required: the keys it must have.
        source: the file, for the message.
        key: the mapping's own key (prefix of the message's key path).

    Raises:
        ModelFileError: an unknown or a missing key (the message names it).
    """
    for name in mapping:
        if name not in allowed:
            raise ModelFileError(
                source, f"{key}.{key_part(name)}" if key else key_part(name),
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


def parse_inertial(value: Any, source: str, key: str) -> Inertial:
    """``{mass: KG, com: [x, y, z]}`` (com defaults to the frame origin).

    Args:
        value: the mapping.
        source: the file, for the message.
        key: the key, for the message.

    Returns:
        The :class:`Inertial` (kg, m).

    Raises:
        ModelFileError: not a mapping, an unknown key, a negative mass, a bad com.
    """
    mapping = require_mapping(value, source, key)
    check_keys(mapping, _INERTIAL_KEYS, {"mass"}, source, key)
    mass = parse_quantity(mapping["mass"], "mass", source, f"{key}.mass")
    if mass < 0.0:
        raise ModelFileError(source, f"{key}.mass", f"must not be negative, got {mass!r} kg")
    com = _vector(mapping.get("com", [0, 0, 0]), 3, "length", source, f"{key}.com")
    return Inertial(mass, (float(com[0]), float(com[1]), float(com[2])))


def parse_pose(mapping: dict, source: str, key: str) -> np.ndarray:
    """A 4x4 transform from ``xyz`` plus one of ``rpy``, a quaternion or ``matrix``.

    Quaternion keys (:data:`~.transforms.QUATERNION_KEYS`): ``quaternion_wxyz``,
    ``quaternion_xyzw``, or ``quaternion`` meaning w x y z.

    Args:
        mapping: the frame's mapping.
        source: the file, for the message.
        key: the key, for the message.

    Returns:
        The (4, 4) transform, m.

    Raises:
        ModelFileError: two orientations, a bad vector, a non-unit quaternion, a matrix that is
            not a rotation.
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


MAX_MESHES = 1000
"""Most mesh references a model file may hold (a vendor arm has two per link)."""
MAX_FILENAME_LENGTH = 1000
_MESH_KEYS = {"link", "role", "filename", "scale", "xyz", "rpy", "matrix", *QUATERNION_KEYS}


def meshes_from_list(data: Any, dof: int, source: str) -> tuple[MeshReference, ...]:
    """The ``meshes`` list of a model file.

    Args:
        data: the parsed list, each entry ``{link, role, filename, scale?, pose keys?}`` (the pose
            keys of a fixed frame, lengths with units as elsewhere in the model file).
        dof: the model's number of joints (which links exist).
        source: the file, for the messages.

    Returns:
        The references, in file order.

    Raises:
        ModelFileError: not a list, too many entries, an unknown link or role, a filename that is
            not one line of text, a scale that is not three positive numbers, a bad pose.
    """
    if not isinstance(data, list):
        raise ModelFileError(source, "meshes", "expected a list of {link, role, filename, ...}")
    if len(data) > MAX_MESHES:
        raise ModelFileError(source, "meshes", f"{len(data)} entries, more than {MAX_MESHES}")
    links = mesh_links(dof)
    meshes = []
    for index, entry in enumerate(data):
        key = f"meshes[{index}]"
        entry = require_mapping(entry, source, key)
        check_keys(entry, _MESH_KEYS, {"link", "role", "filename"}, source, key)
        if entry["link"] not in links:
            raise ModelFileError(source, f"{key}.link", f"expected one of {', '.join(links)}, "
                                 f"got {str(entry['link'])[:60]!r}")
        if entry["role"] not in MESH_ROLES:
            raise ModelFileError(source, f"{key}.role", f"expected visual or collision, got "
                                 f"{str(entry['role'])[:60]!r}")
        filename = entry["filename"]
        if (not isinstance(filename, str) or not filename or len(filename) > MAX_FILENAME_LENGTH
                or not filename.isprintable()):
            raise ModelFileError(source, f"{key}.filename", "expected one line of printable "
                                 f"text of at most {MAX_FILENAME_LENGTH} characters")
        scale = entry.get("scale", [1.0, 1.0, 1.0])
        if not isinstance(scale, list) or len(scale) != 3:
            raise ModelFileError(source, f"{key}.scale", "expected three numbers")
        if not all(type(v) in (int, float) and np.isfinite(v) and v > 0 for v in scale):
            raise ModelFileError(source, f"{key}.scale", f"expected three positive numbers, got "
                                 f"{str(scale)[:80]}")
        values = tuple(float(v) for v in scale)
        pose = {k: v for k, v in entry.items() if k not in ("link", "role", "filename", "scale")}
        transform = parse_pose(pose, source, key) if pose else np.eye(4)
        meshes.append(MeshReference(entry["link"], entry["role"], filename,
                                    (values[0], values[1], values[2]), transform))
    return tuple(meshes)


def meshes_to_list(meshes: tuple[MeshReference, ...]) -> list[dict[str, Any]]:
    """The ``meshes`` list :func:`meshes_from_list` reads back (SI, full precision).

    Args:
        meshes: the references.

    Returns:
        One mapping per reference, pose as ``xyz`` and ``quaternion_wxyz`` (w x y z).
    """
    return [
        {"link": mesh.link, "role": mesh.role, "filename": mesh.filename,
         "scale": [float(v) for v in mesh.scale],
         "xyz": [float(v) for v in mesh.transform_mesh_to_link[:3, 3]],
         "quaternion_wxyz": [float(v) for v in
                             quaternion_from_rotation(mesh.transform_mesh_to_link[:3, :3])]}
        for mesh in meshes
    ]
