"""General 6R IK: every solution by polynomial elimination (Raghavan and Roth 1993, solved as an
eigenproblem after Manocha and Canny 1994).

The chain is the one the refiner uses (:class:`powerball_pin.ik.refine.ChainKinematics`): the flange
pose in the base is ``G = Rz(t1) C1 Rz(t2) C2 ... Rz(t6) C6`` with ``t_i = q_i + o_i`` and constant
rigid ``C_i`` read from the model's own DH frames, so a Hayati ``beta`` or any other constant
factor is honoured (the elimination never needs the pure DH form, only that each link is a
rotation about its z axis followed by a constant transform).

Closing the loop at joint ``k`` gives one of 12 closures (:class:`Formulation`), each a 6R chain
``Rz(f1) E1 ... Rz(f5) E5 Rz(f6) = W``. Steps 1-4, the elimination of one closure down to a 24 x 24
generalized eigenproblem whose real roots are the candidate configurations, are in
:mod:`powerball_pin.ik.elimination_roots` (:func:`solve_formulation`). This module chooses the
closure per arm and polishes:

5. Every root is polished by Newton steps on the exact chain
   (:func:`powerball_pin.ik.refine.refine`) to :data:`POLISH_TOLERANCE`; roots that polish to
   one configuration (a near-double root) are one solution.

Lengths are divided by the chain's largest link length first (every equation of order 1).

Degeneracies: some arms make ``Q`` rank-deficient or ``det M`` vanish identically for one
closure (intersecting or parallel axes), or give a double root ``f3`` to two solutions (e.g. a
wrist flip leaves ``f1..f3`` unchanged when axes 4, 5, 6 meet). :class:`GeneralIK` therefore
picks, once per arm, the closure that recovers the generating configurations of test poses and
turns every real root into a distinct solution (:meth:`GeneralIK.choose_formulation`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.transforms import invert_transform
from .elimination_roots import (
    GRID,
    NULL_TOLERANCE,
    PHI_OFFSET,
    REAL_TOLERANCE,
    Formulation,
    lhs_coefficients,
    line_features,
    rhs_coefficients,
    rotations_z,
    solve_formulation,
)
from .refine import POLISH_TOLERANCE, ChainKinematics, refine

__all__ = [
    "ACCEPT_TOLERANCE", "BLOCK", "CLOSURE_ORDER", "GENERAL_TOPOLOGIES", "GRID", "MAX_SOLUTIONS",
    "MERGE_TOLERANCE", "NULL_TOLERANCE", "PHI_OFFSET", "POLISH_ITERATIONS", "REAL_TOLERANCE",
    "RECOVERY_TOLERANCE", "TEST_POSES", "Formulation", "FormulationScore", "GeneralIK",
    "lhs_coefficients", "line_features", "rhs_coefficients", "rotations_z", "solve_formulation",
    "wrapped_difference",
]

MAX_SOLUTIONS = 16
GENERAL_TOPOLOGIES: tuple[str, ...] = tuple(f"g{i:02d}" for i in range(1, MAX_SOLUTIONS + 1))

ACCEPT_TOLERANCE = 1e-12
"""A polished root is a solution when its pose error is below this (m, rad)."""

MERGE_TOLERANCE = 1e-7
"""Polished roots closer than this (rad, every joint, modulo 2 pi) are one solution."""

CLOSURE_ORDER = (0, 5, 6, 11, 1, 2, 3, 4, 7, 8, 9, 10)
"""The order :meth:`GeneralIK.choose_formulation` tries the closures in (pose-free first)."""

POLISH_ITERATIONS = 20
"""Newton steps at most of the polish of each root."""

BLOCK = 256
"""Poses solved together at most by :meth:`GeneralIK.solve_many`."""

TEST_POSES = 8
"""Random configurations on which :meth:`GeneralIK.choose_formulation` scores each closure."""

RECOVERY_TOLERANCE = 1e-8
"""A test pose's generating configuration is recovered when a solution is within this (rad)."""


def wrapped_difference(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The distance of two angles on the circle, ``|remainder(a - b + pi, 2 pi) - pi|``.

    Args:
        a: angles, rad, any shape.
        b: angles, rad, broadcastable with ``a``.

    Returns:
        ``|a - b|`` modulo 2 pi, in [0, pi] (rad), elementwise.
    """
    return np.abs(np.remainder(a - b + np.pi, 2.0 * np.pi) - np.pi)


@dataclass(frozen=True)
class FormulationScore:
    """How one closure did on the test poses: ``recovered`` of ``poses`` generating configurations
    found, ``solutions`` distinct solutions in all, ``conditioning`` the worst of ``Q``."""

    shift: int
    recovered: int
    poses: int
    solutions: int
    conditioning: float

    def key(self) -> tuple[int, int, bool, float]:
        """The sort key of the closures (larger is better).

        Returns:
            ``(recovered, solutions, pose_free, conditioning)``: most generating configurations
            recovered, most solutions, then the faster closure (``P`` computed once), then the
            best-conditioned ``Q``.
        """
        return (self.recovered, self.solutions, Formulation(self.shift).pose_free,
                self.conditioning)


class GeneralIK:
    """Every IK solution of a general 6R chain by polynomial elimination (see the module).

    Args:
        kinematics: the chain (its model's joint limits give the test poses).
        shift: the closure (:class:`Formulation`, 0..11); None chooses it
            (:meth:`choose_formulation`).
    """

    def __init__(self, kinematics: ChainKinematics, shift: int | None = None) -> None:
        self.kinematics = kinematics
        constants = kinematics.constants.copy()
        self.length = float(max(np.linalg.norm(constants[:, :3, 3], axis=1).max(), 1e-6))
        constants[:, :3, 3] /= self.length
        self.constants = constants
        self.base_inverse = invert_transform(kinematics.base)
        self.tool_inverse = invert_transform(kinematics.tool)
        self.scores: list[FormulationScore] = []
        self._lhs: dict[int, NDArray[np.float64]] = {}
        self.formulation = Formulation(0 if shift is None else shift)
        if shift is None:
            self.formulation = self.choose_formulation()

    def choose_formulation(self, poses: int = TEST_POSES, seed: int = 0) -> Formulation:
        """The closure that, on ``poses`` random configurations inside the limits (fixed seed),
        recovers the most generating configurations, then finds the most solutions (then
        :meth:`FormulationScore.key`); the scores tried are kept in ``scores``.

        The closures are tried pose-free ones first (:data:`CLOSURE_ORDER`); the first *clean* one
        (every generating configuration recovered and every real root a distinct solution: no
        double root, no root lost in the polish) is taken without trying the rest (a generic arm:
        every closure is clean).

        Args:
            poses: the number of random test configurations.
            seed: the seed of their generator (the choice is deterministic).

        Returns:
            The chosen closure (also left in ``formulation``).
        """
        model = self.kinematics.model
        q = model.random_configurations(poses, np.random.default_rng(seed))
        targets = self.kinematics.pose(q)
        self.scores = []
        for shift in CLOSURE_ORDER:
            self.formulation = Formulation(shift)
            results, conditioning, roots = self._solve_many(targets)
            recovered = sum(
                bool(found.shape[0])
                and bool(wrapped_difference(found, configuration).max(axis=1).min()
                         < RECOVERY_TOLERANCE)
                for (found, _, _), configuration in zip(results, q, strict=True)
            )
            solutions = sum(found.shape[0] for found, _, _ in results)
            score = FormulationScore(shift, recovered, poses, solutions, float(conditioning.min()))
            self.scores.append(score)
            if recovered == poses and solutions == roots:
                return Formulation(shift)
        best = max(self.scores, key=FormulationScore.key)
        return Formulation(best.shift)

    @property
    def score(self) -> FormulationScore | None:
        """The chosen closure's score (None when it was given, not chosen)."""
        return next((s for s in self.scores if s.shift == self.formulation.shift), None)

    def chain_poses(self, targets: NDArray[np.float64]) -> NDArray[np.float64]:
        """The chain poses the elimination works on, ``G = base^-1 T tool^-1``, lengths scaled.

        Args:
            targets: tool poses ``T`` (..., 4, 4) in the world, metres.

        Returns:
            ``G`` (..., 4, 4) with its translation divided by ``length`` (dimensionless).
        """
        poses = np.array(self.base_inverse @ targets @ self.tool_inverse)
        poses[..., :3, 3] /= self.length
        return poses

    def _pose_free_lhs(self) -> NDArray[np.float64] | None:
        """``P`` of the closure, computed once, when links 2..5 do not hold ``C6 G^-1``."""
        shift = self.formulation.shift
        if not self.formulation.pose_free:
            return None
        if shift not in self._lhs:
            links, _ = self.formulation.links(self.constants, np.eye(4))
            self._lhs[shift] = lhs_coefficients(links)
        return self._lhs[shift]

    def roots(
        self, targets: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.float64]]:
        """The real roots of the chosen closure, unpolished (steps 1-4, :func:`solve_formulation`).

        Args:
            targets: tool poses (N, 4, 4) in the world, metres.

        Returns:
            Joint angles ``q = t - o`` (K, 6), rad, one row per real root; the pose of each row
            (K,); the conditioning of each pose's ``Q`` (N,) (0: degenerate, no rows).
        """
        theta, index, conditioning = solve_formulation(
            self.formulation, self.constants, self.chain_poses(targets), self._pose_free_lhs()
        )
        return theta - self.kinematics.offsets, index, conditioning

    def solve(
        self, target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Every solution of one pose, polished (step 5 of the module).

        Args:
            target: the tool pose (4, 4) in the chain's world (metres), e.g. the flange in the base.

        Returns:
            Distinct solutions (K, 6) in [-pi, pi] (rad; K <= 16, lexicographic order; K = 0 when
            the pose is unreachable), with their position (m) and rotation (rad) errors, each below
            :data:`ACCEPT_TOLERANCE`.
        """
        return self._solve_many(target[None])[0][0]

    def solve_many(
        self, targets: NDArray[np.float64]
    ) -> list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]]:
        """:meth:`solve` for N poses (N, 4, 4) at once (one polish of all their roots).

        Args:
            targets: tool poses (N, 4, 4), metres.

        Returns:
            Per pose, what :meth:`solve` returns (blocks of :data:`BLOCK` poses: the pencils of
            10,000 poses at once would take 90 MB).
        """
        out = []
        for start in range(0, targets.shape[0], BLOCK):
            out.extend(self._solve_many(targets[start : start + BLOCK])[0])
        return out

    def _solve_many(self, targets: NDArray[np.float64]) -> tuple[
        list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]],
        NDArray[np.float64],
        int,
    ]:
        """:meth:`solve_many`, each pose's conditioning of ``Q`` and the number of real roots."""
        seeds, index, conditioning = self.roots(targets)
        empty = (np.zeros((0, 6)), np.zeros(0), np.zeros(0))
        if seeds.shape[0] == 0:
            return [empty] * targets.shape[0], conditioning, 0
        result = refine(
            self.kinematics,
            targets[index],
            seeds,
            POLISH_TOLERANCE,
            POLISH_TOLERANCE,
            POLISH_ITERATIONS,
        )
        accepted = (result.position_error < ACCEPT_TOLERANCE) & (
            result.rotation_error < ACCEPT_TOLERANCE
        )
        q = np.remainder(result.q + np.pi, 2.0 * np.pi) - np.pi
        out = []
        for pose in range(targets.shape[0]):
            rows = np.flatnonzero(accepted & (index == pose))
            close = (wrapped_difference(q[rows][:, None], q[rows][None]).max(axis=2)
                     < MERGE_TOLERANCE).tolist()
            keep: list[int] = []  # positions in rows, each unlike every earlier one kept
            for i in range(rows.size):
                if not any(close[i][j] for j in keep):
                    keep.append(i)
            chosen = rows[np.array(keep, dtype=np.intp)]
            order = chosen[np.lexsort(q[chosen].T[::-1])][:MAX_SOLUTIONS]
            out.append((q[order], result.position_error[order], result.rotation_error[order]))
        return out, conditioning, seeds.shape[0]
