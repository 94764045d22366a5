"""The refined path's fallback: the branches Newton missed near a singularity of the ideal arm.

The refined path (a calibrated model) converges the eight branches of the nearest ideal closed form
by damped Newton (:func:`powerball_pin.ik.refine.refine`). Near a singularity of the ideal arm
(elbow stretched or folded, wrist axes aligned, wrist centre near axis 1) a seed can stall at a
least-squares minimum short of a solution the model has. :class:`RefinedFallback` repairs the
refiner's arrays in place, in two stages, only on poses where a branch did not converge:

1. **Continuation from the ideal branch** (cheap, keeps the branch's topology code): the exact
   closed-form solution of the ideal model for the branch is tracked along the straight path of
   DH values (and Hayati betas) from the ideal model to the calibrated one, in
   :data:`CONTINUATION_STEPS` steps of Newton (the pose is fixed; each step starts next to the
   solution of the previous model).
2. **General 6R elimination** (exact, every solution;
   :class:`powerball_pin.ik.elimination.GeneralIK`, about 1 ms a pose): on the poses still short
   (:func:`unexplained_losses`, an odd number of solutions, or none). Every solution not already
   found fills an empty branch slot (the slot whose Newton stalled nearest it), so no reachable
   pose is left without a solution.

The counts of both stages are kept in :attr:`RefinedFallback.statistics` (docs/ik.md quotes the
rate and the cost).
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..compiled import numba_available
from ..model.robot_model import RobotModel
from .chain import chain_of
from .closed_form import solve_poses
from .elimination import GeneralIK, wrapped_difference
from .fallback_family import (
    FAMILY_ITERATIONS,
    FAMILY_STALL,
    FAMILY_TURNS,
    SHOULDER_OFFSET_TOLERANCE,
    SHOULDER_RADIUS,
    WRIST_ALIGNMENT,
    family_rows,
    family_seeds,
    lateral_offset,
    shoulder_seeds,
    wrist_centre_radii,
    wrist_coefficients,
    wrist_cosines,
)
from .refine import CONVERGED, ITERATIONS, MERGED, ChainKinematics, refine
from .topology import TOPOLOGIES

CONTINUATION_STEPS = 4
"""Models on the path from the ideal model to the calibrated one (the last is the calibrated)."""

STEP_TOLERANCE = 1e-9
"""Newton tolerance (m, rad) of the intermediate models of the continuation."""

FINAL_TOLERANCE = 1e-12
"""Tolerance (m, rad) of the solutions the fallback adds (the refined path's own)."""

DISTINCT_TOLERANCE = 1e-7
"""A fallback solution within this (rad, every joint) of one already found is not new."""

FOLD_TOLERANCE = 0.3
"""Two lost partner branches that stalled within this (rad, every joint) of each other sit at a
fold."""

CONTINUATION, ELIMINATION, FAMILY = -1, -2, -3
"""What the iterations column of a repaired branch or extra solution holds: found by continuation,
elimination, or the wrist-family search."""

EXTRA_SLOTS = 8
"""Extra solutions per pose at most (a 6R pose has at most 16 solutions, the branches hold 8)."""

EXTRA_TOPOLOGIES: tuple[str, ...] = tuple(f"x{i}" for i in range(1, EXTRA_SLOTS + 1))
"""Codes of the extra solutions of the refined path (slots 8-15), in the order found."""

REFINED_TOPOLOGIES: tuple[str, ...] = TOPOLOGIES + EXTRA_TOPOLOGIES
"""The refined path's 16 codes: Table 4.3's eight branches, then the extra solutions."""


class Extras(NamedTuple):
    """Solutions of a repair beyond the eight branch slots, one row each.

    ``poses`` (K,) pose index, ``slots`` (K,) extra slot (0-7: result slot 8 + slot), ``values``
    (K, 9) as the refiner's (q in [-pi, pi] rad, errors m and rad, sigma_min), ``counts`` (K, 3)
    (iterations :data:`FAMILY` or :data:`ELIMINATION`, converged 1, merged into -1).
    """

    poses: NDArray[np.intp]
    slots: NDArray[np.intp]
    values: NDArray[np.float64]
    counts: NDArray[np.intp]


class Repair(NamedTuple):
    """What :meth:`RefinedFallback.repair` did: ``added`` branches filled in the eight slots, and
    the :class:`Extras`."""

    added: int
    extras: Extras


def no_extras() -> Extras:
    """No extra solutions.

    Returns:
        An empty :class:`Extras`.
    """
    return Extras(np.zeros(0, dtype=np.intp), np.zeros(0, dtype=np.intp), np.zeros((0, 9)),
                  np.zeros((0, 3), dtype=np.intp))


class _ExtraRows:
    """The extra solutions of one repair, collected pose by pose (distinct, at most
    :data:`EXTRA_SLOTS` a pose)."""

    def __init__(self) -> None:
        self.rows: dict[int, list[NDArray[np.float64]]] = {}
        self.markers: dict[int, list[int]] = {}

    def known(self, pose: int) -> NDArray[np.float64]:
        """(K, 6) the angles (rad) of the pose's extras."""
        return np.array([row[:6] for row in self.rows.get(pose, [])]).reshape(-1, 6)

    def add(self, pose: int, value: NDArray[np.float64], marker: int) -> bool:
        """Add one value row (q already wrapped) unless it repeats an extra or the pose is full."""
        known = self.known(pose)
        if known.shape[0] >= EXTRA_SLOTS or (known.shape[0] and wrapped_difference(
                known, value[:6]).max(axis=1).min() < DISTINCT_TOLERANCE):
            return False
        self.rows.setdefault(pose, []).append(value)
        self.markers.setdefault(pose, []).append(marker)
        return True

    def counts(self, poses: NDArray[np.intp]) -> NDArray[np.intp]:
        """(P,) the number of extras of each pose."""
        return np.array([len(self.rows.get(p, ())) for p in poses.tolist()], dtype=np.intp)

    def extras(self) -> Extras:
        """The :class:`Extras`, in pose order."""
        if not self.rows:
            return no_extras()
        poses = sorted(self.rows)
        counts = np.zeros((sum(len(self.rows[p]) for p in poses), 3), dtype=np.intp)
        counts[:, ITERATIONS] = [m for p in poses for m in self.markers[p]]
        counts[:, CONVERGED], counts[:, MERGED] = 1, -1
        return Extras(np.array([p for p in poses for _ in self.rows[p]], dtype=np.intp),
                      np.array([j for p in poses for j in range(len(self.rows[p]))],
                               dtype=np.intp),
                      np.array([row for p in poses for row in self.rows[p]]), counts)


NO_REPAIR = Repair(0, no_extras())
"""Nothing added, no extras (read-only: its arrays are empty)."""


def _wrapped(angles: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.remainder(angles + np.pi, 2.0 * np.pi) - np.pi


def _found(counts: NDArray[np.intp]) -> NDArray[np.bool_]:
    """(M,) the branches holding a solution: converged and not merged into an earlier one."""
    return (counts[:, CONVERGED] == 1) & (counts[:, MERGED] < 0)


def path_models(ideal: RobotModel, model: RobotModel, steps: int) -> list[RobotModel]:
    """The models on the straight path of DH values from ``ideal`` to ``model``.

    ``table(t) = table_ideal + t (table - table_ideal)`` with the angle differences wrapped into
    [-pi, pi) and each joint's Hayati ``beta`` scaled by ``t``, for ``t = 1/steps, ..., 1``.

    Args:
        ideal: the ideal model (its betas are 0).
        model: the calibrated model (same joints).
        steps: the number of models.

    Returns:
        ``steps`` models, the last with ``model``'s DH table and betas.
    """
    start, end = ideal.dh_table(), model.dh_table()
    delta = end - start
    delta[:, [0, 3]] = _wrapped(delta[:, [0, 3]])
    betas = [joint.beta for joint in model.joints]
    out = []
    for t in np.arange(1, steps + 1) / steps:
        step = model.with_dh_table(end if t == 1.0 else start + t * delta)
        out.append(replace(step, joints=tuple(
            replace(joint, beta=float(t * beta)) for joint, beta in zip(step.joints, betas,
                                                                         strict=True))))
    return out


def unexplained_losses(found: NDArray[np.bool_], q: NDArray[np.float64]) -> NDArray[np.bool_]:
    """The lost branches a fold does not explain.

    A branch is lost where its Newton stalled. When a partner (branch ``k ^ 1``, ``k ^ 2`` or
    ``k ^ 4``: the other root of the shoulder, wrist or elbow subproblem) is lost too and both
    stalled within :data:`FOLD_TOLERANCE` of one configuration, the pose lies beyond the fold where
    the two solutions meet (e.g. the elbow stretched): both are absent on this model, and nothing
    is missing.

    Args:
        found: (P, 8) the branches holding a solution.
        q: (P, 8, 6) the refined angles (rad; the stall point of a lost branch).

    Returns:
        (P, 8) lost branches without that explanation.
    """
    lost = ~found
    folded = np.zeros_like(lost)
    for bit in (1, 2, 4):  # the shoulder, wrist and elbow partners
        partner = np.arange(8) ^ bit
        folded |= lost[:, partner] & (
            wrapped_difference(q, q[:, partner]).max(axis=2) < FOLD_TOLERANCE)
    return lost & ~folded


class RefinedFallback:
    """The fallback of one calibrated model's refined path (see the module).

    Args:
        model: the calibrated model with its base at the identity (the refiner's chain).
        ideal: the ideal model whose closed form seeds the refinement (same base).
        geometry_class: the ideal model's class, ``"opw"`` or ``"three_parallel"``.
        kinematics: the refiner's chain of ``model``.
    """

    def __init__(self, model: RobotModel, ideal: RobotModel, geometry_class: str,
                 kinematics: ChainKinematics) -> None:
        self.model, self.ideal, self.geometry_class = model, ideal, geometry_class
        self.kinematics = kinematics
        self._chain = chain_of(ideal, geometry_class)
        self._path: list[ChainKinematics] | None = None
        self._general: GeneralIK | None = None
        self._wrist = wrist_coefficients(self._chain.h)
        self._alignment_limit = math.cos(WRIST_ALIGNMENT) ** 2
        self._shoulder = geometry_class == "opw" and abs(lateral_offset(
            self._chain.h, self._chain.p)) < SHOULDER_OFFSET_TOLERANCE
        self.statistics = {"poses": 0, "repaired_poses": 0, "continued": 0, "family_poses": 0,
                           "family_extras": 0, "eliminated_poses": 0, "eliminated": 0,
                           "eliminated_extras": 0}
        self._warm = False

    @property
    def general_ik(self) -> GeneralIK:
        """The elimination solver of the model's chain (built on first use: it scores its
        closures)."""
        if self._general is None:
            self._general = GeneralIK(self.kinematics)
        return self._general

    def _path_kinematics(self) -> list[ChainKinematics]:
        if self._path is None:
            models = path_models(self.ideal, self.model, CONTINUATION_STEPS)
            self._path = [ChainKinematics(m) for m in models[:-1]] + [self.kinematics]
        return self._path

    def warm_up(self, flange: NDArray[np.float64]) -> None:
        """Load everything a repair runs (the compiled closed form, the elimination's kernels,
        SciPy's assignment), once, on the refined path's first call: a repair needed at call 3,000
        of a process must not stall it loading them (issue 26: no call above 10x the warm median).
        Only where the kernels run compiled (a process running them interpreted, such as the
        one-shot ``powerball ik``, loads them on its first repair).

        Args:
            flange: (1, 4, 4) a flange pose in the base frame (metres), e.g. the first target.
        """
        from scipy.optimize import linear_sum_assignment  # noqa: F401  (loaded, used by repairs)

        self._warm = True
        solve_poses(self._chain, flange, self.geometry_class, compiled=True)
        self._path_kinematics()
        self.general_ik.solve_many(flange)

    def repair(self, flange: NDArray[np.float64], seeds: NDArray[np.float64],
               values: NDArray[np.float64], counts: NDArray[np.intp]) -> Repair:
        """Fill the branches the refiner missed, in place, and find the extra solutions.

        Args:
            flange: (N, 4, 4) flange poses in the base frame (metres).
            seeds: (N, 8, 6) or (8 N, 6) the refiner's seeds (rad).
            values: (8 N, 9) the refiner's values (q, errors, sigma_min), changed in place.
            counts: (8 N, 3) its counts (iterations, converged, merged into), changed in place;
                a repaired branch has iterations :data:`CONTINUATION` or :data:`ELIMINATION`.

        Returns:
            The :class:`Repair`: the number of branches added, and the extra solutions.
        """
        n = flange.shape[0]
        if not self._warm and numba_available():  # a compiled process: no stall later
            self.warm_up(flange[:1])
        self.statistics["poses"] += n
        if n == 1 and self._complete(values, counts):
            return NO_REPAIR  # the common single pose, without NumPy calls
        extras = _ExtraRows()
        lost = np.flatnonzero(~_found(counts).reshape(n, 8).all(axis=1))
        added = 0
        if lost.size:
            self.statistics["repaired_poses"] += int(lost.size)
            seeds = seeds.reshape(n, 8, 6)
            ideal = solve_poses(self._chain, flange[lost], self.geometry_class, compiled=True)
            added = self._continue(flange, seeds, values, counts, lost, ideal.q, ideal.valid)
        searched = self._family(flange, values, counts, extras)
        poses = np.union1d(lost, searched)
        if poses.size == 0:
            return Repair(added, no_extras())
        found = _found(counts).reshape(n, 8)[poses]
        count = found.sum(axis=1) + extras.counts(poses)
        missing = poses[unexplained_losses(found, values.reshape(n, 8, 9)[poses, :, :6]).any(axis=1)
                        | (count % 2 == 1) | (count == 0)]
        added += self._eliminate(flange, values, counts, missing, extras)
        return Repair(added, extras.extras())

    def repaired(self, flange: NDArray[np.float64], seeds: NDArray[np.float64],
                 values: NDArray[np.float64], counts: NDArray[np.intp]
                 ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """:meth:`repair` of one pose, its extra solutions appended as rows 8, 9, ...

        Args:
            flange: (1, 4, 4) the flange pose in the base frame (metres).
            seeds: (8, 6) the refiner's seeds (rad).
            values: (8, 9) the refiner's values, changed in place.
            counts: (8, 3) its counts, changed in place.

        Returns:
            ``(values, counts)`` with 8 + K rows (the arrays given when K = 0).
        """
        extras = self.repair(flange, seeds, values, counts).extras
        if extras.poses.size == 0:
            return values, counts
        return np.vstack([values, extras.values]), np.vstack([counts, extras.counts])

    def _complete(self, values: NDArray[np.float64], counts: NDArray[np.intp]) -> bool:
        """One pose: every branch found and no wrist near aligned (nothing to repair or search)."""
        for count in counts.tolist():
            if count[CONVERGED] != 1 or count[MERGED] >= 0:
                return False
        a, b, c = self._wrist
        limit, cos, sin = self._alignment_limit, math.cos, math.sin
        for q5 in values[:, 4].tolist():
            cosine = a * cos(q5) + b * sin(q5) + c
            if cosine * cosine > limit:
                return False
        return True

    def _family(self, flange: NDArray[np.float64], values: NDArray[np.float64],
                counts: NDArray[np.intp], extras: _ExtraRows) -> NDArray[np.intp]:
        """The wrist-family search (:mod:`powerball_pin.ik.fallback_family`): the new solutions
        are added to ``extras``; returns the poses searched."""
        found = _found(counts)
        cosines = wrist_cosines(self._wrist, values[:, 4])
        rows = family_rows(found, cosines)
        seeds = family_seeds(values[rows, :6], cosines[rows])
        if self._shoulder:  # every found branch of a pose with the wrist centre near axis 1
            near = wrist_centre_radii(self._chain.h, self._chain.p, self._chain.rotation_tool,
                                      flange) < SHOULDER_RADIUS
            shoulder = np.flatnonzero(found & np.repeat(near, 8))
            rows = np.concatenate([rows, shoulder])
            seeds = np.vstack([seeds, shoulder_seeds(values[shoulder, :6])])
        if rows.size == 0:
            return rows
        poses = rows // 8
        result = refine(self.kinematics, flange[poses], seeds, FINAL_TOLERANCE, FINAL_TOLERANCE,
                        FAMILY_ITERATIONS, FAMILY_STALL)
        searched = np.unique(poses)
        self.statistics["family_poses"] += int(searched.size)
        ok = result.converged
        if not ok.any():
            return searched
        of_seed = np.repeat(poses, len(FAMILY_TURNS))[ok]
        candidates = result.values[ok]
        candidates[:, :6] = _wrapped(candidates[:, :6])
        known = values.reshape(-1, 8, 9)[of_seed, :, :6]
        repeated = (wrapped_difference(known, candidates[:, None, :6]).max(axis=2)
                    < DISTINCT_TOLERANCE) & found.reshape(-1, 8)[of_seed]
        new = ~repeated.any(axis=1)
        for pose, value in zip(of_seed[new].tolist(), candidates[new], strict=True):
            self.statistics["family_extras"] += extras.add(pose, value, FAMILY)
        return searched

    def _continue(self, flange: NDArray[np.float64], seeds: NDArray[np.float64],
                  values: NDArray[np.float64], counts: NDArray[np.intp], poses: NDArray[np.intp],
                  ideal_q: NDArray[np.float64], ideal_valid: NDArray[np.bool_]) -> int:
        """Stage 1: each unconverged branch from the ideal solution nearest its seed."""
        converged = _found(counts).reshape(-1, 8)[poses]
        has_branches: NDArray[np.bool_] = np.asarray(ideal_valid.any(axis=1))
        rows, slots = np.nonzero(~converged & has_branches[:, None])
        if rows.size == 0:
            return 0
        distance = wrapped_difference(ideal_q[rows], seeds[poses[rows], slots][:, None, :]).max(
            axis=2)
        distance[~ideal_valid[rows]] = np.inf
        q = ideal_q[rows, distance.argmin(axis=1)]
        targets = flange[poses[rows]]
        for step, kinematics in enumerate(path := self._path_kinematics()):
            tolerance = FINAL_TOLERANCE if step == len(path) - 1 else STEP_TOLERANCE
            result = refine(kinematics, targets, q, tolerance, tolerance)
            q = result.q.copy()
        return self._accept(values, counts, 8 * poses[rows] + slots, result.values,
                            result.converged, CONTINUATION, "continued")

    def _eliminate(self, flange: NDArray[np.float64], values: NDArray[np.float64],
                   counts: NDArray[np.intp], poses: NDArray[np.intp], extras: _ExtraRows) -> int:
        """Stage 2: the elimination solutions not yet found fill the empty slots, the rest are
        extras."""
        if poses.size == 0:
            return 0
        from scipy.optimize import linear_sum_assignment  # SciPy only when it runs

        self.statistics["eliminated_poses"] += int(poses.size)
        added = 0
        for pose, (found, _, _) in zip(poses.tolist(), self.general_ik.solve_many(flange[poses]),
                                       strict=True):
            block = slice(8 * pose, 8 * pose + 8)
            done = _found(counts[block])
            known = np.vstack([values[block, :6][done], extras.known(pose)])
            new = [x for x in found if not known.shape[0]
                   or wrapped_difference(known, x).max(axis=1).min() >= DISTINCT_TOLERANCE]
            if not new:
                continue
            new_q = np.array(new)
            result = refine(self.kinematics, flange[pose][None], new_q, FINAL_TOLERANCE,
                            FINAL_TOLERANCE, 2)  # the Jacobian's sigma_min at each solution
            empty = np.flatnonzero(~done)
            chosen = np.zeros(0, dtype=np.intp)
            if empty.size:
                # more new solutions than empty slots (a general 6R pose has up to 16): each slot
                # takes the one nearest where its Newton stalled (the least total distance)
                stalled = values[8 * pose + empty, :6]
                difference = wrapped_difference(stalled[:, None, :], new_q[None])
                slot_index, chosen = linear_sum_assignment(np.sqrt((difference ** 2).sum(axis=2)))
                added += self._accept(values, counts, 8 * pose + empty[slot_index],
                                      result.values[chosen], result.converged[chosen],
                                      ELIMINATION, "eliminated")
            for j in np.setdiff1d(np.arange(new_q.shape[0]), chosen).tolist():
                if result.converged[j]:
                    value = result.values[j].copy()
                    value[:6] = _wrapped(value[:6])
                    self.statistics["eliminated_extras"] += extras.add(pose, value, ELIMINATION)
        return added

    def _accept(self, values: NDArray[np.float64], counts: NDArray[np.intp],
                rows: NDArray[np.intp], new_values: NDArray[np.float64],
                converged: NDArray[np.bool_], marker: int, statistic: str) -> int:
        """Write the converged new branches that differ from their pose's known ones."""
        accepted = 0
        for row, value, ok in zip(rows.tolist(), new_values, converged.tolist(), strict=True):
            if not ok:
                continue
            block = slice(row - row % 8, row - row % 8 + 8)
            done = _found(counts[block])
            q = _wrapped(value[:6])
            known = values[block, :6][done]
            if known.shape[0] and wrapped_difference(known, q).max(axis=1).min() < (
                    DISTINCT_TOLERANCE):
                continue
            values[row] = value
            values[row, :6] = q
            counts[row, ITERATIONS], counts[row, CONVERGED], counts[row, MERGED] = marker, 1, -1
            accepted += 1
        self.statistics[statistic] += accepted
        return accepted
