"""What a set of poses will give, before it is measured: parameter sigmas, conditioning, held-out
RMS.

For a design S of n poses with K markers (m = nK marker positions, 3m residuals) and tracker noise
sigma (m, per axis, independent Gaussian), the linearised least-squares fit at the nominal model
has the covariance of the free parameters

    C = sigma^2 (J_S^T J_S)^-1

(:func:`powerball_pin.calibration.validation.covariance_from_normal` with ``|r|^2 = sigma^2 (3m -
p)``, the expected residual sum); the predicted sigma of parameter j is ``sqrt(C_jj)`` in its SI
unit. The condition number and O1 are the calibration's
(:func:`powerball_pin.calibration.identifiability.regressor_conditioning`, column-scaled).

Predicted held-out RMS, on held-out poses T (random feasible poses, not the design): the error of
the calibrated model at a held-out marker position i is ``J_i dx`` (dx ~ N(0, C)), so

    RMS_model = sqrt( (1 / |T| K) sum_i trace(J_i C J_i^T) )

is the RMS distance between the calibrated prediction and the true marker position (the accuracy
the calibration gives); a held-out *measurement* adds the tracker's own noise, so the RMS a
tracker would show is ``sqrt(RMS_model^2 + 3 sigma^2)``. Both hold when the model (the chosen
terms) describes the arm; a missing term adds its own, unpredicted, error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.identifiability import regressor_conditioning
from ..calibration.validation import covariance_from_normal
from ..errors import CalibrationError, PlanningError
from .design import IdentificationProblem


@dataclass(frozen=True)
class DesignFigures:
    """Predicted figures of one set of poses: ``sigma`` (p,) SI units per free parameter (names
    and units beside), the condition number and O1 of the scaled regressor, ``log det`` of the
    scaled information, and the predicted held-out RMS (m) of the model and as measured."""

    pose_count: int
    names: list[str]
    units: list[str]
    sigma: NDArray[np.float64]
    covariance: NDArray[np.float64]
    condition_number: float
    observability_index: float
    log_det_scaled: float
    holdout_rms_model_m: float
    holdout_rms_measured_m: float
    noise_std_m: float

    def to_dict(self) -> dict:
        """The figures as JSON types.

        Returns:
            ``pose_count``, ``condition_number``, ``observability_index_O1``,
            ``log_det_scaled_information``, ``predicted_holdout_rms_model_mm``,
            ``predicted_holdout_rms_measured_mm``, ``tracker_noise_mm`` and ``sigma``
            (name -> ``{"value", "unit"}``, SI).
        """
        return {
            "pose_count": self.pose_count,
            "condition_number": self.condition_number,
            "observability_index_O1": self.observability_index,
            "log_det_scaled_information": self.log_det_scaled,
            "predicted_holdout_rms_model_mm": self.holdout_rms_model_m * 1e3,
            "predicted_holdout_rms_measured_mm": self.holdout_rms_measured_m * 1e3,
            "tracker_noise_mm": self.noise_std_m * 1e3,
            "sigma": {name: {"value": float(value), "unit": unit}
                      for name, value, unit in zip(self.names, self.sigma, self.units,
                                                   strict=True)},
        }


def design_figures(problem: IdentificationProblem, indices: ArrayLike, noise_std: float,
                   held_out: ArrayLike) -> DesignFigures:
    """Predicted sigmas, conditioning and held-out RMS of the candidates ``indices``.

    Args:
        problem: the identification problem (rows of every candidate).
        indices: the design's candidate indices.
        noise_std: tracker noise sigma per axis, m.
        held_out: candidate indices of the held-out poses.

    Returns:
        The :class:`DesignFigures`.

    Raises:
        PlanningError: a non-positive noise, or a design that cannot determine the parameters.
    """
    if not noise_std > 0:
        raise PlanningError(f"tracker noise must be a positive length (m), got {noise_std}")
    indices = np.asarray(indices, dtype=np.intp)
    normal = problem.normal(indices)
    rows_per_pose = problem.rows.shape[1]
    residuals = indices.size * rows_per_pose
    p = problem.parameter_count
    try:
        covariance, _ = covariance_from_normal(normal, noise_std**2 * (residuals - p), residuals)
    except CalibrationError as error:
        raise PlanningError(f"{indices.size} poses cannot determine the {p} parameters: "
                            f"{error}") from error
    markers = rows_per_pose // 3
    condition, o1, _ = regressor_conditioning(normal, indices.size * markers)
    test = problem.rows[np.asarray(held_out, dtype=np.intp)].reshape(-1, p) * problem.column_scale
    variance = np.einsum("ij,jk,ik->", test, covariance, test) / (test.shape[0] / 3)
    model_rms = float(np.sqrt(max(variance, 0.0)))
    scaled = problem.rows[indices].reshape(-1, p)
    sign, log_det = np.linalg.slogdet(scaled.T @ scaled)
    space = problem.space
    return DesignFigures(
        pose_count=int(indices.size),
        names=space.free_names,
        units=[space.unit(int(i)) for i in space.free_indices],
        sigma=np.sqrt(np.clip(np.diag(covariance), 0.0, None)),
        covariance=covariance,
        condition_number=condition,
        observability_index=o1,
        log_det_scaled=float(log_det) if sign > 0 else float("-inf"),
        holdout_rms_model_m=model_rms,
        holdout_rms_measured_m=float(np.sqrt(model_rms**2 + 3 * noise_std**2)),
        noise_std_m=float(noise_std),
    )
