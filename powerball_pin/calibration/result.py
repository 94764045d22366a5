"""What a calibration is asked to do (:class:`CalibrationOptions`) and what it returns
(:class:`CalibrationResult`).

Lengths in metres, angles in radians (also the joint-angle harmonic errors), times in seconds,
compliances in rad/Nm.
Both are re-exported by :mod:`powerball_pin.calibration.pipeline`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError
from ..model.robot_model import RobotModel
from .circle_point_analysis import CPAResult
from .identifiability import DEFAULT_TOLERANCE, IdentifiabilityReport
from .model_selection import DEFAULT_ALPHA, DEFAULT_FOLDS, THINNED_SAMPLES, ModelSelection
from .observations import MarkerObservations
from .parameters import DELAY_PARAMETER_NAME, CalibrationState, ParameterSpace
from .pose_groups import POSE_TOLERANCE, Repeatability
from .solvers import ROBUST_LOSSES, SolverResult
from .validation import ErrorStatistics


@dataclass(frozen=True)
class CalibrationOptions:
    """Choices of the calibration; lengths in metres, angles in radians."""

    loss: str = "soft_l1"
    f_scale: float | None = None  # robust loss scale (m); None: 3 x the robust noise estimate
    start: str = "auto"  # auto | cpa | kabsch
    holdout_fraction: float = 0.2
    holdout_blocks: int = 50
    identifiability_tolerance: float = DEFAULT_TOLERANCE
    fixed: tuple[str, ...] = ()
    min_joint_range: float = math.radians(5.0)
    max_iterations: int = 100
    outlier_sigma: float = 5.0
    physical_length_bound: float = 0.05  # warn when a length moves further from nominal
    physical_angle_bound: float = math.radians(5.0)
    estimate_delay: bool = (
        True  # residual joint-to-tracker delay, when the samples have joint velocities
    )
    velocity_limit_factor: float = (
        1.5  # |qdot| beyond this x the joint velocity limit: no usable velocity
    )
    compliance: str | tuple[int, ...] = (
        "auto"  # auto | none | all | joint numbers (1-based) to estimate
    )
    beta: str = (
        "auto"  # auto | none | on: Hayati beta where consecutive axes are within 1 deg of parallel
    )
    # joint-angle harmonic errors s_j sin q_j + c_j cos q_j: none (default) | auto | all | joints
    harmonics: str | tuple[int, ...] = "none"
    selection_folds: int = DEFAULT_FOLDS  # k of the k-fold cross-validation behind "auto"
    selection_alpha: float = DEFAULT_ALPHA  # significance of the signed-rank test behind "auto"
    selection_blocks: int = 50  # time blocks of a continuous run's training samples (the pairs)
    pose_tolerance: float = POSE_TOLERANCE  # rad: rows this close on every joint are one pose
    # model selection, nominal fit and first geometric solve on at most this many training samples
    # (every s-th; None: all); the final fits use all
    thinned_samples: int | None = THINNED_SAMPLES
    threads: int | None = 1  # BLAS threads during the calibration (None: the libraries' default)

    def __post_init__(self) -> None:
        if self.loss not in ROBUST_LOSSES:
            raise CalibrationError(
                f"loss must be one of {', '.join(ROBUST_LOSSES)}, got {self.loss!r}"
            )
        if self.start not in ("auto", "cpa", "kabsch"):
            raise CalibrationError(f"start must be auto, cpa or kabsch, got {self.start!r}")
        if self.f_scale is not None and not self.f_scale > 0:
            raise CalibrationError(f"f_scale must be positive metres, got {self.f_scale}")
        if not self.velocity_limit_factor > 0:
            raise CalibrationError(
                f"velocity_limit_factor must be positive, got {self.velocity_limit_factor}"
            )
        if self.beta not in ("auto", "none", "on"):
            raise CalibrationError(f"beta must be auto, none or on, got {self.beta!r}")
        for term in ("compliance", "harmonics"):
            object.__setattr__(self, term, _joint_choice(term, getattr(self, term)))
        if self.threads is not None and self.threads < 1:
            raise CalibrationError(f"threads must be a positive count or None, got {self.threads}")
        if self.selection_folds < 2:
            raise CalibrationError(
                f"selection_folds must be at least 2, got {self.selection_folds}"
            )
        if not 0.0 < self.selection_alpha < 1.0:
            raise CalibrationError(f"selection_alpha must be in (0, 1), got {self.selection_alpha}")
        if not self.pose_tolerance >= 0.0:
            raise CalibrationError(
                f"pose_tolerance must be a non-negative angle (rad), got {self.pose_tolerance}"
            )
        if self.thinned_samples is not None and self.thinned_samples < 100:
            raise CalibrationError(
                f"thinned_samples must be at least 100 or None, got "
                f"{self.thinned_samples}"
            )


def _joint_choice(term: str, value: str | tuple[int, ...]) -> str | tuple[int, ...]:
    """``auto``, ``none``, ``all`` or a tuple of 1-based joint numbers, checked."""
    if isinstance(value, str):
        if value not in ("auto", "none", "all"):
            raise CalibrationError(
                f"{term} must be auto, none, all or joint numbers, got {value!r}"
            )
        return value
    joints = tuple(int(j) for j in value)
    if not joints or any(j < 1 or j > 6 for j in joints):
        raise CalibrationError(f"{term} joints must be numbers 1..6, got {value!r}")
    return joints


@dataclass
class CalibrationResult:
    """Everything a calibration found (SI units: m, rad, s, rad/Nm).

    ``model`` is the calibrated model; ``vector`` / ``std`` the estimate and its standard
    deviations over ``space`` (NaN where fixed, ``identifiability.fixed_reasons`` says why),
    ``covariance`` over the free parameters; ``errors_*`` and ``holdout_*`` the position error
    statistics on all and on the held-out samples ("before" = nominal DH with the camera pose and
    marker offsets fitted, "geometric" = DH values fitted without beta, compliance and harmonics,
    "after" = the chosen model); ``model_selection`` the choice of the physical terms;
    ``observations`` the samples as calibrated (residual delay applied), ``input_observations`` as
    given.
    """

    model: RobotModel
    nominal: RobotModel
    state: CalibrationState
    start_state: CalibrationState
    space: ParameterSpace
    vector: NDArray[np.float64]
    std: NDArray[np.float64]  # full length, NaN for fixed parameters
    covariance: NDArray[np.float64]  # free x free
    sigma: float
    identifiability: IdentifiabilityReport
    condition_number: float
    observability_index: float
    start_method: str
    cpa: CPAResult | None
    errors_before: ErrorStatistics  # all samples, nominal DH + aligned frames
    errors_after: ErrorStatistics  # all samples, final fit
    holdout_before: ErrorStatistics
    holdout_after: ErrorStatistics
    training_samples: int
    holdout_samples: int
    inliers: int
    outliers: int
    solver: SolverResult
    training_solver: SolverResult
    time_s: float
    observations: MarkerObservations
    """The samples as calibrated: q with the residual delay applied (q0 - qdot delta), no
    velocities."""
    baseline_vector: NDArray[np.float64]
    warnings: list[str] = field(default_factory=list)
    dropped_markers: list[str] = field(default_factory=list)
    implausible: list[str] = field(default_factory=list)
    """DH values that moved further from nominal than a well-built arm allows
    (options.physical_*_bound)."""
    input_observations: MarkerObservations | None = None
    """The samples as given (before the residual delay was applied); ``errors_before`` refers to
    them."""
    notes: list[str] = field(default_factory=list)
    velocity_source: str = "none"
    """Where the joint velocities for the delay column came from: joint log, central differences, or
    none."""
    samples_with_velocity: int = 0
    """Samples with a usable, non-zero joint velocity (the others have a zero delay column)."""
    gravity_torques: NDArray[np.float64] | None = None
    """g(q) (N, 6) N m of the samples at the starting model, behind the compliance columns."""
    holdout_geometric: ErrorStatistics | None = None
    """Held-out errors of the geometric model (no beta, no compliance) fitted to the training
    samples."""
    model_selection: ModelSelection | None = None
    effective_compliance: bool = False
    """True when the torques came from the lumped-mass estimate (no inertial data): compliances are
    effective."""

    def _block(
        self, kind: str
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
        part = self.space.beta_slice if kind == "beta" else self.space.compliance_slice
        if part is None:
            return np.zeros(6), np.full(6, np.nan), np.zeros(6, dtype=bool)
        return self.vector[part], self.std[part], self.space.free[part]

    @property
    def beta(self) -> NDArray[np.float64]:
        """Hayati beta per joint (rad), estimated or at the start value."""
        return self._block("beta")[0]

    @property
    def compliance(self) -> NDArray[np.float64]:
        """Joint compliance (rad/Nm), estimated or at the start value."""
        return self._block("compliance")[0]

    @property
    def compliance_std(self) -> NDArray[np.float64]:
        """Standard deviation of the compliances (rad/Nm), NaN where not estimated."""
        return self._block("compliance")[1]

    @property
    def beta_std(self) -> NDArray[np.float64]:
        """Standard deviation of the betas (rad), NaN where not estimated."""
        return self._block("beta")[1]
    held_out_indices: NDArray[np.intp] | None = None
    """Indices of the held-out samples (rows of ``observations``), for the plots."""
    repeatability: Repeatability | None = None
    """The poses of the data and the scatter of their repeated readings (:mod:`.pose_groups`)."""
    static: bool = True
    """True for stop-and-measure data (groups are poses), False for a continuous run (time
    blocks)."""
    gravity_iterations: int = 0
    """Outer iterations of the final fit with g(q) recomputed at the estimate (0: compliances not
    estimated, the torques of the starting model)."""

    @property
    def harmonics(self) -> NDArray[np.float64]:
        """Joint-angle harmonic errors (6, 2) of (s_j, c_j), rad, estimated or at the start."""
        return self.state.harmonics

    @property
    def harmonics_std(self) -> NDArray[np.float64]:
        """Standard deviations (6, 2) of the harmonic errors, rad; NaN where not estimated."""
        part = self.space.harmonic_slice
        return np.full((6, 2), np.nan) if part is None else self.std[part].reshape(6, 2)

    @property
    def delay_estimated(self) -> bool:
        """True when the residual delay was a free parameter."""
        return self.space.delay_index is not None and bool(self.space.free[self.space.delay_index])

    @property
    def delay_residual_s(self) -> float | None:
        """Estimated residual delay delta (s): the true delay is the synchronisation delay + delta.
        """
        return float(self.vector[self.space.delay_index]) if self.delay_estimated else None

    @property
    def delay_residual_std_s(self) -> float | None:
        """Standard deviation of the residual delay (s), or None."""
        return float(self.std[self.space.delay_index]) if self.delay_estimated else None

    @property
    def delay_fixed_reason(self) -> str | None:
        """Why the residual delay was not estimated, or None."""
        return (
            None
            if self.delay_estimated
            else self.identifiability.fixed_reasons.get(DELAY_PARAMETER_NAME)
        )

    @property
    def transform_world_to_camera(self) -> NDArray[np.float64]:
        """The estimated T_world_to_camera (4, 4), m."""
        return self.state.transform_world_to_camera

    @property
    def marker_offsets(self) -> NDArray[np.float64]:
        """The estimated marker offsets in the flange frame (K, 3), m."""
        return self.state.marker_offsets
