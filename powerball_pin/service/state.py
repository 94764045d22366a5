"""The model a service holds: an immutable snapshot, swapped whole when the model file changes.

A :class:`ModelSnapshot` bundles everything derived from one model (the
:class:`~powerball_pin.model.robot_model.RobotModel`, its Pinocchio
:class:`~powerball_pin.model.kinematics.Kinematics`, its
:class:`~powerball_pin.ik.IKSolver`, the YAML / JSON / URDF texts, a revision number and the
SHA-256 of the file's bytes). :class:`ModelHolder` keeps the current one; a request takes
``holder.current`` once and uses only that snapshot, and :meth:`ModelHolder.reload` builds the
new snapshot completely before one attribute assignment publishes it. So a request sees the old
model or the new one, never a mix (``--watch``). A file that does not load (a calibration still
writing it, a typo) leaves the old model in place and the reason is reported.

Kinematics and IK solvers keep working buffers, so each is used by one thread: the snapshot's own
by the event loop (single poses), those of :func:`worker_snapshot` by the worker thread (batches,
the page; :mod:`.app`).
"""

from __future__ import annotations

import hashlib
import json
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..ik import IKSolver
from ..model.kinematics import Kinematics
from ..model.model_file import load_model, model_to_dict, model_to_yaml
from ..model.robot_model import RobotModel


@dataclass
class ModelSnapshot:
    """One model and everything the service derives from it (never mutated once published).

    Attributes:
        model: the robot model (SI units).
        revision: 1 for the model the service started with, +1 per reload.
        source: the model file, or ``"<embedded ...>"``.
        sha256: hex digest of the file's bytes (of the YAML text for the embedded model).
        kinematics: Pinocchio FK / Jacobians of ``model``.
        solver: the IK solver of ``model``.
        model_yaml: the model file text as :func:`~powerball_pin.model.model_file.save_model`
            writes it.
        model_json: :func:`~powerball_pin.model.model_file.model_to_dict` as JSON text.
        urdf: the generated URDF, fixed frames (tools, markers) included.
    """

    model: RobotModel
    revision: int
    source: str
    sha256: str
    kinematics: Kinematics
    solver: IKSolver
    model_yaml: str
    model_json: str
    urdf: str
    views: dict[str, Any] = field(default_factory=dict)
    """Lazily built browser-view helpers (:mod:`.page`), keyed by name; worker thread only."""


def build_snapshot(model: RobotModel, revision: int, source: str,
                   sha256: str | None = None) -> ModelSnapshot:
    """Derive everything the service needs from ``model``.

    Args:
        model: the robot model.
        revision: its revision number.
        source: where it came from (for ``/v1/info``).
        sha256: digest of the file bytes (None: of the YAML text).

    Returns:
        The snapshot.
    """
    kinematics = Kinematics(model)
    model_yaml = model_to_yaml(model)
    digest = sha256 or hashlib.sha256(model_yaml.encode()).hexdigest()
    return ModelSnapshot(
        model=model, revision=revision, source=source, sha256=digest, kinematics=kinematics,
        solver=IKSolver(model), model_yaml=model_yaml,
        model_json=json.dumps(model_to_dict(model), indent=1), urdf=kinematics.full_urdf)


def worker_snapshot(snapshot: ModelSnapshot) -> ModelSnapshot:
    """The snapshot with Kinematics and IK solver of its own for the worker thread (built on first
    use, on that thread), sharing everything else (the texts, the page's views).

    Args:
        snapshot: the published snapshot (its Kinematics and solver serve the event loop).

    Returns:
        The worker's copy.
    """
    from dataclasses import replace

    worker = snapshot.views.get("worker")
    if worker is None:
        worker = snapshot.views["worker"] = replace(
            snapshot, kinematics=Kinematics(snapshot.model), solver=IKSolver(snapshot.model))
    return worker


def warm_up(snapshot: ModelSnapshot) -> None:
    """Load the compiled IK kernels and run each path once, so the first request is not the one
    that pays Numba's compilation or cache load (seconds; a service is a long-lived process, the
    case :mod:`powerball_pin.ik.kernel_choice` compiles for).

    Args:
        snapshot: the model.
    """
    import numpy as np

    from ..ik import use_compiled_kernel

    use_compiled_kernel(True)
    lower, upper = snapshot.model.joint_limits()
    q = np.clip(0.5 * (lower + upper) + 0.3, lower, upper)
    target = snapshot.kinematics.transform_frame_to_world(q)
    snapshot.solver.solve(target, previous=q)
    snapshot.solver.solve_batch(np.array([target, target]))


def _file_signature(path: Path) -> tuple[int, int, int] | None:
    try:
        status = path.stat()
    except OSError:
        return None
    return (status.st_mtime_ns, status.st_size, status.st_ino)


class ModelHolder:
    """The current :class:`ModelSnapshot` of a service, and its reload from the model file.

    Args:
        path: the model file (None: the embedded nominal Powerball).

    Raises:
        ModelFileError: the file does not load at start (the service does not start).
    """

    def __init__(self, path: str | Path | None = None) -> None:
        self.path = None if path is None else Path(path)
        self._lock = threading.Lock()
        self._signature = None if self.path is None else _file_signature(self.path)
        self.last_error: str | None = None
        self.current = self._load(1)

    def _load(self, revision: int) -> ModelSnapshot:
        if self.path is None:
            return build_snapshot(load_model(None), revision, "<embedded powerball_lwa4p.yaml>")
        data = self.path.read_bytes()
        model = load_model(self.path)
        return build_snapshot(model, revision, str(self.path), hashlib.sha256(data).hexdigest())

    def changed(self) -> bool:
        """Whether the file's modification time, size or inode differ from the last load.

        Returns:
            True when a reload is due (False for the embedded model).
        """
        return self.path is not None and _file_signature(self.path) != self._signature

    def reload(self) -> bool:
        """Load the file again and publish the new snapshot, or keep the old one.

        Returns:
            True when a new model is published; False when the file did not load
            (``last_error`` says why) or nothing changed.
        """
        from ..errors import PowerballError

        if self.path is None:
            return False
        with self._lock:
            signature = _file_signature(self.path)
            if signature == self._signature:
                return False
            self._signature = signature
            try:
                snapshot = self._load(self.current.revision + 1)
            except (PowerballError, OSError) as error:
                self.last_error = str(error)
                return False
            if snapshot.sha256 == self.current.sha256:
                return False  # touched, same bytes
            self.last_error = None
            self.current = snapshot  # one assignment: requests see the old or the new snapshot
            return True

