"""What the calibration view draws: samples, two models and the errors, with one RMS definition.

The two errors are the ones ``powerball calibrate`` prints (``RMS error: X mm
nominal -> Y mm calibrated``), computed by the same functions
(:class:`~powerball_pin.calibration.validation.ErrorStatistics`):

* **nominal**: the nominal DH values with the camera pose and marker offsets
  fitted to the data with those DH values (the pipeline's "before",
  ``baseline_vector``), on the joint angles as given;
* **calibrated**: the calibrated model, camera pose and marker offsets, on
  the joint angles as calibrated (``q0 - qdot delta`` with the residual delay).

Joint compliance (a model with nonzero ``compliance``) follows the calibration:
``q_eff = q - C g(q) + h(q)`` (h the joint-angle harmonic errors) with the gravity torques ``g``
computed once, at the nominal model (its inertials, else the lumped-mass estimate of
:func:`~powerball_pin.model.gravity.with_lumped_mass_inertials`) on the joint
angles as given, for both models (:func:`gravity_torques_of`).

Everything is drawn in the world frame of the calibrated camera pose:
``p_world = T_world_to_camera^-1 p_camera``. The nominal fit has its own
camera pose, so its predictions are mapped by
``transform_nominal_fit_to_world = T_world_to_camera^-1 T_world_to_camera,nominal``
(a rigid motion: the error norms, hence the RMS, are those of the camera frame).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..calibration.observations import checked_timestamps
from ..calibration.validation import ErrorStatistics
from ..errors import VisualizationError
from ..model.dh_kinematics import joint_frame_transforms
from ..model.gravity import gravity_torques, with_lumped_mass_inertials
from ..model.joint_harmonics import harmonic_error
from ..model.robot_model import RobotModel

WHICH = ("nominal", "calibrated")


@dataclass(frozen=True)
class ParameterChange:
    """One calibrated parameter: its name (``a_2``, ``compliance_3``), unit (``m``, ``rad``,
    ``rad/Nm``...), its change from the start (calibrated - start, in that unit) and standard
    deviation (NaN where it was fixed)."""

    name: str
    unit: str
    change: float
    std: float

    @property
    def sigmas(self) -> float:
        """|change| / std (NaN when fixed or without a deviation)."""
        if not (np.isfinite(self.std) and self.std > 0):
            return float("nan")
        return abs(self.change) / self.std


def parameter_changes(names: Sequence[str], units: Sequence[str], values: ArrayLike,
                      starts: ArrayLike, stds: Sequence[float | None],
                      ) -> tuple[ParameterChange, ...]:
    """The :class:`ParameterChange` of each parameter (sequences of equal length).

    Args:
        names: the parameter names.
        units: their units.
        values: calibrated values.
        starts: start values (nominal DH values).
        stds: standard deviations, None or NaN where fixed.

    Returns:
        One change per name.
    """
    return tuple(
        ParameterChange(str(n), str(u), float(v) - float(s),
                        float("nan") if d is None else float(d))
        for n, u, v, s, d in zip(names, units, np.asarray(values, dtype=float).tolist(),
                                 np.asarray(starts, dtype=float).tolist(), list(stds),
                                 strict=True)
    )


@dataclass(frozen=True)
class AxisLine:
    """A joint axis as a line in the world frame: ``point + s direction`` (metres, unit direction).
    """

    joint: int  # 1-based joint number
    point: NDArray[np.float64]
    direction: NDArray[np.float64]

    def __post_init__(self) -> None:
        point = np.asarray(self.point, dtype=float).reshape(-1)
        direction = np.asarray(self.direction, dtype=float).reshape(-1)
        if point.shape != (3,) or direction.shape != (3,):
            raise VisualizationError(
                f"axis of joint {self.joint}: point and direction must have 3 components"
            )
        norm = float(np.linalg.norm(direction))
        if not (np.all(np.isfinite(point)) and np.isfinite(norm) and norm > 1e-12):
            raise VisualizationError(
                f"axis of joint {self.joint}: point must be finite and direction non-zero"
            )
        object.__setattr__(self, "point", point)
        object.__setattr__(self, "direction", direction / norm)


@dataclass(frozen=True)
class CalibrationViewData:
    """What the calibration view draws (SI units, positions in the world frame).

    ``q`` (N, 6) rad, the joint angles as calibrated; ``measured_positions``
    (N, K, 3) m, NaN where a marker was lost; ``marker_names`` (K);
    ``marker_offsets`` (K, 3) marker positions in the flange frame for the
    calibrated model, ``nominal_marker_offsets`` the same for the nominal fit
    (default: ``marker_offsets``); ``axes`` the CPA axis lines;
    ``timestamps_ns`` (N,) optional; ``nominal_q`` (N, 6) the joint angles
    as given, for the nominal prediction (default: ``q``);
    ``transform_nominal_fit_to_world`` (4, 4) the nominal fit's world frame in
    this one (default: identity; see the module docstring); ``parameters`` the
    calibration's parameter changes and deviations, for the legend (optional).
    """

    calibrated: RobotModel
    nominal: RobotModel
    q: NDArray[np.float64]
    measured_positions: NDArray[np.float64]
    marker_names: tuple[str, ...]
    marker_offsets: NDArray[np.float64]
    nominal_marker_offsets: NDArray[np.float64] | None = None
    axes: tuple[AxisLine, ...] = ()
    timestamps_ns: NDArray[np.int64] | None = None
    nominal_q: NDArray[np.float64] | None = None
    transform_nominal_fit_to_world: NDArray[np.float64] | None = None
    parameters: tuple[ParameterChange, ...] = ()

    def __post_init__(self) -> None:
        q = self._joint_angles(self.q, "q")
        positions = np.asarray(self.measured_positions, dtype=float)
        names = tuple(str(n) for n in self.marker_names)
        if positions.ndim == 2:
            positions = positions[:, None, :]
        if positions.shape != (q.shape[0], len(names), 3):
            raise VisualizationError(
                f"measured positions must have shape ({q.shape[0]}, {len(names)}, 3) for "
                f"{q.shape[0]} samples and {len(names)} markers, got {positions.shape}"
            )
        if np.any(np.isinf(positions)):
            raise VisualizationError(
                "measured positions contain infinite values (use NaN for a lost marker)"
            )
        offsets = self._offsets(self.marker_offsets, len(names), "marker_offsets")
        nominal = (
            offsets
            if self.nominal_marker_offsets is None
            else self._offsets(self.nominal_marker_offsets, len(names), "nominal_marker_offsets")
        )
        if self.calibrated.dof != self.nominal.dof:
            raise VisualizationError(
                f"the calibrated model has {self.calibrated.dof} joints, the nominal "
                f"{self.nominal.dof}"
            )
        nominal_q = q if self.nominal_q is None else self._joint_angles(self.nominal_q, "nominal_q")
        if nominal_q.shape != q.shape:
            raise VisualizationError(
                f"nominal_q must have the shape of q {q.shape}, got {nominal_q.shape}"
            )
        fit = (
            np.eye(4)
            if self.transform_nominal_fit_to_world is None
            else np.asarray(self.transform_nominal_fit_to_world, dtype=float)
        )
        if (
            fit.shape != (4, 4)
            or not np.all(np.isfinite(fit))
            or not np.allclose(fit[:3, :3] @ fit[:3, :3].T, np.eye(3), atol=1e-6)
        ):
            raise VisualizationError(
                "transform_nominal_fit_to_world must be a finite 4x4 rigid transform"
            )
        stamps = checked_timestamps(self.timestamps_ns, q.shape[0])
        for name, value in (
            ("q", q),
            ("measured_positions", positions),
            ("marker_names", names),
            ("marker_offsets", offsets),
            ("nominal_marker_offsets", nominal),
            ("axes", tuple(self.axes)),
            ("timestamps_ns", stamps),
            ("nominal_q", nominal_q),
            ("transform_nominal_fit_to_world", fit),
        ):
            object.__setattr__(self, name, value)

    @property
    def _nominal_q(self) -> NDArray[np.float64]:
        """``nominal_q``, never None once constructed (``__post_init__`` fills in ``q``)."""
        assert self.nominal_q is not None
        return self.nominal_q

    @property
    def _nominal_offsets(self) -> NDArray[np.float64]:
        """``nominal_marker_offsets``, never None once constructed (``__post_init__`` fills in
        ``marker_offsets``)."""
        assert self.nominal_marker_offsets is not None
        return self.nominal_marker_offsets

    def _joint_angles(self, value: ArrayLike, what: str) -> NDArray[np.float64]:
        q = np.asarray(value, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.calibrated.dof or q.shape[0] == 0:
            raise VisualizationError(
                f"{what} must have shape (N, {self.calibrated.dof}) with N > 0, got {q.shape}"
            )
        if not np.all(np.isfinite(q)):
            row = int(np.flatnonzero(~np.all(np.isfinite(q), axis=1))[0])
            raise VisualizationError(f"{what} contains NaN or infinite joint angles (sample {row})")
        return q

    @staticmethod
    def _offsets(value: ArrayLike, count: int, what: str) -> NDArray[np.float64]:
        offsets = np.asarray(value, dtype=float)
        if offsets.shape != (count, 3) or not np.all(np.isfinite(offsets)):
            raise VisualizationError(
                f"{what} must be {count} finite (x, y, z) rows in metres, got shape {offsets.shape}"
            )
        return offsets

    @property
    def sample_count(self) -> int:
        """Number of samples N."""
        return self.q.shape[0]

    @property
    def seen(self) -> NDArray[np.bool_]:
        """(N, K) True where the marker was measured."""
        return np.all(np.isfinite(self.measured_positions), axis=2)

    def predicted_positions(self, which: str = "calibrated") -> NDArray[np.float64]:
        """World marker positions predicted by the calibrated model or the nominal fit.

        A model with joint compliance is evaluated at its configuration deflected under gravity,
        ``q - C g`` with the torques :attr:`gravity_torques` (see the module docstring); Hayati
        betas are part of its DH chain.

        Args:
            which: ``"calibrated"`` (the calibrated model) or ``"nominal"`` (the nominal fit).

        Returns:
            (N, K, 3) positions, m.

        Raises:
            VisualizationError: another ``which``.
        """
        if which == "calibrated":
            model, offsets, q, pose = self.calibrated, self.marker_offsets, self.q, None
        elif which == "nominal":
            model, offsets, q = self.nominal, self._nominal_offsets, self._nominal_q
            pose = self.transform_nominal_fit_to_world
        else:
            raise VisualizationError(f"which must be 'calibrated' or 'nominal', got {which!r}")
        q_eff = q
        compliance = model.compliances()
        if np.any(compliance):
            q_eff = q_eff - compliance * self.gravity_torques
        if model.has_harmonics:  # the joint-angle harmonic errors, functions of the recorded q
            q_eff = q_eff + harmonic_error(model.harmonics(), q)
        flange = joint_frame_transforms(model, q_eff)[:, -1]
        if pose is not None:
            flange = pose @ flange
        return np.einsum("nij,kj->nki", flange[:, :3, :3], offsets) + flange[:, None, :3, 3]

    @property
    def gravity_torques(self) -> NDArray[np.float64]:
        """(N, 6) Nm: :func:`gravity_torques_of` the nominal model at ``nominal_q`` (computed once,
        kept)."""
        cached = self.__dict__.get("_gravity_torques")
        if cached is None:
            cached = gravity_torques_of(self.nominal, self._nominal_q)
            object.__setattr__(self, "_gravity_torques", cached)
        return cached

    def residuals(self, which: str = "calibrated") -> NDArray[np.float64]:
        """``measured - predicted``, NaN where the marker was lost.

        Args:
            which: ``"calibrated"`` (the calibrated model) or ``"nominal"`` (the nominal fit).

        Returns:
            (N, K, 3), m.

        Raises:
            VisualizationError: another ``which``.
        """
        return self.measured_positions - self.predicted_positions(which)

    def error_statistics(self, which: str = "calibrated") -> ErrorStatistics:
        """RMS, maximum and mean position error over the seen markers (what calibrate prints).

        Args:
            which: ``"calibrated"`` (the calibrated model) or ``"nominal"`` (the nominal fit).

        Returns:
            The statistics, m.

        Raises:
            VisualizationError: another ``which``.
        """
        return ErrorStatistics.of(self.residuals(which)[self.seen])

    def rms_error(self, which: str = "calibrated") -> float:
        """RMS position error over the seen markers, ``sqrt(mean |e|^2)``.

        Args:
            which: ``"calibrated"`` (the calibrated model) or ``"nominal"`` (the nominal fit).

        Returns:
            The RMS error, m.

        Raises:
            VisualizationError: another ``which``.
        """
        return self.error_statistics(which).rms


def gravity_torques_of(nominal: RobotModel, q: ArrayLike) -> NDArray[np.float64]:
    """Gravity torques holding ``nominal`` at ``q``: its inertials, else the lumped-mass estimate
    (the torques the calibration computes once at its starting model).

    Args:
        nominal: the nominal model.
        q: (N, dof) or (dof,) joint angles, rad.

    Returns:
        (N, dof) torques, Nm.
    """
    masses = nominal if nominal.has_inertials else with_lumped_mass_inertials(nominal)
    return np.atleast_2d(gravity_torques(masses, np.asarray(q, dtype=float)))


def camera_to_world(points: ArrayLike, transform_world_to_camera: ArrayLike) -> NDArray[np.float64]:
    """``p_world = R^T (p_camera - t)`` for ``T_world_to_camera = [R t]`` (NaN stays NaN).

    Args:
        points: (..., 3) points in the camera frame, m.
        transform_world_to_camera: (4, 4) the camera pose's inverse as calibrated, m.

    Returns:
        (..., 3) points in the world frame, m.
    """
    camera = np.asarray(transform_world_to_camera, dtype=float)
    return (np.asarray(points, dtype=float) - camera[:3, 3]) @ camera[:3, :3]


def nominal_fit_to_world(transform_world_to_camera: ArrayLike,
                         nominal_fit_world_to_camera: ArrayLike) -> NDArray[np.float64]:
    """``T_world_to_camera^-1 T_world_to_camera,nominal``: the nominal fit's world frame in the
    calibrated one.

    Args:
        transform_world_to_camera: (4, 4) calibrated, m.
        nominal_fit_world_to_camera: (4, 4) of the nominal model's fit, m.

    Returns:
        (4, 4) ``T_nominal_fit_to_world``, m.
    """
    return np.linalg.inv(np.asarray(transform_world_to_camera, dtype=float)) @ np.asarray(
        nominal_fit_world_to_camera, dtype=float)


def view_data_from_result(result) -> CalibrationViewData:
    """:class:`CalibrationViewData` of a ``calibrate()`` result (its observations are in the camera
    frame).

    Uses ``result.model``, ``result.nominal``, ``result.observations`` (q as
    calibrated, positions, marker_names, timestamps_ns),
    ``result.input_observations.q`` (q as given), the calibrated state's
    camera pose and marker offsets, the nominal fit
    (``result.space.unpack(result.baseline_vector)``) and ``result.cpa.axes``
    (joint index -> line in the camera frame) when present.

    Args:
        result: the calibration result.

    Returns:
        The view data, every position in the world frame.
    """
    camera = np.asarray(result.transform_world_to_camera, dtype=float)
    observations = result.observations
    given = getattr(result, "input_observations", None)
    given = observations if given is None else given
    baseline = result.space.unpack(result.baseline_vector)
    lines = []
    cpa = getattr(result, "cpa", None)
    if cpa is not None:
        for joint, fit in sorted(cpa.axes.items()):
            lines.append(
                AxisLine(
                    joint + 1, camera_to_world(fit.point, camera), fit.direction @ camera[:3, :3]
                )
            )
    return CalibrationViewData(
        result.model,
        result.nominal,
        observations.q,
        camera_to_world(observations.positions, camera),
        tuple(observations.marker_names),
        result.marker_offsets,
        baseline.marker_offsets,
        tuple(lines),
        getattr(observations, "timestamps_ns", None),
        nominal_q=given.q,
        transform_nominal_fit_to_world=nominal_fit_to_world(
            camera, baseline.transform_world_to_camera
        ),
        parameters=parameter_changes(
            result.space.names, [result.space.unit(i) for i in range(result.space.size)],
            result.vector, result.space.pack(result.start_state), result.std.tolist(),
        ),
    )
