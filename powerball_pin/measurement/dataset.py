"""A recorded (or simulated) calibration dataset: a directory of CSV logs and JSON metadata.

Layout::

    DIR/joints.csv          joint log (see readers/project_csv.py)
    DIR/tracker.csv         tracker log, marker positions in the camera frame
    DIR/dataset.json        metadata calibration may use (marker names, rates, model, sequence)
    DIR/model_nominal.yaml  optional: the nominal model the run was planned with
    DIR/truth.json          simulated runs only: ground truth. No calibration code reads it;
                            only tests and reports do (read_truth).

``dataset.json`` keys: ``format`` ("powerball-dataset"), ``version`` (1),
``joints`` / ``tracker`` (file names), ``marker_names``, ``joint_rate_hz``,
``tracker_rate_hz``, ``model_name``, ``model_file`` (or null), ``sequence``
("joint-by-joint", "multi-joint", "static-poses", or free text), ``static_poses``
(bool: one tracker sample per pose at the joint sample's timestamp),
``tracker_frame`` ("camera"), ``units``, ``source`` (free text).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..atomic_output import write_text_atomic
from ..errors import MeasurementError
from ..input_files import InputFileError
from ..model.input_limits import InputLimitError, excerpt, read_document
from ..model.model_file import default_model, load_model
from ..model.robot_model import RobotModel
from .logs import JointLog, TrackerLog
from .readers.project_csv import read_joint_log, read_tracker_log
from .writers import write_joint_log, write_tracker_log

DATASET_FORMAT = "powerball-dataset"
DATASET_VERSION = 1
METADATA_FILE = "dataset.json"
TRUTH_FILE = "truth.json"
JOINTS_FILE = "joints.csv"
TRACKER_FILE = "tracker.csv"
MODEL_FILE = "model_nominal.yaml"
UNITS = {"time": "ns (integer)", "angle": "rad", "angular_velocity": "rad/s", "length": "m",
         "quaternion": "w x y z"}


class DatasetError(MeasurementError):
    """A dataset directory that is missing files or has malformed metadata."""


@dataclass(frozen=True)
class Dataset:
    """Logs and metadata of one run, as read from (or written to) a directory."""

    joints: JointLog
    tracker: TrackerLog
    metadata: dict[str, Any]
    path: Path | None = None

    @property
    def static_poses(self) -> bool:
        """True when the run is static poses (``dataset.json`` ``static_poses``): delay 0."""
        return bool(self.metadata.get("static_poses", False))

    def nominal_model(self) -> RobotModel:
        """The nominal model of the run.

        Returns:
            The model file named in the metadata (relative to the directory), else the embedded
            Powerball.

        Raises:
            ModelFileError: the named model file is missing or malformed.
        """
        name = self.metadata.get("model_file")
        if name and self.path is not None:
            return load_model(
                dataset_file(self.path, name, "model_file", str(self.path / METADATA_FILE))
            )
        return default_model()


@dataclass(frozen=True)
class Truth:
    """Ground truth of a simulated dataset (SI units). For tests and reports only."""

    dh_table: NDArray[np.float64]
    transform_world_to_camera: NDArray[np.float64]
    marker_offsets_in_flange: NDArray[np.float64]
    delay_s: float
    tracker_bias_m: NDArray[np.float64]
    raw: dict[str, Any] = field(default_factory=dict)

    def true_model(self, nominal: RobotModel) -> RobotModel:
        """The true robot of the simulation.

        Args:
            nominal: the nominal model (frames, limits, inertials).

        Returns:
            ``nominal`` with the true DH table.
        """
        return nominal.with_dh_table(self.dh_table)


def _read_json(path: Path) -> dict[str, Any]:
    """A JSON object from ``path``: UTF-8 (BOM allowed), strict JSON, bounded
    (:mod:`..model.input_limits`)."""
    try:
        data = read_document(path, "json")
    except InputFileError:
        if not os.path.lexists(path):
            raise DatasetError(f"{path}: missing (is {path.parent} a dataset directory?)") from None
        raise
    except InputLimitError as error:
        raise DatasetError(f"{path}: {error}") from None
    if not isinstance(data, dict):
        raise DatasetError(f"{path}: expected a JSON object")
    return data


_NUMBER = (int, float)
METADATA_TYPES: dict[str, tuple[tuple[type, ...], str]] = {
    "format": ((str,), "a string"),
    "version": ((int,), "an integer"),
    "joints": ((str,), "a file name"),
    "tracker": ((str,), "a file name"),
    "marker_names": ((list,), "a list of strings"),
    "joint_rate_hz": (_NUMBER, "a number (Hz)"),
    "tracker_rate_hz": (_NUMBER, "a number (Hz)"),
    "model_name": ((str,), "a string"),
    "model_file": ((str,), "a file name"),
    "sequence": ((str,), "a string"),
    "static_poses": ((bool,), "true or false (a JSON boolean, not a string)"),
    "tracker_frame": ((str,), "a string"),
    "units": ((dict,), "an object"),
    "source": ((str,), "a string"),
}
"""Type of every known ``dataset.json`` key (``null`` is allowed for all but ``static_poses``);
others are kept."""


def check_metadata(metadata: dict[str, Any], source: str) -> None:
    """Strict types for the known ``dataset.json`` keys (:data:`METADATA_TYPES`).

    Args:
        metadata: the parsed ``dataset.json``.
        source: the file, for messages.

    Raises:
        DatasetError: a key of the wrong type, naming the file, the key and a short excerpt of the
            value (e.g. ``"static_poses": "false"``, a string, is refused).
    """
    for key, (types, wanted) in METADATA_TYPES.items():
        if key not in metadata or (metadata[key] is None and key != "static_poses"):
            continue
        value = metadata[key]
        ok = isinstance(value, types) and (bool in types or not isinstance(value, bool))
        if ok and key == "marker_names":
            ok = all(isinstance(name, str) for name in value)
        if not ok:
            raise DatasetError(f"{source}: key {key!r} must be {wanted}, got {excerpt(value)}")
        if key.endswith("_rate_hz") and not (math.isfinite(value) and value > 0):
            raise DatasetError(
                f"{source}: key {key!r} must be a positive finite rate in Hz, got {excerpt(value)}"
            )


def check_units(metadata: dict[str, Any], source: str, angle_unit: str, length_unit: str) -> None:
    """Refuse a ``dataset.json`` whose ``units`` contradict the units the logs are read in.

    Args:
        metadata: the parsed ``dataset.json``.
        source: the file, for messages.
        angle_unit: the joint log's angle unit the caller reads with ("rad" or "deg").
        length_unit: the tracker log's length unit ("m" or "mm").

    Raises:
        DatasetError: ``units.angle`` or ``units.length`` differs (naming both and the option).
    """
    units = metadata.get("units") or {}
    for kind, given, option in (("angle", angle_unit, "--angle-unit"),
                                ("length", length_unit, "--length-unit")):
        stated = units.get(kind)
        if stated is not None and stated != given:
            raise DatasetError(
                f"{source}: units.{kind} is {excerpt(stated)} but the logs are read in {given!r}; "
                f"pass {option} {excerpt(stated)} or correct the file"
            )


def dataset_file(directory: Path, name: str, key: str, source: str) -> Path:
    """A file named by ``dataset.json``, confined to the dataset directory.

    A file given on the command line may be anywhere; one named inside ``dataset.json`` may not
    leave its directory (``"joints": "/etc/shadow"`` or ``"../x"``), so a dataset from elsewhere
    cannot make a command read, or echo lines of, files outside it.

    Args:
        directory: the dataset directory.
        name: the file name from the metadata.
        key: the metadata key, for the message.
        source: ``dataset.json``'s path, for the message.

    Returns:
        ``directory / name``.

    Raises:
        DatasetError: the name resolves (links followed) outside ``directory``.
    """
    path = directory / name
    root = directory.resolve()
    if not path.resolve().is_relative_to(root):
        raise DatasetError(
            f"{source}: key {key!r} names a file outside the dataset directory {directory}; "
            "only files inside it are read"
        )
    return path


def load_dataset(
    directory: str | os.PathLike[str], angle_unit: str = "rad", length_unit: str = "m"
) -> Dataset:
    """Read ``DIR/dataset.json`` and the logs it names (default joints.csv, tracker.csv).

    Marker names in the metadata, if given, must match the tracker log's columns.

    Args:
        directory: the dataset directory.
        angle_unit: "rad" or "deg", the unit of the joint log.
        length_unit: "m" or "mm", the unit of the tracker log.

    Returns:
        The :class:`Dataset` (logs in SI units: rad, rad/s, m, integer ns).

    Raises:
        DatasetError: not a directory, a missing or malformed ``dataset.json``, marker names that
            do not match.
        RecordingError: a malformed log, naming file, line and column.
    """
    path = Path(directory)
    if not path.is_dir():
        raise DatasetError(f"{path}: not a directory")
    metadata = _read_json(path / METADATA_FILE)
    check_metadata(metadata, str(path / METADATA_FILE))
    if metadata.get("format", DATASET_FORMAT) != DATASET_FORMAT:
        raise DatasetError(
            f"{path / METADATA_FILE}: format {metadata.get('format')!r} is not {DATASET_FORMAT!r}"
        )
    source = str(path / METADATA_FILE)
    check_units(metadata, source, angle_unit, length_unit)
    joints = read_joint_log(
        dataset_file(path, metadata.get("joints") or JOINTS_FILE, "joints", source),
        angle_unit=angle_unit,
    )
    tracker = read_tracker_log(
        dataset_file(path, metadata.get("tracker") or TRACKER_FILE, "tracker", source),
        length_unit=length_unit,
    )
    names = metadata.get("marker_names")
    if names is not None and list(names) != tracker.marker_names:
        raise DatasetError(
            f"{path / METADATA_FILE}: marker_names {excerpt(names)} do not match the tracker log's "
            f"{excerpt(tracker.marker_names)}"
        )
    return Dataset(joints, tracker, metadata, path)


def write_dataset(
    directory: str | os.PathLike[str],
    dataset: Dataset,
    model: RobotModel | None = None,
    truth: dict[str, Any] | None = None,
    comment: str | None = None,
) -> Path:
    """Write the logs and ``dataset.json`` (plus ``model_nominal.yaml`` with ``model``,
    ``truth.json`` with ``truth``), each file atomically.

    Args:
        directory: the dataset directory (created if missing).
        dataset: the logs and extra metadata.
        model: the nominal model the run was planned with, or None.
        truth: ground truth of a simulation (JSON types), or None.
        comment: a comment line for the CSV headers, or None.

    Returns:
        The directory.

    Raises:
        OSError: a file cannot be written.
    """
    from ..model.model_file import save_model

    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    metadata = {"format": DATASET_FORMAT, "version": DATASET_VERSION, "joints": JOINTS_FILE,
                "tracker": TRACKER_FILE, "marker_names": dataset.tracker.marker_names,
                "tracker_frame": "camera", "units": UNITS, **dataset.metadata}
    metadata["joints"], metadata["tracker"] = JOINTS_FILE, TRACKER_FILE
    write_joint_log(path / JOINTS_FILE, dataset.joints, comment=comment)
    write_tracker_log(path / TRACKER_FILE, dataset.tracker, comment=comment)
    if model is not None:
        save_model(model, path / MODEL_FILE, header="nominal model the run was planned with")
        metadata["model_file"] = MODEL_FILE
        metadata.setdefault("model_name", model.name)
    write_text_atomic(path / METADATA_FILE, json.dumps(metadata, indent=2, allow_nan=False) + "\n")
    if truth is not None:
        write_text_atomic(path / TRUTH_FILE, json.dumps(truth, indent=2, allow_nan=False) + "\n")
    return path


def read_truth(directory: str | os.PathLike[str]) -> Truth:
    """Ground truth of a simulated dataset (``truth.json``); tests and reports only.

    Args:
        directory: the dataset directory.

    Returns:
        The :class:`Truth` (SI units).

    Raises:
        DatasetError: a missing file or key, or arrays of the wrong shape.
    """
    path = Path(directory) / TRUTH_FILE
    raw = _read_json(path)
    try:
        truth = Truth(
            dh_table=np.array(raw["dh_table"], dtype=float),
            transform_world_to_camera=np.array(raw["transform_world_to_camera"], dtype=float),
            marker_offsets_in_flange=np.array(raw["marker_offsets_in_flange"], dtype=float),
            delay_s=float(raw["delay_s"]),
            tracker_bias_m=np.array(raw.get("tracker_bias_m", [0.0, 0.0, 0.0]), dtype=float),
            raw=raw,
        )
    except KeyError as error:
        raise DatasetError(f"{path}: missing key {error.args[0]!r}") from None
    if truth.dh_table.shape != (6, 4) or truth.transform_world_to_camera.shape != (4, 4):
        raise DatasetError(f"{path}: dh_table must be 6x4 and transform_world_to_camera 4x4")
    return truth
