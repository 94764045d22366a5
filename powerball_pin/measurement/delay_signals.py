"""Speed signals of the joint and tracker streams and their cross-correlation over a delay.

Both streams are resampled on one uniform grid: joint speed ``|dq/dt|`` (2-norm over the joints,
from the angles interpolated on the grid) and marker speed (median over the visible markers of the
frame-to-frame speed, spikes from outliers removed by a running median over 5 frames); stretches
where a stream has a gap are NaN. :func:`correlate_speeds` gives the normalised (Pearson)
cross-correlation of the two over a range of lags, :func:`peak_candidates` and
:func:`parabolic_peak` its sub-grid maxima, :func:`motion_onset` the start of the first motion
(used as a check). Used by :func:`powerball_pin.measurement.synchronisation.estimate_delay`.
Times in integer nanoseconds, speeds in rad/s and m/s.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import MeasurementError
from .logs import JointLog, TrackerLog

NS = 1e-9


def grid_speed_joints(
    joints: JointLog, grid_ns: NDArray[np.int64], max_gap_ns: int
) -> NDArray[np.float64]:
    """Joint speed |dq/dt| (2-norm over the joints) on a grid, from q interpolated on it.

    Args:
        joints: the joint log.
        grid_ns: (G,) grid times on the joint clock, integer ns.
        max_gap_ns: joint-log spacing beyond which the grid point is in a gap, ns.

    Returns:
        (G,) rad/s (central differences, running median over 5 points), NaN outside the log and in
        gaps.
    """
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
        from scipy.ndimage import median_filter  # here: building samples needs no SciPy import

        speed[valid] = median_filter(speed[valid], size=5, mode="nearest")
    return speed


@dataclass(frozen=True)
class FrameSpeed:
    """Mean marker speed between consecutive tracker frames (m/s) at the midpoints of the frame
    pairs (integer ns), only where a marker was seen in both frames; spikes removed."""

    midpoints_ns: NDArray[np.int64]
    speed: NDArray[np.float64]

    @classmethod
    def of(cls, tracker: TrackerLog) -> FrameSpeed:
        """The frame-to-frame marker speed of a tracker log (computed once per delay search).

        Args:
            tracker: the tracker log (m, ns).

        Returns:
            :class:`FrameSpeed`.

        Raises:
            MeasurementError: fewer than 2 consecutive frame pairs with a seen marker.
        """
        t = tracker.timestamps_ns
        dt = np.diff(t) * NS
        step = (
            np.linalg.norm(np.diff(tracker.positions, axis=0), axis=2) / dt[:, None]
        )  # (M-1, K), NaN if lost
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN rows: no marker in both
            speed = np.nanmedian(step, axis=1)
        valid = np.isfinite(speed)
        if valid.sum() < 2:
            raise MeasurementError(
                "the tracker log has too few consecutive frames with a visible marker to find a "
                "delay"
            )
        # an outlier makes a two-frame spike: a running median over 5 frames removes it
        from scipy.ndimage import median_filter  # imported by the delay search only

        midpoints = t[:-1] + np.diff(t) // 2
        return cls(midpoints[valid], median_filter(speed[valid], size=5, mode="nearest"))


def grid_speed_tracker(
    frames: FrameSpeed, grid_ns: NDArray[np.int64], max_gap_ns: int
) -> NDArray[np.float64]:
    """Marker speed on a grid, interpolated from the frame-to-frame speed.

    Args:
        frames: the tracker's :class:`FrameSpeed`.
        grid_ns: (G,) grid times on the tracker clock, integer ns.
        max_gap_ns: spacing of the speed samples beyond which the grid point is in a gap, ns.

    Returns:
        (G,) m/s, NaN outside the log, in gaps and where no marker was seen in consecutive frames.
    """
    midpoints = frames.midpoints_ns
    values = np.interp(grid_ns.astype(float), midpoints.astype(float), frames.speed)
    values[(grid_ns < midpoints[0]) | (grid_ns > midpoints[-1])] = np.nan
    index = np.clip(np.searchsorted(midpoints, grid_ns), 1, midpoints.size - 1)
    span = midpoints[index] - midpoints[index - 1]
    values[span > max_gap_ns] = np.nan
    return values


def motion_onset(
    times_ns: NDArray[np.int64], speed: NDArray[np.float64], hold: int = 10
) -> float | None:
    """Start of the first motion: the speed exceeds its threshold for ``hold`` grid points; then
    back to where it left 2 x its rest level.

    The threshold is max(5 x rest, 5 % of the 99th percentile), rest the 10th percentile.

    Args:
        times_ns: (G,) grid times, integer ns.
        speed: (G,) speed on the grid (NaN = unknown).
        hold: grid points the speed must stay above the threshold.

    Returns:
        The onset time, s (``times_ns`` x 1e-9), or None without a sustained motion.
    """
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


def pearson_by_lag(
    a: NDArray[np.float64], b: NDArray[np.float64], lags: NDArray[np.int64], min_overlap: int
) -> NDArray[np.float64]:
    """corr(a[n], b[n - lag]) over the overlap where both are finite, for each integer lag.

    Args:
        a: (G,) first signal.
        b: (G,) second signal, on the same grid.
        lags: integer lags, grid steps.
        min_overlap: finite pairs a lag needs.

    Returns:
        (len(lags),) Pearson correlation, NaN where the overlap is too small or a signal constant.
    """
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


def correlate_speeds(
    joints: JointLog,
    tracker: TrackerLog,
    frame_speed: FrameSpeed,
    period_ns: int,
    centre_s: float,
    half_range_s: float,
    max_gap_ns: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pearson correlation of marker speed against joint speed for delays ``centre +- half_range``.

    Args:
        joints: the joint log.
        tracker: the tracker log.
        frame_speed: the tracker's :class:`FrameSpeed`.
        period_ns: the grid period, ns.
        centre_s: the centre of the delays tried, s.
        half_range_s: their half-width, s.
        max_gap_ns: gap beyond which a stream is masked, ns (at least 3 grid periods).

    Returns:
        (delays s, correlations) of the lags tried.

    Raises:
        MeasurementError: the logs do not overlap within the range.
    """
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
    marker_speed = grid_speed_tracker(frame_speed, grid, gap)
    joint_speed = grid_speed_joints(joints, grid - shift_ns, gap)
    max_lag = int(np.ceil(half_range_s / (period_ns * NS)))
    lags = np.arange(-max_lag, max_lag + 1)
    overlap = max(
        10, int(0.2 * min(np.isfinite(joint_speed).sum(), np.isfinite(marker_speed).sum()))
    )
    correlations = pearson_by_lag(marker_speed, joint_speed, lags, overlap)
    return np.asarray(centre_s + lags * period_ns * NS, dtype=np.float64), correlations


def peak_candidates(lags: NDArray[np.float64], values: NDArray[np.float64], count: int,
                     separation_s: float) -> list[tuple[float, int]]:
    """Up to ``count`` highest local maxima, at least ``separation_s`` apart.

    Args:
        lags: (L,) delays, s.
        values: (L,) correlations (NaN = none).
        count: maxima at most.
        separation_s: their smallest spacing, s.

    Returns:
        (parabolic delay s, index) of each, highest first.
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
        lag, _, local = parabolic_peak(lags[window], values[window])
        result.append((lag, window.start + local))
    return result


def parabolic_peak(x: NDArray[np.float64], y: NDArray[np.float64]) -> tuple[float, float, int]:
    """The maximum of sampled values, refined by a parabola through it and its neighbours.

    Args:
        x: (L,) evenly spaced abscissae.
        y: (L,) values (NaN = none).

    Returns:
        (refined abscissa, the largest value, its index); the offset from the sample is at most
        half a step.
    """
    best = int(np.nanargmax(y))
    offset = 0.0
    if 0 < best < y.size - 1 and np.all(np.isfinite(y[best - 1: best + 2])):
        left, centre, right = y[best - 1: best + 2]
        curvature = left - 2 * centre + right
        if curvature < 0:
            offset = float(np.clip(0.5 * (left - right) / curvature, -0.5, 0.5))
    step = float(x[1] - x[0]) if x.size > 1 else 0.0
    return float(x[best] + offset * step), float(y[best]), best
