"""The identification problem of a campaign: which parameters, and each candidate pose's scaled
rows of the calibration's Jacobian.

Everything here is the calibration's own machinery, evaluated at the nominal model before any
measurement exists:

* the parameter vector is :class:`powerball_pin.calibration.parameters.ParameterSpace` (24 DH
  values, camera pose, 3 offsets per marker, and with the terms the Hayati betas and the joint
  compliances; no residual delay, the poses are static);
* the rows are :meth:`powerball_pin.calibration.measurement_model.MarkerMeasurementModel.jacobian`
  (eq. 6.16-6.21, analytic), 3 rows per marker and pose, in the tracker frame of the planned
  tracker, with g(q) of the nominal model for the compliance columns;
* the parameter set is what
  :func:`powerball_pin.calibration.identifiability.analyse_identifiability` keeps on the whole
  candidate set (beta and compliance candidates from
  :func:`powerball_pin.calibration.model_selection.term_reasons`), so the plan optimises exactly
  the free set the calibration would fit;
* columns are scaled by their RMS norm per pose over the candidates
  (:func:`powerball_pin.calibration.identifiability.scaled_normal` divided by sqrt(C)), so a
  column of the scaled rows is dimensionless and of order 1 whatever its unit.

The information matrix of a design S (a set of candidate indices) is ``M(S) = sum_{c in S} A_c^T
A_c`` with ``A_c`` the (3K, p) scaled rows of candidate c. With tracker noise sigma per axis the
covariance of the free parameters is ``sigma^2 D^-1 M(S)^-1 D^-1`` (D the column scales).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.identifiability import (
    DEFAULT_TOLERANCE,
    IdentifiabilityReport,
    analyse_identifiability,
    scaled_normal,
)
from ..calibration.measurement_model import MarkerMeasurementModel, gravity_torques_for
from ..calibration.model_selection import term_reasons
from ..calibration.observations import MarkerObservations
from ..calibration.parameters import CalibrationState, ParameterSpace
from ..errors import PlanningError
from ..model.robot_model import RobotModel

TERMS = ("geometry", "beta", "compliance")
"""Parameter groups a plan can target: the geometry (DH values, camera pose, marker offsets) is
always in; ``beta`` adds the Hayati betas of nearly parallel axes, ``compliance`` the joint
compliances whose gravity torque varies."""


def parse_terms(terms: str | Iterable[str]) -> tuple[str, ...]:
    """The parameter groups of a plan, checked.

    Args:
        terms: comma-separated text (``geometry,compliance``) or names from :data:`TERMS`.

    Returns:
        The names, ``geometry`` first, without repeats.

    Raises:
        PlanningError: an unknown name (the message lists the known ones).
    """
    names = [t.strip() for t in (terms.split(",") if isinstance(terms, str) else terms)]
    unknown = [name for name in names if name and name not in TERMS]
    if unknown:
        raise PlanningError(f"unknown term {unknown[0]!r} in --terms (known: {', '.join(TERMS)})")
    return tuple(name for name in TERMS if name == "geometry" or name in names)


def marker_names(count: int) -> tuple[str, ...]:
    """``marker_1`` .. ``marker_K``, the names of :mod:`powerball_pin.calibration.synthetic`.

    Args:
        count: K.

    Returns:
        K names.
    """
    return tuple(f"marker_{k + 1}" for k in range(count))


@dataclass(frozen=True)
class IdentificationProblem:
    """The candidates of a plan and their scaled Jacobian rows.

    ``q`` (C, 6) rad; ``space`` the calibration parameter space with the free mask the plan
    targets; ``rows`` (C, 3K, p) scaled rows of the free parameters; ``column_scale`` (p,) the
    RMS column norm per pose (m per parameter unit); ``identifiability`` the analysis on the whole
    candidate set; ``torques`` (C, 6) N m g(q) of the nominal model (None without compliance).
    """

    model: RobotModel
    q: NDArray[np.float64]
    space: ParameterSpace
    rows: NDArray[np.float64]
    column_scale: NDArray[np.float64]
    identifiability: IdentifiabilityReport
    torques: NDArray[np.float64] | None
    terms: tuple[str, ...]

    @property
    def parameter_count(self) -> int:
        """p, the number of free parameters."""
        return int(self.rows.shape[2])

    @property
    def free_names(self) -> list[str]:
        """Names of the free parameters."""
        return self.space.free_names

    def normal(self, indices: ArrayLike) -> NDArray[np.float64]:
        """Unscaled normal matrix J^T J of the free parameters over some candidates.

        Args:
            indices: candidate indices (repeats count twice).

        Returns:
            (p, p), m^2 per parameter unit squared.
        """
        rows = self.rows[np.asarray(indices, dtype=np.intp)].reshape(-1, self.parameter_count)
        return (rows.T @ rows) * np.outer(self.column_scale, self.column_scale)


def calibration_state(model: RobotModel, transform_world_to_camera: ArrayLike,
                      marker_offsets: ArrayLike) -> CalibrationState:
    """The nominal point of parameter space a plan linearises at.

    Args:
        model: the nominal robot.
        transform_world_to_camera: (4, 4) the tracker pose, m.
        marker_offsets: (K, 3) m in the flange frame.

    Returns:
        The state (the model's DH table, betas and compliances).
    """
    return CalibrationState(model.dh_table(), np.asarray(transform_world_to_camera, dtype=float),
                            np.asarray(marker_offsets, dtype=float), beta=model.betas(),
                            compliance=model.compliances())


def identification_problem(model: RobotModel, q: ArrayLike, marker_offsets: ArrayLike,
                           transform_world_to_camera: ArrayLike, terms: Iterable[str] = TERMS[:1],
                           tolerance: float = DEFAULT_TOLERANCE) -> IdentificationProblem:
    """Parameter set and scaled Jacobian rows of every candidate pose (see the module docstring).

    Args:
        model: the nominal robot.
        q: (C, 6) candidate configurations, rad.
        marker_offsets: (K, 3) m in the flange frame.
        transform_world_to_camera: (4, 4) the tracker pose, m.
        terms: groups from :data:`TERMS`.
        tolerance: the identifiability tolerance of the calibration.

    Returns:
        The :class:`IdentificationProblem`.

    Raises:
        PlanningError: unknown terms, fewer candidates than free parameters.
    """
    chosen = parse_terms(terms)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    offsets = np.asarray(marker_offsets, dtype=float).reshape(-1, 3)
    state = calibration_state(model, transform_world_to_camera, offsets)
    names = marker_names(offsets.shape[0])
    beta, compliance = "beta" in chosen, "compliance" in chosen
    space = ParameterSpace(state, names, beta=beta, compliance=compliance)
    observations = MarkerObservations(q, np.zeros((q.shape[0], offsets.shape[0], 3)), names)
    torques = gravity_torques_for(model, q) if compliance else None
    measurement = MarkerMeasurementModel(model, observations, space, torques)
    vector = space.pack(state)
    jacobian = measurement.jacobian(vector)
    normal = measurement.normal_equations(vector, free_only=False)[0]
    preset = term_reasons(model, space, np.zeros((0, 6)) if torques is None else torques,
                          "on" if beta else "none", "all" if compliance else "none")
    report = analyse_identifiability(normal, space, tolerance, measured_points=observations.
                                     measurement_count, fixed_reasons=preset)
    free = report.free
    if q.shape[0] * 3 * offsets.shape[0] < free.sum():
        raise PlanningError(f"{q.shape[0]} candidate poses give fewer rows than the "
                            f"{int(free.sum())} free parameters")
    _, norms = scaled_normal(normal[np.ix_(free, free)])
    scale = np.where(norms > 0, norms, 1.0) / np.sqrt(q.shape[0])
    rows = (jacobian[:, free] / scale).reshape(q.shape[0], 3 * offsets.shape[0], -1)
    return IdentificationProblem(model, q, space.with_free(free), np.ascontiguousarray(rows),
                                 scale, report, torques, chosen)
