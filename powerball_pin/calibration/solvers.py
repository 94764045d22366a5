"""Nonlinear least-squares solvers for the calibration (thesis section 6.2).

* :func:`levenberg_marquardt`: the default. Levenberg-Marquardt with
  Marquardt's diagonal scaling, ``(J^T W J + lambda diag(J^T W J)) dx = -J^T W r``,
  on the free parameters with the analytic Jacobian; a robust loss is applied
  by iteratively reweighted least squares (W = rho'(r^2 / f^2), the
  Gauss-Newton model of the robust cost, as scipy does without its
  second-order correction). It asks the measurement model for the small
  normal matrix, accumulated chunk by chunk, instead of an SVD of the tall
  Jacobian: memory stays flat in the number of samples.
  It is the only solver of the pipeline: ``scipy.optimize.least_squares``
  needs the tall Jacobian in memory and an SVD or QR of it per iteration, and
  measured on the whole pipeline (scripts/bench_calibration.py, one BLAS
  thread) it took 0.66-0.76 s against 0.43 s for 10,000 samples and 5.2-6.7 s
  against 1.8 s for 50,000, with the same optimum; it stays in the tests as
  the independent reference (tests/test_calibration_solver.py).
* :func:`thesis_gauss_newton`: a faithful port of the thesis's appendix C:
  all 24 DH values, the tracked point as the origin of DH frame 6 (the marker
  offset is absorbed by d6/a6/theta6), data already aligned to the base,
  ``dphi = pinv(J) dy`` (eq. 6.23), ``phi += relaxation * dphi`` with the
  golden-ratio relaxation 2/(1+sqrt 5) of the text (the listing's line 238
  reads ``2/(1+5^.2)``), angles wrapped with ``mod(., 2 pi)``, stop when
  max |dphi| < 1e-4 or after 61 iterations. Kept for comparison only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CalibrationError
from ..model.dh_kinematics import joint_frame_transforms
from ..model.robot_model import RobotModel
from .measurement_model import MarkerMeasurementModel

ROBUST_LOSSES = ("linear", "soft_l1", "huber", "cauchy", "arctan")
GOLDEN_RATIO_RELAXATION = 2.0 / (1.0 + math.sqrt(5.0))

ProgressCallback = Callable[[int, float], None]


@dataclass
class SolverResult:
    """Outcome of a least-squares solve: the parameter vector (full length, SI units), the
    iteration and evaluation counts, convergence, the time (s) and per iteration the vector and
    the RMS error (m).
    """

    vector: NDArray[np.float64]
    iterations: int
    function_evaluations: int
    converged: bool
    message: str
    time_s: float
    history_vectors: list[NDArray[np.float64]] = field(default_factory=list)
    history_rms: list[float] = field(default_factory=list)



def _check_problem(measurement) -> NDArray[np.bool_]:
    """The free-parameter mask, after checking there is something to estimate and enough data for
    it."""
    free = measurement.space.free
    if not free.any():
        raise CalibrationError("no free parameters to estimate")
    if measurement.residual_count < free.sum():
        raise CalibrationError(
            f"too few measurements: {measurement.residual_count // 3} marker positions for "
            f"{free.sum()} free parameters"
        )
    return free

def rms_error(errors: NDArray[np.float64]) -> float:
    """Root mean square of the 3D error norms, sqrt(mean |e|^2).

    Args:
        errors: (V, 3) or flat (3V,) position errors, metres.

    Returns:
        The RMS in metres (NaN without errors).
    """
    flat = np.asarray(errors, dtype=float).reshape(-1)
    return float(np.sqrt(3.0 * np.dot(flat, flat) / flat.size)) if flat.size else float("nan")


def _loss_sum_and_weights(r: NDArray, f_scale: float, loss: str) -> tuple[float, NDArray]:
    """(sum rho(z), rho'(z)) of scipy's robust losses, z = (r / f)^2, with one array allocated.
    """
    z = np.multiply(r, 1.0 / f_scale)
    z *= z
    n = z.size
    if loss == "linear":
        return float(z.sum()), np.ones_like(z)
    if loss == "soft_l1":  # rho = 2 (sqrt(1 + z) - 1), rho' = 1 / sqrt(1 + z)
        z += 1.0
        np.sqrt(z, out=z)
        total = 2.0 * (float(z.sum()) - n)
        return total, np.reciprocal(z, out=z)
    if loss == "huber":  # rho = z (z <= 1), 2 sqrt(z) - 1; rho' = 1, 1 / sqrt(z)
        small = z <= 1
        total = float(z[small].sum())
        np.sqrt(z, out=z)
        total += float(2.0 * z[~small].sum() - np.count_nonzero(~small))
        np.reciprocal(z, out=z, where=~small)
        z[small] = 1.0
        return total, z
    if loss == "cauchy":  # rho = log(1 + z), rho' = 1 / (1 + z)
        z += 1.0
        total = float(np.log(z).sum())
        return total, np.reciprocal(z, out=z)
    if loss == "arctan":  # rho = arctan z, rho' = 1 / (1 + z^2)
        total = float(np.arctan(z).sum())
        z *= z
        z += 1.0
        return total, np.reciprocal(z, out=z)
    raise CalibrationError(f"loss must be one of {', '.join(ROBUST_LOSSES)}, got {loss!r}")


def loss_weights(r: NDArray, f_scale: float, loss: str) -> NDArray:
    """IRLS weights rho'((r / f)^2) of the robust loss at residuals ``r`` (1 for the linear loss).

    Args:
        r: residuals, m.
        f_scale: the loss scale f, m.
        loss: "linear", "soft_l1", "huber", "cauchy" or "arctan".

    Returns:
        The weights, shaped like ``r``.
    """
    return _loss_sum_and_weights(np.asarray(r, dtype=float), f_scale, loss)[1]


def levenberg_marquardt(measurement: MarkerMeasurementModel, start: ArrayLike, loss: str = "linear",
                        f_scale: float = 1e-3, max_iterations: int = 100,
                        progress: ProgressCallback | None = None, tolerance: float = 1e-9,
                        cost_tolerance: float = 1e-7) -> SolverResult:
    """Minimise sum f^2 rho((r_i / f)^2) over the free parameters (see the module docstring).

    Stops when the step is below ``tolerance`` relative to the parameters, the relative cost
    reduction is below ``cost_tolerance``, or no step reduces the cost (damping above 1e12).

    Args:
        measurement: the measurement model: residuals (m) and the normal equations J^T W J,
            J^T W r over its free parameters.
        start: the full parameter vector to start from.
        loss: "linear", "soft_l1", "huber", "cauchy" or "arctan" (scipy's definitions).
        f_scale: the loss scale f, m.
        max_iterations: iterations at most.
        progress: called with (iteration, RMS error m) after each, or None.
        tolerance: relative step size that ends the solve.
        cost_tolerance: relative cost reduction that ends the solve.

    Returns:
        :class:`SolverResult`.

    Raises:
        CalibrationError: no free parameter, fewer residuals than free parameters, an unknown
            loss.
    """
    start = np.asarray(start, dtype=float)
    free = _check_problem(measurement)
    began = time.perf_counter()

    def cost_and_weights(r: NDArray) -> tuple[float, NDArray]:
        total, weight = _loss_sum_and_weights(r, f_scale, loss)
        return 0.5 * f_scale**2 * total, weight

    vector = start.copy()
    r = measurement.residuals(vector)
    cost, weights = cost_and_weights(r)
    history_vectors, history_rms = [vector.copy()], [rms_error(r)]
    if progress is not None:
        progress(0, history_rms[-1])
    damping = None
    iterations, evaluations, converged, message = (
        0,
        1,
        False,
        "maximum number of iterations reached",
    )
    while iterations < max_iterations:
        A, g = measurement.normal_equations(vector, r, weights)
        assert g is not None
        diagonal = np.maximum(np.diag(A), 1e-300)
        if damping is None:
            damping = 1e-3
        iterations += 1
        accepted = False
        while not accepted:
            try:
                step = -np.linalg.solve(A + damping * np.diag(diagonal), g)
            except np.linalg.LinAlgError:
                damping *= 10
                continue
            candidate = vector.copy()
            candidate[free] += step
            r_new = measurement.residuals(candidate)
            evaluations += 1
            cost_new, weights_new = cost_and_weights(r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                accepted = True
            else:
                damping *= 4.0
                if damping > 1e12:
                    break
        if not accepted:
            message = "no step reduces the cost (damping limit)"
            converged = True
            break
        reduction = (cost - cost_new) / max(cost, 1e-300)
        small_step = np.linalg.norm(step) <= tolerance * (np.linalg.norm(vector[free]) + tolerance)
        vector, r, cost, weights = candidate, r_new, cost_new, weights_new
        damping = max(damping / 3.0, 1e-9)
        history_vectors.append(vector.copy())
        history_rms.append(rms_error(r))
        if progress is not None:
            progress(iterations, history_rms[-1])
        if small_step or reduction < cost_tolerance:
            converged, message = True, "converged: step or cost reduction below tolerance"
            break
    return SolverResult(
        vector,
        iterations,
        evaluations,
        converged,
        message,
        time.perf_counter() - began,
        history_vectors,
        history_rms,
    )


def _frame6_origin_and_jacobian(
    robot: RobotModel, q: NDArray, dh: NDArray
) -> tuple[NDArray, NDArray]:
    """Origins of DH frame 6 (N, 3) and d origin / d (theta_offset, d, a, alpha) per joint, (3N,
    24).

    Rows ordered x of all points, then y, then z, as eq. 6.21.
    """
    frames = joint_frame_transforms(robot, q, dh)
    p = frames[:, -1, :3, 3]
    origins, x_axes, z_axes = frames[:, :, :3, 3], frames[:, :, :3, 0], frames[:, :, :3, 2]
    dp = np.empty((q.shape[0], 24, 3))
    dp[:, 0::4] = np.cross(z_axes[:, :6], p[:, None] - origins[:, :6])
    dp[:, 1::4] = z_axes[:, :6]
    dp[:, 2::4] = x_axes[:, 1:]
    dp[:, 3::4] = np.cross(x_axes[:, 1:], p[:, None] - origins[:, 1:])
    return p, dp.transpose(2, 0, 1).reshape(3 * q.shape[0], 24)


@dataclass
class ThesisGaussNewtonResult:
    """Outcome of :func:`thesis_gauss_newton`: the DH table (6, 4) m/rad, iterations, convergence,
    time (s) and the histories of the DH table, the mean and the RMS error (m).
    """

    dh_table: NDArray[np.float64]
    iterations: int
    converged: bool
    time_s: float
    history_dh: list[NDArray[np.float64]]
    history_mean_error: list[float]
    history_rms: list[float]


def thesis_gauss_newton(
    robot: RobotModel,
    q: ArrayLike,
    positions_world: ArrayLike,
    dh_start: ArrayLike,
    relaxation: float = GOLDEN_RATIO_RELAXATION,
    tolerance: float = 1e-4,
    max_iterations: int = 60,
) -> ThesisGaussNewtonResult:
    """The thesis's appendix C Gauss-Newton on all 24 DH values (see the module docstring).

    Args:
        robot: the model (base transform, joint count).
        q: (N, 6) joint angles, rad.
        positions_world: (N, 3) tracked points already aligned to the robot base, m; the point
            model is the origin of DH frame 6.
        dh_start: (6, 4) start DH table (theta offset, d, a, alpha), m and rad.
        relaxation: step factor (the text's 2 / (1 + sqrt 5)).
        tolerance: max |dphi| that ends the iteration.
        max_iterations: iterations at most (the listing's 61).

    Returns:
        :class:`ThesisGaussNewtonResult`; angles wrapped to [0, 2 pi).

    Raises:
        CalibrationError: positions not finite or not of shape (N, 3).
    """
    q = np.asarray(q, dtype=float)
    pose = np.asarray(positions_world, dtype=float)
    if pose.shape != (q.shape[0], 3) or not np.all(np.isfinite(pose)):
        raise CalibrationError(
            f"positions_world must be finite with shape ({q.shape[0]}, 3), got {pose.shape}"
        )
    y = pose.T.reshape(-1)  # [x...; y...; z...]
    phi = np.asarray(dh_start, dtype=float).reshape(-1).copy()  # joint-major (theta, d, a, alpha)
    angle_entries = np.r_[0:24:4, 3:24:4]
    began = time.perf_counter()
    history_dh, history_mean, history_rms = [phi.reshape(6, 4).copy()], [], []
    change = np.ones_like(phi)
    i = 0
    while np.max(np.abs(change)) > tolerance and i <= max_iterations:
        i += 1
        p, A = _frame6_origin_and_jacobian(robot, q, phi.reshape(6, 4))
        error = y - p.T.reshape(-1)
        history_mean.append(float(np.mean(np.linalg.norm(error.reshape(3, -1), axis=0))))
        history_rms.append(float(np.sqrt(np.mean(np.sum(error.reshape(3, -1) ** 2, axis=0)))))
        delta = np.linalg.pinv(A) @ error  # eq. 6.23
        previous = phi.copy()
        phi = phi + delta * relaxation
        phi[angle_entries] = np.mod(phi[angle_entries], 2 * np.pi)
        history_dh.append(phi.reshape(6, 4).copy())
        change = previous - phi
        if not np.all(np.isfinite(phi)):
            break
    elapsed = time.perf_counter() - began
    p, _ = (
        _frame6_origin_and_jacobian(robot, q, phi.reshape(6, 4))
        if np.all(np.isfinite(phi))
        else (pose * np.nan, None)
    )
    final = pose - p
    history_mean.append(float(np.mean(np.linalg.norm(final, axis=1))))
    history_rms.append(float(np.sqrt(np.mean(np.sum(final**2, axis=1)))))
    converged = bool(np.max(np.abs(change)) <= tolerance)
    return ThesisGaussNewtonResult(
        phi.reshape(6, 4), i, converged, elapsed, history_dh, history_mean, history_rms
    )
