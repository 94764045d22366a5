"""OPW parameters (opw_kinematics) of a 6R arm with an ortho-parallel basis and a spherical wrist.

OPW geometry (Brandstoetter, Angerer, Hofbaur 2014), in the zero pose: axis 1 is the base
z axis; axis 2 is parallel to y through ``(a1, ., c1)``; axis 3 is parallel to y,
``c2`` above axis 2; the wrist centre is at ``(a1 + a2, b, c1 + c2 + c3)``; axis 4 is
vertical through it, axis 5 parallel to y, axis 6 vertical; the tool frame has the
base orientation and sits ``c4`` above the wrist centre. Forward kinematics::

    C = Rz(q1) [ (a1 + c2 sin q2 + k sin(q2 + q3 + psi3), b, c2 cos q2 + k cos(q2 + q3 + psi3)) ]
        + (0, 0, c1)
    R = Rz(q1) Ry(q2 + q3) Rz(q4) Ry(q5) Rz(q6),   tool = C + c4 R e_z
    k = sqrt(a2^2 + c3^2), psi3 = atan2(a2, c3)

with opw_kinematics' joint convention ``q_opw = sign_correction * q - offset``.

Frame mapping (exact, for any model this module accepts)::

    T_flange_to_world(q) = T_opw_base_to_world . T_tool_to_opw_base(q_opw) . T_flange_to_opw_tool

where "flange" is DH frame 6 (``dh_flange``, here and in the file's keys, not REP 199's
``flange``), the OPW base is DH frame 0 (``T_opw_base_to_world`` = the model's
``T_base_to_world``) and ``T_flange_to_opw_tool`` is a fixed rotation (identity when the
flange z axis is joint 6's axis, as for the Powerball). Joint 1 is never sign-corrected.

Models that are not of this type (axes 2, 3 not parallel, a non-spherical wrist, a flange
off axis 6, ...) raise :class:`OPWNotRepresentableError` listing every defect, or with
``approximate=True`` give the nearest parameter set plus warnings listing what was dropped
and both flange errors below.

Approximate fit (a calibrated arm is never exactly OPW). The OPW parameters and the two
transforms together have redundant directions: c1 against a base z shift, c4 against a tool z
shift, offset 1 against a base yaw, offset 6 against a tool yaw. Fitting them all at once lets
the solution drift along those directions (metres of c1 and c4 cancelled by the transforms),
which is useless to a reader of the ``opw_kinematics_*`` keys alone, such as MoveIt's OPW
plugin. So the gauge is fixed in two stages:

1. the 7 lengths and 6 offsets alone are fitted, with the OPW base held at DH frame 0 and the
   OPW tool at the flange (up to right-angle turns of its axes): least squares on the flange
   position and orientation (0.3 m per rad) over random configurations;
2. then the base and tool corrections are added, each restricted to the four directions OPW
   cannot hold (rotation about x and y, shift along x and y), with a weak pull of the OPW
   parameters toward stage 1.

The file states both maxima over random configurations: the keys alone (base = DH frame 0,
tool = flange) and the keys with both transforms. What is left is the part of the calibration
no OPW arm can hold (axes 2 and 3 not parallel, a non-spherical wrist); where the calibration
changed only what OPW and the corrections can hold, the error with the transforms is round-off.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml
from numpy.typing import NDArray

from ..atomic_output import write_text_atomic
from ..errors import ExportError
from ..model.dh_kinematics import joint_frame_transforms
from ..model.robot_model import RobotModel
from .harmonic_support import check_representable, without_harmonics
from .opw_chain import (
    OPWParameters,
    flange_error,
    flange_poses_from_opw,
    opw_forward,
    replace_parameters,
    wrap_angle,
)
from .text_safety import one_line

ANGLE_TOLERANCE = 1e-9
"""Default tolerance (rad) on perpendicular/parallel axes."""
LENGTH_TOLERANCE = 1e-9
"""Default tolerance (m) on intersecting axes and on the flange lying on axis 6."""
_X, _Y, _Z = np.eye(3)


class OPWNotRepresentableError(ExportError):
    """The model is not an ortho-parallel arm with a spherical wrist; ``problems`` lists why.

    Args:
        model_name: the model's name, for the message.
        problems: one line per violated condition.
    """

    def __init__(self, model_name: str, problems: list[str]) -> None:
        self.problems = list(problems)
        super().__init__(
            f"model {model_name} cannot be represented by OPW parameters: "
            + "; ".join(problems)
            + " (use approximate=True / --approximate for the nearest OPW parameter set)"
        )


# ---------------------------------------------------------------- extraction


def _snap(value: float) -> float:
    """Round-off below 1e-14 (m or rad) to exactly 0 so the file shows the clean zeros."""
    return 0.0 if abs(value) < 1e-14 else float(value)


def _closest_point(p: NDArray, d: NDArray, p_other: NDArray, d_other: NDArray) -> NDArray:
    """Point on line (p, d) closest to line (p_other, d_other); for parallel lines the foot of
    p_other."""
    w = p - p_other
    b = float(d @ d_other)
    denominator = 1.0 - b * b
    if denominator < 1e-12:
        return p + d * float((p_other - p) @ d)
    t = (b * float(d_other @ w) - float(d @ w)) / denominator
    return p + t * d


def _line_distance(p: NDArray, d: NDArray, p_other: NDArray, d_other: NDArray) -> float:
    if 1.0 - float(d @ d_other) ** 2 < 1e-12:
        return _point_line_distance(p_other, p, d)
    a = _closest_point(p, d, p_other, d_other)
    b = _closest_point(p_other, d_other, p, d)
    return float(np.linalg.norm(a - b))


def _point_line_distance(point: NDArray, p: NDArray, d: NDArray) -> float:
    w = point - p
    return float(np.linalg.norm(w - d * float(w @ d)))


def _nearest_point(points: list[NDArray], directions: list[NDArray]) -> NDArray:
    """Least-squares point nearest to several lines (the wrist centre)."""
    lhs = np.zeros((3, 3))
    rhs = np.zeros(3)
    for p, d in zip(points, directions, strict=True):
        projector = np.eye(3) - np.outer(d, d)
        lhs += projector
        rhs += projector @ p
    return np.linalg.solve(lhs, rhs)


def _signed_angle(vector: NDArray, target: NDArray, axis: NDArray) -> float:
    """Rotation about ``axis`` taking ``vector`` towards ``target`` (both projected on the plane).
    """
    return math.atan2(
        float(axis @ np.cross(vector, target)),
        float(vector @ target - (vector @ axis) * (target @ axis)),
    )


class _Arm:
    """Joint axes of the model in DH frame 0 at configuration ``q``."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model.with_base(np.eye(4))

    def frames(self, q: NDArray) -> NDArray:
        return joint_frame_transforms(self.model, q)[0]

    def axes(self, q: NDArray) -> tuple[list[NDArray], list[NDArray], NDArray]:
        frames = self.frames(q)
        points = [frames[i, :3, 3] for i in range(6)]
        directions = [frames[i, :3, 2] for i in range(6)]
        return points, directions, frames[6]


_GENERIC_CONFIGURATION = np.array([0.31, -0.47, 0.53, 0.71, 0.89, 1.13])
"""Where the axis relations are checked: no two axes of a 6R arm are parallel there by accident."""


def _geometry_problems(arm: _Arm, angle_tol: float, length_tol: float) -> list[str]:
    points, z, flange = arm.axes(_GENERIC_CONFIGURATION)
    problems = []

    def perpendicular(i: int, j: int) -> None:
        deviation = math.asin(min(1.0, abs(float(z[i - 1] @ z[j - 1]))))
        if deviation > angle_tol:
            problems.append(
                f"axes {i} and {j} are not perpendicular (off by {math.degrees(deviation):.6g} deg)"
            )

    perpendicular(1, 2)
    parallel = math.asin(min(1.0, float(np.linalg.norm(np.cross(z[1], z[2])))))
    if parallel > angle_tol:
        problems.append(f"axes 2 and 3 are not parallel (off by {math.degrees(parallel):.6g} deg)")
    perpendicular(3, 4)
    perpendicular(4, 5)
    perpendicular(5, 6)
    for i, j in ((4, 5), (5, 6), (4, 6)):
        distance = _line_distance(points[i - 1], z[i - 1], points[j - 1], z[j - 1])
        if distance > length_tol:
            problems.append(
                f"wrist not spherical: axes {i} and {j} miss each other by {distance * 1e3:.6g} mm"
            )
    wrist = _nearest_point(points[3:6], z[3:6])
    off_axis = _point_line_distance(flange[:3, 3], points[5], z[5])
    if off_axis > length_tol:
        problems.append(
            f"flange origin is {off_axis * 1e3:.6g} mm off axis 6 (OPW has no tool offset)"
        )
    if _point_line_distance(wrist, points[2], z[2]) < length_tol:
        problems.append("the wrist centre lies on axis 3 (c3 = a2 = 0), a degenerate OPW arm")
    if _line_distance(points[1], z[1], points[2], z[2]) < length_tol and parallel <= angle_tol:
        problems.append("axes 2 and 3 coincide (c2 = 0), a degenerate OPW arm")
    return problems


def _upright_joint_angle(
    arm: _Arm, q: NDArray, joint: int, height, length_tolerance: float
) -> float:
    """Angle of ``joint`` (0-based) that turns the next axis vertical, of the two that do (``up``,
    ``up + pi``) the one where ``height(points, directions, flange)`` is positive (then the smaller
    joint change)."""
    _, z, _ = arm.axes(q)
    up = _signed_angle(z[joint + 1], _Z, z[joint])
    candidates = []
    for angle in (up, up + math.pi):
        trial = q.copy()
        trial[joint] = wrap_angle(q[joint] + angle)
        candidates.append((trial[joint], height(*arm.axes(trial))))
    return max(candidates, key=lambda c: (c[1] > length_tolerance, -abs(c[0])))[0]


def opw_parameters(
    model: RobotModel,
    approximate: bool = False,
    angle_tolerance: float = ANGLE_TOLERANCE,
    length_tolerance: float = LENGTH_TOLERANCE,
    check_configurations: int = 200,
    rng: np.random.Generator | None = None,
) -> OPWParameters:
    """OPW parameters of ``model`` (see the module docstring for the frames and the refusal).

    Args:
        model: a 6R robot.
        approximate: fit the nearest OPW parameter set when the geometry is not exactly OPW.
        angle_tolerance: tolerance on perpendicular / parallel axes, rad.
        length_tolerance: tolerance on intersecting axes and the flange on axis 6, m.
        check_configurations: random configurations on which the flange error is measured.
        rng: generator of those configurations (default: seed 0).

    Returns:
        The parameters, offsets, sign corrections, base and tool transforms, and their flange
        error (m, rad).

    Raises:
        OPWNotRepresentableError: not 6 joints, or (without ``approximate``) not OPW geometry.
        HarmonicsNotRepresentableError: (without ``approximate``) the model has joint-angle
            harmonic errors; with ``approximate`` they are dropped and ``dropped`` says what that
            costs.
    """
    if model.dof != 6:
        raise OPWNotRepresentableError(
            model.name, [f"OPW needs 6 joints, the model has {model.dof}"]
        )
    arm = _Arm(model)
    problems = _geometry_problems(arm, angle_tolerance, length_tolerance)
    if problems and not approximate:
        raise OPWNotRepresentableError(model.name, problems)
    if not approximate:
        check_representable(model, "an OPW parameter set")
    rigid, harmonic_warning = without_harmonics(model)
    if harmonic_warning is not None:  # approximate: fitted to the arm without its harmonics
        fitted = opw_parameters(rigid, True, angle_tolerance, length_tolerance,
                                check_configurations, rng)
        return replace(fitted, dropped=(*fitted.dropped, harmonic_warning))

    q = _opw_zero_configuration(arm, length_tolerance)
    params, flange = _parameters_at(arm, q)
    params = replace_parameters(
        params,
        transform_opw_base_to_world=np.array(model.transform_base_to_world, float),
        transform_flange_to_opw_tool=_flange_to_tool(params, q, flange, approximate),
    )

    rng = np.random.default_rng(0) if rng is None else rng
    qs = model.random_configurations(check_configurations, rng)
    if approximate:
        from .opw_fit import FIT_CONFIGURATIONS, approximate_fit

        return approximate_fit(
            model, params, problems, qs, model.random_configurations(FIT_CONFIGURATIONS, rng)
        )
    position_error, angle_error = flange_error(model, params, qs)
    if position_error > 1e3 * length_tolerance + 1e-9 or angle_error > 1e3 * angle_tolerance + 1e-9:
        raise RuntimeError(  # pragma: no cover - a geometry the checks above missed
            f"OPW parameters of {model.name} do not reproduce the model: flange error "
            f"{position_error:.3g} m, "
            f"{angle_error:.3g} rad"
        )
    return replace_parameters(
        params, keys_only_error=(position_error, angle_error), error=(position_error, angle_error)
    )


def _opw_zero_configuration(arm: _Arm, length_tolerance: float) -> NDArray[np.float64]:
    """The joint angles (rad) that put the arm in the OPW zero pose, joint after joint.

    Axis 2 along +-y of the OPW base, the 2-3 common normal up, axis 4 vertical with the wrist
    centre above the elbow, axis 5 along +-y, axis 6 vertical with the flange above the wrist
    centre, flange x towards +x (flange y towards +y when flange x is along axis 6).
    """
    q = np.zeros(6)
    # joint 1: axis 2 along +y or -y of the OPW base (= DH frame 0)
    _, z, _ = arm.axes(q)
    phi = math.atan2(z[1][1], z[1][0])
    q[0] = min((wrap_angle(math.pi / 2 - phi), wrap_angle(-math.pi / 2 - phi)), key=abs)
    # joint 2: the common normal from axis 2 to axis 3 points up (+z), c2 > 0
    points, z, _ = arm.axes(q)
    normal = points[2] - points[1]
    normal -= z[1] * float(normal @ z[1])
    q[1] = wrap_angle(q[1] + _signed_angle(normal, _Z, z[1]))
    # joint 3: axis 4 vertical with the wrist centre above the elbow (c3 > 0 when c3 != 0)
    q[2] = _upright_joint_angle(
        arm,
        q,
        2,
        lambda p, d, flange: float(
            (_nearest_point(p[3:6], d[3:6]) - _closest_point(p[2], d[2], p[1], d[1])) @ _Z
        ),
        length_tolerance,
    )
    # joint 4: axis 5 along +-y (smallest joint change)
    _, z, _ = arm.axes(q)
    along_y = _signed_angle(z[4], _Y, z[3])
    q[3] = min((wrap_angle(q[3] + along_y), wrap_angle(q[3] + along_y + math.pi)), key=abs)
    # joint 5: axis 6 vertical with the flange above the wrist centre (c4 > 0 when c4 != 0)
    q[4] = _upright_joint_angle(
        arm,
        q,
        4,
        lambda p, d, flange: float((flange[:3, 3] - _nearest_point(p[3:6], d[3:6])) @ _Z),
        length_tolerance,
    )
    # joint 6: flange x towards +x (or flange y towards +y when flange x is along axis 6)
    _, z, flange = arm.axes(q)
    reference, target = (
        (flange[:3, 0], _X)
        if np.linalg.norm(np.cross(flange[:3, 0], z[5])) > 1e-6
        else (flange[:3, 1], _Y)
    )
    q[5] = wrap_angle(q[5] + _signed_angle(reference, target, z[5]))
    return q


def _parameters_at(
    arm: _Arm, q: NDArray[np.float64]
) -> tuple[OPWParameters, NDArray[np.float64]]:
    """The OPW lengths (m), offsets (rad) and sign corrections read off the arm at its OPW zero
    pose ``q``, and the flange pose there (4x4, OPW base frame)."""
    points, z, flange = arm.axes(q)
    signs = (
        1,
        *(
            int(np.sign(float(z[i] @ axis)) or 1)
            for i, axis in ((1, _Y), (2, _Y), (3, _Z), (4, _Y), (5, _Z))
        ),
    )
    shoulder = _closest_point(points[1], z[1], points[0], z[0])
    elbow = _closest_point(points[2], z[2], shoulder, z[1])
    wrist = _nearest_point(points[3:6], z[3:6])
    c1 = float(shoulder[2])
    params = OPWParameters(
        a1=_snap(shoulder[0]),
        a2=_snap(wrist[0] - elbow[0]),
        b=_snap(wrist[1]),
        c1=_snap(c1),
        c2=_snap(elbow[2] - c1),
        c3=_snap(wrist[2] - elbow[2]),
        c4=_snap((flange[:3, 3] - wrist) @ _Z),
        offsets=tuple(_snap(wrap_angle(s * qi)) for s, qi in zip(signs, q, strict=True)),
        sign_corrections=signs,
    )
    return params, flange


def _flange_to_tool(
    params: OPWParameters,
    q: NDArray[np.float64],
    flange: NDArray[np.float64],
    approximate: bool,
) -> NDArray[np.float64]:
    """The OPW tool frame in the model's flange frame (4x4): a pure rotation for an exact OPW
    arm, re-orthonormalised by SVD; with ``approximate`` it keeps the translation too."""
    tool_at_zero = opw_forward(params, q)
    transform_flange_to_tool = np.asarray(np.linalg.solve(tool_at_zero, flange), dtype=float)
    if not approximate:
        transform_flange_to_tool[:3, 3] = 0.0
    u, _, vt = np.linalg.svd(transform_flange_to_tool[:3, :3])
    transform_flange_to_tool[:3, :3] = u @ vt
    transform_flange_to_tool[np.abs(transform_flange_to_tool) < 1e-15] = 0.0
    return transform_flange_to_tool


def opw_yaml(params: OPWParameters, model_name: str) -> str:
    """YAML with the ``opw_kinematics_*`` keys of MoveIt's OPW plugin, the frame mapping and any
    warnings.

    Args:
        params: the parameters.
        model_name: the model's name (header and ``model`` key).

    Returns:
        The YAML text, with a comment header (metres, radians).
    """
    header = (
        f"# OPW kinematics parameters of {one_line(model_name)} (opw_kinematics; Brandstoetter et "
        "al. 2014),\n"
        "# generated by powerball_pin.export.opw. Units: metres, radians.\n"
        "# Joint convention (opw_kinematics): q_opw = sign_correction * q - offset.\n"
        "# Frames: T_flange_to_world = T_opw_base_to_world . FK_opw(q) . T_flange_to_opw_tool;\n"
        "# the OPW base is DH frame 0 of the model; 'flange' in this file's keys is DH frame 6\n"
        "# (dh_flange), not REP 199's flange.\n"
    )
    if params.approximate:
        header += (
            "# APPROXIMATE: the model is not an exact OPW arm; see 'dropped'.\n"
            f"# The opw_kinematics_* keys alone (what MoveIt's OPW plugin reads): flange within "
            f"{params.keys_only_error[0] * 1e3:.3g} mm, "
            f"{math.degrees(params.keys_only_error[1]):.3g} deg;\n"
            f"# with both transforms below: {params.error[0] * 1e3:.3g} mm, "
            f"{math.degrees(params.error[1]):.3g} deg.\n"
        )
    data = {
        "model": model_name,
        "opw_kinematics_geometric_parameters": params.geometric(),
        "opw_kinematics_joint_offsets": [float(v) for v in params.offsets],
        "opw_kinematics_joint_sign_corrections": [int(v) for v in params.sign_corrections],
        "transform_opw_base_to_world": [
            [float(v) for v in row] for row in params.transform_opw_base_to_world
        ],
        "transform_flange_to_opw_tool": [
            [float(v) for v in row] for row in params.transform_flange_to_opw_tool
        ],
        "approximate": bool(params.approximate),
        "flange_error_keys_only": _error_entry(params.keys_only_error),
        "flange_error_with_transforms": _error_entry(params.error),
        "dropped": list(params.dropped),
    }
    return header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)


def _error_entry(error: tuple[float, float]) -> dict[str, float]:
    return {"max_position_m": float(f"{error[0]:.6g}"), "max_angle_rad": float(f"{error[1]:.6g}")}


def _error_from(entry: dict | None) -> tuple[float, float]:
    return (
        (0.0, 0.0) if not entry else (float(entry["max_position_m"]), float(entry["max_angle_rad"]))
    )


def opw_from_yaml(text: str) -> OPWParameters:
    """Read :func:`opw_yaml` output back (for tests and tools).

    Args:
        text: the YAML text.

    Returns:
        The parameters as written.
    """
    data = yaml.safe_load(text)
    geometric = data["opw_kinematics_geometric_parameters"]
    return OPWParameters(
        **{name: float(geometric[name]) for name in ("a1", "a2", "b", "c1", "c2", "c3", "c4")},
        offsets=tuple(float(v) for v in data["opw_kinematics_joint_offsets"]),
        sign_corrections=tuple(int(v) for v in data["opw_kinematics_joint_sign_corrections"]),
        transform_opw_base_to_world=np.array(
            data.get("transform_opw_base_to_world", np.eye(4)), float
        ),
        transform_flange_to_opw_tool=np.array(
            data.get("transform_flange_to_opw_tool", np.eye(4)), float
        ),
        approximate=bool(data.get("approximate", False)),
        dropped=tuple(data.get("dropped", ())),
        error=_error_from(data.get("flange_error_with_transforms")),
        keys_only_error=_error_from(data.get("flange_error_keys_only")),
    )


def write_opw(
    model: RobotModel, path: str | Path, approximate: bool = False, **options
) -> OPWParameters:
    """Compute :func:`opw_parameters` and write :func:`opw_yaml` to ``path`` atomically.

    Args:
        model: a 6R robot.
        path: the file to write.
        approximate: as :func:`opw_parameters`.
        options: the other keywords of :func:`opw_parameters`.

    Returns:
        The parameters written.

    Raises:
        OPWNotRepresentableError: as :func:`opw_parameters`.
        OSError: the file cannot be written.
    """
    params = opw_parameters(model, approximate=approximate, **options)
    write_text_atomic(path, opw_yaml(params, model.name))
    return params


__all__ = [  # the OPW API, including the parameter set and its FK from .opw_chain
    "ANGLE_TOLERANCE",
    "LENGTH_TOLERANCE",
    "OPWNotRepresentableError",
    "OPWParameters",
    "flange_error",
    "flange_poses_from_opw",
    "opw_forward",
    "opw_from_yaml",
    "opw_parameters",
    "opw_yaml",
    "write_opw",
]
