"""What each service endpoint computes: a function of one model snapshot and a JSON body.

Every function here calls the package's public Python API (no second implementation):
FK and Jacobians :class:`~powerball_pin.model.kinematics.Kinematics`, IK
:meth:`~powerball_pin.ik.IKSolver.solve` / :meth:`~powerball_pin.ik.IKSolver.solve_batch`,
compensation :func:`~powerball_pin.ik.compensation.solve_ik_compensated` and
:func:`~powerball_pin.ik.compensation.compensate_deflection`. The HTTP layer (:mod:`.app`) is
independent of them, so a test or a benchmark can call them in process.

Units are named in every key: ``_rad`` radians, ``_m`` metres, ``_nm`` newton metres,
``_rad_per_s``, ``quaternion_wxyz`` scalar first; ``matrix_m`` is a 4x4 homogeneous transform
given row by row (rotation dimensionless, translation in metres). Frame names are those of
``GET /v1/frames``; ``T_frame_to_world`` maps frame coordinates to world coordinates.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import PowerballError
from ..model.robot_model import DH_FLANGE_FRAME, ROS_FLANGE_FRAME
from ..model.transforms import quaternion_from_rotation
from .requests import (
    UNPROCESSABLE,
    RequestError,
    choice,
    flag,
    joint_angles,
    number_array,
    parse_body,
    pose,
    poses,
)
from .state import ModelSnapshot

REFERENCES = ("local_world_aligned", "local")


@dataclass(frozen=True)
class Limits:
    """Per-request limits of a service.

    Attributes:
        max_body_bytes: the largest request body, bytes (413 beyond).
        max_batch: the most configurations or poses in one batch request (413 beyond).
        request_seconds: the longest a batch (or the page's arms) may compute before the answer is
            503 (one pose or configuration is bounded work and answered at once).
        idle_seconds: how long a connection may take to send its headers or sit idle.
        body_seconds: how long a client may take to send its body.
    """

    max_body_bytes: int = 4 * 1024 * 1024
    max_batch: int = 10_000
    request_seconds: float = 10.0
    idle_seconds: float = 10.0
    body_seconds: float = 10.0


def _pose_fields(transform: NDArray[np.float64]) -> dict[str, Any]:
    return {"matrix_m": transform.tolist(), "position_m": transform[:3, 3].tolist(),
            "quaternion_wxyz": quaternion_from_rotation(transform[:3, :3]).tolist()}


def _frame(snapshot: ModelSnapshot, body: dict, ik: bool = False) -> str:
    frame = choice(body, "frame", (), DH_FLANGE_FRAME)
    names = snapshot.model.frame_names if ik else None
    if frame == ROS_FLANGE_FRAME:  # its meaning changed (REP 199): refused, as on the command line
        raise RequestError(f"frame: 'flange' now means REP 199's flange (x out of the flange); "
                           f"for DH frame 6, what 'flange' meant before, send {DH_FLANGE_FRAME!r}")
    try:
        if names is not None and frame not in names:
            raise RequestError(f"frame: unknown IK target frame {frame!r}; the model has "
                               f"{', '.join(names)}")
        snapshot.kinematics.frame_id(frame)
    except KeyError as error:
        raise RequestError(f"frame: {error}") from None
    return frame


def _call(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Run an API call, turning its user errors (bad pose, bad angles) into 400 answers."""
    try:
        return function(*args, **kwargs)
    except (PowerballError, ValueError, KeyError) as error:
        if isinstance(error, RequestError):
            raise
        raise RequestError(str(error).strip("'\"").splitlines()[0]) from None


# ------------------------------------------------------------------------------------ GET
def info(snapshot: ModelSnapshot, limits: Limits) -> dict[str, Any]:
    """``GET /v1/info``: the model's identity and the service's limits.

    Args:
        snapshot: the model.
        limits: the service limits.

    Returns:
        The answer.
    """
    from .. import __version__

    return {"service": "powerball-pin", "version": __version__,
            "model_revision": snapshot.revision, "model_source": snapshot.source,
            "model_sha256": snapshot.sha256, "dof": snapshot.model.dof,
            "geometry_class": snapshot.solver.geometry_class, "ik_method": snapshot.solver.method,
            "topologies": list(snapshot.solver.topologies),
            "max_body_bytes": limits.max_body_bytes, "max_batch": limits.max_batch,
            "request_seconds": limits.request_seconds}


def joint_limits(snapshot: ModelSnapshot) -> dict[str, Any]:
    """``GET /v1/limits``: the joint limits.

    Args:
        snapshot: the model.

    Returns:
        Joint names, lower / upper position limits (rad), velocity limits (rad/s).
    """
    lower, upper = snapshot.model.joint_limits()
    return {"model_revision": snapshot.revision, "joint_names": snapshot.model.joint_names,
            "lower_rad": lower.tolist(), "upper_rad": upper.tolist(),
            "velocity_rad_per_s": snapshot.model.velocity_limits().tolist()}


def frames(snapshot: ModelSnapshot) -> dict[str, Any]:
    """``GET /v1/frames``: the frames FK and Jacobians accept, and the IK targets.

    Args:
        snapshot: the model.

    Returns:
        ``frames`` (every link and fixed frame the requests accept: not ``flange``, refused
        since it follows REP 199) and ``ik_frames`` (``dh_flange`` and fixed frames).
    """
    from ..model.dh_kinematics import frame_names

    accepted = [name for name in frame_names(snapshot.model) if name != ROS_FLANGE_FRAME]
    return {"model_revision": snapshot.revision, "frames": accepted,
            "ik_frames": snapshot.model.frame_names}


# ----------------------------------------------------------------------------------- POST
def fk(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/fk``: the pose of a frame at one configuration, rigid or deflected under load.

    Args:
        snapshot: the model.
        data: body ``{"q_rad", "frame"?, "deflected"?}``.
        limits: the service limits.

    Returns:
        ``matrix_m``, ``position_m``, ``quaternion_wxyz`` of ``T_frame_to_world``.

    Raises:
        RequestError: 400 for a malformed body.
    """
    body = parse_body(data, ("q_rad", "frame", "deflected"), ("q_rad",))
    q = joint_angles(body, "q_rad", snapshot.model.dof)
    frame, deflected = _frame(snapshot, body), flag(body, "deflected", False)
    transform = _call(snapshot.kinematics.transform_frame_to_world, q, frame, deflected)
    return {"model_revision": snapshot.revision, "frame": frame, "deflected": deflected,
            **_pose_fields(transform)}


def fk_batch(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/fk/batch``: :func:`fk` for N configurations.

    Args:
        snapshot: the model.
        data: body ``{"q_rad": N x dof, "frame"?, "deflected"?}``.
        limits: the service limits (``max_batch``).

    Returns:
        ``matrix_m`` (N x 4 x 4), ``position_m`` (N x 3), ``quaternion_wxyz`` (N x 4).

    Raises:
        RequestError: 400 malformed, 413 more than ``max_batch`` configurations.
    """
    body = parse_body(data, ("q_rad", "frame", "deflected"), ("q_rad",))
    q = number_array(body["q_rad"], "q_rad", (None, snapshot.model.dof), "rad", limits.max_batch)
    frame, deflected = _frame(snapshot, body), flag(body, "deflected", False)
    transforms = _call(snapshot.kinematics.transforms_frame_to_world, q, frame, deflected) \
        if len(q) else np.zeros((0, 4, 4))
    return {"model_revision": snapshot.revision, "frame": frame, "deflected": deflected,
            "matrix_m": transforms.tolist(), "position_m": transforms[:, :3, 3].tolist(),
            "quaternion_wxyz": [quaternion_from_rotation(t[:3, :3]).tolist()
                                for t in transforms]}


def jacobian(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/jacobian``: the frame Jacobian ``[v; omega] = J dq`` at one configuration.

    Args:
        snapshot: the model.
        data: body ``{"q_rad", "frame"?, "reference"?, "deflected"?}``; ``reference`` is
            ``local_world_aligned`` (at the frame origin, world axes) or ``local`` (frame axes).
        limits: the service limits.

    Returns:
        ``linear_m_per_rad`` (3 x dof) and ``angular_rad_per_rad`` (3 x dof).

    Raises:
        RequestError: 400 for a malformed body.
    """
    body = parse_body(data, ("q_rad", "frame", "reference", "deflected"), ("q_rad",))
    q = joint_angles(body, "q_rad", snapshot.model.dof)
    frame, deflected = _frame(snapshot, body), flag(body, "deflected", False)
    reference = choice(body, "reference", REFERENCES, REFERENCES[0])
    matrix = _call(snapshot.kinematics.frame_jacobian, q, frame, reference, deflected)
    return {"model_revision": snapshot.revision, "frame": frame, "reference": reference,
            "deflected": deflected, "linear_m_per_rad": matrix[:3].tolist(),
            "angular_rad_per_rad": matrix[3:].tolist()}


def _solution(solution: Any) -> dict[str, Any]:
    return {"topology": solution.topology, "q_rad": [float(x) for x in solution.q],
            "within_limits": solution.within_limits, "singular": solution.singular,
            "singularity": solution.singularity,
            "distance_to_previous_rad": solution.distance_to_previous,
            "position_error_m": solution.position_error,
            "rotation_error_rad": solution.rotation_error, "iterations": solution.iterations}


def ik(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/ik``: every IK solution of one pose, or the one nearest a previous configuration.

    Args:
        snapshot: the model.
        data: body ``{"pose", "frame"?, "previous_q_rad"?, "respect_limits"?, "nearest_only"?}``.
        limits: the service limits.

    Returns:
        ``solutions`` (each with its topology code, ``q_rad``, limit and singularity flags),
        ``dropped`` (code -> reason), ``topologies``, ``method``.

    Raises:
        RequestError: 400 malformed, 422 no solution (the IK's reason).
    """
    body = parse_body(data, ("pose", "frame", "previous_q_rad", "respect_limits",
                             "nearest_only"), ("pose",))
    target = pose(body["pose"])
    frame = _frame(snapshot, body, ik=True)
    previous = joint_angles(body, "previous_q_rad", snapshot.model.dof, optional=True)
    respect, nearest_only = flag(body, "respect_limits", True), flag(body, "nearest_only", False)
    if nearest_only and previous is None:
        raise RequestError("nearest_only: needs previous_q_rad")
    result = _call(snapshot.solver.solve, target, frame, previous, respect)
    solutions = result.solutions if respect or previous is not None else result.all_solutions
    if not respect and previous is not None:
        solutions = sorted(result.all_solutions,
                           key=lambda s: float(np.linalg.norm(s.q - previous)))
    if not solutions:
        raise RequestError(f"no IK solution: {result.reason or 'unreachable'}", UNPROCESSABLE)
    chosen = solutions[:1] if nearest_only else solutions
    return {"model_revision": snapshot.revision, "frame": frame, "method": result.method,
            "topologies": list(result.topologies), "respect_limits": respect,
            "solutions": [_solution(s) for s in chosen], "dropped": dict(result.dropped)}


def ik_batch(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/ik/batch``: every branch of N poses (vectorised).

    Args:
        snapshot: the model.
        data: body ``{"poses", "frame"?, "previous_q_rad"?}`` (previous dof or N x dof).
        limits: the service limits (``max_batch``).

    Returns:
        ``q_rad`` (N x B x dof, null for a branch that does not reach), ``valid``,
        ``within_limits``, ``singular`` (N x B), ``topologies`` (B codes).

    Raises:
        RequestError: 400 malformed, 413 more than ``max_batch`` poses.
    """
    body = parse_body(data, ("poses", "frame", "previous_q_rad"), ("poses",))
    targets = poses(body["poses"], "poses", limits.max_batch)
    frame = _frame(snapshot, body, ik=True)
    dof = snapshot.model.dof
    previous = None
    if body.get("previous_q_rad") is not None:
        value = body["previous_q_rad"]
        nested = isinstance(value, list) and bool(value) and isinstance(value[0], list)
        previous = number_array(value, "previous_q_rad", (len(targets), dof) if nested else (dof,),
                                "rad")
    if not len(targets):
        topologies = list(snapshot.solver.topologies)
        return {"model_revision": snapshot.revision, "frame": frame, "topologies": topologies,
                "q_rad": [], "valid": [], "within_limits": [], "singular": []}
    result = _call(snapshot.solver.solve_batch, targets, frame, previous)
    q = result.q.tolist()
    for n, b in np.argwhere(~result.valid).tolist():
        q[n][b] = None
    return {"model_revision": snapshot.revision, "frame": frame, "method": result.method,
            "topologies": list(result.topologies), "q_rad": q, "valid": result.valid.tolist(),
            "within_limits": result.within_limits.tolist(), "singular": result.singular.tolist()}


def ik_compensated(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/ik/compensated``: IK under load, the commanded angles whose deflected pose is the
    target.

    Args:
        snapshot: the model (with joint compliances and inertials).
        data: body ``{"pose", "frame"?, "previous_q_rad"?, "respect_limits"?}``.
        limits: the service limits.

    Returns:
        ``solutions``: topology, ``q_commanded_rad``, ``q_effective_rad``, limit flag, the
        deflected pose's errors (m, rad).

    Raises:
        RequestError: 400 malformed, 422 no solution.
    """
    from ..ik.compensation import solve_ik_compensated

    body = parse_body(data, ("pose", "frame", "previous_q_rad", "respect_limits"), ("pose",))
    target = pose(body["pose"])
    frame = _frame(snapshot, body, ik=True)
    previous = joint_angles(body, "previous_q_rad", snapshot.model.dof, optional=True)
    respect = flag(body, "respect_limits", True)
    solutions = _call(solve_ik_compensated, snapshot.model, target, frame, previous, respect,
                      kinematics=snapshot.kinematics)
    if not solutions:
        raise RequestError("no IK solution under load (unreachable or outside the joint limits)",
                           UNPROCESSABLE)
    return {"model_revision": snapshot.revision, "frame": frame, "respect_limits": respect,
            "solutions": [{"topology": s.topology, "q_commanded_rad": s.q_commanded.tolist(),
                           "q_effective_rad": s.q_effective.tolist(),
                           "within_limits": s.within_limits,
                           "position_error_m": s.position_error,
                           "rotation_error_rad": s.rotation_error} for s in solutions]}


def deflection(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/deflection``: where the arm stands under gravity when commanded ``q_rad``
    (``q_eff = q - C g(q)``).

    Args:
        snapshot: the model.
        data: body ``{"q_rad"}``.
        limits: the service limits.

    Returns:
        ``q_effective_rad`` and ``gravity_torques_nm``.

    Raises:
        RequestError: 400 for a malformed body.
    """
    body = parse_body(data, ("q_rad",), ("q_rad",))
    q = joint_angles(body, "q_rad", snapshot.model.dof)
    kinematics = snapshot.kinematics
    return {"model_revision": snapshot.revision,
            "q_effective_rad": _call(kinematics.deflected_configuration, q).tolist(),
            "gravity_torques_nm": _call(kinematics.gravity_torques, q).tolist()}


def compensate(snapshot: ModelSnapshot, data: bytes, limits: Limits) -> dict[str, Any]:
    """``POST /v1/deflection/compensate``: the commanded angles whose deflected configuration is
    ``q_effective_rad`` (the inverse of :func:`deflection`).

    Args:
        snapshot: the model.
        data: body ``{"q_effective_rad"}``.
        limits: the service limits.

    Returns:
        ``q_commanded_rad``.

    Raises:
        RequestError: 400 malformed, 422 the fixed point does not converge.
    """
    from ..ik.compensation import compensate_deflection

    body = parse_body(data, ("q_effective_rad",), ("q_effective_rad",))
    q = number_array(body["q_effective_rad"], "q_effective_rad", (snapshot.model.dof,), "rad")
    try:
        q_commanded = compensate_deflection(snapshot.model, q)
    except PowerballError as error:
        raise RequestError(str(error), UNPROCESSABLE) from None
    return {"model_revision": snapshot.revision, "q_commanded_rad": q_commanded.tolist()}


POST_OPERATIONS: dict[str, Callable[[ModelSnapshot, bytes, Limits], dict[str, Any]]] = {
    "/v1/fk": fk, "/v1/fk/batch": fk_batch, "/v1/jacobian": jacobian, "/v1/ik": ik,
    "/v1/ik/batch": ik_batch, "/v1/ik/compensated": ik_compensated,
    "/v1/deflection": deflection, "/v1/deflection/compensate": compensate,
}
"""Path -> computation of every JSON POST endpoint."""
