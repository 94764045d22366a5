"""The arm's joint recorder: one CSV row per SYNC once every drive answered it.

The SYNC loop tells the recorder when it sent a SYNC (:meth:`JointRecorder.sync_sent`)
and when a new cycle starts (:meth:`JointRecorder.cycle`); the bus thread offers
every TPDO (:meth:`JointRecorder.offer`). A row holds the positions (rad) and
velocities (rad/s) all drives sampled at one SYNC, stamped with the host
``time.time_ns()`` at which the master sent that SYNC.

Each TPDO belongs to the newest SYNC sent before the frame's bus time stamp
(:attr:`~.drive.DriveFeedback.bus_time_ns`), not to the newest SYNC at the moment the
host's bus thread gets to it: on a loaded machine the bus thread runs late, and an
answer to SYNC k handled after SYNC k+1 was sent would otherwise be written under
k+1's time. Rows of the last :data:`PENDING_SYNCS` SYNCs are filled in as their
answers come; a row is written once all drives answered (rows stay in time order),
and every SYNC sent while recording that never got a complete row is counted as an
incomplete cycle.

While recording, rows go to ``<name>.partial`` (flushed every few rows, so a
crash loses at most the last few); :meth:`JointRecorder.stop` renames it to the
requested name. A file under the requested name is therefore always a closed
recording; a ``.partial`` left behind is one that was cut off by a crash.
"""

from __future__ import annotations

import bisect
import logging
import os
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..atomic_output import check_output_file
from ..measurement.recording import JointLogWriter
from .drive import Drive, DriveFeedback
from .watchdog import SafetyEvent

logger = logging.getLogger(__name__)

PARTIAL_SUFFIX = ".partial"
PENDING_SYNCS = 512
"""SYNCs whose rows may still be completed by late answers (5.12 s at the default 10 ms: a master
bus thread that a busy host let fall 0.64 s behind lost every row of a run with the former 64)."""


@dataclass
class RecordingSummary:
    """What a recording holds: samples and the largest gaps (seconds)."""

    path: Path | None
    samples: int = 0
    first_timestamp_ns: int | None = None
    last_timestamp_ns: int | None = None
    largest_sample_gap_s: float = 0.0
    largest_feedback_gap_s: dict[int, float] = field(default_factory=dict)
    incomplete_cycles: int = 0
    overruns: int = 0
    clamped_setpoints: int = 0
    start_monotonic: float | None = None
    trajectory_start_ns: int | None = None  # host wall time of t = 0 of the played trajectory
    safety_event: SafetyEvent | None = None

    @property
    def duration_s(self) -> float:
        """Time from the first to the last row, s (0 before two rows)."""
        if self.first_timestamp_ns is None or self.last_timestamp_ns is None:
            return 0.0
        return (self.last_timestamp_ns - self.first_timestamp_ns) * 1e-9

    def __str__(self) -> str:
        gaps = ", ".join(
            f"{node}: {gap * 1000:.0f} ms"
            for node, gap in sorted(self.largest_feedback_gap_s.items())
        )
        text = (
            f"{self.samples} samples over {self.duration_s:.2f} s"
            + (f" in {self.path}" if self.path else "")
            + f"; largest gap between samples {self.largest_sample_gap_s * 1000:.0f} ms; "
            f"largest feedback gap per node: {gaps or '-'}; "
            f"{self.incomplete_cycles} SYNC cycles without complete feedback, {self.overruns} "
            "control overruns, "
            f"{self.clamped_setpoints} clamped set-points"
        )
        if self.safety_event is not None:
            text += f"; STOPPED: {self.safety_event.message}"
        return text


def check_writable(path: str | Path) -> Path:
    """Fail early (before any drive is enabled) if ``path`` cannot be recorded to.

    Args:
        path: the joint-log file to write.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OSError: the path (or its ``.partial``) is a directory, device or FIFO, or an input of
            the command (:func:`powerball_pin.atomic_output.check_output_file`), or its directory
            is missing or not writable.
    """
    path = check_output_file(path)  # a regular file, not one of the command's inputs
    check_output_file(path.with_name(path.name + PARTIAL_SUFFIX))
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise OSError(f"{path}: directory {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OSError(f"{path}: directory {parent} is not writable")
    return path


class JointRecorder:
    """Records the drives' feedback row by row; state shared by the SYNC loop and the bus thread.

    Args:
        drives: the drives, in joint order (one row holds all of them).
    """

    def __init__(self, drives: Sequence[Drive]):
        self.drives = list(drives)
        self._lock = (
            threading.Lock()
        )  # the bus thread writes rows, the SYNC loop counts, the caller starts / stops
        self._writer: JointLogWriter | None = None
        self._summary: RecordingSummary | None = None
        self._last_sync: tuple[float, int] | None = None  # (monotonic, wall ns) of the newest SYNC
        self._sync_ns: deque[int] = deque(maxlen=PENDING_SYNCS)  # wall ns of the recent SYNCs
        self._rows: dict[int, dict[str, dict[int, float]]] = {}  # SYNC ns -> positions, velocities
        self._syncs_recorded = 0  # SYNCs sent while recording
        self._last_feedback_time: dict[int, float] = {}

    @property
    def active(self) -> bool:
        """True while a recording is open."""
        return self._summary is not None

    @property
    def samples(self) -> int:
        """Rows written so far to the open recording (0 when none is open)."""
        summary = self._summary
        return 0 if summary is None else summary.samples

    def start(self, path: str | Path, comment: str) -> None:
        """Open ``<path>.partial`` for a new recording (closing any running one first).

        Args:
            path: the joint log's final name (the file is renamed there by :meth:`stop`).
            comment: header comment of the log.

        Raises:
            OSError: the path cannot be written.
        """
        path = check_writable(path)
        self.stop()
        writer = JointLogWriter(
            path.with_name(path.name + PARTIAL_SUFFIX), with_velocities=True, comment=comment
        )
        with self._lock:
            self._writer = writer
            self._summary = RecordingSummary(path, start_monotonic=time.monotonic())
            self._rows.clear()
            self._syncs_recorded = 0

    def stop(
        self, finish: Callable[[RecordingSummary], None] | None = None
    ) -> RecordingSummary | None:
        """Close the recording and rename it into place.

        Args:
            finish: called with the summary before it is returned (to add the loop's counters).

        Returns:
            The summary, or None if none was running.
        """
        with self._lock:
            summary, writer = self._summary, self._writer
            if summary is not None:
                summary.incomplete_cycles = max(0, self._syncs_recorded - summary.samples)
            self._summary = None
            self._writer = None
            self._rows.clear()
        if writer is not None:
            writer.close()
            if summary is not None and summary.path is not None:
                os.replace(writer.path, summary.path)
        if summary is not None and finish is not None:
            finish(summary)
        return summary

    # --- called by the SYNC loop ------------------------------------------------------------
    def sync_sent(self, monotonic: float, wall_ns: int) -> None:
        """The SYNC loop sent a SYNC: its time stamps the row the drives' answers make.

        Args:
            monotonic: host ``time.monotonic()`` of the SYNC, s.
            wall_ns: host ``time.time_ns()`` of the SYNC, ns.
        """
        with self._lock:
            self._last_sync = (monotonic, wall_ns)
            self._sync_ns.append(wall_ns)
            oldest = self._sync_ns[0]
            while self._rows and next(iter(self._rows)) < oldest:  # rows are in SYNC order
                del self._rows[next(iter(self._rows))]  # no answer can be filed under it any more
            summary = self._summary
            if summary is not None and summary.start_monotonic is not None \
                    and monotonic >= summary.start_monotonic:
                self._syncs_recorded += 1
                self._rows[wall_ns] = {"q": {}, "dq": {}}

    def cycle(self) -> None:
        """Before the next SYNC: the running count of SYNCs without a complete row (rows of the
        last :data:`PENDING_SYNCS` SYNCs may still complete; :meth:`stop` gives the final count).
        """
        with self._lock:
            summary = self._summary
            if summary is not None:
                summary.incomplete_cycles = max(
                    0, self._syncs_recorded - summary.samples - len(self._rows)
                )

    # --- called by the bus thread -----------------------------------------------------------
    def feedback(self, drive: Drive, feedback: DriveFeedback) -> None:
        """Track the largest gap between one node's feedback messages while recording.

        Args:
            drive: the drive that sent it.
            feedback: its newest TPDO1 feedback (host receive times).
        """
        previous = self._last_feedback_time.get(drive.node_id)
        self._last_feedback_time[drive.node_id] = feedback.time_monotonic
        summary = self._summary
        if summary is not None and previous is not None and summary.start_monotonic is not None \
                and previous >= summary.start_monotonic:
            gap = feedback.time_monotonic - previous
            if gap > summary.largest_feedback_gap_s.get(drive.node_id, 0.0):
                summary.largest_feedback_gap_s[drive.node_id] = gap

    def _sync_of(self, bus_time_ns: int) -> int | None:
        """The wall ns of the newest SYNC sent at or before ``bus_time_ns`` (None: older than the
        SYNCs kept)."""
        index = bisect.bisect_right(self._sync_ns, bus_time_ns) - 1
        return self._sync_ns[index] if index >= 0 else None

    def offer(self) -> None:
        """On every TPDO: file each drive's newest answers under the SYNC they answer (by bus
        time) and write the rows that are complete, in time order."""
        with self._lock:
            summary, writer = self._summary, self._writer
            if summary is None or writer is None or not self._rows:
                return
            touched: set[int] = set()  # only a row that got an answer now can be complete now
            for drive in self.drives:
                feedback = drive.feedback
                if feedback is not None:
                    sync_ns = self._sync_of(feedback.bus_time_ns) or -1
                    row = self._rows.get(sync_ns)
                    if row is not None:
                        row["q"][drive.node_id] = feedback.position
                        touched.add(sync_ns)
                if drive.velocity_time_monotonic is not None:
                    sync_ns = self._sync_of(drive.velocity_bus_time_ns) or -1
                    row = self._rows.get(sync_ns)
                    if row is not None:
                        row["dq"][drive.node_id] = drive.velocity
                        touched.add(sync_ns)
            nodes = [drive.node_id for drive in self.drives]
            for sync_ns in sorted(touched):
                row = self._rows.get(sync_ns)
                if row is None or len(row["q"]) < len(nodes) or len(row["dq"]) < len(nodes):
                    continue
                while self._rows and next(iter(self._rows)) <= sync_ns:
                    del self._rows[next(iter(self._rows))]  # written now, or never (time order)
                self._write_row(summary, writer, sync_ns,
                                np.array([row["q"][node] for node in nodes]),
                                np.array([row["dq"][node] for node in nodes]))

    @staticmethod
    def _write_row(summary: RecordingSummary, writer: JointLogWriter, sync_ns: int,
                   q: np.ndarray, dq: np.ndarray) -> None:
        writer.append(sync_ns, q, dq)
        if summary.last_timestamp_ns is not None:
            summary.largest_sample_gap_s = max(summary.largest_sample_gap_s,
                                               (sync_ns - summary.last_timestamp_ns) * 1e-9)
        else:
            summary.first_timestamp_ns = sync_ns
        summary.last_timestamp_ns = sync_ns
        summary.samples += 1
