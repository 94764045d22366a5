"""Synchronising the joint stream with the tracker stream: the joint-to-tracker delay.

Delay convention: a joint sample stamped ``t_joint`` happened at tracker time
``t_joint + delay_s``. So the joint angles at tracker time ``t`` are the joint
log interpolated at ``t - delay_s``. (The thesis found a multi-second delay by
hand, from the start of motion; section 5.)

:func:`estimate_delay` finds it automatically:

1. both streams are resampled on one uniform grid (the tracker's median period
   by default): joint speed ``|dq/dt|`` (2-norm over the joints, from the
   angles) and marker speed (mean over the visible markers, spikes from
   outliers clipped); stretches where a stream has a gap are masked;
2. coarse: the lag maximising the normalised (Pearson) cross-correlation of
   the two speed signals over ``|lag| <= max_delay_s``; the difference of the
   motion onsets (first time each speed exceeds 5 % of its 99th percentile
   and 5 times its rest level, the 10th percentile) is
   reported alongside as a check;
3. fine: a parabola through the correlation at the best lag and its two
   neighbours gives the sub-grid peak.

:func:`build_samples` (in :mod:`.samples`, re-exported here) then pairs each tracker
frame with the joint angles at its delayed time. The speed signals and their correlation live in
:mod:`.delay_signals`, the rigid-fit refinement against the model (the one Kabsch implementation,
:func:`powerball_pin.model.rigid_fit.kabsch`) in :mod:`.delay_refinement`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ..errors import MeasurementError
from ..model.robot_model import RobotModel
from .delay_refinement import refine_delay_with_model
from .delay_signals import (
    NS,
    FrameSpeed,
    correlate_speeds,
    grid_speed_joints,
    grid_speed_tracker,
    motion_onset,
    parabolic_peak,
    peak_candidates,
)
from .logs import JointLog, TrackerLog
from .samples import (
    CalibrationSamples,
    SampleSummary,
    build_samples,
    interpolate_joints,
    rigid_outliers,
)

__all__ = [
    "CalibrationSamples",
    "DelayEstimate",
    "SampleSummary",
    "build_samples",
    "estimate_delay",
    "interpolate_joints",
    "rigid_outliers",
]


@dataclass
class _Trial:
    """One delay candidate of estimate_delay: the correlation peak and, once refined against the
    model, its rigid-fit residual."""

    delay: float
    peak: float
    coarse: float
    best: int
    residual: float | None = None

    def residual_key(self) -> float:
        """Sort key for refined trials (every trial sorted by it has a residual)."""
        return float("inf") if self.residual is None else self.residual


@dataclass(frozen=True)
class DelayEstimate:
    """Estimated joint-to-tracker delay (see the module's convention) and diagnostics."""

    delay_s: float
    coarse_delay_s: float
    onset_delay_s: float | None
    correlation: float
    grid_period_s: float
    lags_s: NDArray[np.float64] = field(repr=False)
    correlations: NDArray[np.float64] = field(repr=False)
    warnings: list[str] = field(default_factory=list)
    refined: bool = False
    residual_rms_m: float | None = None
    candidates: tuple[tuple[float, float | None], ...] = ()
    """(delay s, rigid-fit RMS m) of each correlation peak tried; the smallest RMS wins."""
    reliable: bool = True
    """False when the best lag is at the edge of the search range or the refined rigid-fit RMS
    exceeds :data:`UNRELIABLE_RMS_M`: do not calibrate with this delay."""

    def summary(self) -> str:
        """One line for the terminal.

        Returns:
            The delay (s), the correlation peak and grid, the motion-onset check, the rigid-fit
            RMS of the refinement (mm) with the other peaks tried, and the warnings.
        """
        onset = "n/a" if self.onset_delay_s is None else f"{self.onset_delay_s:.4f} s"
        text = (
            f"delay {self.delay_s:.4f} s (joint stamp + delay = tracker time); correlation peak "
            f"{self.correlation:.3f} at grid {self.grid_period_s * 1e3:.2f} ms; motion onset says "
            f"{onset}"
        )
        if self.refined and self.residual_rms_m is not None:
            text += f"; refined by rigid fit to the model, RMS {self.residual_rms_m * 1e3:.3f} mm"
            others = [
                f"{d:.3f} s ({r * 1e3:.1f} mm)"
                for d, r in self.candidates
                if r is not None and d != self.delay_s
            ]
            if others:
                text += f" (other correlation peaks: {', '.join(others)})"
        return text + "".join(f"; warning: {w}" for w in self.warnings)


UNRELIABLE_RMS_M = 0.02
"""Rigid-fit RMS (m) above which a delay is not trusted: at the right delay the markers fit the
nominal model to its errors plus noise (about 1 mm in the simulated runs); a wrong one leaves tens
of centimetres."""

CANDIDATE_PEAKS = 6
"""Correlation peaks tried by the rigid-fit refinement (a joint-by-joint run correlates at several
lags), plus the peak nearest the motion-onset difference."""
SCREEN_FRAMES = 400
"""Tracker frames of the quick rigid-fit screening of each candidate (the best two are refined
fully)."""
CANDIDATE_SEPARATION_S = 0.5
"""Minimum spacing (s) of candidate peaks."""


def estimate_delay(
    joints: JointLog,
    tracker: TrackerLog,
    max_delay_s: float = 5.0,
    grid_period_s: float | None = None,
    max_gap_s: float = 0.1,
    model: RobotModel | None = None,
    refine: bool = True,
    refine_range_s: float = 0.25,
    max_frames: int = 1500,
) -> DelayEstimate:
    """Delay ``d`` such that a joint sample stamped ``t`` happened at tracker time ``t + d`` (s).

    1. coarse: cross-correlation of joint speed and marker speed on a 40 ms grid
       over ``|d| <= max_delay_s`` (:mod:`.delay_signals`);
    2. the same on the tracker's frame period (or ``grid_period_s``) around it,
       with a parabolic peak;
    3. (``refine``) the delay within ``+-refine_range_s`` that minimises the RMS
       of a rigid fit of the markers to the flange poses of ``model`` at the
       delayed joint angles, fitting the camera pose and marker offsets
       (``max_frames`` frames used; :mod:`.delay_refinement`). This is done
       around the :data:`CANDIDATE_PEAKS` highest correlation peaks and the one
       nearest the motion-onset difference (a quick screening of each, then the
       best two in full), and the smallest RMS wins: a joint-by-joint run, where
       every move has a similar speed profile, also correlates moves away.

    Streams are masked across gaps longer than ``max_gap_s``.

    Args:
        joints: the joint log (rad, ns).
        tracker: the tracker log (m, ns).
        max_delay_s: half-width of the search, s.
        grid_period_s: the fine grid, s (default: the tracker's median frame period).
        max_gap_s: gap of either stream beyond which it is masked, s.
        model: the model of the refinement (default: the nominal Powerball).
        refine: run step 3.
        refine_range_s: half-width of the refinement, s.
        max_frames: tracker frames used by the refinement.

    Returns:
        :class:`DelayEstimate` with the delay (s), the diagnostics and ``reliable`` (False: do not
        calibrate with it).

    Raises:
        MeasurementError: fewer than 3 samples or frames, a non-positive range or grid, logs that do
            not overlap within the search range, too few frames with a visible marker.
    """
    period_ns, max_gap_ns = _grid(joints, tracker, max_delay_s, grid_period_s, max_gap_s)
    coarse_period_ns = max(period_ns, 40_000_000)
    frame_speed = FrameSpeed.of(tracker)  # once: every correlation below resamples it
    lags, correlations = correlate_speeds(
        joints, tracker, frame_speed, coarse_period_ns, 0.0, max_delay_s, max_gap_ns
    )
    if not np.any(np.isfinite(correlations)):
        raise MeasurementError(_no_overlap_message(joints, tracker, max_delay_s))
    onset_delay = _onset_delay(joints, tracker, frame_speed, period_ns, max_gap_ns)
    candidates = peak_candidates(lags, correlations, CANDIDATE_PEAKS if refine else 1,
                                  separation_s=CANDIDATE_SEPARATION_S)
    if refine and onset_delay is not None and abs(onset_delay) <= max_delay_s:
        candidates += _onset_candidate(lags, correlations, onset_delay, candidates)
    trials = [
        _fine_trial(joints, tracker, frame_speed, period_ns, coarse_period_ns, max_gap_ns,
                    coarse, float(correlations[best]), best)
        for coarse, best in candidates
    ]
    notes: list[str] = []
    refined_trials: list[_Trial] = []
    if refine:
        from ..model.model_file import default_model

        refined_trials = _refine_trials(
            model or default_model(), joints, tracker, trials, period_ns, max_gap_s,
            refine_range_s, max_frames, notes,
        )
    chosen = min(refined_trials, key=_Trial.residual_key) if refined_trials else trials[0]
    at_edge = chosen.best in (0, lags.size - 1)
    notes += _warnings(chosen, onset_delay, at_edge, bool(refined_trials), max_delay_s)
    residual = chosen.residual
    reliable = (not at_edge) and (
        not refined_trials or residual is None or residual <= UNRELIABLE_RMS_M
    )
    tried = tuple(
        (float(trial.delay), None if trial.residual is None else float(trial.residual))
        for trial in trials
    )
    return DelayEstimate(
        chosen.delay,
        chosen.coarse,
        onset_delay,
        chosen.peak,
        period_ns * NS,
        lags,
        correlations,
        notes,
        bool(refined_trials),
        residual,
        tried,
        reliable,
    )


def _grid(
    joints: JointLog,
    tracker: TrackerLog,
    max_delay_s: float,
    grid_period_s: float | None,
    max_gap_s: float,
) -> tuple[int, int]:
    """The fine grid period and the masking gap (ns), after checking the inputs."""
    if len(joints) < 3 or len(tracker) < 3:
        raise MeasurementError(
            "need at least 3 joint samples and 3 tracker frames to estimate a delay"
        )
    if max_delay_s <= 0:
        raise MeasurementError(f"max_delay_s must be positive, got {max_delay_s}")
    period = (
        float(np.median(np.diff(tracker.timestamps_ns))) * NS
        if grid_period_s is None
        else grid_period_s
    )
    if not period > 0:
        raise MeasurementError(f"grid period must be positive, got {period}")
    return max(round(period * 1e9), 1), int(max_gap_s * 1e9)


def _no_overlap_message(joints: JointLog, tracker: TrackerLog, max_delay_s: float) -> str:
    """The one line for logs whose speed signals never overlap within the search range."""
    joint_span = (joints.timestamps_ns[-1] - joints.timestamps_ns[0]) * NS
    tracker_span = (tracker.timestamps_ns[-1] - tracker.timestamps_ns[0]) * NS
    start_gap = (tracker.timestamps_ns[0] - joints.timestamps_ns[0]) * NS
    return (
        "the joint and tracker logs do not overlap in time within the delay search range "
        f"+-{max_delay_s} s (joint log {len(joints)} samples over {joint_span:.6g} s, tracker "
        "log "
        f"{len(tracker)} frames over {tracker_span:.6g} s, starting {start_gap:+.6g} s apart; "
        "timestamps must be integer nanoseconds on comparable clocks)"
    )


def _onset_delay(
    joints: JointLog, tracker: TrackerLog, frame_speed: FrameSpeed, period_ns: int, max_gap_ns: int
) -> float | None:
    """Tracker motion onset minus joint motion onset (s), or None when either stream never moves."""
    gap_ns = max(max_gap_ns, 3 * period_ns)
    onset_grid = np.arange(
        joints.timestamps_ns[0], joints.timestamps_ns[-1], period_ns, dtype=np.int64
    )
    onset_joint = motion_onset(onset_grid, grid_speed_joints(joints, onset_grid, gap_ns))
    tracker_grid = np.arange(
        tracker.timestamps_ns[0], tracker.timestamps_ns[-1], period_ns, dtype=np.int64
    )
    onset_tracker = motion_onset(
        tracker_grid, grid_speed_tracker(frame_speed, tracker_grid, gap_ns)
    )
    return None if onset_joint is None or onset_tracker is None else onset_tracker - onset_joint


def _onset_candidate(
    lags: NDArray[np.float64],
    correlations: NDArray[np.float64],
    onset_delay: float,
    candidates: list[tuple[float, int]],
) -> list[tuple[float, int]]:
    """The correlation peak nearest the motion-onset difference, unless a candidate is that near."""
    near = np.flatnonzero(np.abs(lags - onset_delay) <= CANDIDATE_SEPARATION_S)
    if not (near.size and np.any(np.isfinite(correlations[near]))):
        return []
    index = int(near[np.nanargmax(correlations[near])])
    if all(abs(lags[index] - lag) >= 0.5 * CANDIDATE_SEPARATION_S for lag, _ in candidates):
        return [(float(lags[index]), index)]
    return []


def _fine_trial(
    joints: JointLog,
    tracker: TrackerLog,
    frame_speed: FrameSpeed,
    period_ns: int,
    coarse_period_ns: int,
    max_gap_ns: int,
    coarse: float,
    coarse_peak: float,
    best: int,
) -> _Trial:
    """A coarse candidate refined on the fine grid around it, with a parabolic peak."""
    fine_lags, fine_correlations = correlate_speeds(
        joints, tracker, frame_speed, period_ns, coarse, 3 * coarse_period_ns * NS, max_gap_ns
    )
    if np.any(np.isfinite(fine_correlations)):
        delay, peak, _ = parabolic_peak(fine_lags, fine_correlations)
    else:  # pragma: no cover - the coarse search succeeded on the same data
        delay, peak = coarse, coarse_peak
    return _Trial(delay, peak, coarse, best)


def _refine_trials(
    model: RobotModel,
    joints: JointLog,
    tracker: TrackerLog,
    trials: list[_Trial],
    period_ns: int,
    max_gap_s: float,
    refine_range_s: float,
    max_frames: int,
    notes: list[str],
) -> list[_Trial]:
    """Screen every trial by a short rigid-fit scan, then refine the best two fully (in place).

    A periodic motion (one joint after another) correlates at several lags: the delayed joint
    angles that explain the markers best (smallest rigid-fit residual against ``model``) win.
    Returns the fully refined trials (empty when none could be screened).
    """
    for trial in trials:
        try:
            trial.residual = refine_delay_with_model(
                model, joints, tracker, trial.delay, 2 * period_ns * NS, max_gap_s,
                SCREEN_FRAMES, scan_points=5, polish=False,
            )[1]
        except ValueError as error:
            notes.append(f"not refined at {trial.delay:.3f} s: {error}")
    screened = sorted(
        (trial for trial in trials if trial.residual is not None), key=_Trial.residual_key
    )[:2]
    for trial in screened:
        trial.delay, trial.residual = refine_delay_with_model(
            model, joints, tracker, trial.delay, refine_range_s, max_gap_s, max_frames
        )
    return screened


def _warnings(
    chosen: _Trial, onset_delay: float | None, at_edge: bool, refined: bool, max_delay_s: float
) -> list[str]:
    """What the diagnostics of the chosen delay say against it."""
    notes = []
    delay, residual = chosen.delay, chosen.residual
    if onset_delay is not None and abs(onset_delay - delay) > 1.0:
        notes.append(f"motion onsets differ by {onset_delay:.3f} s, the estimate is {delay:.3f} s")
    if chosen.peak < 0.5:
        notes.append(f"weak correlation peak {chosen.peak:.2f}: is there motion in both logs?")
    if at_edge:
        notes.append(f"the best lag is at the edge of the search range +-{max_delay_s} s")
    if refined and residual is not None and residual > UNRELIABLE_RMS_M:
        notes.append(
            f"the markers do not fit the model at this delay (rigid-fit RMS {residual * 1e3:.1f} "
            "mm > "
            f"{UNRELIABLE_RMS_M * 1e3:g} mm): the true delay is probably outside +-{max_delay_s} s "
            "or the logs do not belong together"
        )
    return notes
