"""Damped Newton (Levenberg-Marquardt) refinement of IK seeds, vectorised over M seeds at once.

The one refiner of the IK, used for a single pose (M = its eight seeds) as for
a batch (M = 8 N): calibrated models seeded by the closed form of the nearest
ideal geometry, polishing of closed-form and search solutions.

Forward kinematics: the DH joint transform factors as ``Rz(q_i + o_i) C_i``
with a constant ``C_i`` (``Tz(d) Tx(a) Rx(alpha)``, and whatever further
constant factor the model's DH convention appends, e.g. ``Ry(beta)``), so
``C_i`` is read once from the model's own DH frames at q = 0
(:func:`powerball_pin.model.dh_kinematics.joint_frame_transforms`) and every
evaluation is ``F_i = F_{i-1} Rz(q_i + o_i) C_i`` on (M, 4, 4) arrays.
Jacobian: the geometric one, column ``i = [z_{i-1} x (p - o_{i-1}); z_{i-1}]``
in the world (exact for any chain of revolute joints, whatever the constant
factors). Error ``e = [p_target - p; log(R_target R^T)]``; step
``dq = (J^T J + lambda I)^-1 J^T e`` with ``lambda = mu |e|^2 + 1e-14``
(the damping vanishes at the solution, so the last steps are Newton steps),
at most :data:`MAX_STEP` per joint and halved while the error grows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel

POSITION_TOLERANCE = 1e-10
"""Converged when the frame origin is within this distance (m) of the target ..."""
ROTATION_TOLERANCE = 1e-10
"""... and the rotation error angle is below this (rad)."""
POLISH_TOLERANCE = 1e-13
"""Closed-form and search solutions are polished (Newton steps) until within this (m, rad), if they
can be."""
MAX_ITERATIONS = 30
DAMPING = 1e-3
MAX_STEP = 0.3
"""Largest change (rad) of any joint in one step."""
STALL_RATIO = 0.25
STALL_ITERATIONS = 8
"""A seed stops (not converged) after this many iterations in a row that kept more than STALL_RATIO
of the
squared error: it sits at a least-squares minimum short of the target (Newton steps near a solution
    cut the error by orders of magnitude)."""
SMALL_BATCH = 64
"""Up to this many configurations :meth:`ChainKinematics.pose` multiplies the stacked joint
transforms (fewest NumPy calls); beyond, the column-wise chain of
:mod:`powerball_pin.model.dh_kinematics` is faster.
"""
LAPACK_BATCH = 64
"""Up to this many 6x6 systems NumPy's batched LAPACK (fewest calls) solves them; beyond, the
Cholesky factorisation of :func:`solve_normal_equations` on (6, 6, M) rows (LAPACK costs ~0.6 us per
system, the row-wise factorisation ~0.1 us on the 2-core x86_64 machine)."""
HALVINGS = 6
"""A step that increases the error is halved up to this many times (then taken anyway)."""
BLOCK = 2048
"""Seeds refined together at most (a larger set is cut into blocks). Measured on the 2-core x86_64
machine,
FK of the chain per seed: 0.5 us in blocks of 512-2048, 1.6 us for 16000 at once (arrays out of
    cache)."""
SINGULAR_VALUE_TOLERANCE = 1e-9
"""A refined solution is flagged singular when the Jacobian's smallest singular value is below this.
"""


@dataclass(frozen=True)
class Refinement:
    """Refined configurations (M, 6) with per-seed ``converged``, ``iterations``, ``position_error``
    (m), ``rotation_error`` (rad) and ``smallest_singular_value`` (of the 6x6 geometric Jacobian;
    see :func:`smallest_singular_values`: exact below 1e-6, a lower bound above)."""

    q: NDArray[np.float64]
    converged: NDArray[np.bool_]
    iterations: NDArray[np.intp]
    position_error: NDArray[np.float64]
    rotation_error: NDArray[np.float64]
    smallest_singular_value: NDArray[np.float64]


_FIELDS = (
    "q",
    "converged",
    "iterations",
    "position_error",
    "rotation_error",
    "smallest_singular_value",
)


class ChainKinematics:
    """FK and geometric Jacobian of a model's DH chain on (M, 6) configurations (world frame, with a
    tool)."""

    def __init__(
        self, model: RobotModel, transform_frame_to_flange: NDArray[np.float64] | None = None
    ) -> None:
        from ..model.dh_kinematics import joint_frame_transforms

        self.model = model
        frames = joint_frame_transforms(model, np.zeros((1, model.dof)))[0]
        offsets = model.dh_table()[:, 0]
        self.offsets = offsets
        self.base = frames[0]
        constants = []
        for i in range(model.dof):
            step = np.linalg.solve(frames[i], frames[i + 1])  # Rz(o_i) C_i
            c, s = np.cos(offsets[i]), np.sin(offsets[i])
            unturn = np.array([[c, s, 0, 0], [-s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            constants.append(unturn @ step)
        self.constants = np.array(constants)  # (6, 4, 4)
        self.tool = (
            np.eye(4)
            if transform_frame_to_flange is None
            else np.asarray(transform_frame_to_flange, float)
        )
        self._identity_tool = bool(np.array_equal(self.tool, np.eye(4)))

    def frames(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Frames 0..5 (M, 6, 4, 4) (the joint axes are their z columns) and the tool pose (M, 4,
        4).

        ``Rz(theta_i) C_i`` for all joints at once (two rows of ``C_i`` mixed by cos and sin), then
        six stacked 4x4 products (~30 ns per product in NumPy, for one configuration as for 10^5).
        """
        m = q.shape[0]
        theta = (q + self.offsets)[:, :, None]
        cos, sin = np.cos(theta), np.sin(theta)
        constants = self.constants
        local = np.empty((m, 6, 4, 4))  # Rz(theta_i) C_i for all joints at once
        local[:, :, 0] = cos * constants[:, 0] - sin * constants[:, 1]
        local[:, :, 1] = sin * constants[:, 0] + cos * constants[:, 1]
        local[:, :, 2:] = constants[:, 2:]
        chain = np.empty((m, 7, 4, 4))
        chain[:, 0] = self.base
        for i in range(6):
            np.matmul(chain[:, i], local[:, i], out=chain[:, i + 1])
        pose = chain[:, 6] if self._identity_tool else chain[:, 6] @ self.tool
        return chain[:, :6], pose

    def pose(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Tool poses (M, 4, 4) in the world (beyond :data:`SMALL_BATCH` the column-wise chain of
        :mod:`powerball_pin.model.dh_kinematics`, faster when the frames are not needed)."""
        if q.shape[0] > SMALL_BATCH:
            from ..model.dh_kinematics import forward_kinematics_dh

            pose = forward_kinematics_dh(self.model, q)
            return pose if self._identity_tool else pose @ self.tool
        return self.frames(q)[1]

    @staticmethod
    def jacobian(frames: NDArray[np.float64], point: NDArray[np.float64]) -> NDArray[np.float64]:
        """Geometric Jacobians (M, 6, 6), rows [v; omega] in the world, at ``point`` (M, 3), from
        frames 0..5."""
        return np.swapaxes(ChainKinematics.jacobian_columns(frames, point), 1, 2)

    @staticmethod
    def jacobian_columns(
        frames: NDArray[np.float64], point: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """The transposed Jacobians (M, 6, 6), contiguous: row i is column i, ``[z_i x (p - o_i);
        z_i]``."""
        m = frames.shape[0]
        axes = frames[:, :, :3, 2]
        lever = point[:, None, :] - frames[:, :, :3, 3]  # (M, 6, 3)
        columns = np.empty((m, 6, 6))
        ax, ay, az = axes[..., 0], axes[..., 1], axes[..., 2]
        rx, ry, rz = lever[..., 0], lever[..., 1], lever[..., 2]
        np.subtract(ay * rz, az * ry, out=columns[:, :, 0])
        np.subtract(az * rx, ax * rz, out=columns[:, :, 1])
        np.subtract(ax * ry, ay * rx, out=columns[:, :, 2])
        columns[:, :, 3:] = axes
        return columns


SCREEN_BOUND = 1e-6
"""Jacobians whose lower bound ``|det J| / |J|_F^5`` on the smallest singular value is above this
skip the SVD."""


def smallest_singular_values(jacobians: NDArray[np.float64]) -> NDArray[np.float64]:
    """Smallest singular value of each (M, 6, 6) Jacobian: exact (SVD) where the cheap lower bound
    ``|det J| / |J|_F^5 <= sigma_min`` is below :data:`SCREEN_BOUND`, else that bound (a 6x6 SVD
    costs ~10 us, a determinant ~1 us; only the near-singular ones need the exact figure). Beyond
    :data:`LAPACK_BATCH` Jacobians ``|det J|`` is the product of the diagonal of the Cholesky factor
    of ``J^T J`` (NaN where that is not positive definite in floating point: then the SVD decides).
    """
    norm = np.sqrt((jacobians * jacobians).sum(axis=(1, 2)))
    if jacobians.shape[0] <= LAPACK_BATCH:
        determinant = np.abs(np.linalg.det(jacobians))
    else:
        factor = _cholesky(
            np.ascontiguousarray((np.swapaxes(jacobians, 1, 2) @ jacobians).transpose(1, 2, 0))
        )[0]
        determinant = np.prod(factor[_DIAGONAL, _DIAGONAL], axis=0)
    bound = determinant / np.maximum(norm, 1e-300) ** 5
    suspect = np.flatnonzero(~(bound >= SCREEN_BOUND))
    if suspect.size:
        bound[suspect] = np.linalg.svd(jacobians[suspect], compute_uv=False)[:, -1]
    return bound


_DIAGONAL = np.arange(6)


def _cholesky(a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower Cholesky factors of symmetric (n, n, M) matrices, in place (lower triangle), and 1 /
    diagonal (n, M).

    ``L_jj = sqrt(A_jj - sum_k<j L_jk^2)``, ``L_ij = (A_ij - sum_k<j L_ik L_jk) / L_jj`` (i > j),
    one column of all M at once; a matrix that is not positive definite gets NaN."""
    n = a.shape[0]
    inverse = np.empty((n, a.shape[2]))
    with np.errstate(invalid="ignore", divide="ignore"):
        for j in range(n):
            if j:
                a[j:, j] -= (a[j:, :j] * a[j, :j]).sum(axis=1)
            diagonal = np.sqrt(a[j, j])
            np.divide(1.0, diagonal, out=inverse[j])
            a[j + 1:, j] *= inverse[j]
            a[j, j] = diagonal
    return a, inverse


def solve_normal_equations(
    normal: NDArray[np.float64], rhs: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Solve the symmetric SPD systems ``normal x = rhs``: (M, 6, 6), (M, 6) to (M, 6).

    LAPACK up to :data:`LAPACK_BATCH` systems, else Cholesky ``L L^T`` (:func:`_cholesky`) with
    forward and back substitution, each step over all M systems (contiguous (M,) rows); a system
    whose factorisation breaks down (not positive definite in floating point) is handed to LAPACK.
    """
    if normal.shape[0] <= LAPACK_BATCH:
        return np.asarray(np.linalg.solve(normal, rhs[..., None])[..., 0], dtype=np.float64)
    factor, inverse = _cholesky(np.ascontiguousarray(normal.transpose(1, 2, 0)))
    x = np.ascontiguousarray(rhs.T)  # (6, M)
    n = x.shape[0]
    for j in range(n):  # L y = b
        if j:
            x[j] -= (factor[j, :j] * x[:j]).sum(axis=0)
        x[j] *= inverse[j]
    for j in range(n - 1, -1, -1):  # L^T x = y
        if j < n - 1:
            x[j] -= (factor[j + 1:, j] * x[j + 1:]).sum(axis=0)
        x[j] *= inverse[j]
    failed = np.flatnonzero(~np.isfinite(x).all(axis=0))
    if (
        failed.size
    ):  # not positive definite in floating point (a singular J with vanishing damping): LAPACK
        x[:, failed] = np.linalg.solve(normal[failed], rhs[failed][..., None])[..., 0].T
    return x.T


def rotation_vectors(rotations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Axis-angle vectors of rotations (M, 3, 3) with angle < pi (log map of SO(3))."""
    trace = rotations[:, 0, 0] + rotations[:, 1, 1] + rotations[:, 2, 2]
    skew = np.empty((rotations.shape[0], 3))
    np.subtract(rotations[:, 2, 1], rotations[:, 1, 2], out=skew[:, 0])
    np.subtract(rotations[:, 0, 2], rotations[:, 2, 0], out=skew[:, 1])
    np.subtract(rotations[:, 1, 0], rotations[:, 0, 1], out=skew[:, 2])
    sine = 0.5 * np.sqrt((skew * skew).sum(axis=1))
    angle = np.arctan2(sine, 0.5 * (trace - 1.0))
    factor = np.where(sine > 1e-12, angle / (2.0 * np.maximum(sine, 1e-300)), 0.5)
    skew *= factor[:, None]
    return skew


def pose_errors(pose: NDArray[np.float64], target: NDArray[np.float64]) -> NDArray[np.float64]:
    """(M, 6) errors ``[p_target - p; log(R_target R^T)]`` of poses against targets, both (M, 4, 4).
    """
    error = np.empty((pose.shape[0], 6))
    np.subtract(target[:, :3, 3], pose[:, :3, 3], out=error[:, :3])
    error[:, 3:] = rotation_vectors(target[:, :3, :3] @ np.swapaxes(pose[:, :3, :3], 1, 2))
    return error


def refine(
    kinematics: ChainKinematics,
    targets: NDArray[np.float64],
    seeds: NDArray[np.float64],
    position_tolerance: float = POSITION_TOLERANCE,
    rotation_tolerance: float = ROTATION_TOLERANCE,
    max_iterations: int = MAX_ITERATIONS,
    stall_iterations: int = STALL_ITERATIONS,
) -> Refinement:
    """Refine seeds (M, 6) until the tool poses match targets (M, 4, 4) (world) to the tolerances.

    A seed stops unconverged after ``stall_iterations`` steps in a row without real progress (see
    :data:`STALL_ITERATIONS`).
    """
    q = np.array(seeds, dtype=float).reshape(-1, 6)
    m = q.shape[0]
    targets = np.broadcast_to(targets, (m, 4, 4))
    if (
        m > BLOCK
    ):  # blocks whose arrays stay in cache (one (M, 7, 4, 4) chain of 10^5 seeds is 90 MB)
        parts = [
            refine(
                kinematics,
                targets[start : start + BLOCK],
                q[start : start + BLOCK],
                position_tolerance,
                rotation_tolerance,
                max_iterations,
                stall_iterations,
            )
            for start in range(0, m, BLOCK)
        ]
        return Refinement(
            *(np.concatenate([getattr(part, name) for part in parts]) for name in _FIELDS)
        )
    converged = np.zeros(m, dtype=bool)
    iterations = np.zeros(m, dtype=np.intp)
    position_error = np.full(m, np.inf)
    rotation_error = np.full(m, np.inf)
    smallest = np.zeros(m)
    final_columns = np.empty((m, 6, 6))  # J^T where a seed stops (converged or out of iterations)
    scored = np.zeros(m, dtype=bool)
    active = np.arange(m)
    frames, pose = kinematics.frames(q)
    error = pose_errors(pose, targets)
    stalled = np.zeros(m, dtype=np.intp)
    for iteration in range(max_iterations + 1):
        squares = error * error
        position = np.sqrt(squares[:, :3].sum(axis=1))
        rotation = np.sqrt(squares[:, 3:].sum(axis=1))
        position_error[active], rotation_error[active] = position, rotation
        iterations[active] = iteration
        columns = kinematics.jacobian_columns(frames, pose[:, :3, 3])  # J^T, contiguous
        done = (position < position_tolerance) & (rotation < rotation_tolerance)
        if done.any():
            finished = active[done]
            converged[finished] = scored[finished] = True
            final_columns[finished] = columns[done]
        keep = ~done & np.isfinite(position) & (stalled < stall_iterations)
        if iteration == max_iterations or not keep.any():
            rest = active[keep]
            if rest.size:
                scored[rest] = True
                final_columns[rest] = columns[keep]
            break
        if not keep.all():
            columns, error, stalled = columns[keep], error[keep], stalled[keep]
            active = active[keep]
        squared = (error * error).sum(axis=1)
        normal = columns @ np.swapaxes(columns, 1, 2)  # J^T J
        normal[:, _DIAGONAL, _DIAGONAL] += (DAMPING * squared + 1e-14)[:, None]
        gradient = (columns @ error[:, :, None])[:, :, 0]  # J^T e
        step = solve_normal_equations(normal, gradient)
        # at most MAX_STEP rad on any joint (near a singularity the Newton step is huge), halved
        # while the error grows
        step *= np.minimum(1.0, MAX_STEP / np.maximum(np.abs(step).max(axis=1), 1e-300))[:, None]
        start = q[active]
        candidate = start + step
        frames, pose = kinematics.frames(candidate)
        active_targets = targets[active]
        error = pose_errors(pose, active_targets)
        new_squared = (error * error).sum(axis=1)
        worse = np.flatnonzero(new_squared > squared)
        for _ in range(HALVINGS):  # only the seeds whose error grew are re-evaluated
            if worse.size == 0:
                break
            step[worse] *= 0.5
            candidate[worse] = start[worse] + step[worse]
            retry_frames, retry_pose = kinematics.frames(candidate[worse])
            frames[worse], pose[worse] = retry_frames, retry_pose
            error[worse] = pose_errors(retry_pose, active_targets[worse])
            new_squared[worse] = (error[worse] * error[worse]).sum(axis=1)
            worse = worse[new_squared[worse] > squared[worse]]
        q[active] = candidate
        # a least-squares minimum short of the target (an unreachable branch): the error stops
        # shrinking
        progress = new_squared > STALL_RATIO * squared
        stalled = np.where(progress, stalled + 1, 0)
    which = np.flatnonzero(scored)  # one singular-value screen for all (not one per iteration)
    if which.size:
        smallest[which] = smallest_singular_values(np.swapaxes(final_columns[which], 1, 2))
    return Refinement(q, converged, iterations, position_error, rotation_error, smallest)
