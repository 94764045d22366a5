"""From branches to an :class:`~powerball_pin.ik.result.IKResult`: wrapping, limits, reasons, order.

A solver path produces, per branch, the joint angles and a singularity note
(``entries``) and the reasons of the codes it could not produce (``dropped``).
:class:`ResultAssembly` turns them into solutions: each angle wrapped to the
2 pi-equivalent nearest the previous configuration (inside the limits when one
is, for joints whose range reaches past +-pi), the limit check (within
LIMIT_TOLERANCE, or the conditioning-aware round-off tolerance just outside a
limit), the "outside joint limits" reasons, sorting by the Euclidean joint
distance to ``previous`` and the ``reason`` of an empty answer. The Powerball
kernel's arrays (``q`` (8, 6), flags (8,)) are assembled lazily, on first access
to the solutions (:class:`~powerball_pin.ik.result.LazyIKResult`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import partial
from operator import attrgetter
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .analytic import DUPLICATE_MASK, NEAR, SINGULAR_MASK, WITHIN, branch_note
from .elimination import GENERAL_TOPOLOGIES
from .geometry import NominalGeometry
from .limits import (
    LIMIT_TOLERANCE,
    MAX_ROUNDOFF_TOLERANCE,
    TWO_PI,
    roundoff_tolerance,
    wrap_angle,
)
from .refine import (
    CONVERGED,
    ITERATIONS,
    MERGED,
    POSITION,
    ROTATION,
    SIGMA,
    SINGULAR_VALUE_TOLERANCE,
)
from .result import Arrays, IKResult, IKSolution, LazyIKResult, Resolution
from .topology import TOPOLOGIES

Entry = tuple[int, list[float], str, int, float | None, float | None]
"""(branch index, q, singularity note, iterations, position error, rotation error) of one solution.
"""

_by_distance = attrgetter("distance_to_previous")


class ResultAssembly:
    """The limits and codes of one solver's model, and the assembly of its results.

    Args:
        model: the robot model (joint limits and names).
        topologies: the branch codes, in branch order.
        method: the solver path (``"analytic"``, ``"refined"``, ``"search"``).
        geometry: the Powerball kernel's geometry, or None.
        geometry_class: ``"opw"``, ``"three_parallel"`` or ``"general"``.
        solver: the one line naming the solver.
    """

    def __init__(self, model: RobotModel, topologies: tuple[str, ...], method: str,
                 geometry: NominalGeometry | None, geometry_class: str, solver: str) -> None:
        self.model = model
        self.topologies = topologies
        self.method, self.geometry, self.geometry_class, self.solver = (
            method, geometry, geometry_class, solver)
        lower, upper = model.joint_limits()
        self.lower, self.upper = lower.tolist(), upper.tolist()
        self._names = model.joint_names
        self._low = [x - LIMIT_TOLERANCE for x in self.lower]
        self._high = [x + LIMIT_TOLERANCE for x in self.upper]
        self._low_roundoff = [x - MAX_ROUNDOFF_TOLERANCE for x in self.lower]
        self._high_roundoff = [x + MAX_ROUNDOFF_TOLERANCE for x in self.upper]
        # joints whose range reaches past +-pi: there the 2 pi-equivalent inside the limits may not
        # be principal
        self.wide_joints = [
            i for i in range(6) if self.lower[i] < -math.pi or self.upper[i] > math.pi
        ]

    def wrap(
        self, q: list[float] | tuple[float, ...], previous: tuple[float, ...] | None = None
    ) -> list[float]:
        """Each angle to its 2 pi-equivalent nearest ``previous`` (else 0), moved inside the limits
        if one is.

        Angles of joints whose limits lie within [-pi, pi] are taken in [-pi, pi]
        (the only candidate inside the limits).

        Args:
            q: 6 joint angles (rad).
            previous: the reference configuration (rad) or None.

        Returns:
            The 6 wrapped angles (rad).
        """
        out = [math.remainder(angle, TWO_PI) for angle in q]
        for i in self.wide_joints:
            out[i] = wrap_angle(
                q[i], self.lower[i], self.upper[i], previous[i] if previous is not None else 0.0
            )
        return out

    def inside(self, q: list[float] | tuple[float, ...]) -> bool:
        """Inside ``[lower, upper]`` within LIMIT_TOLERANCE, or just outside (at most
        MAX_ROUNDOFF_TOLERANCE) but within the conditioning-aware round-off tolerance (near a
        singularity).

        Args:
            q: 6 joint angles (rad).

        Returns:
            Whether q counts as inside the limits.
        """
        (l0, l1, l2, l3, l4, l5), (h0, h1, h2, h3, h4, h5) = self._low, self._high
        a, b, c, d, e, f = q
        if (
            l0 <= a <= h0
            and l1 <= b <= h1
            and l2 <= c <= h2
            and l3 <= d <= h3
            and l4 <= e <= h4
            and l5 <= f <= h5
        ):
            return True
        return self._inside_roundoff(q)

    def _inside_roundoff(self, q: list[float] | tuple[float, ...]) -> bool:
        low, high = self._low_roundoff, self._high_roundoff
        if not all(low[i] <= q[i] <= high[i] for i in range(6)):
            return False
        excess = max(max(self.lower[i] - q[i], q[i] - self.upper[i]) for i in range(6))
        return excess <= float(roundoff_tolerance(self.model, np.array([q]))[0])

    def outside_text(self, q: list[float] | tuple[float, ...]) -> str:
        """Which joints of q are outside their limits, e.g. "joint_5 = 2.5000 rad not in [-2.4435,
        2.4435]".

        Args:
            q: 6 joint angles (rad).

        Returns:
            The text ("" when every joint is inside).
        """
        lo, hi = self._low, self._high
        return "; ".join(
            [
                f"{self._names[i]} = {q[i]:.4f} rad not in [{self.lower[i]:.4f}, "
                f"{self.upper[i]:.4f}]"
                for i in range(6)
                if not lo[i] <= q[i] <= hi[i]
            ]
        )

    def resolve(self, entries: list[Entry], dropped: dict[str, str],
                previous: tuple[float, ...] | None, respect_limits: bool,
                inside: list[bool] | None = None,
                branch_q: NDArray[np.float64] | None = None) -> Resolution:
        """Solutions and all solutions from the entries of one pose, and the function that gives
        the dropped codes and the reason (their texts are built only when asked for).

        ``inside`` (per entry) is the limit check already done (by the kernel), else it is done
        here; ``branch_q`` (B, 6), if given, holds each branch's angles (the kernel's array: the
        solutions' ``q`` are its rows).

        Args:
            entries: the solutions of the pose (:data:`Entry`).
            dropped: code -> reason of the branches the solver could not produce (completed here).
            previous: the reference configuration (rad) or None.
            respect_limits: only solutions inside the limits in ``solutions``.
            inside: per entry, whether it is inside the limits, or None.
            branch_q: (B, 6) the branches' angles, or None.

        Returns:
            ``(solutions, all_solutions, reasons)`` (:data:`~powerball_pin.ik.result.Resolution`).
        """
        all_solutions = []
        solutions = []
        outside = []
        wrap = bool(self.wide_joints) or self.method == "search"
        if wrap:  # the closed forms and the refiner return angles in [-pi, pi] already
            entries = [(k, self.wrap(q, previous), note, iterations, position, rotation)
                       for k, q, note, iterations, position, rotation in entries]
        if branch_q is None or wrap:
            rows = np.array([entry[1] for entry in entries]).reshape(-1, 6)
        else:
            rows = (branch_q[[entry[0] for entry in entries]]
                    if len(entries) < branch_q.shape[0] else branch_q)
        topologies = self.topologies
        for index, (k, q, note, iterations, position_error, rotation_error) in enumerate(entries):
            within = self.inside(q) if inside is None else inside[index]
            distance = None if previous is None else math.dist(q, previous)
            solution = IKSolution(rows[index], topologies[k], bool(note), within, distance,
                                  note, iterations, position_error, rotation_error)
            all_solutions.append(solution)
            if within or not respect_limits:
                solutions.append(solution)
            else:
                outside.append((k, q))
        if previous is not None:
            solutions.sort(key=_by_distance)
        return solutions, all_solutions, partial(self._reasons, dropped, outside,
                                                 not solutions, len(all_solutions))

    def _reasons(self, dropped: dict[str, str], outside: list[tuple[int, list[float]]],
                 empty: bool, count: int) -> tuple[dict[str, str], str | None]:
        """The dropped codes with their reasons (in branch order), and the reason of an empty
        answer."""
        for k, q in outside:
            dropped[self.topologies[k]] = f"outside joint limits: {self.outside_text(q)}"
        reason = None
        if empty:
            if count:
                reason = f"all {count} solutions are outside the joint limits"
            else:
                reasons = set(dropped.values())
                reason = reasons.pop() if len(reasons) == 1 else "; ".join(
                    f"{code}: {dropped[code]}" for code in self.topologies if code in dropped)
        if len(dropped) > 1:
            dropped = {code: dropped[code] for code in self.topologies if code in dropped}
        return dropped, reason

    def result(self, entries: list[Entry], dropped: dict[str, str],
               previous: tuple[float, ...] | None, frame: str, respect_limits: bool) -> IKResult:
        """The :class:`IKResult` of one pose (see :meth:`resolve`).

        Args:
            entries: the solutions of the pose.
            dropped: code -> reason of the branches not produced.
            previous: the reference configuration (rad) or None.
            frame: the target frame.
            respect_limits: only solutions inside the limits in ``solutions``.

        Returns:
            The :class:`IKResult`.
        """
        solutions, all_solutions, reasons = self.resolve(
            entries, dropped, previous, respect_limits)
        dropped, reason = reasons()
        return IKResult(solutions, all_solutions, dropped, self.method, frame,
                        None if previous is None else np.array(previous), reason, self.geometry,
                        self.geometry_class, self.solver, self.topologies)

    def deferred_result(self, entries_of: Callable[[], tuple[list[Entry], dict[str, str]]],
                        previous: tuple[float, ...] | None, frame: str,
                        respect_limits: bool) -> IKResult:
        """The :class:`IKResult` of one pose whose entries are computed on first access.

        Args:
            entries_of: returns ``(entries, dropped)`` of the pose (e.g. the polish and entries of
                closed-form branches already solved).
            previous: the reference configuration (rad) or None.
            frame: the target frame.
            respect_limits: only solutions inside the limits in ``solutions``.

        Returns:
            A :class:`~powerball_pin.ik.result.LazyIKResult`.
        """
        def resolution() -> Resolution:
            entries, dropped = entries_of()
            return self.resolve(entries, dropped, previous, respect_limits)

        return LazyIKResult(resolution, self.method, frame,
                            None if previous is None else np.array(previous), self.geometry,
                            self.geometry_class, self.solver, self.topologies)

    def kernel_result(self, q: NDArray[np.float64] | list[float],
                      flags: NDArray[np.int64] | list[int],
                      previous: NDArray[np.float64] | None, frame: str,
                      respect_limits: bool) -> IKResult:
        """The :class:`IKResult` of the Powerball kernel's branches (``q`` (48,), flags (8,)),
        assembled on first access.

        Args:
            q: (48,) the eight branches' angles (rad), array or list.
            flags: (8,) their flags (bits of :mod:`powerball_pin.ik.analytic`).
            previous: (6,) the reference configuration (rad) or None.
            frame: the target frame.
            respect_limits: only solutions inside the limits in ``solutions``.

        Returns:
            A :class:`~powerball_pin.ik.result.LazyIKResult`.
        """
        return LazyIKResult(partial(self._kernel_resolution, q, flags, previous, respect_limits),
                            self.method, frame, previous, self.geometry, self.geometry_class,
                            self.solver, self.topologies,
                            None if self.wide_joints else partial(self._kernel_arrays, q, flags))

    def _kernel_arrays(self, q: NDArray[np.float64] | list[float],
                       flags: NDArray[np.int64] | list[int]) -> Arrays:
        """``(all_q, all_topologies, all_within_limits)`` of the kernel's branches, as
        :meth:`_kernel_resolution` gives them (joint ranges inside [-pi, pi]: the rows unwrapped),
        without the solution objects."""
        values = flags.tolist() if isinstance(flags, np.ndarray) else flags
        keep = [k for k, value in enumerate(values) if not value & DUPLICATE_MASK]
        rows = np.asarray(q, dtype=float).reshape(8, 6)
        if len(keep) < 8:
            rows = rows[keep]
        codes = self.topologies
        within = [bool(values[k] & WITHIN) or (bool(values[k] & NEAR) and self._inside_roundoff(
            rows[i].tolist())) for i, k in enumerate(keep)]
        return rows, tuple(codes[k] for k in keep), np.array(within, dtype=bool)

    def _kernel_resolution(self, q: NDArray[np.float64] | list[float],
                           flags: NDArray[np.int64] | list[int],
                           previous: NDArray[np.float64] | None,
                           respect_limits: bool) -> Resolution:
        entries: list[Entry] = []
        dropped: dict[str, str] = {}
        inside: list[bool] | None = None if self.wide_joints else []
        codes = self.topologies
        flat = q.tolist() if isinstance(q, np.ndarray) else q
        qs = [flat[6 * k:6 * k + 6] for k in range(8)]
        for k, value in enumerate(flags.tolist() if isinstance(flags, np.ndarray) else flags):
            note = branch_note(value) if value & SINGULAR_MASK else ""
            duplicate = (value & DUPLICATE_MASK) - 1
            if duplicate >= 0:
                dropped[codes[k]] = f"same configuration as {codes[duplicate]} (singular: {note})"
                continue
            entries.append((k, qs[k], note, 0, None, None))
            if inside is not None:
                inside.append(bool(value & WITHIN) or (bool(value & NEAR)
                              and self._inside_roundoff(qs[k])))
        return self.resolve(entries, dropped, None if previous is None else tuple(
            previous.tolist()), respect_limits, inside,
            q.reshape(8, 6) if isinstance(q, np.ndarray) else np.array(flat).reshape(8, 6))

    def refined_result(self, values: NDArray[np.float64], counts: NDArray[np.intp],
                       previous: tuple[float, ...] | None, frame: str,
                       respect_limits: bool) -> IKResult:
        """The :class:`IKResult` of one pose's eight refined seeds (and the fallback's extra
        solutions after them), assembled on first access.

        Args:
            values: (8 + K, 9) the refiner's values (:class:`powerball_pin.ik.refine.Refinement`),
                then the K extra solutions' (row 8 + j has code ``topologies[8 + j]``).
            counts: (8 + K, 3) its counts (iterations, converged, merged into).
            previous: the reference configuration (rad) or None.
            frame: the target frame.
            respect_limits: only solutions inside the joint limits in ``solutions``.

        Returns:
            A :class:`~powerball_pin.ik.result.LazyIKResult`: a seed that did not converge is
            dropped as unreachable (with its residual), one that converged onto an earlier
            branch's configuration as merged with it (with the Jacobian's smallest singular
            value).
        """
        return LazyIKResult(partial(self._refined_resolution, values, counts, previous,
                                    respect_limits),
                            self.method, frame, None if previous is None else np.array(previous),
                            self.geometry, self.geometry_class, self.solver, self.topologies)

    def _refined_resolution(self, values: NDArray[np.float64], counts: NDArray[np.intp],
                            previous: tuple[float, ...] | None,
                            respect_limits: bool) -> Resolution:
        entries: list[Entry] = []
        dropped: dict[str, str] = {}
        codes = self.topologies
        # Python lists once (not one NumPy scalar access per branch and field)
        for k, (row, count) in enumerate(zip(values.tolist(), counts.tolist(), strict=True)):
            iterations, converged, merged_with = count[ITERATIONS], count[CONVERGED], count[MERGED]
            position, rotation, smallest = row[POSITION], row[ROTATION], row[SIGMA]
            if not converged:
                dropped[codes[k]] = (
                    f"unreachable: refined from the ideal geometry's branch it stays "
                    f"{position:.1e} m, {rotation:.1e} rad off after {iterations} "
                    f"iterations (the pose is beyond this branch's reach on this model, or at a "
                    f"singularity)"
                )
            elif merged_with >= 0:
                dropped[codes[k]] = (
                    f"merges with {codes[merged_with]}: both seeds converge to one "
                    f"configuration (the pose is near a singularity; Jacobian smallest singular "
                    f"value {smallest:.1e})"
                )
            else:
                singular = smallest < SINGULAR_VALUE_TOLERANCE
                note = f"Jacobian smallest singular value {smallest:.1e}" if singular else ""
                entries.append((k, row[:6], note, iterations, position, rotation))
        return self.resolve(entries, dropped, previous, respect_limits, None, values[:, :6])


def closed_form_entries(branches: list[Any], polished: dict[int, list[float]],
                        reasons: dict[tuple[str, str], str], geometry_class: str
                        ) -> tuple[list[Entry], dict[str, str]]:
    """The entries and dropped codes of one pose's closed-form branches.

    Args:
        branches: the eight :class:`~powerball_pin.ik.closed_form.ScalarBranch` (TOPOLOGIES order).
        polished: branch index -> Newton-polished angles (rad) replacing the branch's.
        reasons: (class, failed joint) -> why a branch has no root.
        geometry_class: ``"opw"`` or ``"three_parallel"``.

    Returns:
        ``(entries, dropped)``; with no entry and one reason, that reason for every code.
    """
    entries: list[Entry] = []
    dropped: dict[str, str] = {}
    for k, branch in enumerate(branches):
        code = TOPOLOGIES[k]
        if branch.failed or branch.q is None:
            dropped[code] = (f"unreachable: {reasons[geometry_class, branch.failed]} "
                             f"(no {branch.failed} on this branch)")
        elif branch.duplicate_of >= 0:
            dropped[code] = (f"same configuration as {TOPOLOGIES[branch.duplicate_of]} "
                             f"(singular: {branch.singularity})")
        else:
            entries.append((k, polished.get(k, list(branch.q)), branch.singularity, 0, None, None))
    if not entries:
        unique = set(dropped.values())
        if len(unique) == 1:
            dropped = dict.fromkeys(TOPOLOGIES, unique.pop())
    return entries, dropped


def search_entries(q: NDArray[np.float64], position: NDArray[np.float64],
                   rotation: NDArray[np.float64]) -> tuple[list[Entry], dict[str, str]]:
    """The entries and dropped codes of one pose's general-6R solutions (elimination).

    Args:
        q: (K, 6) solutions (rad).
        position: (K,) their position errors (m).
        rotation: (K,) their rotation errors (rad).

    Returns:
        ``(entries, dropped)``: codes g01.. for the solutions, the rest dropped with the count.
    """
    entries: list[Entry] = [(k, q[k].tolist(), "", 0, float(position[k]), float(rotation[k]))
                            for k in range(q.shape[0])]
    dropped = {code: f"no such solution: the pose has {q.shape[0]} (real roots of the elimination)"
               for code in GENERAL_TOPOLOGIES[q.shape[0]:]}
    if not entries:
        dropped = dict.fromkeys(GENERAL_TOPOLOGIES,
                                "unreachable: the elimination polynomial has no real root")
    return entries, dropped
