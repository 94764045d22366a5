"""Result objects of the IK: one solution, the solutions of one pose, the branches of N poses.

Plain dataclasses built with their constructors; ``q`` in radians, errors in
metres and radians, topology codes as described in :mod:`powerball_pin.ik.topology`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any, Generic, TypeVar

import numpy as np
from numpy.typing import NDArray

from .geometry import NominalGeometry
from .topology import TOPOLOGIES


@dataclass(slots=True, eq=False)
class IKSolution:
    """One configuration reaching the target.

    ``q`` joint angles (rad, wrapped into the joint range where possible);
    ``topology`` the branch code (Table 4.3's ``"wes"`` bits for the closed-form classes,
    ``"g01"``.. for a general 6R arm); ``singular`` True at an elbow, shoulder or wrist singularity
    (``singularity`` says which); ``distance_to_previous`` Euclidean joint distance (rad) to the
    previous configuration, if given; ``iterations``, ``position_error`` (m), ``rotation_error``
    (rad): refinement figures (0 and None on the analytic path, which is exact to round-off).
    """

    q: NDArray[np.float64]
    topology: str
    singular: bool
    within_limits: bool
    distance_to_previous: float | None = None
    singularity: str = ""
    iterations: int = 0
    position_error: float | None = None
    rotation_error: float | None = None

    def to_dict(self) -> dict[str, Any]:
        """The solution as JSON-ready Python values (angles in rad, errors in m and rad).

        Returns:
            A dict of the fields.
        """
        return {
            "q": [float(x) for x in self.q], "topology": self.topology, "singular": self.singular,
            "singularity": self.singularity, "within_limits": self.within_limits,
            "distance_to_previous": self.distance_to_previous, "iterations": self.iterations,
            "position_error": self.position_error, "rotation_error": self.rotation_error,
        }


@dataclass
class IKResult:
    """All IK solutions of one target pose.

    ``solutions``: the usable ones (inside the joint limits when ``respect_limits``),
    sorted by distance to ``previous`` when given, else in branch order.
    ``all_solutions``: every distinct branch that reaches the pose, limits
    ignored, in branch order (each with its ``within_limits`` flag).
    ``dropped``: topology -> reason for each code not in ``solutions``
    ("unreachable: ...", "outside joint limits: ...", "same configuration as
    ... (singular: ...)", "merges with ...", "did not converge ...").
    ``reason``: why ``solutions`` is empty.
    ``method``: ``"analytic"`` (closed form), ``"refined"`` (closed-form seeds of the nearest ideal
        geometry + damped Newton) or ``"search"`` (general 6R); ``geometry_class`` and ``solver``
        say which solver; ``topologies`` every branch code of the model, in branch order (Table
        4.3's eight, or ``g01``..``g16``).
    """

    solutions: list[IKSolution]
    all_solutions: list[IKSolution]
    dropped: dict[str, str]
    method: str
    frame: str
    previous: NDArray[np.float64] | None = None
    reason: str | None = None
    geometry: NominalGeometry | None = None
    geometry_class: str = "opw"
    solver: str = ""
    topologies: tuple[str, ...] = TOPOLOGIES

    @property
    def found(self) -> bool:
        """Whether there is at least one usable solution."""
        return bool(self.solutions)

    @property
    def nearest(self) -> IKSolution | None:
        """The usable solution nearest ``previous`` (None without a previous configuration)."""
        if self.previous is None or not self.solutions:
            return None
        return self.solutions[0]

    @property
    def all_q(self) -> NDArray[np.float64]:
        """(B, 6) the angles (rad) of ``all_solutions``, one row each, in their order (on the
        Powerball kernel's path an array read without building the solution objects)."""
        return arrays_of(self.all_solutions)[0]

    @property
    def all_topologies(self) -> tuple[str, ...]:
        """The topology codes of ``all_solutions``, in their order."""
        return arrays_of(self.all_solutions)[1]

    @property
    def all_within_limits(self) -> NDArray[np.bool_]:
        """(B,) whether each of ``all_solutions`` is inside the joint limits."""
        return arrays_of(self.all_solutions)[2]

    def by_topology(self, topology: str) -> IKSolution | None:
        """The solution with this topology code among ``all_solutions``, or None.

        Args:
            topology: a branch code of ``topologies``.

        Returns:
            The :class:`IKSolution`, or None when that branch was dropped.
        """
        for solution in self.all_solutions:
            if solution.topology == topology:
                return solution
        return None

    def to_dict(self) -> dict[str, Any]:
        """The result as JSON-ready Python values (what ``powerball ik --json`` prints).

        Returns:
            A dict with the method, solver, frame, units, solutions, nearest, dropped and reason.
        """
        nearest = self.nearest
        return {
            "method": self.method, "geometry_class": self.geometry_class, "solver": self.solver,
            "frame": self.frame, "units": {"angle": "rad", "length": "m"},
            "solutions": [s.to_dict() for s in self.solutions],
            "nearest": None if nearest is None else nearest.to_dict(),
            "dropped": dict(self.dropped), "reason": self.reason,
        }


Arrays = tuple[NDArray[np.float64], tuple[str, ...], NDArray[np.bool_]]
"""(all_q, all_topologies, all_within_limits) of one pose, without the solution objects."""


def arrays_of(solutions: list[IKSolution]) -> Arrays:
    """``(all_q, all_topologies, all_within_limits)`` of solutions: (B, 6) angles (rad), their
    codes, (B,) limit flags.

    Args:
        solutions: the solutions, in order.

    Returns:
        The three as :data:`Arrays`.
    """
    return (np.array([s.q for s in solutions], dtype=float).reshape(-1, 6),
            tuple(s.topology for s in solutions),
            np.array([s.within_limits for s in solutions], dtype=bool))


T = TypeVar("T")


class lazy_field(Generic[T]):  # noqa: N801 (a decorator, named like functools.cached_property)
    """``functools.cached_property`` without its lock (Python 3.11 takes an ``RLock`` on every
    first access, about 1 us each: a fifth of reading a single-pose result): computed on first
    access, then stored in the instance's ``__dict__``, which shadows this non-data descriptor.

    Args:
        function: computes the value from the instance.
    """

    def __init__(self, function: Callable[[Any], T]) -> None:
        self.function, self.name, self.__doc__ = function, function.__name__, function.__doc__

    def __set_name__(self, owner: type, name: str) -> None:
        self.name = name

    def __get__(self, instance: Any, owner: type | None = None) -> T:
        if instance is None:
            return self  # type: ignore[return-value]
        value = self.function(instance)
        instance.__dict__[self.name] = value
        return value


Resolution = tuple[
    list[IKSolution], list[IKSolution], Callable[[], tuple[dict[str, str], str | None]]
]
"""(solutions, all_solutions, reasons) of one pose; ``reasons()`` gives (dropped, reason)."""


class LazyIKResult(IKResult):
    """An :class:`IKResult` whose ``solutions``, ``all_solutions``, ``dropped`` and ``reason`` are
    computed by ``resolve()`` on first access (:class:`lazy_field`), so a caller that
    reads only some fields of a fast single-pose call does not pay for the rest. It pickles as the
    plain :class:`IKResult` with the same fields (``IKResult(**fields)`` builds that one too).

    Args:
        resolve: returns ``(solutions, all_solutions, reasons)``, and ``reasons()`` returns
            ``(dropped, reason)`` (built only when one of them is read).
        arrays: returns :data:`Arrays` without building the solutions (None: from them).
        method, frame, previous, geometry, geometry_class, solver, topologies: as in
            :class:`IKResult`.
    """

    def __init__(self, resolve: Callable[[], Resolution], method: str, frame: str,
                 previous: NDArray[np.float64] | None, geometry: NominalGeometry | None,
                 geometry_class: str, solver: str, topologies: tuple[str, ...],
                 arrays: Callable[[], Arrays] | None = None) -> None:
        self._resolve, self._arrays = resolve, arrays
        self.method, self.frame, self.previous, self.geometry = method, frame, previous, geometry
        self.geometry_class, self.solver, self.topologies = geometry_class, solver, topologies

    @lazy_field
    def _resolution(self) -> Resolution:
        return self._resolve()

    @lazy_field
    def solutions(self) -> list[IKSolution]:  # type: ignore[override]
        """The usable solutions (as :class:`IKResult`'s), built on first access."""
        return self._resolution[0]

    @lazy_field
    def all_solutions(self) -> list[IKSolution]:  # type: ignore[override]
        """Every solution, inside the limits or not, built on first access."""
        return self._resolution[1]

    @lazy_field
    def _reasons(self) -> tuple[dict[str, str], str | None]:
        return self._resolution[2]()

    @lazy_field
    def dropped(self) -> dict[str, str]:  # type: ignore[override]
        """Topology -> reason for each code not in ``solutions``, built on first access."""
        return self._reasons[0]

    @lazy_field
    def reason(self) -> str | None:  # type: ignore[override]
        """Why ``solutions`` is empty (else None), built on first access."""
        return self._reasons[1]

    @lazy_field
    def _array_views(self) -> Arrays:
        if self._arrays is not None and "_resolution" not in self.__dict__:
            return self._arrays()
        return arrays_of(self.all_solutions)

    @property
    def all_q(self) -> NDArray[np.float64]:
        """(B, 6) the angles (rad) of ``all_solutions`` (the kernel's rows, no objects built)."""
        return self._array_views[0]

    @property
    def all_topologies(self) -> tuple[str, ...]:
        """The topology codes of ``all_solutions``."""
        return self._array_views[1]

    @property
    def all_within_limits(self) -> NDArray[np.bool_]:
        """(B,) whether each of ``all_solutions`` is inside the joint limits."""
        return self._array_views[2]

    def __reduce__(self) -> tuple[type[IKResult], tuple[Any, ...]]:
        return IKResult, tuple(getattr(self, f.name) for f in fields(IKResult))


@dataclass(frozen=True)
class BatchIKResult:
    """IK of N poses; branch axis in ``topologies`` order (Table 4.3 for the closed-form classes).

    ``q`` (N, B, 6) joint angles (rad), ``valid`` (N, B) the branch reaches the pose,
    ``within_limits`` (N, B) valid and inside the joint limits, ``singular`` (N, B) at an elbow,
    shoulder or wrist singularity, ``topologies`` the B codes (8 for the closed forms; 16 for a
    general 6R arm, and for the refined path: the eight branches, then the extra solutions
    ``x1``..``x8``).
    ``method`` as in :class:`IKResult`.
    """

    q: NDArray[np.float64]
    valid: NDArray[np.bool_]
    within_limits: NDArray[np.bool_]
    singular: NDArray[np.bool_]
    topologies: tuple[str, ...] = TOPOLOGIES
    method: str = "analytic"

    @property
    def count(self) -> int:
        """The number of poses N."""
        return self.q.shape[0]

    @lazy_field
    def solution_counts(self) -> NDArray[np.intp]:
        """(N,) number of valid branches per pose."""
        return np.count_nonzero(self.valid, axis=1)

    def usable(self, respect_limits: bool = True) -> NDArray[np.bool_]:
        """(N, B) mask of the branches to use: valid, and inside the limits if asked.

        Args:
            respect_limits: only the branches inside the joint limits.

        Returns:
            ``within_limits`` if ``respect_limits``, else ``valid``.
        """
        return self.within_limits if respect_limits else self.valid
