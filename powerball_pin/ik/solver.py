"""Inverse kinematics of any 6R arm a model file describes: the solver and its entry points.

``solve_ik(model, T)`` returns an :class:`~powerball_pin.ik.result.IKResult`
with every solution, the nearest one and the branches dropped with their
reason; ``solve_ik_batch(model, Ts)`` a :class:`~powerball_pin.ik.result.BatchIKResult`.
Targets are the pose of the flange or of a named fixed frame in the world.

The model's geometry class (:func:`powerball_pin.ik.chain.classify`) picks the
path, named in ``method``:

* ``"analytic"``: the closed form is exact. The Powerball's nominal-type
  geometry (:mod:`powerball_pin.ik.geometry`) uses the scalar kernel of thesis
  section 4.2 (:mod:`powerball_pin.ik.analytic`, :mod:`powerball_pin.ik.batch`)
  with Table 4.3's codes; any other OPW arm (spherical wrist, axes 2 and 3
  parallel) or UR-family arm (axes 2, 3, 4 parallel) the subproblem closed
  form of :mod:`powerball_pin.ik.closed_form`, polished by Newton steps where
  round-off near a double root left more than 1e-13.
* ``"refined"``: a calibrated or near-ideal model (within :data:`REFINE_LIMIT`
  of a class): the closed form of the nearest ideal model seeds every branch,
  and :func:`powerball_pin.ik.refine.refine` converges all of them at once; where a branch
  stalls, :mod:`powerball_pin.ik.fallback` continues it from the ideal arm or eliminates.
* ``"search"``: a general 6R arm, every solution by polynomial elimination
  (:mod:`powerball_pin.ik.elimination`; the name ``"search"`` is kept for the API).
"""

from __future__ import annotations

from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..model.dh_kinematics import transform_frame_to_flange
from ..model.robot_model import FLANGE_FRAME, RobotModel
from ..model.transforms import PoseLike, as_transform
from .analytic import (
    BAD_POSE,
    REACHABLE,
    SEED_ELBOW_MARGIN,
    UNREACHABLE_POSE,
    kernel_constants,
    reach_reason,
)
from .assembly import Entry, ResultAssembly, closed_form_entries, search_entries
from .batch_solve import DUPLICATE_TOLERANCE, REFINED_TOLERANCE, solve_poses
from .chain import CLASS_DESCRIPTIONS, chain_of, classify, nearest_ideal_model
from .closed_form import (
    FAILURE_REASONS,
    SCALAR_SOLVERS,
    SOLVERS,
    ClosedFormBranches,
    ScalarBranch,
    scalar_chain,
)
from .elimination import GENERAL_TOPOLOGIES, GeneralIK
from .fallback import REFINED_TOPOLOGIES, RefinedFallback
from .geometry import geometry_deviation, nearest_nominal_geometry, nominal_geometry
from .kernel_choice import compiled_refiner, seed_kernel, single_pose_kernel
from .limits import TWO_PI
from .nominal_equations import NO_PREVIOUS, NO_PREVIOUS_LIST, constants_array
from .poses import check_pose, check_previous, invert
from .refine import POLISH_TOLERANCE, ChainKinematics, newton_polish, pose_errors, refine
from .result import BatchIKResult, IKResult
from .topology import TOPOLOGIES

REFINE_LIMIT = 0.05
"""A model within this (m or rad) of a geometry class is solved by refining that class's closed
form."""


class IKSolver:
    """IK for one :class:`RobotModel`; construct once and call :meth:`solve` or :meth:`solve_batch`.

    Attributes: ``method`` (see the module), ``geometry_class`` (``"opw"``, ``"three_parallel"`` or
    ``"general"``), ``classification`` (with the deviation figures), ``solver`` (one line saying
    which solver and why), ``topologies`` (the branch codes), ``geometry`` (the Powerball kernel's
    nominal-type geometry when that kernel is used, else None). For :mod:`.batch_solve` and the
    benchmarks: ``uses_kernel`` (the Powerball kernel solves or seeds), ``constants`` and
    ``kernel_array`` (its constants, tuple and array), ``ideal_chain`` and ``scalar_constants``
    (the closed form's chain and kernel constants), ``base_inverse`` (None for an identity base),
    ``kinematics`` (the refiner's chain), ``assembly`` (limits, result assembly), ``fallback``
    (the refined path's :class:`~powerball_pin.ik.fallback.RefinedFallback`, else None; set it to
    None to switch it off).

    Args:
        model: the robot model (DH table, joint limits, base, fixed frames).
    """

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.classification = classification = classify(model)
        # the Powerball kernel reads only the DH table: exact only if the axes are too (no Hayati
        # beta, ...)
        self.geometry = nominal_geometry(model) if classification.exact else None
        self.geometry_class = classification.geometry_class
        self.topologies = TOPOLOGIES
        self.uses_kernel = self.geometry is not None  # the Powerball kernel (exact or as the seed)
        self.ideal_chain = None
        base_free = model.with_base(np.eye(4))
        self.kinematics = ChainKinematics(base_free)
        self.fallback: RefinedFallback | None = None  # the refined path's (docs/ik.md)
        if self.geometry is not None:
            self.method, what = "analytic", "closed form of thesis section 4.2 (Powerball kernel)"
        elif classification.exact:
            self.method, what = "analytic", "closed form by subproblems"
            self.ideal_chain = chain_of(model, classification.geometry_class)
        elif (
            geometry_deviation(model) <= REFINE_LIMIT
            and model.dh_table()[1, 2] > 0
            and model.dh_table()[3, 1] > 0
        ):
            self.geometry = nearest_nominal_geometry(model)
            self.uses_kernel = True
            self.geometry_class = "opw"
            self.fallback = RefinedFallback(base_free, nearest_ideal_model(
                base_free.with_dh_table(self.geometry.dh_table()), "opw"), "opw", self.kinematics)
            self.topologies = REFINED_TOPOLOGIES  # eight branches, then the extra solutions
            self.method, what = (
                "refined",
                "Powerball kernel of the nearest nominal-type geometry + damped Newton",
            )
        elif (
            classification.deviation <= REFINE_LIMIT
            and classify(ideal := nearest_ideal_model(model, classification.geometry_class)).exact
        ):
            self.ideal_chain = chain_of(ideal, classification.geometry_class)
            self.fallback = RefinedFallback(base_free, ideal.with_base(np.eye(4)),
                                            classification.geometry_class, self.kinematics)
            self.topologies = REFINED_TOPOLOGIES
            self.method, what = (
                "refined",
                "closed form of the nearest ideal geometry + damped Newton",
            )
        else:
            self.geometry_class = "general"
            self.topologies = GENERAL_TOPOLOGIES
            self.method, what = "search", "polynomial elimination + Newton polish (general 6R)"
        self.solver = f"{what}; geometry: {classification.describe()}"
        if self.geometry_class == "general":
            self.solver = (
                f"{what}; geometry: {CLASS_DESCRIPTIONS['general']} (nearest closed-form class "
                f"{classification.describe()})"
            )
        self.constants = kernel_constants(self.geometry) if self.uses_kernel else None
        self.scalar_constants = None if self.ideal_chain is None else scalar_chain(self.ideal_chain)
        self.assembly = ResultAssembly(model, self.topologies, self.method,
                                       self.geometry if self.uses_kernel else None,
                                       self.geometry_class, self.solver)
        self._lower, self._upper = self.assembly.lower, self.assembly.upper
        self._wide_joints = self.assembly.wide_joints
        self.kernel_array = None  # the Powerball kernel's constants and limits, when used
        if self.uses_kernel:
            assert self.constants is not None
            limits = (None, None) if self._wide_joints else model.joint_limits()
            self.kernel_array = constants_array(self.constants, *limits)
            self._kernel_constants_list = self.kernel_array.tolist()
        base = np.asarray(model.transform_base_to_world, dtype=float)
        self.base_inverse = None if np.array_equal(base, np.eye(4)) else invert(base)
        self._tool_inverse: dict[str, NDArray[np.float64] | None] = {FLANGE_FRAME: None}

    def tool_inverse(self, frame: str) -> NDArray[np.float64] | None:
        """``T_frame_to_flange^-1`` of a frame (cached), None for the flange.

        Args:
            frame: ``"dh_flange"`` or a fixed frame of the model.

        Returns:
            The (4, 4) inverse tool transform (metres), or None.

        Raises:
            KeyError: an unknown frame.
        """
        if frame not in self._tool_inverse:
            self._tool_inverse[frame] = invert(transform_frame_to_flange(self.model, frame))
        return self._tool_inverse[frame]

    def flange_in_base(
        self, transform_frame_to_world: NDArray[np.float64], frame: str
    ) -> NDArray[np.float64]:
        """``T_base^-1 T_frame_to_world T_frame_to_flange^-1``: the flange pose(s) the chain must
        reach.

        Args:
            transform_frame_to_world: (4, 4) or (N, 4, 4) poses of ``frame`` in the world (metres).
            frame: ``"dh_flange"`` or a fixed frame of the model.

        Returns:
            The flange pose(s) in the base frame, same shape.
        """
        pose = np.asarray(transform_frame_to_world, dtype=float)
        tool = self.tool_inverse(frame)
        if tool is not None:
            pose = pose @ tool
        if self.base_inverse is not None:
            pose = self.base_inverse @ pose
        return pose

    # ---------------------------------------------------------------- one pose
    def solve(self, transform_frame_to_world: PoseLike, frame: str = FLANGE_FRAME,
              previous: ArrayLike | None = None, respect_limits: bool = True) -> IKResult:
        """All solutions for the pose of ``frame`` (4x4, metres) in the world.

        Args:
            transform_frame_to_world: target pose of ``frame`` (metres): a rigid 4x4 array,
                ``pin.SE3``, scipy ``RigidTransform`` or
                :class:`~powerball_pin.model.transforms.Pose` (position and a named quaternion
                order; :func:`~powerball_pin.model.transforms.as_transform`).
            frame: a flange-rigid frame: ``"dh_flange"``, ``"tool0"``, ``"link_6"`` or a fixed
                frame of the model (:func:`~powerball_pin.model.dh_kinematics.frame_attachment`).
            previous: 6 joint angles (rad): solutions are sorted by distance to it, ``nearest`` is
                the first,
                and it fixes the free angles at singularities.
            respect_limits: only solutions inside the joint limits in ``solutions``.

        Returns:
            The :class:`IKResult` (on the refined path and the Powerball kernel's, its solutions
            are assembled on first access).

        Raises:
            ValueError: a bad pose or previous configuration (one line naming the problem), a
                frame that is not rigid to the flange.
            KeyError: an unknown frame.
        """
        if type(transform_frame_to_world) is not np.ndarray:  # pin.SE3, RigidTransform, Pose
            transform_frame_to_world = as_transform(transform_frame_to_world, "target pose")
        if self.kernel_array is not None:
            if self.method == "analytic":
                return self._kernel_solve(transform_frame_to_world, frame, previous,
                                          respect_limits)
            return self._kernel_refined_solve(transform_frame_to_world, frame, previous,
                                              respect_limits)
        rows = check_pose(transform_frame_to_world)
        previous_tuple = None if previous is None else check_previous(previous, 6)
        if (frame != FLANGE_FRAME or self.base_inverse is not None) and (
                self.base_inverse is not None or self.tool_inverse(frame) is not None):
            rows = self.flange_in_base(np.array(rows), frame).tolist()
        if self.method == "analytic":  # the kernel now, the entries and result on first access
            assert self.scalar_constants is not None
            flange = np.array(rows)
            branches = SCALAR_SOLVERS[self.geometry_class](self.scalar_constants, rows,
                                                           previous_tuple)
            return self.assembly.deferred_result(
                partial(self._closed_form_entries, flange, branches), previous_tuple, frame,
                respect_limits)
        elif self.method == "refined":
            assert self.scalar_constants is not None
            seeds = np.array([branch.q for branch in SCALAR_SOLVERS[self.geometry_class](
                self.scalar_constants, rows, previous_tuple, seeding=True)])
            flange = np.array(rows)
            flange[3] = (0.0, 0.0, 0.0, 1.0)
            return self._refined_result(flange, seeds, previous_tuple, frame, respect_limits)
        else:
            entries, dropped = search_entries(*self.general_ik().solve(np.array(rows)))
        return self.assembly.result(entries, dropped, previous_tuple, frame, respect_limits)

    def _kernel_solve(self, transform_frame_to_world: ArrayLike, frame: str,
                      previous: ArrayLike | None, respect_limits: bool) -> IKResult:
        """The Powerball kernel's path: the eight branches with their flags (limits checked),
        assembled lazily."""
        status, q, flags, reference, pose = self._kernel_branches(
            transform_frame_to_world, frame, previous, False)
        if status == UNREACHABLE_POSE:
            assert self.constants is not None
            c = self.constants
            matrix = np.asarray(pose, dtype=float)
            wrist = matrix[:3, 3] - c.d6 * matrix[:3, 2] - np.array([0.0, 0.0, c.d1])
            reason = reach_reason(float(np.linalg.norm(wrist)), c)
            previous_tuple = None if reference is None else tuple(reference.tolist())
            return self.assembly.result([], dict.fromkeys(TOPOLOGIES, reason), previous_tuple,
                                        frame, respect_limits)
        return self.assembly.kernel_result(q, flags, reference, frame, respect_limits)

    def _kernel_refined_solve(self, transform_frame_to_world: ArrayLike, frame: str,
                              previous: ArrayLike | None, respect_limits: bool) -> IKResult:
        """The refined path of a calibrated Powerball: the compiled kernel's eight seeds (of the
        nearest nominal-type geometry, :func:`powerball_pin.ik.kernel_choice.seed_kernel`), the
        wrist margin and the refinement in compiled code, the result assembled lazily."""
        _, q, _, reference, pose = self._kernel_branches(
            transform_frame_to_world, frame, previous, True)
        seeds = (q if isinstance(q, np.ndarray) else np.array(q)).reshape(8, 6)
        previous_tuple = None if reference is None else tuple(reference.tolist())
        return self._refined_result(np.asarray(pose, dtype=float), self._wrist_margin(seeds),
                                    previous_tuple, frame, respect_limits)

    def _refined_result(self, flange: NDArray[np.float64], seeds: NDArray[np.float64],
                        previous: tuple[float, ...] | None, frame: str,
                        respect_limits: bool) -> IKResult:
        """Refine the eight seeds (8, 6) of one flange pose (4, 4) on the model; lazy result (the
        fallback's extra solutions after the eight branches, codes ``x1``...)."""
        refinement = refine(self.kinematics, flange[None], seeds, REFINED_TOLERANCE,
                            REFINED_TOLERANCE, merge_tolerance=DUPLICATE_TOLERANCE)
        values, counts = refinement.values, refinement.counts
        if self.fallback is not None:  # None: switched off by the caller (docs/ik.md)
            values, counts = self.fallback.repaired(flange[None], seeds, values, counts)
        return self.assembly.refined_result(values, counts, previous, frame, respect_limits)

    def _kernel_branches(self, transform_frame_to_world: ArrayLike, frame: str,
                         previous: ArrayLike | None, seeding: bool) -> tuple[int, Any, Any,
                                                                             Any, Any]:
        """One Powerball kernel call validates the pose and the previous configuration and gives
        the eight branches (``q`` (48,), ``flags`` (8,)); anything it refuses takes the full
        checks, which raise naming the problem. The compiled kernel works on arrays, the
        interpreted one on lists of Python floats (its fastest form). Returns ``(status, q,
        flags, reference, pose)``: the reference configuration (None or (6,)) and the flange pose
        solved."""
        pose_branches, compiled = seed_kernel() if seeding else single_pose_kernel()
        pose = transform_frame_to_world
        if type(previous) is np.ndarray and previous.dtype == np.float64 and previous.shape == (6,):
            reference: NDArray[np.float64] | None = previous.copy()
        elif previous is None:
            reference = None
        else:  # the pose is checked first, as on the other paths
            check_pose(pose)
            reference = np.array(check_previous(previous, 6))
        has_previous = reference is not None
        if compiled:
            constants: Any = self.kernel_array
            values: Any = NO_PREVIOUS if reference is None else reference
            q: Any = np.empty(48)
            flags: Any = np.empty(8, dtype=np.int64)
            scratch: Any = np.empty(57)
        else:
            constants = self._kernel_constants_list
            values = NO_PREVIOUS_LIST if reference is None else reference.tolist()
            q = [0.0] * 48
            flags = [0] * 8
            scratch = [0.0] * 57
        status = BAD_POSE
        if (type(pose) is np.ndarray and pose.dtype == np.float64 and pose.shape == (4, 4)
                and self.base_inverse is None and frame == FLANGE_FRAME):
            flat = pose.reshape(16)
            status = pose_branches(constants, flat if compiled else flat.tolist(), 0, values,
                                   has_previous, seeding, False, q, flags, scratch, 1, 0)
        if status != REACHABLE and status != UNREACHABLE_POSE:
            rows = check_pose(pose)  # raises naming the problem, else accepts within tolerances
            check_previous(previous, 6)
            flange = np.array(rows)
            flange[3] = (0.0, 0.0, 0.0, 1.0)
            if (frame != FLANGE_FRAME or self.base_inverse is not None) and (
                    self.base_inverse is not None or self.tool_inverse(frame) is not None):
                flange = self.flange_in_base(flange, frame)
            flat = np.ascontiguousarray(flange).reshape(16)
            status = pose_branches(constants, flat if compiled else flat.tolist(), 0, values,
                                   has_previous, seeding, False, q, flags, scratch, 1, 0)
            pose = flange
        return status, q, flags, reference, pose

    def _closed_form_entries(
        self, flange: NDArray[np.float64], branches: list[ScalarBranch]
    ) -> tuple[list[Entry], dict[str, str]]:
        """The entries and dropped codes of one pose's closed-form branches (rough ones polished
        by Newton steps first)."""
        rough = [k for k, branch in enumerate(branches) if branch.rough and branch.q is not None]
        polished: dict[int, list[float]] = {}
        if rough:  # near a double root the arccos lost digits: Newton steps
            q = np.array([branches[k].q for k in rough])
            self._polish(flange[None], q[None], np.ones((1, len(rough)), dtype=bool))
            polished = dict(zip(rough, q.tolist(), strict=True))
        return closed_form_entries(branches, polished, FAILURE_REASONS, self.geometry_class)

    def closed_form_branches(self, flange: NDArray[np.float64],
                             previous: NDArray[np.float64] | None,
                             seeding: bool = False) -> ClosedFormBranches:
        """Closed-form branches (N poses) of the (ideal) chain; polished unless seeding.

        Args:
            flange: (N, 4, 4) flange poses in the base frame (metres).
            previous: (N, 6) joint angles (rad) fixing the free angles, or None.
            seeding: seeds of the refined path (no polish, roots kept off double roots).

        Returns:
            The :class:`~powerball_pin.ik.closed_form.ClosedFormBranches`.
        """
        assert self.ideal_chain is not None
        branches = SOLVERS[self.geometry_class](self.ideal_chain, flange, previous, seeding)
        if not seeding:
            self._polish(flange, branches.q, branches.valid & branches.rough)
        return branches

    def _polish(
        self, flange: NDArray[np.float64], q: NDArray[np.float64], valid: NDArray[np.bool_]
    ) -> None:
        """Newton steps, in place, on the valid branches (N, 8, 6) whose pose error exceeds
        POLISH_TOLERANCE."""
        index = np.flatnonzero(valid.reshape(-1))
        if index.size == 0:
            return
        flat = q.reshape(-1, 6)
        targets = np.repeat(flange, q.shape[1], axis=0)[index]
        error = np.abs(pose_errors(self.kinematics.pose(flat[index]), targets)).max(axis=1)
        rough = error > POLISH_TOLERANCE
        if rough.any():
            which = index[rough]
            if compiled_refiner():
                result = refine(self.kinematics, targets[rough], flat[which], POLISH_TOLERANCE,
                                POLISH_TOLERANCE, 4)
                q_new, error_new = result.q, np.where(result.converged, 0.0, np.maximum(
                    result.position_error, result.rotation_error))
            else:  # in NumPy: no Numba load mid-process (kernel_choice)
                q_new, error_new = newton_polish(self.kinematics, targets[rough], flat[which],
                                                 POLISH_TOLERANCE, 4)
            better = error_new < error[rough]
            flat[which[better]] = np.remainder(q_new[better] + np.pi, TWO_PI) - np.pi

    def refined_seeds(
        self, flange: NDArray[np.float64], previous: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        """The seeds of the refined path: every branch of the nearest ideal geometry.

        Args:
            flange: (N, 4, 4) flange poses in the base frame (metres).
            previous: (N, 6) or (6,) joint angles (rad) fixing the free angles, or None.

        Returns:
            (N, 8, 6) seeds (rad), branch axis in TOPOLOGIES order.
        """
        if self.uses_kernel:
            assert self.geometry is not None and self.constants is not None
            assert self.kernel_array is not None
            from .refined_kernels import kernel_seeds

            return kernel_seeds(self.kernel_array, self.constants, flange, previous,
                                float(self.geometry.theta_offsets[4]), SEED_ELBOW_MARGIN)
        return self.closed_form_branches(flange, previous, seeding=True).q

    def _wrist_margin(self, seeds: NDArray[np.float64]) -> NDArray[np.float64]:
        """A copy of kernel seeds (8, 6) with the wrist angle t5 = q5 + o5 kept SEED_ELBOW_MARGIN
        from 0 on the branch's side (:func:`powerball_pin.ik.refined_kernels.wrist_margin`)."""
        assert self.geometry is not None
        from .refined_kernels import wrist_margin

        out = np.array(seeds, dtype=np.float64, order="C")
        wrist_margin(out, float(self.geometry.theta_offsets[4]), SEED_ELBOW_MARGIN)
        return out

    def general_ik(self) -> GeneralIK:
        """The elimination solver of this chain (built on first use: it scores its closures; on the
        refined path the fallback's).

        Returns:
            The :class:`~powerball_pin.ik.elimination.GeneralIK` of the model's chain.
        """
        if self.fallback is not None:
            return self.fallback.general_ik
        if getattr(self, "_general", None) is None:
            self._general = GeneralIK(self.kinematics)
        return self._general

    # ---------------------------------------------------------------- N poses
    def solve_batch(self, transforms_frame_to_world: PoseLike, frame: str = FLANGE_FRAME,
                    previous: ArrayLike | None = None) -> BatchIKResult:
        """Every branch for N poses (N, 4, 4) of ``frame`` in the world, vectorised (see
        :class:`BatchIKResult`).

        ``previous`` (6,) or (N, 6) joint angles (rad) fix the free angles at singularities and pick
        the 2 pi equivalents of joints with ranges wider than [-pi, pi].

        Args:
            transforms_frame_to_world: (N, 4, 4) target poses of ``frame`` (rigid, metres), or N
                poses as a list of ``pin.SE3``, a stacked ``RigidTransform`` or a batched
                :class:`~powerball_pin.model.transforms.Pose`.
            frame: a flange-rigid frame (``"dh_flange"``, ``"tool0"``, ``"link_6"``, a fixed
                frame of the model).
            previous: (6,) or (N, 6) joint angles (rad), or None.

        Returns:
            The :class:`BatchIKResult`.

        Raises:
            ValueError: a bad pose (named by index) or previous configuration, a frame that is not
                rigid to the flange.
            KeyError: an unknown frame.
        """
        if type(transforms_frame_to_world) is not np.ndarray:
            transforms_frame_to_world = as_transform(transforms_frame_to_world, "target poses")
        return solve_poses(self, transforms_frame_to_world, frame, previous)


_SOLVERS: dict[int, tuple[RobotModel, IKSolver]] = {}


def solver_for(model: RobotModel) -> IKSolver:
    """A cached :class:`IKSolver` for this model object.

    Args:
        model: the robot model.

    Returns:
        Its :class:`IKSolver` (built on first use, kept for the 16 most recent models).
    """
    entry = _SOLVERS.get(id(model))
    if entry is None or entry[0] is not model:
        if len(_SOLVERS) >= 16:
            _SOLVERS.clear()
        entry = (model, IKSolver(model))
        _SOLVERS[id(model)] = entry
    return entry[1]


def solve_ik(model: RobotModel, transform_frame_to_world: PoseLike, frame: str = FLANGE_FRAME,
             previous: ArrayLike | None = None, respect_limits: bool = True) -> IKResult:
    """All IK solutions for the pose of ``frame`` in the world (see :meth:`IKSolver.solve`).

    Args:
        model: the robot model.
        transform_frame_to_world: target pose of ``frame`` (metres): a rigid 4x4 array,
            ``pin.SE3``, scipy ``RigidTransform`` or :class:`~powerball_pin.model.transforms.Pose`.
        frame: a flange-rigid frame (``"dh_flange"``, ``"tool0"``, ``"link_6"``, a fixed frame
            of the model).
        previous: 6 joint angles (rad) the solutions are sorted by, or None.
        respect_limits: only solutions inside the joint limits in ``solutions``.

    Returns:
        The :class:`IKResult`.

    Raises:
        ValueError: a bad pose or previous configuration.
        KeyError: an unknown frame.
    """
    return solver_for(model).solve(transform_frame_to_world, frame, previous, respect_limits)


def solve_ik_batch(
    model: RobotModel,
    transforms_frame_to_world: PoseLike,
    frame: str = FLANGE_FRAME,
    previous: ArrayLike | None = None,
) -> BatchIKResult:
    """Every branch for each of N poses (N, 4, 4): see :meth:`IKSolver.solve_batch`.

    Args:
        model: the robot model.
        transforms_frame_to_world: (N, 4, 4) target poses of ``frame`` (rigid, metres), a list of
            ``pin.SE3``, a stacked ``RigidTransform`` or a batched
            :class:`~powerball_pin.model.transforms.Pose`.
        frame: a flange-rigid frame (``"dh_flange"``, ``"tool0"``, ``"link_6"``, a fixed frame
            of the model).
        previous: (6,) or (N, 6) joint angles (rad), or None.

    Returns:
        The :class:`BatchIKResult`.

    Raises:
        ValueError: a bad pose (named by index) or previous configuration.
        KeyError: an unknown frame.
    """
    return solver_for(model).solve_batch(transforms_frame_to_world, frame, previous)
