"""The calibrated model and the plausibility of the estimate.

:func:`calibrated_model` writes the estimated DH values, betas and compliances into the nominal
model and adds one frame per marker under ``dh_flange`` (DH frame 6); :func:`wrap_angles_near` keeps
the DH angles within pi of the start; :func:`delayed_angles` gives the samples' joint angles as
calibrated (with the residual delay); :func:`plausibility_warnings` names the values that moved
further from nominal than a well-built arm does, and compliances negative beyond 3 sigma. Lengths in
metres, angles in radians, compliances in rad/Nm.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import DH_FLANGE_FRAME, FixedFrame, RobotModel
from ..model.transforms import transform_from_rotation_translation
from .measurement_model import MarkerMeasurementModel
from .parameters import DH_PARAMETER_COUNT, CalibrationState, ParameterSpace
from .result import CalibrationOptions


def wrap_angles_near(vector: NDArray, reference: NDArray) -> NDArray:
    """DH angles moved by multiples of 2 pi to lie within pi of the reference.

    Args:
        vector: a parameter vector (DH values first, 4 per joint).
        reference: the vector whose angles are the reference.

    Returns:
        A copy with every theta offset and alpha within pi of ``reference``'s.
    """
    out = vector.copy()
    angles = np.r_[0:DH_PARAMETER_COUNT:4, 3:DH_PARAMETER_COUNT:4]
    out[angles] = reference[angles] + np.angle(np.exp(1j * (vector[angles] - reference[angles])))
    return out


def delayed_angles(
    measurement: MarkerMeasurementModel, state: CalibrationState
) -> NDArray[np.float64]:
    """q0 - qdot delta: the joint angles as commanded, with the residual delay but without the
    deflection.

    Args:
        measurement: the measurement model of the samples.
        state: the estimate (its residual delay, s).

    Returns:
        (N, 6) rad.
    """
    return measurement.joint_angles(
        replace(state, compliance=np.zeros(6), harmonics=np.zeros((6, 2)))
    )


def calibrated_model(nominal: RobotModel, state: CalibrationState, marker_names: tuple[str, ...],
                     mass_model: RobotModel | None = None) -> RobotModel:
    """The nominal model with the estimated DH values, betas, compliances and joint-angle harmonic
    errors, its frames and the marker frames.

    A compliance estimated below zero (noise around a stiff joint; beyond 3 sigma it is also a
    warning of :func:`plausibility_warnings`) is written as 0 rad/Nm, the physical bound, which
    the model file requires; ``report.json`` keeps the estimate and its sigma.

    Marker k becomes a fixed frame named after it under ``dh_flange`` (offset, no rotation), so
    ``powerball fk --model model_calibrated.yaml --frame marker_1`` works; a nominal frame of the
    same name is replaced.

    Args:
        nominal: the nominal model (frames, limits, inertials are kept).
        state: the estimate (DH table m/rad, beta rad, compliance rad/Nm, harmonics rad, marker
            offsets m).
        marker_names: the K marker names.
        mass_model: supplies the inertials when the compliances refer to its (lumped) masses, or
            None.

    Returns:
        The calibrated :class:`RobotModel`, named ``<nominal>_calibrated``.
    """
    model = (
        nominal.with_dh_table(state.dh_table)
        .with_betas(state.beta)
        .with_compliances(np.maximum(state.compliance, 0.0))  # a joint does not stiffen: 0 at most
        .with_harmonics(state.harmonics)
    )
    if mass_model is not None:
        model = model.with_inertials(tuple(joint.inertial for joint in mass_model.joints))
    markers = tuple(
        FixedFrame(name, DH_FLANGE_FRAME, transform_from_rotation_translation(np.eye(3), offset))
        for name, offset in zip(marker_names, state.marker_offsets, strict=True)
    )
    kept = tuple(frame for frame in nominal.frames if frame.name not in marker_names)
    return replace(model.with_frames(kept + markers), name=f"{nominal.name}_calibrated")


def plausibility_warnings(
    state: CalibrationState,
    start_state: CalibrationState,
    vector: NDArray[np.float64],
    std: NDArray[np.float64],
    space: ParameterSpace,
    options: CalibrationOptions,
) -> tuple[list[str], list[str]]:
    """Values that moved implausibly far from nominal, and the warnings to give.

    Args:
        state: the estimate.
        start_state: the nominal values (DH table, beta) it started from.
        vector: the estimate as a parameter vector of ``space``.
        std: its standard deviations (NaN where fixed).
        space: the parameter space.
        options: ``physical_length_bound`` (m) and ``physical_angle_bound`` (rad).

    Returns:
        (implausible, warnings): one text per DH value or beta beyond its bound (the calibrate
        command refuses to write such a model unless told), and the warnings: each of those with
        advice, and each compliance negative beyond 3 sigma.
    """
    dh_nominal = start_state.dh_table
    compliance_part = space.compliance_slice
    warnings: list[str] = []
    deviation = state.dh_table - dh_nominal
    implausible = []
    for i in range(6):
        for c, label in enumerate(("theta_offset", "d", "a", "alpha")):
            bound = options.physical_angle_bound if c in (0, 3) else options.physical_length_bound
            if abs(deviation[i, c]) > bound:
                implausible.append(
                    f"{label}_{i + 1} moved {deviation[i, c]:+.4g} {'rad' if c in (0, 3) else 'm'} "
                    f"from nominal (bound {bound:.3g})"
                )
    for i in range(6):
        if abs(state.beta[i] - start_state.beta[i]) > options.physical_angle_bound:
            implausible.append(
                f"beta_{i + 1} moved {state.beta[i] - start_state.beta[i]:+.4g} rad from nominal "
                f"(bound {options.physical_angle_bound:.3g})"
            )
    warnings.extend(f"{text}: check the data and the nominal model" for text in implausible)
    if compliance_part is None:
        return implausible, warnings
    for j in np.flatnonzero(space.free[compliance_part]):
        value, spread = vector[compliance_part][j], std[compliance_part][j]
        if value < -3.0 * spread:
            warnings.append(
                f"compliance_{j + 1} = {value:.3g} rad/Nm is negative beyond 3 sigma "
                f"({spread:.2g}): "
                "a joint does not stiffen under load; check the masses and the base orientation"
            )
    return implausible, warnings
