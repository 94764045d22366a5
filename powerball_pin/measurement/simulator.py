"""A realistic simulated calibration run, written in exactly the recording formats.

The hidden true robot is the nominal model with every DH value perturbed
uniformly within manufacturing tolerances (default +-2 mm, +-0.3 deg). A camera
(the tracker) stands ``camera_distance_m`` from the base looking at the arm; K
markers sit on a rigid tool 5-15 cm from the flange. The run executes a
sequence (bounded-jerk moves, eq. 5.1) and records:

* the tracker at ``tracker_rate_hz`` (timestamps with small jitter): marker
  positions in the camera frame, ``p = T_world_to_camera T_flange_to_world(q) o_k``
  plus Gaussian noise (``noise_m``, default 0.1 mm per axis) and a constant
  ``bias_m``, lost in bursts (``dropout_rate`` of marker samples) and with
  ``outlier_rate`` gross errors (5-50 mm);
* the joint feedback at ``joint_rate_hz`` with irregular intervals (``joint_jitter``,
  fraction of a period), ``joint_gap_count`` gaps of up to ``max_joint_gap_s``
  (1.8 s, as the thesis saw), encoder noise, and stamps shifted by the delay:
  a joint sample stamped ``t`` happened at tracker time ``t + delay_s``
  (the convention of :mod:`powerball_pin.measurement.synchronisation`).

Static poses (``sequence="static-poses"``): one tracker sample per pose with a
joint sample at the same timestamp (a laser tracker's stop-and-measure run; no
delay, no gaps). Ground truth goes to ``truth.json`` only.

Physics of the true robot (all off by default, deterministic: they draw no random
numbers, so a seed gives the same geometry with or without them):

* ``compliance_rad_per_nm``: joint compliances; the markers are measured at the
  DEFLECTED configuration ``q - C g(q)`` (:mod:`powerball_pin.model.gravity`), gravity
  from the model's link inertials (the lumped-mass estimate where it has none) plus the
  payload. :data:`REALISTIC_POWERBALL_STIFFNESS` gives realistic values.
* ``beta_rad``: Hayati betas of the true robot (e.g. on joint 2, the nearly parallel
  axes 2-3), which a standard-DH model cannot represent.
* ``payload_kg`` at ``payload_com_m`` (flange frame): a known payload, written into the
  nominal model too (the user knows what is mounted).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import MeasurementError
from ..model.dh_kinematics import joint_frame_transforms
from ..model.gravity import deflected_configuration, with_lumped_mass_inertials
from ..model.model_file import default_model
from ..model.perturbation import perturbed_model
from ..model.robot_model import DH_PARAMETER_NAMES, Inertial, RobotModel
from ..model.transforms import invert_transform, transform_from_rotation_translation
from ..motion.sequences import (
    JointTrajectory,
    calibration_sequence,
    multi_joint_sequence,
    static_pose_sequence,
)
from .dataset import Dataset, write_dataset
from .recording import JointLog, TrackerLog
from .simulation_settings import READY_POSE as READY_POSE  # re-exported: part of the simulator API
from .simulation_settings import REALISTIC_POWERBALL_COMPLIANCE as REALISTIC_POWERBALL_COMPLIANCE
from .simulation_settings import REALISTIC_POWERBALL_STIFFNESS as REALISTIC_POWERBALL_STIFFNESS
from .simulation_settings import SEQUENCE_KINDS as SEQUENCE_KINDS
from .simulation_settings import SimulationSettings

TIME_ORIGIN_NS = 1_700_000_000_000_000_000
"""Tracker-clock time of the start of the trajectory (an epoch-like ROS time)."""
UNIDENTIFIABLE_DH = ((0, 0), (0, 1), (5, 0), (5, 1), (5, 2), (5, 3))
"""(joint, column) of theta_offset1, d1, theta_offset6, d6, a6, alpha6: absorbed by camera and
marker poses."""


@dataclass(frozen=True)
class SimulatedDataset:
    """A simulated run: the dataset (logs + metadata) and its hidden truth."""

    dataset: Dataset
    nominal_model: RobotModel
    true_model: RobotModel
    transform_world_to_camera: NDArray[np.float64]
    marker_offsets_in_flange: NDArray[np.float64]
    trajectory: JointTrajectory
    settings: SimulationSettings
    truth: dict[str, Any] = field(default_factory=dict)

    @property
    def joints(self) -> JointLog:
        """The simulated joint log (rad, rad/s, ns)."""
        return self.dataset.joints

    @property
    def tracker(self) -> TrackerLog:
        """The simulated tracker log (m, ns, camera frame)."""
        return self.dataset.tracker

    def write(self, directory: str | Path) -> Path:
        """Write joints.csv, tracker.csv, dataset.json, model_nominal.yaml and truth.json.

        Args:
            directory: the dataset directory (created if missing).

        Returns:
            The directory.

        Raises:
            OSError: a file cannot be written.
        """
        settings = self.settings
        comment = (f"simulated by powerball_pin.measurement.simulator "
                   f"(seed {settings.seed}, {settings.sequence})")
        return write_dataset(
            directory, self.dataset, model=self.nominal_model, truth=self.truth, comment=comment
        )


def _payload(settings: SimulationSettings) -> Inertial:
    x, y, z = (float(c) for c in settings.payload_com_m)
    return Inertial(float(settings.payload_kg), (x, y, z))


def physical_true_model(true_model: RobotModel, settings: SimulationSettings) -> RobotModel:
    """The perturbed geometry with the settings' beta, compliance, joint-angle harmonic errors and
    payload (lumped masses where none).

    Args:
        true_model: the perturbed (geometric) true robot.
        settings: ``beta_rad`` (rad), ``compliance_rad_per_nm`` (rad/Nm), ``harmonics_rad``
            (rad, s and c per joint), ``payload_kg`` and its centre of mass (m).

    Returns:
        The true robot the markers are measured on.

    Raises:
        MeasurementError: a beta or compliance list without one value per joint, or harmonics
            without two.
    """
    for name, values in (
        ("beta_rad", settings.beta_rad),
        ("compliance_rad_per_nm", settings.compliance_rad_per_nm),
    ):
        if values is not None and len(values) != true_model.dof:
            raise MeasurementError(
                f"{name} needs {true_model.dof} values (one per joint), got {len(values)}"
            )
    model = true_model
    if settings.beta_rad is not None:
        model = model.with_betas(settings.beta_rad)
    if settings.payload_kg > 0.0:
        model = model.with_payload(_payload(settings))
    if settings.compliance_rad_per_nm is not None and any(settings.compliance_rad_per_nm):
        model = with_lumped_mass_inertials(model).with_compliances(settings.compliance_rad_per_nm)
    if settings.harmonics_rad is not None:
        if len(settings.harmonics_rad) != 2 * true_model.dof:
            raise MeasurementError(
                f"harmonics_rad needs {2 * true_model.dof} values (sin and cos per joint), got "
                f"{len(settings.harmonics_rad)}"
            )
        model = model.with_harmonics(np.reshape(settings.harmonics_rad, (true_model.dof, 2)))
    return model


def camera_pose(rng: np.random.Generator, distance: float, target: NDArray[np.float64] | None = None
                ) -> NDArray[np.float64]:
    """``T_world_to_camera`` of a camera ``distance`` m from the base, 1.2-1.8 m high, looking at
    ``target``.

    Camera axes: z along the line of sight, x to the right, y down (the usual optical frame).

    Args:
        rng: random generator (azimuth, height).
        distance: horizontal distance from the base, m.
        target: (3,) the point looked at, m (default 0.5 m above the base).

    Returns:
        (4, 4) T_world_to_camera.
    """
    target = np.array([0.0, 0.0, 0.5]) if target is None else np.asarray(target, dtype=float)
    azimuth = rng.uniform(-math.pi, math.pi)
    height = rng.uniform(1.2, 1.8)
    position = np.array([distance * math.cos(azimuth), distance * math.sin(azimuth), height])
    z = target - position
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    camera_to_world = transform_from_rotation_translation(np.column_stack([x, y, z]), position)
    return invert_transform(camera_to_world)


def marker_offsets(rng: np.random.Generator, count: int) -> NDArray[np.float64]:
    """Marker offsets on a tool, 5-15 cm from the flange origin, spread around the axis.

    Args:
        rng: random generator.
        count: the number of markers.

    Returns:
        (count, 3) offsets in the flange frame, m.
    """
    angles = (
        rng.uniform(0, 2 * math.pi)
        + 2 * math.pi * np.arange(count) / count
        + rng.uniform(-0.3, 0.3, count)
    )
    radius = rng.uniform(0.04, 0.09, count)
    height = rng.uniform(0.03, 0.11, count)
    return np.column_stack([radius * np.cos(angles), radius * np.sin(angles), height])


def _trajectory(
    model: RobotModel, settings: SimulationSettings, rng: np.random.Generator
) -> JointTrajectory:
    if settings.sequence == "joint-by-joint":
        return calibration_sequence(model, start=settings.start, dwell=settings.dwell_s,
                                    velocity_scale=settings.velocity_scale)
    if settings.sequence == "multi-joint":
        return multi_joint_sequence(
            model,
            count=settings.pose_count or 12,
            rng=rng,
            start=settings.start,
            dwell=settings.dwell_s,
            velocity_scale=settings.velocity_scale,
        )
    return static_pose_sequence(
        model,
        count=settings.pose_count or 40,
        rng=rng,
        velocity_scale=settings.velocity_scale,
        dwell=max(settings.dwell_s, 0.5),
    )


def _marker_positions(model: RobotModel, q: NDArray[np.float64], offsets: NDArray[np.float64],
                      world_to_camera: NDArray[np.float64]) -> NDArray[np.float64]:
    """Markers in the camera frame with the arm at its deflected configuration (``q`` itself if
    rigid)."""
    flange = joint_frame_transforms(model, deflected_configuration(model, q))[:, -1]
    world = np.einsum("nij,kj->nki", flange[:, :3, :3], offsets) + flange[:, None, :3, 3]
    return world @ world_to_camera[:3, :3].T + world_to_camera[:3, 3]


def _dropouts(
    rng: np.random.Generator, frames: int, markers: int, rate: float, burst: float
) -> NDArray[np.bool_]:
    """Lost-marker mask from a two-state Markov chain: mean burst ``burst`` frames, lost fraction
    ``rate``."""
    lost = np.zeros((frames, markers), dtype=bool)
    if rate <= 0:
        return lost
    leave = 1.0 / burst
    enter = rate * leave / (1.0 - rate)
    for k in range(markers):
        state = rng.random() < rate
        draws = rng.random(frames)
        column = lost[:, k]
        for n in range(frames):
            state = draws[n] >= leave if state else draws[n] < enter
            column[n] = state
    return lost


def _seconds_to_ns(seconds: ArrayLike) -> NDArray[np.int64]:
    return TIME_ORIGIN_NS + np.round(np.asarray(seconds) * 1e9).astype(np.int64)


def _sample_times(
    settings: SimulationSettings, trajectory: JointTrajectory, rng: np.random.Generator,
    static: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Tracker frame times and joint sample times (true time, s) and the joint-stream delay (s):
    the middle of each dwell for static poses; jittered streams at their rates otherwise."""
    if static:
        times = np.array(
            [
                segment.start_time + 0.5 * segment.duration
                for segment in trajectory.segments
                if segment.kind == "dwell"
            ]
        )
        return times, times.copy(), 0.0
    start, stop = -settings.record_margin_s, trajectory.duration + settings.record_margin_s
    period = 1.0 / settings.tracker_rate_hz
    times = np.arange(start, stop, period)
    times = times + rng.uniform(-1.0, 1.0, times.size) * settings.tracker_jitter_s
    joint_period = 1.0 / settings.joint_rate_hz
    count = int((stop - start) / joint_period * 1.2) + 10
    steps = joint_period * (1.0 + rng.uniform(-1.0, 1.0, count) * settings.joint_jitter)
    joint_times = start + np.cumsum(steps)
    return times, joint_times[joint_times < stop], settings.delay_s


def _joint_gaps(
    settings: SimulationSettings, trajectory: JointTrajectory, joint_times: NDArray[np.float64],
    rng: np.random.Generator, static: bool,
) -> tuple[NDArray[np.float64], list[tuple[float, float]]]:
    """The joint samples left after the feedback gaps (kept away from the ends of the record),
    and every sample-free interval longer than two nominal periods (true time, s)."""
    keep = np.ones(joint_times.size, dtype=bool)
    if not static and settings.joint_gap_count and settings.max_joint_gap_s > 0:
        lengths = rng.uniform(0.2, 1.0, settings.joint_gap_count) * settings.max_joint_gap_s
        lengths[0] = settings.max_joint_gap_s
        starts = rng.uniform(
            0.0, max(trajectory.duration - settings.max_joint_gap_s, 0.0), lengths.size
        )
        for gap_start, length in zip(starts, lengths, strict=True):
            keep &= ~((joint_times > gap_start) & (joint_times < gap_start + length))
    joint_times = joint_times[keep]
    gaps: list[tuple[float, float]] = []
    if joint_times.size > 1 and not static:
        intervals = np.diff(joint_times)
        long = np.flatnonzero(intervals > 2.0 / settings.joint_rate_hz)
        gaps = [(float(joint_times[i]), float(joint_times[i + 1])) for i in long]
    return joint_times, gaps


def _measured_positions(
    true_model: RobotModel, q: NDArray[np.float64], offsets: NDArray[np.float64],
    world_to_camera: NDArray[np.float64], settings: SimulationSettings,
    rng: np.random.Generator, static: bool,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """Marker positions as the tracker reports them (camera frame, m): the true arm's, plus bias,
    Gaussian noise and gross outliers (5-50 mm), NaN where dropped. Returns the positions and the
    outlier and dropout masks (frames, markers)."""
    positions = _marker_positions(true_model, q, offsets, world_to_camera)
    positions = (
        positions + np.asarray(settings.bias_m) + rng.normal(0.0, settings.noise_m, positions.shape)
    )
    outliers = rng.random(positions.shape[:2]) < settings.outlier_rate
    if np.any(outliers):
        direction = rng.normal(size=(int(outliers.sum()), 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        positions[outliers] += direction * rng.uniform(0.005, 0.05, (direction.shape[0], 1))
    lost = _dropouts(
        rng,
        q.shape[0],
        settings.marker_count,
        0.0 if static else settings.dropout_rate,
        settings.dropout_burst_frames,
    )
    positions[lost] = np.nan
    return positions, outliers, lost


def _truth(
    nominal: RobotModel, true_model: RobotModel, world_to_camera: NDArray[np.float64],
    names: list[str], offsets: NDArray[np.float64], delay: float, settings: SimulationSettings,
    trajectory: JointTrajectory, gaps: list[tuple[float, float]], lost: NDArray[np.bool_],
    outliers: NDArray[np.bool_],
) -> dict:
    """The ground truth written to ``truth.json`` (SI units, ns timestamps)."""
    return {
        "note": "ground truth of a simulated run; calibration code must not read this file",
        "dh_parameter_names": list(DH_PARAMETER_NAMES),
        "dh_table": true_model.dh_table().tolist(),
        "dh_table_nominal": nominal.dh_table().tolist(),
        "beta_rad": true_model.betas().tolist(),
        "compliance_rad_per_nm": true_model.compliances().tolist(),
        "harmonics_rad": true_model.harmonics().tolist(),
        "link_masses_kg": [
            0.0 if j.inertial is None else j.inertial.mass for j in true_model.joints
        ],
        "link_coms_m": [
            [0.0, 0.0, 0.0] if j.inertial is None else list(j.inertial.com)
            for j in true_model.joints
        ],
        "payload": None
        if true_model.payload is None
        else {"mass_kg": true_model.payload.mass, "com_m": list(true_model.payload.com)},
        "transform_world_to_camera": world_to_camera.tolist(),
        "marker_names": names,
        "marker_offsets_in_flange": offsets.tolist(),
        "delay_s": delay,
        "tracker_bias_m": list(settings.bias_m),
        "trajectory_start_ns": TIME_ORIGIN_NS,
        "trajectory_duration_s": trajectory.duration,
        "joint_gaps_tracker_time_ns": [
            [int(_seconds_to_ns(a)), int(_seconds_to_ns(b))] for a, b in gaps
        ],
        "marker_samples_lost": int(lost.sum()),
        "outlier_samples": [[int(n), int(k)] for n, k in np.argwhere(outliers & ~lost)],
        "settings": asdict(settings),
    }


def simulate_dataset(
    settings: SimulationSettings | None = None, model: RobotModel | None = None
) -> SimulatedDataset:
    """Simulate one calibration run of a hidden true robot (see the module docstring).

    Args:
        settings: the run (default ``SimulationSettings()``).
        model: the nominal model (default the embedded Powerball).

    Returns:
        :class:`SimulatedDataset`: the logs, the nominal and true models, camera pose, marker
        offsets, the trajectory and the truth for ``truth.json``.

    Raises:
        MeasurementError: settings the simulation cannot run (e.g. beta or compliance lists of
            the wrong length).
    """
    settings = SimulationSettings() if settings is None else settings
    nominal = default_model() if model is None else model
    rng = np.random.default_rng(settings.seed)
    if settings.payload_kg > 0.0:
        nominal = nominal.with_payload(_payload(settings))
    mask = np.ones((nominal.dof, 4), dtype=bool)
    if not settings.perturb_unidentifiable:
        mask[tuple(np.array(UNIDENTIFIABLE_DH).T)] = False
    true_model = perturbed_model(
        nominal,
        rng,
        settings.length_tolerance_m,
        settings.angle_tolerance_rad,
        distribution="uniform",
        mask=mask,
    )
    true_model = physical_true_model(true_model, settings)
    world_to_camera = camera_pose(rng, settings.camera_distance_m)
    offsets = marker_offsets(rng, settings.marker_count)
    names = [f"marker_{k + 1}" for k in range(settings.marker_count)]
    trajectory = _trajectory(nominal, settings, rng)
    static = settings.sequence == "static-poses"
    times, joint_times, delay = _sample_times(settings, trajectory, rng, static)
    joint_times, gaps = _joint_gaps(settings, trajectory, joint_times, rng, static)
    q_joint, dq_joint = trajectory.sample(joint_times)
    q_joint = (
        q_joint + rng.normal(0.0, settings.encoder_noise_rad, q_joint.shape)
        if settings.encoder_noise_rad
        else q_joint
    )
    joint_stamps = _seconds_to_ns(joint_times - delay)
    joints = JointLog(joint_stamps, q_joint, dq_joint if settings.with_velocities else None)
    q_tracker, _ = trajectory.sample(times)
    positions, outliers, lost = _measured_positions(
        true_model, q_tracker, offsets, world_to_camera, settings, rng, static
    )
    tracker = TrackerLog(_seconds_to_ns(times), names, positions)
    metadata = {
        "source": "powerball_pin.measurement.simulator",
        "sequence": settings.sequence,
        "static_poses": static,
        "model_name": nominal.name,
        "joint_rate_hz": settings.joint_rate_hz,
        "tracker_rate_hz": settings.tracker_rate_hz,
        "tracker_noise_m": settings.noise_m,
    }
    truth = _truth(nominal, true_model, world_to_camera, names, offsets, delay, settings,
                   trajectory, gaps, lost, outliers)
    dataset = Dataset(joints, tracker, metadata)
    return SimulatedDataset(
        dataset, nominal, true_model, world_to_camera, offsets, trajectory, settings, truth
    )


SIMULATION_BYTES_PER_JOINT_SAMPLE = 1000
"""Peak memory of :func:`simulate_dataset` per joint sample (bytes): q, dq, times, interpolation
temporaries."""
SIMULATION_BYTES_PER_MARKER_SAMPLE = 400
"""Peak memory per tracker frame and marker (bytes): positions, noise, dropout masks, CSV text."""
SIMULATION_BYTES_PER_FRAME = 2000
"""Peak memory per tracker frame (bytes): the forward kinematics transforms of every joint."""


def estimated_memory_bytes(settings: SimulationSettings, model: RobotModel | None = None) -> int:
    """Rough peak memory of :func:`simulate_dataset` with ``settings``, known before it allocates.

    From the run's duration (the planned trajectory, cheap) times the sample rates; the per-sample
    constants above are measured upper bounds (see docs/safety.md).

    Args:
        settings: the run.
        model: the nominal model (default the embedded Powerball).

    Returns:
        Bytes.
    """
    nominal = default_model() if model is None else model
    trajectory = _trajectory(nominal, settings, np.random.default_rng(settings.seed))
    if settings.sequence == "static-poses":
        frames = joints = float(len(trajectory.segments))
    else:
        duration = trajectory.duration + 2.0 * settings.record_margin_s
        joints = duration * settings.joint_rate_hz * 1.2
        frames = duration * settings.tracker_rate_hz
    return int(joints * SIMULATION_BYTES_PER_JOINT_SAMPLE + frames * SIMULATION_BYTES_PER_FRAME
               + frames * settings.marker_count * SIMULATION_BYTES_PER_MARKER_SAMPLE)
