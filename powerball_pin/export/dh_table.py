"""The DH table: its content in SI units, built from a model and turned back into one.

Each row is one joint of eq. 4.1, ``T_{i-1,i} = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``,
optionally followed by a Hayati rotation ``Ry(beta)`` (the modified parameterisation for
nearly parallel axes; ``beta`` is 0 or absent for a plain DH model).

The file formats are one module each: ``dh_csv.py`` (CSV, the units in the column names) and
``dh_json.py`` (JSON, a ``units`` mapping). This module holds what both share: the
:class:`DHTable` type, the parameter names and units, the checks a table read from a file must
pass (:class:`DHTableError` names the file, the place and the problem), and the conversions
:func:`dh_table_from_model` / :func:`model_from_dh_table`.

Physics (optional, present only when the model has it): the joint-angle harmonic errors
``harmonic_sin`` and ``harmonic_cos`` (rad; joint j's angle gains ``s sin q + c cos q``,
:mod:`powerball_pin.model.joint_harmonics`), the compliance (rad/Nm) and the link
inertial (mass in kg, centre of mass in DH frame i in m) per joint, and the payload. A joint
without inertial data is a row of mass 0 at the origin and reads back as no inertial (the same
physics).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ExportError
from ..input_files import InputFileError, read_input_text
from ..model.robot_model import (
    DH_FLANGE_FRAME,
    ROS_FLANGE_FRAME,
    DHJoint,
    FixedFrame,
    Inertial,
    RobotModel,
)
from ..model.transforms import is_rigid_transform

FORMAT_NAME = "powerball_pin.dh_table"
FORMAT_VERSION = 2
"""Version 2 names DH frame 6 ``dh_flange`` (a frame's parent); version 1 called it ``flange``,
and its frames are read as hanging on ``dh_flange`` (meaning kept, docs/model.md, "Frames")."""
CONVENTION = (
    "standard DH (thesis eq. 4.1): T_{i-1,i} = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha) "
    "Ry(beta); "
    "beta is the optional Hayati rotation about y (0 when absent)"
)
PARAMETERS: tuple[str, ...] = (
    "theta_offset", "d", "a", "alpha", "beta", "lower", "upper", "velocity",
    "compliance", "mass", "com_x", "com_y", "com_z", "harmonic_sin", "harmonic_cos", "effort",
)
HARMONIC_PARAMETERS: tuple[str, ...] = ("harmonic_sin", "harmonic_cos")
REQUIRED_PARAMETERS: tuple[str, ...] = ("theta_offset", "d", "a", "alpha")
LIMIT_PARAMETERS: tuple[str, ...] = ("lower", "upper", "velocity")
INERTIAL_PARAMETERS: tuple[str, ...] = ("mass", "com_x", "com_y", "com_z")
COLUMN_KIND = {
    "theta_offset": "angle",
    "d": "length",
    "a": "length",
    "alpha": "angle",
    "beta": "angle",
    "lower": "angle",
    "upper": "angle",
    "velocity": "angular_velocity",
    "compliance": "compliance",
    "mass": "mass",
    "com_x": "length",
    "com_y": "length",
    "com_z": "length",
    "harmonic_sin": "angle",
    "harmonic_cos": "angle",
    "effort": "torque",
}
SI_UNITS = {
    "angle": "rad",
    "length": "m",
    "angular_velocity": "rad/s",
    "compliance": "rad/Nm",
    "mass": "kg",
    "torque": "Nm",
}
UNIT_SCALE = {
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "angular_velocity": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "compliance": {"rad/Nm": 1.0, "urad/Nm": 1e-6},
    "mass": {"kg": 1.0, "g": 1e-3},
    "torque": {"Nm": 1.0},
}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class DHTableError(ExportError):
    """A DH table file is malformed; the message names the file, the place and the problem.

    Args:
        source: the file (or ``<csv>`` / ``<json>`` for text).
        where: the place: ``line 4, column d_mm``, ``joints[2].alpha``, ``columns`` ...
        problem: what is wrong, one line.
    """

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}")


@dataclass(frozen=True)
class DHTable:
    """A DH table in SI units, the content of the CSV/JSON files.

    ``table`` is (N, 4) of (theta_offset, d, a, alpha); ``beta`` is (N,) or None;
    ``limits`` is (N, 3) of (lower, upper, velocity) or None when the file has none;
    ``compliance`` is (N,) rad/Nm or None; ``inertial`` is (N, 4) of (mass, com_x, com_y, com_z)
    or None; ``payload`` the payload or None; ``harmonics`` (N, 2) of (harmonic_sin,
    harmonic_cos), rad, or None; ``effort`` (N,) N m or None (all unknown).
    """

    model_name: str
    joint_names: tuple[str, ...]
    table: NDArray[np.float64]
    beta: NDArray[np.float64] | None = None
    limits: NDArray[np.float64] | None = None
    transform_base_to_world: NDArray[np.float64] | None = None
    frames: tuple[FixedFrame, ...] | None = None
    metadata: dict[str, Any] = field(default_factory=dict)
    compliance: NDArray[np.float64] | None = None
    inertial: NDArray[np.float64] | None = None
    payload: Inertial | None = None
    harmonics: NDArray[np.float64] | None = None
    effort: NDArray[np.float64] | None = None


def dh_table_from_model(model: RobotModel) -> DHTable:
    """The model's DH table, limits, base and frames, and beta, compliance and inertials where it
    has them.

    Args:
        model: the robot.

    Returns:
        The table in SI units; ``beta`` / ``compliance`` / ``harmonics`` are None when all zero,
        ``inertial`` when no joint has one.
    """
    beta = model.betas() if np.any(model.betas()) else None
    compliance = model.compliances() if np.any(model.compliances()) else None
    inertial = None
    if any(joint.inertial is not None for joint in model.joints):
        inertial = np.array(
            [
                [0.0, 0.0, 0.0, 0.0] if j.inertial is None else [j.inertial.mass, *j.inertial.com]
                for j in model.joints
            ],
            dtype=float,
        )
    limits = np.array([[j.lower, j.upper, j.velocity] for j in model.joints], dtype=float)
    return DHTable(
        model_name=model.name,
        joint_names=tuple(model.joint_names),
        table=model.dh_table(),
        beta=beta,
        limits=limits,
        transform_base_to_world=np.array(model.transform_base_to_world, dtype=float),
        frames=tuple(model.frames),
        compliance=compliance,
        inertial=inertial,
        payload=model.payload,
        harmonics=model.harmonics() if model.has_harmonics else None,
        effort=np.array([j.effort for j in model.joints]) if any(
            j.effort for j in model.joints) else None,
    )


# ------------------------------------------ reading (shared by the CSV and JSON readers)


def parse_float(text: Any, source: str, where: str) -> float:
    """A finite float from a table cell.

    Args:
        text: the cell (a number or its text).
        source: the file, for the message.
        where: the row and column, for the message.

    Returns:
        The value, in the unit of its column.

    Raises:
        DHTableError: not a number, a boolean, or not finite.
    """
    if isinstance(text, bool) or text is None:
        raise DHTableError(source, where, f"expected a number, got {text!r}")
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise DHTableError(source, where, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise DHTableError(source, where, f"value must be finite, got {text!r}")
    return value


def parse_matrix(values: list, source: str, where: str) -> NDArray[np.float64]:
    """A rigid 4x4 transform from 16 row-major numbers (m).

    Args:
        values: the 16 numbers.
        source: the file, for the message.
        where: the key, for the message.

    Returns:
        The (4, 4) transform.

    Raises:
        DHTableError: not 16 numbers, or not a rigid transform (to 1e-6).
    """
    if len(values) != 16:
        raise DHTableError(source, where, f"expected 16 numbers (row-major 4x4), got {len(values)}")
    matrix = np.array([parse_float(v, source, where) for v in values]).reshape(4, 4)
    if not is_rigid_transform(matrix, 1e-6):
        raise DHTableError(source, where, "not a rigid transform (R orthonormal, last row 0 0 0 1)")
    return matrix

def _check_joint_names(names: list[str], source: str) -> None:
    for i, name in enumerate(names):
        if not _IDENTIFIER.fullmatch(name):
            raise DHTableError(
                source, f"row {i + 1}, column joint", f"expected an identifier, got {name!r}"
            )
    if len(set(names)) != len(names):
        raise DHTableError(source, "column joint", "joint names must be unique")


def parse_payload(mass: Any, com: Any, source: str, where: str) -> Inertial:
    """The payload's mass (kg) and centre of mass (m, flange frame).

    Args:
        mass: the mass, kg.
        com: three numbers, m.
        source: the file, for the message.
        where: the key, for the message.

    Returns:
        The :class:`Inertial`.

    Raises:
        DHTableError: a negative mass or a com that is not three numbers.
    """
    if not isinstance(com, (list, tuple)) or len(com) != 3:
        raise DHTableError(source, where, f"payload com must be 3 numbers (m), got {com!r}")
    value = parse_float(mass, source, f"{where} mass")
    if value < 0.0:
        raise DHTableError(source, where, f"payload mass must not be negative, got {value!r} kg")
    x, y, z = (parse_float(c, source, f"{where} com") for c in com)
    return Inertial(value, (x, y, z))


def _column_group(values: dict[str, list[float]], parameters: tuple[str, ...], count: int,
                  source: str, need: str) -> NDArray[np.float64] | None:
    """The (joints, len(parameters)) columns of a group the file gives whole or not at all
    (limits, harmonics, inertials), in SI units; None when it gives none of them.

    Raises:
        DHTableError: some of the group's columns but not all (``need`` says which belong).
    """
    present = [p for p in parameters if p in values]
    if not present:
        return None
    if len(present) != len(parameters):
        missing = [p for p in parameters if p not in values]
        raise DHTableError(source, "columns", f"{need}; missing {', '.join(missing)}")
    return np.array([values[p] for p in parameters]).T.reshape(count, len(parameters))


def _table_version(metadata: dict) -> int:
    """The file's format version: JSON's ``version``, the CSV's ``# <format> version N`` line, else
    1 (a table written before versions, or by hand)."""
    version = metadata.get("version")
    for key in metadata:
        if isinstance(key, str) and key.startswith(f"{FORMAT_NAME} version "):
            version = key.rsplit(" ", 1)[-1]
    return 2 if str(version) == str(FORMAT_VERSION) else 1


def assemble_model(source: str, model_name: str, names: list[str], values: dict[str, list[float]],
              base: NDArray | None, frames: list[FixedFrame] | None, metadata: dict,
              payload: Inertial | None = None) -> DHTable:
    """A :class:`DHTable` from the parsed columns of a DH CSV or JSON file.

    Args:
        source: the file, for the messages.
        model_name: the model's name.
        names: joint names, base to flange.
        values: per parameter (``theta_offset``, ``d``, ... in SI units) one value per joint.
        base: the base transform (4x4, m) or None for the identity.
        frames: fixed frames of DH frame 6, or None; in a version-1 file (``metadata``) the
            parent ``flange`` is DH frame 6 and becomes ``dh_flange``.
        metadata: the file's metadata (kept in the table; its version decides the parent name).
        payload: the payload, or None.

    Returns:
        The table (its ``model`` is the robot).

    Raises:
        DHTableError: a missing parameter, an incomplete set of limits, a bad value.
    """
    for parameter in REQUIRED_PARAMETERS:
        if parameter not in values:
            raise DHTableError(source, "columns", f"missing {parameter} (give {parameter}_<unit>)")
    limits = _column_group(values, LIMIT_PARAMETERS, len(names), source,
                           "limits need lower, upper and velocity")
    _check_joint_names(names, source)
    table = np.array([values[p] for p in REQUIRED_PARAMETERS]).T.reshape(len(names), 4)
    if limits is not None:
        for i, (lower, upper, velocity) in enumerate(limits):
            if lower > upper:
                raise DHTableError(
                    source,
                    f"row {i + 1} ({names[i]})",
                    f"lower ({lower!r} rad) > upper ({upper!r} rad)",
                )
            if velocity <= 0:
                raise DHTableError(source, f"row {i + 1} ({names[i]}), velocity",
                                   f"must be positive, got {velocity!r} rad/s")
    beta = np.array(values["beta"]) if "beta" in values else None
    compliance = np.array(values["compliance"]) if "compliance" in values else None
    effort = np.array(values["effort"]) if "effort" in values else None
    if effort is not None and np.any(effort < 0):
        i = int(np.argmax(effort < 0))
        raise DHTableError(source, f"row {i + 1} ({names[i]}), effort",
                           f"must not be negative, got {effort[i]!r} Nm")
    harmonics = _column_group(values, HARMONIC_PARAMETERS, len(names), source,
                              "harmonics need harmonic_sin and harmonic_cos")
    inertial = _column_group(values, INERTIAL_PARAMETERS, len(names), source,
                             "inertials need mass, com_x, com_y and com_z")
    if inertial is not None:
        for i, mass in enumerate(inertial[:, 0]):
            if mass < 0:
                raise DHTableError(source, f"row {i + 1} ({names[i]}), mass",
                                   f"must not be negative, got {mass!r} kg")
    if frames is not None and _table_version(metadata) == 1:
        frames = [FixedFrame(f.name, DH_FLANGE_FRAME, f.transform_frame_to_parent)
                  if f.parent == ROS_FLANGE_FRAME else f for f in frames]
    return DHTable(
        model_name,
        tuple(names),
        table,
        beta,
        limits,
        base,
        None if frames is None else tuple(frames),
        {**metadata, "source": source},
        compliance=compliance,
        inertial=inertial,
        payload=payload,
        harmonics=harmonics,
        effort=effort,
    )


def text_and_source(path: str | Path | None, text: str | None, source: str | None,
                     default_source: str) -> tuple[str, str]:
    """The text to parse and the name errors give it: a file's contents and path, or the text
    itself.

    Args:
        path: a file to read, or None.
        text: the contents, or None (exactly one of ``path`` and ``text``).
        source: the name messages give it (default: the path, or ``default_source``).
        default_source: the name of a text given without a source.

    Returns:
        ``(text, source)``.

    Raises:
        TypeError: both or neither of ``path`` and ``text``.
        DHTableError: the file cannot be read.
    """
    if path is None or text is not None:
        if path is not None or text is None:
            raise TypeError("give exactly one of path= (a file) or text= (its contents)")
        return text, source or default_source
    name = source or str(path)
    try:
        return read_input_text(path), name  # regular files only, bounded while reading
    except InputFileError as error:
        raise DHTableError(name, "file", error.problem) from None


def _physics(dh: DHTable, template: RobotModel | None, count: int) -> tuple:
    """Per joint beta (rad), compliance (rad/Nm), harmonics (rad), inertials, effort (N m), and
    the payload: from the table, else from ``template``, else 0 / none."""
    beta = (
        dh.beta
        if dh.beta is not None
        else (template.betas() if template is not None else np.zeros(count))
    )
    compliance = (
        dh.compliance
        if dh.compliance is not None
        else (template.compliances() if template is not None else np.zeros(count))
    )
    harmonics = (
        dh.harmonics
        if dh.harmonics is not None
        else (template.harmonics() if template is not None else np.zeros((count, 2)))
    )
    if dh.inertial is not None:
        inertials = tuple(
            None
            if not np.any(row)
            else Inertial(float(row[0]), (float(row[1]), float(row[2]), float(row[3])))
            for row in dh.inertial
        )
    else:
        inertials = (
            tuple(j.inertial for j in template.joints) if template is not None else (None,) * count
        )
    effort = (
        dh.effort
        if dh.effort is not None
        else (np.array([j.effort for j in template.joints]) if template is not None
              else np.zeros(count))
    )
    payload = (
        dh.payload
        if dh.payload is not None
        else (template.payload if template is not None else None)
    )
    return beta, compliance, harmonics, inertials, effort, payload


def model_from_dh_table(dh: DHTable, template: RobotModel | None = None) -> RobotModel:
    """Build a :class:`RobotModel` from a DH table.

    Limits, base and frames missing from the table are taken from ``template``; without
    one, missing limits are an error and the base is the identity with no frames. Beta,
    compliance, harmonics, efforts, inertials and payload come from the table; where the table has
    none of a kind, from ``template`` (without one: 0 / none). A row of mass 0 at the origin is no
    inertial.

    Args:
        dh: the table (SI units).
        template: the model that supplies what the table lacks, or None.

    Returns:
        The model.

    Raises:
        DHTableError: no limits and no template, a template with another joint count, or a
            frame whose parent is unknown.
    """
    source = dh.metadata.get("source", dh.model_name)
    if template is not None and template.dof != len(dh.joint_names):
        raise DHTableError(source, "joints", f"the table has {len(dh.joint_names)} joints, "
                           f"the template model {template.dof}")
    if dh.limits is None:
        if template is None:
            raise DHTableError(
                source, "columns", "no joint limits (lower, upper, velocity) and no template model"
            )
        limits = np.array([[j.lower, j.upper, j.velocity] for j in template.joints])
    else:
        limits = dh.limits
    count = len(dh.joint_names)
    beta, compliance, harmonics, inertials, effort, payload = _physics(dh, template, count)
    joints = tuple(
        DHJoint(
            name,
            theta_offset=float(dh.table[i, 0]),
            d=float(dh.table[i, 1]),
            a=float(dh.table[i, 2]),
            alpha=float(dh.table[i, 3]),
            lower=float(limits[i][0]),
            upper=float(limits[i][1]),
            velocity=float(limits[i][2]),
            beta=float(beta[i]),
            compliance=float(compliance[i]),
            inertial=inertials[i],
            harmonic_sin=float(harmonics[i][0]),
            harmonic_cos=float(harmonics[i][1]),
            effort=float(effort[i]),
        )
        for i, name in enumerate(dh.joint_names)
    )
    if dh.transform_base_to_world is not None:
        base = dh.transform_base_to_world
    else:
        base = template.transform_base_to_world if template is not None else np.eye(4)
    frames = (
        dh.frames if dh.frames is not None else (template.frames if template is not None else ())
    )
    known = {DH_FLANGE_FRAME}
    for frame in frames:
        if frame.parent not in known:
            raise DHTableError(source, f"frame {frame.name}", f"unknown parent {frame.parent!r} "
                               f"(use {DH_FLANGE_FRAME}, DH frame 6, or a frame listed before)")
        known.add(frame.name)
    return RobotModel(
        name=dh.model_name,
        joints=joints,
        transform_base_to_world=np.array(base, float),
        frames=tuple(frames),
        payload=payload,
    )

