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
frame with the joint angles at its delayed time. The rigid fit of the refinement
uses the one Kabsch implementation, :func:`powerball_pin.model.rigid_fit.kabsch`.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import median_filter

from ..errors import MeasurementError
from ..model.rigid_fit import kabsch
from ..model.robot_model import RobotModel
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

NS = 1e-9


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


def _grid_speed_joints(
    joints: JointLog, grid_ns: NDArray[np.int64], max_gap_ns: int
) -> NDArray[np.float64]:
    """Joint speed norm on ``grid_ns`` (joint clock), from q interpolated on the grid; NaN outside
    and in gaps."""
    t = joints.timestamps_ns
    inside = (grid_ns >= t[0]) & (grid_ns <= t[-1])
    index = np.clip(np.searchsorted(t, grid_ns), 1, t.size - 1)
    usable = inside & ((t[index] - t[index - 1]) <= max_gap_ns)
    q = np.column_stack(
        [np.interp(grid_ns.astype(float), t.astype(float), column) for column in joints.q.T]
    )
    q[~usable] = np.nan
    speed = np.full(grid_ns.size, np.nan)
    step = (grid_ns[2:] - grid_ns[:-2]) * NS
    speed[1:-1] = np.linalg.norm(q[2:] - q[:-2], axis=1) / step
    valid = np.isfinite(speed)
    if valid.sum() > 5:
        speed[valid] = median_filter(speed[valid], size=5, mode="nearest")
    return speed


def _grid_speed_tracker(
    tracker: TrackerLog, grid_ns: NDArray[np.int64], max_gap_ns: int
) -> NDArray[np.float64]:
    """Mean marker speed on ``grid_ns``, NaN where no marker was seen in consecutive frames."""
    t = tracker.timestamps_ns
    dt = np.diff(t) * NS
    step = (
        np.linalg.norm(np.diff(tracker.positions, axis=0), axis=2) / dt[:, None]
    )  # (M-1, K), NaN if lost
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: no marker in both frames
        speed = np.nanmedian(step, axis=1)
    valid = np.isfinite(speed)
    if valid.sum() < 2:
        raise MeasurementError(
            "the tracker log has too few consecutive frames with a visible marker to find a delay"
        )
    # an outlier makes a two-frame spike: a running median over 5 frames removes it
    speed[valid] = median_filter(speed[valid], size=5, mode="nearest")
    midpoints = (t[:-1] + np.diff(t) // 2)
    values = np.interp(grid_ns.astype(float), midpoints[valid].astype(float), speed[valid])
    values[(grid_ns < midpoints[valid][0]) | (grid_ns > midpoints[valid][-1])] = np.nan
    index = np.clip(np.searchsorted(midpoints[valid], grid_ns), 1, int(valid.sum()) - 1)
    span = midpoints[valid][index] - midpoints[valid][index - 1]
    values[span > max_gap_ns] = np.nan
    return values


def _onset(times_ns: NDArray[np.int64], speed: NDArray[np.float64], hold: int = 10) -> float | None:
    """Start of the first motion: the speed exceeds its threshold for ``hold`` grid points; back to
    2x rest."""
    valid = np.isfinite(speed)
    if not valid.any():
        return None
    rest, high = np.percentile(speed[valid], [10, 99])
    threshold = max(5.0 * rest, 0.05 * high)
    if threshold <= 0:
        return None
    moving = (valid & (speed > threshold)).astype(int)
    run = np.convolve(moving, np.ones(hold, dtype=int), mode="valid")
    first = np.flatnonzero(run == hold)
    if first.size == 0:
        return None
    # walk back from the sustained crossing to where the speed left its rest level
    start = int(first[0])
    floor = 2.0 * rest
    while start > 0 and np.isfinite(speed[start - 1]) and speed[start - 1] > floor:
        start -= 1
    return float(times_ns[start]) * NS


def _pearson_by_lag(
    a: NDArray[np.float64], b: NDArray[np.float64], lags: NDArray[np.int64], min_overlap: int
) -> NDArray[np.float64]:
    """corr(a[n], b[n - lag]) over the overlap where both are finite, for each integer lag."""
    result = np.full(lags.size, np.nan)
    count = a.size
    for i, lag in enumerate(lags.tolist()):
        if lag >= 0:
            x, y = a[lag:], b[: count - lag]
        else:
            x, y = a[: count + lag], b[-lag:]
        both = np.isfinite(x) & np.isfinite(y)
        if both.sum() < min_overlap:
            continue
        x, y = x[both], y[both]
        x = x - x.mean()
        y = y - y.mean()
        denominator = np.sqrt(np.dot(x, x) * np.dot(y, y))
        if denominator > 0:
            result[i] = np.dot(x, y) / denominator
    return result


def _correlate(
    joints: JointLog,
    tracker: TrackerLog,
    period_ns: int,
    centre_s: float,
    half_range_s: float,
    max_gap_ns: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pearson correlation of marker speed against joint speed for delays ``centre +- half_range``
    (s)."""
    shift_ns = round(centre_s * 1e9)
    start = max(tracker.timestamps_ns[0], joints.timestamps_ns[0] + shift_ns) - int(
        half_range_s * 1e9
    )
    stop = min(tracker.timestamps_ns[-1], joints.timestamps_ns[-1] + shift_ns) + int(
        half_range_s * 1e9
    )
    if stop <= start:
        raise MeasurementError(
            "the joint and tracker logs do not overlap in time within the delay search range"
        )
    grid = np.arange(start, stop + period_ns, period_ns, dtype=np.int64)
    gap = max(max_gap_ns, 3 * period_ns)
    marker_speed = _grid_speed_tracker(tracker, grid, gap)
    joint_speed = _grid_speed_joints(joints, grid - shift_ns, gap)
    max_lag = int(np.ceil(half_range_s / (period_ns * NS)))
    lags = np.arange(-max_lag, max_lag + 1)
    overlap = max(
        10, int(0.2 * min(np.isfinite(joint_speed).sum(), np.isfinite(marker_speed).sum()))
    )
    correlations = _pearson_by_lag(marker_speed, joint_speed, lags, overlap)
    return np.asarray(centre_s + lags * period_ns * NS, dtype=np.float64), correlations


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


def _peak_candidates(lags: NDArray[np.float64], values: NDArray[np.float64], count: int,
                     separation_s: float) -> list[tuple[float, int]]:
    """Up to ``count`` highest local maxima (parabolic lag, index), at least ``separation_s`` apart.
    """
    finite = np.where(np.isfinite(values), values, -np.inf)
    order = np.argsort(finite)[::-1]
    chosen: list[int] = []
    for index in order:
        if not np.isfinite(finite[index]) or len(chosen) == count:
            break
        if all(abs(lags[index] - lags[other]) >= separation_s for other in chosen):
            chosen.append(int(index))
    result = []
    for index in chosen:
        window = slice(max(index - 1, 0), min(index + 2, lags.size))
        lag, _, local = _parabolic_peak(lags[window], values[window])
        result.append((lag, window.start + local))
    return result


def _parabolic_peak(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float, int]:
    best = int(np.nanargmax(y))
    offset = 0.0
    if 0 < best < y.size - 1 and np.all(np.isfinite(y[best - 1: best + 2])):
        left, centre, right = y[best - 1: best + 2]
        curvature = left - 2 * centre + right
        if curvature < 0:
            offset = float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
    step = float(x[1] - x[0]) if x.size > 1 else 0.0
    return float(x[best] + offset * step), float(y[best]), best


def _rigid_fit(
    flange: NDArray[np.float64],
    positions: NDArray[np.float64],
    visible: NDArray[np.bool_],
    offsets: NDArray[np.float64],
    iterations: int = 12,
) -> tuple[float, NDArray[np.float64]]:
    """RMS of the best rigid fit ``p = T (T_flange o_k)`` over camera pose T and marker offsets o_k.

    Alternates Kabsch (camera pose given offsets) and a linear solve (offsets given the pose).
    """
    rotation_f, translation_f = flange[:, :3, :3], flange[:, :3, 3]
    measured = positions[visible]
    residual = np.inf
    for _ in range(iterations):
        world = np.matmul(rotation_f, offsets.T).transpose(0, 2, 1) + translation_f[:, None, :]
        source = world[visible]
        camera = kabsch(source, measured, check_degenerate=False)
        rotation_c, translation_c = camera[:3, :3], camera[:3, 3]
        residual = float(
            np.sqrt(
                np.mean(np.sum((source @ rotation_c.T + translation_c - measured) ** 2, axis=1))
            )
        )
        in_world = (positions - translation_c) @ rotation_c  # rotation_c^T (p - t)
        in_flange = np.matmul(
            in_world - translation_f[:, None, :], rotation_f
        )  # R_f^T (w - t_f), row vectors
        for k in range(offsets.shape[0]):
            if visible[:, k].any():
                offsets[k] = in_flange[visible[:, k], k].mean(axis=0)
    return residual, offsets


def _refine_with_model(
    model: RobotModel,
    joints: JointLog,
    tracker: TrackerLog,
    centre_s: float,
    half_range_s: float,
    max_gap_s: float,
    max_frames: int,
    scan_points: int = 21,
    polish: bool = True,
) -> tuple[float, float]:
    """Delay minimising the rigid-fit residual of the markers against the model's flange poses
    (a scan of ``scan_points`` over ``centre_s +- half_range_s``, then a bounded search if
    ``polish``)."""
    from scipy.optimize import minimize_scalar

    from ..model.dh_kinematics import joint_frame_transforms

    t = joints.timestamps_ns
    visible = tracker.visible & ~rigid_outliers(tracker.positions, 0.002)
    usable = visible.any(axis=1)
    for shift in (centre_s - half_range_s, centre_s, centre_s + half_range_s):
        query = tracker.timestamps_ns - round(shift * 1e9)
        inside = (query >= t[0]) & (query <= t[-1])
        index = np.clip(np.searchsorted(t, query), 1, t.size - 1)
        usable &= inside & ((t[index] - t[index - 1]) * NS <= max_gap_s)
    frames = np.flatnonzero(usable)
    if frames.size < 20:
        raise MeasurementError("too few tracker frames overlap the joint log to refine the delay")
    frames = frames[
        np.linspace(0, frames.size - 1, min(max_frames, frames.size)).round().astype(int)
    ]
    positions = np.where(visible[frames, :, None], tracker.positions[frames], 0.0)
    mask = visible[frames]
    offsets = np.zeros((tracker.positions.shape[1], 3))
    _rigid_fit(
        joint_frame_transforms(
            model,
            interpolate_joints(joints, tracker.timestamps_ns[frames] - round(centre_s * 1e9))[0],
        )[:, -1],
        positions,
        mask,
        offsets,
        20,
    )

    def residual(delay: float) -> float:
        q, _, _ = interpolate_joints(joints, tracker.timestamps_ns[frames] - round(delay * 1e9))
        flange = joint_frame_transforms(model, q)[:, -1]
        value, _ = _rigid_fit(flange, positions, mask, offsets.copy(), 5)
        return value

    scan = np.linspace(centre_s - half_range_s, centre_s + half_range_s, scan_points)
    values = np.array([residual(d) for d in scan])
    best = int(np.argmin(values))
    if not polish:
        return float(scan[best]), float(values[best])
    low, high = scan[max(best - 1, 0)], scan[min(best + 1, scan.size - 1)]
    result = minimize_scalar(
        residual, bounds=(low, high), method="bounded", options={"xatol": 2e-4}
    )
    if not result.success or result.fun > values[best]:
        return float(scan[best]), float(values[best])
    return float(result.x), float(result.fun)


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
    """Delay ``d`` such that a joint sample stamped ``t`` happened at tracker time ``t + d``
    (seconds).

    1. coarse: cross-correlation of joint speed and marker speed on a 40 ms grid over ``|d| <=
    max_delay_s``; 2. the same on the tracker's frame period (or ``grid_period_s``) around it, with
    a parabolic peak; 3. (``refine``) the delay within ``+-refine_range_s`` that minimises the RMS
    of a rigid fit of the
       markers to the flange poses of ``model`` (default: the nominal Powerball) at the delayed
       joint angles, fitting the camera pose and marker offsets (``max_frames`` frames used). This
       is done around the :data:`CANDIDATE_PEAKS` highest correlation peaks and the one nearest the
       motion-onset difference (a quick screening of each, then the best two in full), and the
       smallest RMS wins: a joint-by-joint run, where every move has a similar speed profile, also
       correlates moves away.

    Streams are masked across gaps longer than ``max_gap_s``.
    """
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
    period_ns = max(round(period * 1e9), 1)
    max_gap_ns = int(max_gap_s * 1e9)
    coarse_period_ns = max(period_ns, 40_000_000)
    lags, correlations = _correlate(joints, tracker, coarse_period_ns, 0.0, max_delay_s, max_gap_ns)
    if not np.any(np.isfinite(correlations)):
        joint_span = (joints.timestamps_ns[-1] - joints.timestamps_ns[0]) * NS
        tracker_span = (tracker.timestamps_ns[-1] - tracker.timestamps_ns[0]) * NS
        start_gap = (tracker.timestamps_ns[0] - joints.timestamps_ns[0]) * NS
        raise MeasurementError(
            "the joint and tracker logs do not overlap in time within the delay search range "
            f"+-{max_delay_s} s (joint log {len(joints)} samples over {joint_span:.6g} s, tracker "
            "log "
            f"{len(tracker)} frames over {tracker_span:.6g} s, starting {start_gap:+.6g} s apart; "
            "timestamps must be integer nanoseconds on comparable clocks)"
        )
    onset_grid = np.arange(
        joints.timestamps_ns[0], joints.timestamps_ns[-1], period_ns, dtype=np.int64
    )
    onset_joint = _onset(
        onset_grid, _grid_speed_joints(joints, onset_grid, max(max_gap_ns, 3 * period_ns))
    )
    tracker_grid = np.arange(
        tracker.timestamps_ns[0], tracker.timestamps_ns[-1], period_ns, dtype=np.int64
    )
    onset_tracker = _onset(
        tracker_grid, _grid_speed_tracker(tracker, tracker_grid, max(max_gap_ns, 3 * period_ns))
    )
    onset_delay = (
        None if onset_joint is None or onset_tracker is None else onset_tracker - onset_joint
    )

    candidates = _peak_candidates(lags, correlations, CANDIDATE_PEAKS if refine else 1,
                                  separation_s=CANDIDATE_SEPARATION_S)
    if refine and onset_delay is not None and abs(onset_delay) <= max_delay_s:
        # the correlation peak nearest the motion onset, as one more candidate
        near = np.flatnonzero(np.abs(lags - onset_delay) <= CANDIDATE_SEPARATION_S)
        if near.size and np.any(np.isfinite(correlations[near])):
            index = int(near[np.nanargmax(correlations[near])])
            if all(abs(lags[index] - lag) >= 0.5 * CANDIDATE_SEPARATION_S for lag, _ in candidates):
                candidates.append((float(lags[index]), index))
    notes: list[str] = []
    trials: list[_Trial] = []
    for coarse, best in candidates:
        fine_lags, fine_correlations = _correlate(
            joints, tracker, period_ns, coarse, 3 * coarse_period_ns * NS, max_gap_ns
        )
        if np.any(np.isfinite(fine_correlations)):
            delay, peak, _ = _parabolic_peak(fine_lags, fine_correlations)
        else:  # pragma: no cover - the coarse search succeeded on the same data
            delay, peak = coarse, float(correlations[best])
        trials.append(_Trial(delay, peak, coarse, best))
    refined = False
    if refine:
        from ..model.model_file import default_model

        # a periodic motion (one joint after another) correlates at several lags: keep the one whose
        # delayed joint angles explain the markers best (smallest rigid-fit residual against the
        # model). Screen every candidate with a short scan, then refine the best two fully.
        nominal = model or default_model()
        for trial in trials:
            try:
                trial.residual = _refine_with_model(
                    nominal,
                    joints,
                    tracker,
                    trial.delay,
                    2 * period_ns * NS,
                    max_gap_s,
                    SCREEN_FRAMES,
                    scan_points=5,
                    polish=False,
                )[1]
            except ValueError as error:
                notes.append(f"not refined at {trial.delay:.3f} s: {error}")
        screened = sorted(
            (trial for trial in trials if trial.residual is not None), key=_Trial.residual_key
        )
        screened = screened[:2]
        for trial in screened:
            trial.delay, trial.residual = _refine_with_model(
                nominal, joints, tracker, trial.delay, refine_range_s, max_gap_s, max_frames
            )
            refined = True
    if refined:
        chosen = min(screened, key=_Trial.residual_key)
    else:
        chosen = trials[0]
    delay, peak, coarse, best, residual = (
        chosen.delay, chosen.peak, chosen.coarse, chosen.best, chosen.residual
    )
    at_edge = best in (0, lags.size - 1)
    if onset_delay is not None and abs(onset_delay - delay) > 1.0:
        notes.append(f"motion onsets differ by {onset_delay:.3f} s, the estimate is {delay:.3f} s")
    if peak < 0.5:
        notes.append(f"weak correlation peak {peak:.2f}: is there motion in both logs?")
    if at_edge:
        notes.append(f"the best lag is at the edge of the search range +-{max_delay_s} s")
    if refined and residual is not None and residual > UNRELIABLE_RMS_M:
        notes.append(
            f"the markers do not fit the model at this delay (rigid-fit RMS {residual * 1e3:.1f} "
            "mm > "
            f"{UNRELIABLE_RMS_M * 1e3:g} mm): the true delay is probably outside +-{max_delay_s} s "
            "or the logs do not belong together"
        )
    reliable = (not at_edge) and (not refined or residual is None or residual <= UNRELIABLE_RMS_M)
    tried = tuple(
        (float(trial.delay), None if trial.residual is None else float(trial.residual))
        for trial in trials
    )
    return DelayEstimate(
        delay,
        coarse,
        onset_delay,
        peak,
        period_ns * NS,
        lags,
        correlations,
        notes,
        refined,
        residual,
        tried,
        reliable,
    )
