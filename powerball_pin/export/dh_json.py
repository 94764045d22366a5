"""DH table as JSON: written from a model (or a :class:`DHTable`) and read back.

The same content as the CSV (``dh_csv.py``): a ``joints`` list with one mapping per joint
(``name``, ``theta_offset``, ``d``, ``a``, ``alpha`` and optionally ``beta``, ``lower``,
``upper``, ``velocity``, ``compliance``, ``mass``, ``com_x``, ``com_y``, ``com_z``,
``harmonic_sin``, ``harmonic_cos``, ``effort`` (N m)), a ``units``
mapping (SI when written; ``deg``, ``mm``, ``deg/s`` ... are accepted on read and converted),
``transform_base_to_world`` and ``frames`` as nested 4x4 lists, and a ``payload`` mapping. The
table itself and its checks are in ``dh_table.py``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic_output import write_text_atomic
from ..model.input_limits import InputLimitError, load_json
from ..model.robot_model import DH_FLANGE_FRAME, FixedFrame, RobotModel
from .dh_table import (
    COLUMN_KIND,
    CONVENTION,
    FORMAT_NAME,
    FORMAT_VERSION,
    INERTIAL_PARAMETERS,
    LIMIT_PARAMETERS,
    PARAMETERS,
    REQUIRED_PARAMETERS,
    SI_UNITS,
    UNIT_SCALE,
    DHTable,
    DHTableError,
    assemble_model,
    dh_table_from_model,
    model_from_dh_table,
    parse_float,
    parse_matrix,
    parse_payload,
    text_and_source,
)


def dh_json_text(model: RobotModel | DHTable) -> str:
    """JSON text of the DH table (SI units declared in ``units``).

    Args:
        model: the robot, or a :class:`DHTable` already made from one.

    Returns:
        The JSON text, indented, ending in a newline.
    """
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
        if dh.harmonics is not None:
            entry["harmonic_sin"], entry["harmonic_cos"] = (float(v) for v in dh.harmonics[i])
        if dh.effort is not None:
            entry["effort"] = float(dh.effort[i])
        joints.append(entry)
    data: dict[str, Any] = {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "model": dh.model_name,
        "convention": CONVENTION,
        "units": {name: SI_UNITS[COLUMN_KIND[name]] for name in PARAMETERS},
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



def write_dh_json(model: RobotModel, path: str | Path) -> Path:
    """Write :func:`dh_json_text` of ``model`` to ``path`` atomically (temporary name, then rename).

    Args:
        model: the robot.
        path: the file to write (replaced if it exists).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the file cannot be written.
    """
    path = Path(path)
    write_text_atomic(path, dh_json_text(model))
    return path



def read_dh_json(
    path: str | Path | None = None, *, text: str | None = None, source: str | None = None
) -> DHTable:
    """Parse a DH JSON from a file or from its contents; give exactly one of them.

    Args:
        path: the file to read (or None with ``text``).
        text: the file's contents instead of a path.
        source: the name error messages give the input (default: the path, or ``<json>``).

    Returns:
        The table in SI units (the file's ``units`` converted), its metadata.

    Raises:
        TypeError: both or neither of ``path`` and ``text``.
        DHTableError: unreadable file, invalid JSON or bad content (the message names the key).
    """
    text, source = text_and_source(path, text, source, "<json>")
    try:
        data = load_json(text)  # depth and size limits, no NaN / Infinity
    except InputLimitError as error:
        raise DHTableError(source, error.where, f"not valid JSON: {error.problem}") from None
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
            kind = COLUMN_KIND[parameter]
            unit = units.get(parameter, SI_UNITS[kind])
            if unit not in UNIT_SCALE[kind]:
                raise DHTableError(
                    source,
                    f"units.{parameter}",
                    f"unknown {kind} unit {unit!r} (use {', '.join(UNIT_SCALE[kind])})",
                )
            value = (
                parse_float(entry[parameter], source, f"{where}.{parameter}")
                * UNIT_SCALE[kind][unit]
            )
            values.setdefault(parameter, []).append(value)
    base = None
    if data.get("transform_base_to_world") is not None:
        base = parse_matrix(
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
            matrix = parse_matrix(
                list(np.ravel(np.asarray(entry["transform_frame_to_parent"], dtype=object))),
                source,
                f"{where}.transform_frame_to_parent",
            )
            frames.append(
                FixedFrame(str(entry["name"]), str(entry.get("parent", DH_FLANGE_FRAME)), matrix)
            )
    payload = None
    if data.get("payload") is not None:
        entry = data["payload"]
        if not isinstance(entry, dict) or "mass" not in entry:
            raise DHTableError(source, "payload", "expected a mapping with mass (kg) and com (m)")
        payload = parse_payload(entry["mass"], entry.get("com", [0, 0, 0]), source, "payload")
    meta = {k: v for k, v in data.items() if k in ("format", "version", "convention")}
    return assemble_model(
        source, str(data.get("model", "dh_model")), names, values, base, frames, meta, payload
    )



def model_from_dh_json(path: str | Path | None = None, template: RobotModel | None = None, *,
                       text: str | None = None) -> RobotModel:
    """Read a DH JSON back to a model (see :func:`~.dh_table.model_from_dh_table`).

    Args:
        path: the file to read (or None with ``text``).
        template: the model that supplies what the table lacks (limits, base, frames, physics).
        text: the file's contents instead of a path.

    Returns:
        The model.

    Raises:
        TypeError: both or neither of ``path`` and ``text``.
        DHTableError: bad content, or no limits and no template.
    """
    return model_from_dh_table(read_dh_json(path, text=text), template)
