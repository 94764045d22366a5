"""DH table as CSV and JSON, written from a model and read back to a model.

Each row is one joint of eq. 4.1, ``T_{i-1,i} = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha)``,
optionally followed by a Hayati rotation ``Ry(beta)`` (the modified parameterisation for
nearly parallel axes; ``beta`` is 0 or absent for a plain DH model).

CSV: ``#`` comment lines carry the metadata (model name, convention, units, base
transform, fixed frames), then one header row whose column names carry the unit
(``theta_offset_rad``, ``d_m``, ``velocity_rad_per_s``; ``_deg``, ``_mm``, ``_deg_per_s``
are accepted on read and converted to SI), then one row per joint. Numbers are written
with ``repr`` so a written table reads back bit for bit. JSON carries the same content
with a ``units`` mapping.

Physics (optional, written only when the model has it): ``compliance_rad_per_Nm`` and the
link inertial ``mass_kg, com_x_m, com_y_m, com_z_m`` (centre of mass in DH frame i) per
joint, and the payload as a ``# payload: mass_kg=M com_m=X Y Z`` comment (JSON: the same
keys per joint and a ``payload`` mapping). A joint without inertial data is written as
mass 0 at the origin and read back as no inertial (the same physics).
"""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..atomic_output import write_text_atomic
from ..errors import ExportError
from ..model.robot_model import FLANGE_FRAME, DHJoint, FixedFrame, Inertial, RobotModel
from ..model.transforms import is_rigid_transform
from .text_safety import one_line

FORMAT_NAME = "powerball_pin.dh_table"
FORMAT_VERSION = 1
CONVENTION = (
    "standard DH (thesis eq. 4.1): T_{i-1,i} = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha) "
    "Ry(beta); "
    "beta is the optional Hayati rotation about y (0 when absent)"
)
PARAMETERS: tuple[str, ...] = (
    "theta_offset", "d", "a", "alpha", "beta", "lower", "upper", "velocity",
    "compliance", "mass", "com_x", "com_y", "com_z",
)
REQUIRED_PARAMETERS: tuple[str, ...] = ("theta_offset", "d", "a", "alpha")
LIMIT_PARAMETERS: tuple[str, ...] = ("lower", "upper", "velocity")
INERTIAL_PARAMETERS: tuple[str, ...] = ("mass", "com_x", "com_y", "com_z")
_KIND = {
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
}
SI_UNITS = {
    "angle": "rad",
    "length": "m",
    "angular_velocity": "rad/s",
    "compliance": "rad/Nm",
    "mass": "kg",
}
_UNIT_SCALE = {
    "angle": {"rad": 1.0, "deg": math.pi / 180.0},
    "length": {"m": 1.0, "mm": 1e-3, "cm": 1e-2},
    "angular_velocity": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "compliance": {"rad/Nm": 1.0, "urad/Nm": 1e-6},
    "mass": {"kg": 1.0, "g": 1e-3},
}
_COLUMN_UNIT = {
    "rad": "rad",
    "deg": "deg",
    "m": "m",
    "mm": "mm",
    "cm": "cm",
    "rad_per_s": "rad/s",
    "deg_per_s": "deg/s",
    "rad_per_Nm": "rad/Nm",
    "urad_per_Nm": "urad/Nm",
    "kg": "kg",
    "g": "g",
}
_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


class DHTableError(ExportError):
    """A DH table file is malformed; the message names the file, the place and the problem."""

    def __init__(self, source: str, where: str, problem: str) -> None:
        self.source, self.where, self.problem = source, where, problem
        super().__init__(f"{source}: {where}: {problem}")


@dataclass(frozen=True)
class DHTable:
    """A DH table in SI units, the content of the CSV/JSON files.

    ``table`` is (N, 4) of (theta_offset, d, a, alpha); ``beta`` is (N,) or None;
    ``limits`` is (N, 3) of (lower, upper, velocity) or None when the file has none;
    ``compliance`` is (N,) rad/Nm or None; ``inertial`` is (N, 4) of (mass, com_x, com_y, com_z)
    or None; ``payload`` the payload or None.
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


def dh_table_from_model(model: RobotModel) -> DHTable:
    """The model's DH table, limits, base and frames, and beta, compliance and inertials where it
    has them."""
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
    )


def _num(value: float) -> str:
    return repr(float(value))


def _column_names(has_beta: bool, has_limits: bool, has_compliance: bool = False,
                  has_inertial: bool = False) -> list[str]:
    columns = ["joint", "theta_offset_rad", "d_m", "a_m", "alpha_rad"]
    if has_beta:
        columns.append("beta_rad")
    if has_limits:
        columns += ["lower_rad", "upper_rad", "velocity_rad_per_s"]
    if has_compliance:
        columns.append("compliance_rad_per_Nm")
    if has_inertial:
        columns += ["mass_kg", "com_x_m", "com_y_m", "com_z_m"]
    return columns


def dh_csv_text(model: RobotModel | DHTable) -> str:
    """CSV text of the DH table (SI units, full double precision)."""
    dh = model if isinstance(model, DHTable) else dh_table_from_model(model)
    lines = [
        f"# {FORMAT_NAME} version {FORMAT_VERSION}",
        f"# model: {one_line(dh.model_name)}",
        f"# convention: {CONVENTION}",
        "# units: theta_offset, alpha, beta, lower, upper in rad; d, a in m; velocity in rad/s "
        "(column names carry the unit)",
    ]
    if dh.transform_base_to_world is not None:
        lines.append("# transform_base_to_world (row-major 4x4, m): "
                     + " ".join(_num(v) for v in np.ravel(dh.transform_base_to_world)))
    for frame in dh.frames or ():
        lines.append(f"# frame: {frame.name} parent={frame.parent} transform_frame_to_parent="
                     + " ".join(_num(v) for v in np.ravel(frame.transform_frame_to_parent)))
    if dh.payload is not None:
        lines.append(
            f"# payload: mass_kg={_num(dh.payload.mass)} com_m="
            + " ".join(_num(v) for v in dh.payload.com)
        )
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(
        _column_names(
            dh.beta is not None,
            dh.limits is not None,
            dh.compliance is not None,
            dh.inertial is not None,
        )
    )
    for i, name in enumerate(dh.joint_names):
        row = [name, *(_num(v) for v in dh.table[i])]
        if dh.beta is not None:
            row.append(_num(dh.beta[i]))
        if dh.limits is not None:
            row += [_num(v) for v in dh.limits[i]]
        if dh.compliance is not None:
            row.append(_num(dh.compliance[i]))
        if dh.inertial is not None:
            row += [_num(v) for v in dh.inertial[i]]
        writer.writerow(row)
    return "\n".join(lines) + "\n" + buffer.getvalue()


def dh_json_text(model: RobotModel | DHTable) -> str:
    """JSON text of the DH table (SI units declared in ``units``)."""
    dh = model if isinstance(model, DHTable) else dh_table_from_model(model)
    joints = []
    for i, name in enumerate(dh.joint_names):
        entry: dict[str, Any] = {"name": name}
        entry.update(
            {key: float(v) for key, v in zip(REQUIRED_PARAMETERS, dh.table[i], strict=True)}
        )
        if dh.beta is not None:
            entry["beta"] = float(dh.beta[i])
        if dh.limits is not None:
            entry.update(
                {key: float(v) for key, v in zip(LIMIT_PARAMETERS, dh.limits[i], strict=True)}
            )
        if dh.compliance is not None:
            entry["compliance"] = float(dh.compliance[i])
        if dh.inertial is not None:
            entry.update(
                {key: float(v) for key, v in zip(INERTIAL_PARAMETERS, dh.inertial[i], strict=True)}
            )
        joints.append(entry)
    data: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "model": dh.model_name,
        "convention": CONVENTION,
        "units": {name: SI_UNITS[_KIND[name]] for name in PARAMETERS},
        "joints": joints,
    }
    if dh.transform_base_to_world is not None:
        data["transform_base_to_world"] = np.asarray(dh.transform_base_to_world, float).tolist()
    if dh.frames is not None:
        data["frames"] = [
            {"name": f.name, "parent": f.parent,
             "transform_frame_to_parent": np.asarray(f.transform_frame_to_parent, float).tolist()}
            for f in dh.frames
        ]
    if dh.payload is not None:
        data["payload"] = {
            "mass": float(dh.payload.mass),
            "com": [float(v) for v in dh.payload.com],
        }
    return json.dumps(data, indent=2) + "\n"


def write_dh_csv(model: RobotModel, path: str | Path) -> Path:
    path = Path(path)
    write_text_atomic(path, dh_csv_text(model))
    return path


def write_dh_json(model: RobotModel, path: str | Path) -> Path:
    path = Path(path)
    write_text_atomic(path, dh_json_text(model))
    return path


# ---------------------------------------------------------------- reading


def _float(text: Any, source: str, where: str) -> float:
    if isinstance(text, bool) or text is None:
        raise DHTableError(source, where, f"expected a number, got {text!r}")
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise DHTableError(source, where, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise DHTableError(source, where, f"value must be finite, got {text!r}")
    return value


def _matrix(values: list, source: str, where: str) -> NDArray[np.float64]:
    if len(values) != 16:
        raise DHTableError(source, where, f"expected 16 numbers (row-major 4x4), got {len(values)}")
    matrix = np.array([_float(v, source, where) for v in values]).reshape(4, 4)
    if not is_rigid_transform(matrix, 1e-6):
        raise DHTableError(source, where, "not a rigid transform (R orthonormal, last row 0 0 0 1)")
    return matrix


def _parse_column(name: str, source: str) -> tuple[str, float]:
    """``d_mm`` -> ("d", 1e-3); the unit suffix is required."""
    name = name.strip()
    if name in _KIND:
        unit = SI_UNITS[_KIND[name]].replace("/", "_per_")
        raise DHTableError(
            source, f"column {name!r}", f"has no unit; name it {name}_{unit} (or another unit)"
        )
    for parameter in sorted(_KIND, key=len, reverse=True):
        if name.startswith(parameter + "_"):
            suffix = name[len(parameter) + 1:]
            kind = _KIND[parameter]
            column_unit = _COLUMN_UNIT.get(suffix)
            if column_unit is None or column_unit not in _UNIT_SCALE[kind]:
                allowed = ", ".join(
                    f"{parameter}_{u.replace('/', '_per_')}" for u in _UNIT_SCALE[kind]
                )
                raise DHTableError(
                    source, f"column {name!r}", f"unknown unit {suffix!r} (use {allowed})"
                )
            return parameter, _UNIT_SCALE[kind][column_unit]
    raise DHTableError(source, f"column {name!r}", "unknown column (expected joint, " +
                       ", ".join(f"{p}_<unit>" for p in PARAMETERS) + ")")


def _check_joint_names(names: list[str], source: str) -> None:
    for i, name in enumerate(names):
        if not _IDENTIFIER.fullmatch(name):
            raise DHTableError(
                source, f"row {i + 1}, column joint", f"expected an identifier, got {name!r}"
            )
    if len(set(names)) != len(names):
        raise DHTableError(source, "column joint", "joint names must be unique")


def _payload(mass: Any, com: Any, source: str, where: str) -> Inertial:
    if not isinstance(com, (list, tuple)) or len(com) != 3:
        raise DHTableError(source, where, f"payload com must be 3 numbers (m), got {com!r}")
    value = _float(mass, source, f"{where} mass")
    if value < 0.0:
        raise DHTableError(source, where, f"payload mass must not be negative, got {value!r} kg")
    x, y, z = (_float(c, source, f"{where} com") for c in com)
    return Inertial(value, (x, y, z))


def _assemble(source: str, model_name: str, names: list[str], values: dict[str, list[float]],
              base: NDArray | None, frames: list[FixedFrame] | None, metadata: dict,
              payload: Inertial | None = None) -> DHTable:
    for parameter in REQUIRED_PARAMETERS:
        if parameter not in values:
            raise DHTableError(source, "columns", f"missing {parameter} (give {parameter}_<unit>)")
    present = [p for p in LIMIT_PARAMETERS if p in values]
    if present and len(present) != 3:
        missing = [p for p in LIMIT_PARAMETERS if p not in values]
        raise DHTableError(
            source,
            "columns",
            f"limits need lower, upper and velocity; missing {', '.join(missing)}",
        )
    _check_joint_names(names, source)
    table = np.array([values[p] for p in REQUIRED_PARAMETERS]).T.reshape(len(names), 4)
    limits = (
        np.array([values[p] for p in LIMIT_PARAMETERS]).T.reshape(len(names), 3)
        if present
        else None
    )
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
    present = [p for p in INERTIAL_PARAMETERS if p in values]
    if present and len(present) != 4:
        missing = [p for p in INERTIAL_PARAMETERS if p not in values]
        raise DHTableError(
            source,
            "columns",
            f"inertials need mass, com_x, com_y and com_z; missing {', '.join(missing)}",
        )
    inertial = (
        np.array([values[p] for p in INERTIAL_PARAMETERS]).T.reshape(len(names), 4)
        if present
        else None
    )
    if inertial is not None:
        for i, mass in enumerate(inertial[:, 0]):
            if mass < 0:
                raise DHTableError(
                    source,
                    f"row {i + 1} ({names[i]}), mass",
                    f"must not be negative, got {mass!r} kg",
                )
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
    )


def _text_and_source(path: str | Path | None, text: str | None, source: str | None,
                     default_source: str) -> tuple[str, str]:
    """The text to parse and the name errors give it: a file's contents and path, or the text
    itself."""
    if path is None or text is not None:
        if path is not None or text is None:
            raise TypeError("give exactly one of path= (a file) or text= (its contents)")
        return text, source or default_source
    name = source or str(path)
    try:
        return Path(path).read_text(), name
    except OSError as error:
        raise DHTableError(name, "file", f"cannot be read ({error.strerror})") from None


def read_dh_csv(
    path: str | Path | None = None, *, text: str | None = None, source: str | None = None
) -> DHTable:
    """Parse a DH CSV from a file (``path``) or from its contents (``text=``); exactly one of them.

    ``source`` names the input in error messages (default: the path, or ``<csv>``).
    TypeError if both or neither are given; :class:`DHTableError` for bad content.
    """
    text, source = _text_and_source(path, text, source, "<csv>")
    comments: list[tuple[int, str]] = []
    data_lines: list[tuple[int, str]] = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped:
            continue
        (comments if stripped.startswith("#") else data_lines).append((number, stripped))
    if not data_lines:
        raise DHTableError(source, "file", "has no header row and no joint rows")
    model_name, base, frames, payload = "dh_model", None, None, None
    metadata: dict[str, Any] = {}
    for number, line in comments:
        body = line.lstrip("#").strip()
        key, _, value = body.partition(":")
        key, value = key.strip(), value.strip()
        where = f"line {number}"
        if key == "model":
            model_name = value or model_name
        elif key.startswith("transform_base_to_world"):
            base = _matrix(value.split(), source, f"{where} (transform_base_to_world)")
        elif key == "frame":
            match = re.fullmatch(r"(\S+)\s+parent=(\S+)\s+transform_frame_to_parent=(.*)", value)
            if match is None:
                raise DHTableError(
                    source,
                    where,
                    "expected 'frame: NAME parent=PARENT transform_frame_to_parent=16 numbers'",
                )
            frames = frames or []
            frames.append(
                FixedFrame(
                    match[1],
                    match[2],
                    _matrix(match[3].split(), source, f"{where} (frame {match[1]})"),
                )
            )
        elif key == "payload":
            match = re.fullmatch(r"mass_kg=(\S+)\s+com_m=(.*)", value)
            if match is None:
                raise DHTableError(source, where, "expected 'payload: mass_kg=M com_m=X Y Z'")
            payload = _payload(match[1], match[2].split(), source, where)
        elif key:
            metadata[key] = value
    rows = list(csv.reader([line for _, line in data_lines]))
    header, body_rows = rows[0], rows[1:]
    if not header or header[0].strip() != "joint":
        raise DHTableError(
            source, f"line {data_lines[0][0]}", "the header row must start with the column 'joint'"
        )
    columns = [_parse_column(name, source) for name in header[1:]]
    seen = [parameter for parameter, _ in columns]
    for parameter in set(seen):
        if seen.count(parameter) > 1:
            raise DHTableError(source, "header", f"{parameter} appears in more than one column")
    if not body_rows:
        raise DHTableError(source, "file", "has a header but no joint rows")
    names: list[str] = []
    values: dict[str, list[float]] = {parameter: [] for parameter in seen}
    for index, row in enumerate(body_rows):
        line_number = data_lines[index + 1][0]
        if len(row) != len(header):
            raise DHTableError(
                source, f"line {line_number}", f"expected {len(header)} columns, got {len(row)}"
            )
        names.append(row[0].strip())
        for (parameter, scale), cell, column in zip(columns, row[1:], header[1:], strict=True):
            values[parameter].append(
                _float(cell, source, f"line {line_number}, column {column.strip()}") * scale
            )
    return _assemble(source, model_name, names, values, base, frames, metadata, payload)


def read_dh_json(
    path: str | Path | None = None, *, text: str | None = None, source: str | None = None
) -> DHTable:
    """Parse a DH JSON from a file (``path``) or from its contents (``text=``); exactly one of them.

    ``source`` names the input in error messages (default: the path, or ``<json>``).
    TypeError if both or neither are given; :class:`DHTableError` for bad content.
    """
    text, source = _text_and_source(path, text, source, "<json>")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise DHTableError(
            source, f"line {error.lineno}", f"not valid JSON ({error.msg})"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("joints"), list) or not data["joints"]:
        raise DHTableError(source, "joints", "expected a non-empty list of joints")
    units = data.get("units", {})
    if not isinstance(units, dict):
        raise DHTableError(source, "units", "expected a mapping of parameter to unit")
    names: list[str] = []
    values: dict[str, list[float]] = {}
    keys = [p for p in PARAMETERS if p in data["joints"][0]]
    for index, entry in enumerate(data["joints"]):
        where = f"joints[{index}]"
        if not isinstance(entry, dict):
            raise DHTableError(source, where, "expected a mapping")
        unknown = set(entry) - set(PARAMETERS) - {"name"}
        if unknown:
            raise DHTableError(source, where, f"unknown keys {sorted(unknown)}")
        if [p for p in PARAMETERS if p in entry] != keys:
            raise DHTableError(
                source, where, f"every joint must give the same parameters ({', '.join(keys)})"
            )
        names.append(str(entry.get("name", f"joint_{index + 1}")))
        for parameter in keys:
            kind = _KIND[parameter]
            unit = units.get(parameter, SI_UNITS[kind])
            if unit not in _UNIT_SCALE[kind]:
                raise DHTableError(
                    source,
                    f"units.{parameter}",
                    f"unknown {kind} unit {unit!r} (use {', '.join(_UNIT_SCALE[kind])})",
                )
            value = (
                _float(entry[parameter], source, f"{where}.{parameter}") * _UNIT_SCALE[kind][unit]
            )
            values.setdefault(parameter, []).append(value)
    base = None
    if data.get("transform_base_to_world") is not None:
        base = _matrix(
            list(np.ravel(np.asarray(data["transform_base_to_world"], dtype=object))),
            source,
            "transform_base_to_world",
        )
    frames = None
    if data.get("frames") is not None:
        frames = []
        for index, entry in enumerate(data["frames"]):
            where = f"frames[{index}]"
            if not isinstance(entry, dict) or not {"name", "transform_frame_to_parent"} <= set(
                entry
            ):
                raise DHTableError(
                    source, where, "expected name, parent and transform_frame_to_parent"
                )
            matrix = _matrix(
                list(np.ravel(np.asarray(entry["transform_frame_to_parent"], dtype=object))),
                source,
                f"{where}.transform_frame_to_parent",
            )
            frames.append(
                FixedFrame(str(entry["name"]), str(entry.get("parent", FLANGE_FRAME)), matrix)
            )
    payload = None
    if data.get("payload") is not None:
        entry = data["payload"]
        if not isinstance(entry, dict) or "mass" not in entry:
            raise DHTableError(source, "payload", "expected a mapping with mass (kg) and com (m)")
        payload = _payload(entry["mass"], entry.get("com", [0, 0, 0]), source, "payload")
    meta = {k: v for k, v in data.items() if k in ("format", "version", "convention")}
    return _assemble(
        source, str(data.get("model", "dh_model")), names, values, base, frames, meta, payload
    )


def model_from_dh_table(dh: DHTable, template: RobotModel | None = None) -> RobotModel:
    """Build a :class:`RobotModel` from a DH table.

    Limits, base and frames missing from the table are taken from ``template``; without
    one, missing limits are an error and the base is the identity with no frames. Beta,
    compliance, inertials and payload come from the table; where the table has none of a
    kind, from ``template`` (without one: 0 / none). A row of mass 0 at the origin is no inertial.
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
    payload = (
        dh.payload
        if dh.payload is not None
        else (template.payload if template is not None else None)
    )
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
    known = {FLANGE_FRAME}
    for frame in frames:
        if frame.parent not in known:
            raise DHTableError(source, f"frame {frame.name}", f"unknown parent {frame.parent!r}")
        known.add(frame.name)
    return RobotModel(
        name=dh.model_name,
        joints=joints,
        transform_base_to_world=np.array(base, float),
        frames=tuple(frames),
        payload=payload,
    )


def model_from_dh_csv(path: str | Path | None = None, template: RobotModel | None = None, *,
                      text: str | None = None) -> RobotModel:
    """Read a DH CSV (a file, or ``text=`` its contents) back to a model (see
    :func:`model_from_dh_table`)."""
    return model_from_dh_table(read_dh_csv(path, text=text), template)


def model_from_dh_json(path: str | Path | None = None, template: RobotModel | None = None, *,
                       text: str | None = None) -> RobotModel:
    """Read a DH JSON (a file, or ``text=`` its contents) back to a model (see
    :func:`model_from_dh_table`)."""
    return model_from_dh_table(read_dh_json(path, text=text), template)
