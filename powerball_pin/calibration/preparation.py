"""Checks and preparation of the samples before a calibration fit.

:func:`check_observations` refuses data that cannot calibrate anything (no marker seen, a joint
that never moved); :func:`check_data_sufficiency` refuses too little data, decided by equations
against identifiable parameters (not by a pose count):

    3 x (distinct training poses x markers seen) >= EQUATIONS_PER_PARAMETER x identifiable
    parameters

where repeated readings of one pose count once (they average noise, they add no geometry) and
the identifiable parameters are those of the same parameter space on a generic design
(:func:`generic_free_count`: the identifiability analysis at :data:`GENERIC_POSES` random
configurations), so a small data set cannot lower the count by being rank deficient;
:func:`drop_unseen_markers` leaves out markers never seen; :func:`joint_velocities` gives the
samples the joint velocities (rad/s) of the residual-delay column (the joint log's, else central
differences of q within continuous stretches, see
:func:`.observations.central_difference_velocities`); rows faster than a multiple of the joint
velocity limits are not a continuous motion (e.g. static poses in a row) and get none.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ..errors import CalibrationError
from ..model.robot_model import RobotModel
from .identifiability import analyse_identifiability
from .measurement_model import MarkerMeasurementModel, gravity_torques_for
from .observations import MarkerObservations, central_difference_velocities
from .parameters import ParameterSpace
from .validation import time_block_split

MIN_POSES = 3
"""Distinct poses below which not even the camera pose can be aligned."""
EQUATIONS_PER_PARAMETER = 2.0
"""Equations (3 per seen marker position of a distinct training pose) per identifiable parameter a
calibration needs at least: twice the unknowns, so the residual variance and the held-out test
have as many degrees of freedom as the fit."""
GENERIC_POSES = 60
"""Random configurations of the generic design behind :func:`generic_free_count`."""


def check_observations(observations: MarkerObservations, min_joint_range: float) -> None:
    """Clear errors for data that cannot calibrate anything.

    Args:
        observations: the samples.
        min_joint_range: the range every joint must have moved through, rad.

    Raises:
        CalibrationError: no marker seen in any sample, or a joint whose range is below
            ``min_joint_range`` (naming it and its range in degrees).
    """
    n = observations.sample_count
    if observations.measurement_count == 0:
        raise CalibrationError(
            f"all markers were lost: none of {', '.join(observations.marker_names)} is seen "
            f"in any of the {n} samples"
        )
    ranges = np.ptp(observations.q, axis=0)
    still = [
        f"joint {j + 1} (range {math.degrees(r):.2f} deg)"
        for j, r in enumerate(ranges)
        if r < min_joint_range
    ]
    if still:
        raise CalibrationError(
            f"{', '.join(still)} never moved by {math.degrees(min_joint_range):.1f} deg or more: "
            "the data cannot calibrate it; move every joint"
        )


def drop_unseen_markers(observations: MarkerObservations) -> tuple[MarkerObservations, list[str]]:
    """Leave out the markers never seen.

    Args:
        observations: the samples.

    Returns:
        (the observations without those markers, their names).
    """
    seen = np.asarray(observations.valid.any(axis=0))
    if seen.all():
        return observations, []
    dropped = [name for name, s in zip(observations.marker_names, seen, strict=True) if not s]
    kept = MarkerObservations(
        observations.q,
        observations.positions[:, seen],
        tuple(np.array(observations.marker_names)[seen]),
        observations.timestamps_ns,
        observations.dq,
    )
    return kept, dropped


def joint_velocities(
    observations: MarkerObservations,
    nominal: RobotModel,
    limit_factor: float = 1.5,
) -> tuple[MarkerObservations, str, str | None]:
    """Observations with usable joint velocities (NaN rows elsewhere), their source and a note.

    Source: the samples' ``dq`` (joint log), else central differences of q
    over the timestamps within continuous stretches, else none. Rows with a
    joint faster than ``limit_factor`` x its velocity limit are not a
    continuous motion and lose their velocity.

    Args:
        observations: the samples.
        nominal: the model whose joint velocity limits (rad/s) bound a continuous motion.
        limit_factor: multiple of the limits beyond which a row has no usable velocity.

    Returns:
        (observations with ``dq`` (N, 6) rad/s or None, the source: "joint log", "central
        differences" or "none", a note for the report or None).
    """
    if observations.dq is not None:
        dq, source = observations.dq, "joint log"
    elif observations.timestamps_ns is not None:
        dq, source = (
            central_difference_velocities(observations.q, observations.timestamps_ns),
            "central differences",
        )
    else:
        return observations, "none", None
    with np.errstate(invalid="ignore"):
        too_fast = np.any(np.abs(dq) > limit_factor * nominal.velocity_limits(), axis=1)
    dq = np.where(too_fast[:, None], np.nan, dq)
    usable = int(np.isfinite(dq).all(axis=1).sum())
    n = observations.sample_count
    if usable == 0:
        return (
            observations.with_velocities(None),
            "none",
            (
                f"no usable joint velocity ({source}: {int(too_fast.sum())} of {n} samples faster "
                "than "
                f"{limit_factor:g} x the velocity limits, the others without neighbours): no delay "
                "refinement"
            ),
        )
    note = None
    if usable < n:
        note = (
            f"{n - usable} of {n} samples have no usable joint velocity ({source}; stretch ends, "
            "gaps or "
            f"{int(too_fast.sum())} faster than {limit_factor:g} x the velocity limits): their "
            "delay column is 0"
        )
    return observations.with_velocities(dq), source, note


def generic_free_count(robot: RobotModel, space: ParameterSpace, vector: NDArray[np.float64],
                       fixed_reasons: dict[str, str], forced_fixed: tuple[str, ...],
                       tolerance: float, with_torques: bool) -> int:
    """Identifiable parameters of ``space`` on a generic design: :data:`GENERIC_POSES` random
    configurations (fixed seed), every marker seen, no joint velocities.

    Args:
        robot: the nominal model (limits, masses).
        space: the parameter space of the calibration (all its parameters).
        vector: the start vector.
        fixed_reasons: the entries fixed up front (switched-off or inapplicable terms).
        forced_fixed: names fixed by the user.
        tolerance: the identifiability tolerance.
        with_torques: give the compliance columns their gravity torques.

    Returns:
        The free-parameter count of the identifiability analysis on that design.
    """
    q = robot.random_configurations(GENERIC_POSES, np.random.default_rng(0))
    positions = np.zeros((GENERIC_POSES, space.marker_count, 3))
    observations = MarkerObservations(q, positions, tuple(space.marker_names))
    torques = gravity_torques_for(robot, q) if with_torques else None
    measurement = MarkerMeasurementModel(robot, observations, space, torques)
    normal = measurement.normal_equations(vector, free_only=False)[0]
    report = analyse_identifiability(normal, space, tolerance, forced_fixed=forced_fixed,
                                     fixed_reasons=fixed_reasons)
    return int(report.free.sum())


def training_group_count(groups: int, holdout_fraction: float, holdout_blocks: int) -> int:
    """Groups left for training by the held-out split of ``groups`` poses.

    Args:
        groups: distinct poses.
        holdout_fraction: the share held out.
        holdout_blocks: the held-out split's block count.

    Returns:
        The training poses of :func:`.validation.time_block_split` over whole poses.
    """
    return int(time_block_split(groups, holdout_fraction, min(holdout_blocks, groups),
                                min_block=1)[0].size)


def check_data_sufficiency(poses: int, points_per_pose: float, training_equations: int,
                           identifiable: int, marker_count: int, holdout_fraction: float,
                           holdout_blocks: int) -> None:
    """Refuse too little data with one line that says how many poses of how many points are needed.

    Args:
        poses: distinct poses in the data.
        points_per_pose: marker positions seen per pose (mean).
        training_equations: 3 x the seen (distinct training pose, marker) pairs.
        identifiable: identifiable parameters with the data's markers
            (:func:`generic_free_count`).
        marker_count: markers in the data (3 offsets each among ``identifiable``).
        holdout_fraction: the share of poses held out.
        holdout_blocks: the held-out split's block count.

    Raises:
        CalibrationError: fewer than :data:`EQUATIONS_PER_PARAMETER` equations per identifiable
            parameter, or fewer than :data:`MIN_POSES` poses.
    """
    if poses >= MIN_POSES and training_equations >= EQUATIONS_PER_PARAMETER * identifiable:
        return

    def needed(points: int) -> int:
        unknowns = identifiable + 3 * (points - marker_count)
        count = MIN_POSES
        while (3 * points * training_group_count(count, holdout_fraction, holdout_blocks)
               < EQUATIONS_PER_PARAMETER * unknowns):
            count += 1
        return count

    points = max(1, round(points_per_pose))
    alternatives = "" if points >= 3 else f" (or {needed(3)} poses of 3 points)"
    raise CalibrationError(
        f"too little data: {poses} poses x {points_per_pose:.3g} "
        f"point{'' if points_per_pose == 1 else 's'} give {training_equations} "
        f"training equations for {identifiable} identifiable parameters (at least "
        f"{EQUATIONS_PER_PARAMETER:g} per parameter); measure at least {needed(points)} poses of "
        f"{points} point{'s' if points > 1 else ''}{alternatives}"
    )
