"""The settings of a simulated calibration run (:class:`SimulationSettings`), SI units.

Kept apart from :mod:`powerball_pin.measurement.simulator` and free of NumPy so that
``powerball simulate --help`` can show the defaults without loading the simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import MeasurementError

SEQUENCE_KINDS: tuple[str, ...] = ("joint-by-joint", "multi-joint", "static-poses")
READY_POSE = (0.0, 0.6, -0.9, 0.0, 0.8, 0.0)
"""Default start of a simulated run (rad): arm reaching forward, away from the straight-up
singularity."""
REALISTIC_POWERBALL_STIFFNESS: tuple[float, ...] = (1.2e4, 1.2e4, 6.0e3, 6.0e3, 2.0e3, 2.0e3)
"""Joint stiffness (Nm/rad) of a realistic simulated Powerball: ERB 145 (joints 1-2), ERB 115 (3-4),
ERB 070 (5-6).

An ASSUMPTION, not a measurement: the order of magnitude of a harmonic drive's low-load torsional
stiffness for the gear sizes such modules carry (roughly 1e4 Nm/rad for the shoulder, a few 1e3 at
the wrist, as in Harmonic Drive's catalogue tables for sizes 14-25), lowered somewhat for the
housings and links, which add their own flex. With the embedded (estimated) link masses the
shoulder (joint 2) then sags up to about 2.4 mrad, 1-2 mm at the flange."""
REALISTIC_POWERBALL_COMPLIANCE: tuple[float, ...] = tuple(
    1.0 / k for k in REALISTIC_POWERBALL_STIFFNESS
)
"""rad/Nm, the inverse of :data:`REALISTIC_POWERBALL_STIFFNESS`."""


@dataclass(frozen=True)
class SimulationSettings:
    """Everything that shapes a simulated run (SI units). Defaults mimic the thesis's setup."""

    seed: int = 0
    sequence: str = "joint-by-joint"
    marker_count: int = 3
    noise_m: float = 1e-4
    bias_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    dropout_rate: float = 0.02
    dropout_burst_frames: float = 6.0
    outlier_rate: float = 0.0
    delay_s: float = 1.5
    joint_rate_hz: float = 250.0
    joint_jitter: float = 0.3
    joint_gap_count: int = 3
    max_joint_gap_s: float = 1.8
    encoder_noise_rad: float = 1e-5
    tracker_rate_hz: float = 120.0
    tracker_jitter_s: float = 2e-4
    record_margin_s: float = 2.0
    length_tolerance_m: float = 2e-3
    angle_tolerance_rad: float = math.radians(0.3)
    perturb_unidentifiable: bool = True
    camera_distance_m: float = 2.5
    start: tuple[float, ...] = READY_POSE
    pose_count: int | None = None
    """Poses of a multi-joint (default 12) or static-poses (default 40) run."""
    velocity_scale: float = 0.5
    dwell_s: float = 1.0
    with_velocities: bool = True
    compliance_rad_per_nm: tuple[float, ...] | None = None
    """Joint compliances of the true robot (rad/Nm), one per joint; None: rigid."""
    beta_rad: tuple[float, ...] | None = None
    """Hayati betas of the true robot (rad), one per joint; None: standard DH."""
    harmonics_rad: tuple[float, ...] | None = None
    """Joint-angle harmonic errors of the true robot, rad: (s_1, c_1, ..., s_6, c_6), joint j's
    angle off by ``s_j sin q_j + c_j cos q_j`` (:mod:`powerball_pin.model.joint_harmonics`);
    None: none."""
    payload_kg: float = 0.0
    payload_com_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.sequence not in SEQUENCE_KINDS:
            raise MeasurementError(
                f"unknown sequence {self.sequence!r}; use one of {', '.join(SEQUENCE_KINDS)}"
            )
        checks = {
            "marker_count": self.marker_count >= 1,
            "noise_m": self.noise_m >= 0,
            "dropout_rate": 0 <= self.dropout_rate < 1,
            "dropout_burst_frames": self.dropout_burst_frames >= 1,
            "outlier_rate": 0 <= self.outlier_rate < 1,
            "joint_rate_hz": self.joint_rate_hz > 0,
            "joint_jitter": 0 <= self.joint_jitter < 1,
            "joint_gap_count": self.joint_gap_count >= 0,
            "max_joint_gap_s": self.max_joint_gap_s >= 0,
            "encoder_noise_rad": self.encoder_noise_rad >= 0,
            "tracker_rate_hz": self.tracker_rate_hz > 0,
            "tracker_jitter_s": self.tracker_rate_hz > 0
            and 0 <= self.tracker_jitter_s < 0.25 / self.tracker_rate_hz,
            "record_margin_s": self.record_margin_s >= 0,
            "camera_distance_m": self.camera_distance_m > 0.5,
            "pose_count": self.pose_count is None or self.pose_count >= 1,
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            hints = {
                "tracker_jitter_s": f" (must be >= 0 and below a quarter of the tracker period, "
                f"{0.25 / self.tracker_rate_hz if self.tracker_rate_hz > 0 else 0:.3g} s)"
            }
            raise MeasurementError(
                "invalid simulation setting(s): "
                + ", ".join(f"{n}={getattr(self, n)!r}{hints.get(n, '')}" for n in bad)
            )
        if len(self.bias_m) != 3 or not all(math.isfinite(b) for b in self.bias_m):
            raise MeasurementError(
                f"bias_m must be three finite numbers (metres), got {self.bias_m!r}"
            )
        if not math.isfinite(self.delay_s):
            raise MeasurementError("delay_s must be finite")
        if self.compliance_rad_per_nm is not None and not all(
            math.isfinite(c) and 0.0 <= c < 0.1 for c in self.compliance_rad_per_nm
        ):
            raise MeasurementError(
                f"compliance_rad_per_nm must be finite, >= 0 and below 0.1 rad/Nm "
                f"(a compliance, not a stiffness), got {self.compliance_rad_per_nm!r}"
            )
        if self.beta_rad is not None and not all(
            math.isfinite(b) and abs(b) < 0.2 for b in self.beta_rad
        ):
            raise MeasurementError(
                f"beta_rad must be finite and small (|beta| < 0.2 rad), got {self.beta_rad!r}"
            )
        if self.harmonics_rad is not None and not all(
            math.isfinite(h) and abs(h) < 0.1 for h in self.harmonics_rad
        ):
            raise MeasurementError(
                f"harmonics_rad must be finite and small (|value| < 0.1 rad), got "
                f"{self.harmonics_rad!r}"
            )
        if not (math.isfinite(self.payload_kg) and self.payload_kg >= 0.0):
            raise MeasurementError(f"payload_kg must be finite and >= 0, got {self.payload_kg!r}")
        if len(self.payload_com_m) != 3 or not all(math.isfinite(c) for c in self.payload_com_m):
            raise MeasurementError(
                f"payload_com_m must be three finite numbers (metres), got {self.payload_com_m!r}"
            )
