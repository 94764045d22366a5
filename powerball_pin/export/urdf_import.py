"""A model file from a vendor URDF: the 6R chain as a standard-DH table, exactly.

Any serial chain of six revolute joints has an exact standard-DH description once a base
transform and the flange's fixed frames are free (eq. 4.1-4.2 with Hayati's ``Ry(beta)`` where
two consecutive axes are nearly parallel). At the URDF's zero configuration, in the coordinates
of the chosen base link (our ``world``):

* frame 0: z along axis 1, origin where axis 1 passes closest to the base link's origin, x the
  base link's x projected onto the plane normal to axis 1 (its y where x is along the axis);
* frame i (1..5): z along axis i+1. For axes that are not parallel, x along their common normal
  (``z_{i-1} x z_i`` where they intersect), origin at its foot on axis i+1: the DH row is then
  ``d`` (along the normal's foot on axis i), ``a`` (its length), ``theta`` and ``alpha``
  (angles about ``z_{i-1}`` and the new x). For parallel or nearly parallel axes (sine of their
  angle below ``parallel_tolerance``) the common normal is ill-defined: ``d = 0``, the origin is
  where axis i+1 meets the plane normal to axis i through frame i-1, and the small tilt is
  Hayati's ``beta`` about the new y (0 for exactly parallel axes);
* frame 6 (``dh_flange``): z along axis 6. It is the URDF's ``tool0`` where that frame's z lies
  on axis 6 (so our ``tool0`` is the vendor's, and a REP 199 ``flange`` of the vendor, tool0
  turned by ``rpy(pi/2, 0, pi/2)^-1``, is ours and is not kept twice); otherwise its origin is
  the tip link's origin projected onto axis 6 and its x the tip link's x projected normal to
  axis 6.

Each row's ``theta`` at q = 0 becomes ``theta_offset``, so the zero configuration is the
URDF's. Every frame is built from the previous one by the row itself (no drift), so the FK of
the model equals the URDF's to rounding (``tests/test_urdf_import.py``: Pinocchio on the
original file, 1e-12 m and rad).

Visual and collision meshes of the base and of each moving body are kept as references (file,
scale, origin moved into our link frames; :mod:`powerball_pin.model.mesh_references`), so the
URDF we write draws the vendor's meshes again. What the model file cannot hold is reported,
never dropped silently: frames on the base side or on links other than the last (the model's
fixed frames hang off ``dh_flange``), primitive visual and collision shapes, inertia tensors
(the model keeps each moving body's mass and centre of mass, fixed children lumped in),
continuous joints (given limits of +-2 pi).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import ExportError
from ..model.dh_kinematics import dh_transform, transform_ros_flange_to_dh_flange
from ..model.mesh_references import MeshReference
from ..model.model_file import GENERATED_NAMES
from ..model.robot_model import DH_FLANGE_FRAME, DHJoint, FixedFrame, Inertial, RobotModel
from .urdf_meshes import link_meshes

JOINT_COUNT = 6
PARALLEL_TOLERANCE = 1e-3
"""Sine of the angle (rad) between consecutive axes below which they count as parallel and the
tilt goes into Hayati's beta instead of a long common normal."""
CONTINUOUS_LIMIT = 2 * math.pi
"""Limits (rad) given to a continuous joint, which the model file cannot leave unlimited."""
DEFAULT_VELOCITY = 1.0
"""Velocity limit (rad/s) of a joint whose URDF gives none (noted in the import)."""
MAX_URDF_BYTES = 20_000_000
_MOVABLE = ("revolute", "continuous")
_NOT_AN_IDENTIFIER = re.compile(r"[^A-Za-z0-9_]")


class UrdfImportError(ExportError):
    """A URDF that holds no importable 6R chain (the message names the links or joints)."""


@dataclass(frozen=True)
class UrdfImport:
    """The imported model and what the import did."""

    model: RobotModel
    base_link: str
    tip_link: str
    notes: tuple[str, ...]
    """One line per decision or loss (renamed frames, dropped frames, Hayati betas, defaults)."""


@dataclass(frozen=True)
class _ChainJoint:
    name: str
    kind: str
    parent: str
    child: str
    origin: NDArray[np.float64]
    axis: NDArray[np.float64]
    limit: Any


def model_from_urdf(
    source: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
    name: str | None = None,
    parallel_tolerance: float = PARALLEL_TOLERANCE,
) -> UrdfImport:
    """Read a URDF and describe its 6R chain as a model (see the module docstring).

    Args:
        source: path of the URDF file.
        base_link: the link the model's ``world`` is (default: the URDF's root link).
        tip_link: the last link of the chain (default: the child of the sixth revolute joint
            below ``base_link``, when there is one such chain).
        name: the model's name (default: the URDF robot's, made an identifier).
        parallel_tolerance: sine of the angle below which consecutive axes count as parallel.

    Returns:
        :class:`UrdfImport` with the model, the chain's ends and the notes.

    Raises:
        UrdfImportError: unreadable XML, no such link, not exactly six revolute joints between
            base and tip, a prismatic or floating joint on the chain, a mimic joint.
        OSError: the file cannot be read.
    """
    robot = _parse(Path(source))
    by_child = {joint.child: joint for joint in robot.joints}
    links = {link.name: link for link in robot.links}
    base = base_link or _root_link(robot, by_child)
    if base not in links:
        raise UrdfImportError(f"{source}: no link {base!r}; links: {', '.join(sorted(links))}")
    tip = tip_link or _default_tip(robot, base, source)
    if tip not in links:
        raise UrdfImportError(f"{source}: no link {tip!r}; links: {', '.join(sorted(links))}")
    path = _path(by_child, base, tip, source)
    notes: list[str] = []
    transforms = _link_transforms(robot, base)  # every link below base at q = 0, base coords
    movable = [joint for joint in path if joint.kind in _MOVABLE]
    axes = [_axis_line(transforms[joint.parent], joint) for joint in movable]
    tool0 = transforms.get("tool0") if _is_below(by_child, "tool0", movable[-1].child) else None
    rows, frames = _dh_rows(axes, transforms[tip], tool0, parallel_tolerance, notes)
    dh_joints = _joints(movable, rows, frames, robot, links, by_child, transforms, notes)
    fixed = _flange_frames(robot, by_child, movable[-1].child, transforms, frames[-1],
                           {j.name for j in dh_joints}, notes)
    _note_dropped(robot, by_child, path, movable, base, transforms, notes)
    model = RobotModel(
        name=_identifier(name or robot.name or "imported"),
        joints=tuple(dh_joints),
        transform_base_to_world=frames[0],
        frames=tuple(fixed),
    )
    model = _without_rep199_flange(model, notes)
    model = model.with_meshes(_mesh_references(robot, by_child, base, movable, transforms, model,
                                               notes))
    return UrdfImport(model, base, tip, tuple(notes))


def _mesh_references(
    robot: Any, by_child: dict[str, Any], base: str, movable: list[_ChainJoint],
    transforms: dict[str, NDArray[np.float64]], model: RobotModel, notes: list[str],
) -> tuple[MeshReference, ...]:
    """The vendor's meshes of the base and of each moving body (:func:`.urdf_meshes.link_meshes`),
    with one note for what is kept and one for the primitive shapes that are not."""
    bodies = [("base_link", _body(by_child, robot, base))] + [
        (f"link_{i + 1}", _body(by_child, robot, joint.child)) for i, joint in enumerate(movable)]
    meshes, note = link_meshes({link.name: link for link in robot.links}, bodies, transforms,
                               model)
    notes[:] = [n for n in notes if not n.startswith("not imported: visual and collision")]
    notes.append(note + "; not imported: inertia tensors (mass and centre of mass are kept)")
    return meshes


def _without_rep199_flange(model: RobotModel, notes: list[str]) -> RobotModel:
    """Drop the vendor's ``flange`` (kept as ``urdf_flange``) where it is our REP 199 ``flange``
    (to 1e-12), which the model generates itself; it stays a fixed frame where it differs."""
    ours = transform_ros_flange_to_dh_flange(model)
    kept = []
    for frame in model.frames:
        if (frame.name == "urdf_flange" and frame.parent == DH_FLANGE_FRAME
                and float(np.abs(frame.transform_frame_to_parent - ours).max()) < 1e-12):
            notes[:] = [note for note in notes if "'urdf_flange'" not in note]
            notes.append("flange: the URDF's flange is REP 199's (x out of the flange), so our "
                         "flange means the same")
            continue
        kept.append(frame)
    return model if len(kept) == len(model.frames) else model.with_frames(tuple(kept))


def _parse(path: Path) -> Any:
    import yourdfpy

    with path.open("rb") as file:
        data = file.read(MAX_URDF_BYTES + 1)
    if len(data) > MAX_URDF_BYTES:
        raise UrdfImportError(f"{path}: larger than {MAX_URDF_BYTES} bytes; not a URDF")
    import io
    import xml.etree.ElementTree as ElementTree

    try:  # well-formed first: yourdfpy would otherwise recover from broken XML and go on
        ElementTree.fromstring(data)
    except ElementTree.ParseError as error:
        raise UrdfImportError(f"{path}: not a readable URDF (XML: {error})") from None
    try:
        urdf = yourdfpy.URDF.load(io.BytesIO(data), build_scene_graph=False, load_meshes=False,
                                  load_collision_meshes=False)
    except Exception as error:  # yourdfpy raises lxml, ValueError, KeyError...: one line
        raise UrdfImportError(f"{path}: not a readable URDF ({type(error).__name__}: "
                              f"{str(error).splitlines()[0] if str(error) else ''})") from None
    return urdf.robot


def _root_link(robot: Any, by_child: dict[str, Any]) -> str:
    roots = [link.name for link in robot.links if link.name not in by_child]
    if len(roots) != 1:
        raise UrdfImportError(f"the URDF has {len(roots)} root links ({', '.join(roots)}): "
                              "pass --base LINK")
    return roots[0]


def _children(robot: Any) -> dict[str, list[Any]]:
    children: dict[str, list[Any]] = {}
    for joint in robot.joints:
        children.setdefault(joint.parent, []).append(joint)
    return children


def _default_tip(robot: Any, base: str, source: str | Path) -> str:
    """The child of the sixth revolute joint below ``base``, when exactly one chain has one."""
    children, found = _children(robot), []
    stack = [(base, 0)]
    while stack:
        link, count = stack.pop()
        for joint in children.get(link, []):
            below = count + (joint.type in _MOVABLE)
            if below == JOINT_COUNT and joint.type in _MOVABLE:
                found.append(joint.child)
            elif below < JOINT_COUNT:
                stack.append((joint.child, below))
    if len(found) != 1:
        what = ", ".join(found) if found else "none"
        raise UrdfImportError(f"{source}: {len(found)} chains of six revolute joints below "
                              f"{base!r} (tips: {what}); pass --base and --tip")
    return found[0]


def _path(by_child: dict[str, Any], base: str, tip: str, source: str | Path) -> list[_ChainJoint]:
    path: list[_ChainJoint] = []
    link = tip
    while link != base:
        if link not in by_child:
            raise UrdfImportError(f"{source}: link {tip!r} is not below {base!r}")
        joint = by_child[link]
        if joint.type not in (*_MOVABLE, "fixed"):
            raise UrdfImportError(f"{source}: joint {joint.name!r} is {joint.type}; only "
                                  "revolute, continuous and fixed joints make a 6R chain")
        if getattr(joint, "mimic", None) is not None:
            raise UrdfImportError(f"{source}: joint {joint.name!r} mimics another joint")
        path.append(_chain_joint(joint))
        link = joint.parent
    path.reverse()
    count = sum(joint.kind in _MOVABLE for joint in path)
    if count != JOINT_COUNT:
        raise UrdfImportError(f"{source}: {count} revolute joints from {base!r} to {tip!r}, "
                              f"expected {JOINT_COUNT}")
    return path


def _chain_joint(joint: Any) -> _ChainJoint:
    origin = np.eye(4) if joint.origin is None else np.asarray(joint.origin, float)
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
    norm = float(np.linalg.norm(axis))
    if joint.type in _MOVABLE and not norm > 0:
        raise UrdfImportError(f"joint {joint.name!r} has a zero axis")
    return _ChainJoint(joint.name, joint.type, joint.parent, joint.child, origin,
                       axis / (norm or 1.0), joint.limit)


def _link_transforms(robot: Any, base: str) -> dict[str, NDArray[np.float64]]:
    """Pose (4x4, base link coordinates) of every link below ``base`` at q = 0."""
    children = _children(robot)
    transforms = {base: np.eye(4)}
    stack = [base]
    while stack:
        link = stack.pop()
        for joint in children.get(link, []):
            transforms[joint.child] = transforms[link] @ _chain_joint(joint).origin
            stack.append(joint.child)
    return transforms


def _is_below(by_child: dict[str, Any], link: str, ancestor: str) -> bool:
    """True when ``link`` hangs off ``ancestor`` through fixed joints only."""
    while link in by_child and link != ancestor:
        joint = by_child[link]
        if joint.type != "fixed":
            return False
        link = joint.parent
    return link == ancestor


def _axis_line(
    transform_parent: NDArray[np.float64], joint: _ChainJoint
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(point, unit direction) of a joint axis in base coordinates at q = 0."""
    frame = transform_parent @ joint.origin
    direction = frame[:3, :3] @ joint.axis
    return frame[:3, 3].copy(), direction / np.linalg.norm(direction)


def _projected_x(frame: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
    """``frame``'s x axis projected onto the plane normal to ``z`` (its y where x is along z)."""
    for column in (0, 1):
        x = frame[:3, column] - (frame[:3, column] @ z) * z
        if np.linalg.norm(x) > 1e-6:
            return x / np.linalg.norm(x)
    raise AssertionError("a rotation matrix has two columns along one axis")  # pragma: no cover


def _frame_zero(point: NDArray[np.float64], z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Frame 0: z along axis 1, origin nearest the base origin, x from the base link's x."""
    frame = np.eye(4)
    x = _projected_x(np.eye(4), z)
    frame[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    frame[:3, 3] = point - (point @ z) * z
    return frame


def _row_to_axis(
    frame: NDArray[np.float64],
    point: NDArray[np.float64],
    direction: NDArray[np.float64],
    parallel_tolerance: float,
) -> tuple[float, float, float, float, float]:
    """(theta, d, a, alpha, beta) of the DH row from ``frame`` (z on axis i) to axis i+1."""
    p = frame[:3, :3].T @ (point - frame[:3, 3])
    u = frame[:3, :3].T @ direction
    sine = math.hypot(u[0], u[1])
    if sine >= parallel_tolerance:
        # feet of the common normal: (0, 0, t1) on the z axis, p + t2 u on axis i+1
        t2 = -(p[0] * u[0] + p[1] * u[1]) / sine**2
        foot = p + t2 * u
        normal = np.array([foot[0], foot[1], 0.0])
        length = float(np.linalg.norm(normal))
        x = normal / length if length > 1e-12 else np.array([-u[1], u[0], 0.0]) / sine
        theta = math.atan2(x[1], x[0])
        alpha = math.atan2(float(np.cross([0.0, 0.0, 1.0], u) @ x), float(u[2]))
        return theta, float(foot[2]), length if length > 1e-12 else 0.0, alpha, 0.0
    meet = p - p[2] / u[2] * u  # where axis i+1 crosses the plane z = 0
    length = math.hypot(meet[0], meet[1])
    theta = math.atan2(meet[1], meet[0]) if length > 1e-12 else 0.0
    c, s = math.cos(theta), math.sin(theta)
    ux, uy, uz = c * u[0] + s * u[1], -s * u[0] + c * u[1], float(u[2])
    beta = 0.0 if sine < 1e-12 else math.atan2(ux, math.hypot(uy, uz))
    return theta, 0.0, length if length > 1e-12 else 0.0, math.atan2(-uy, uz), beta


def _row_to_flange(
    frame: NDArray[np.float64], target: NDArray[np.float64], exact: bool
) -> tuple[float, float, float, float, float]:
    """(theta, d, 0, alpha, 0): frame 5 to the flange ``target`` (z on axis 6 when ``exact``)."""
    z = frame[:3, 2]
    local = frame[:3, :3].T @ (target[:3, 3] - frame[:3, 3])
    x_target = target[:3, 0] if exact else _projected_x(target, z)
    x = frame[:3, :3].T @ x_target
    alpha = 0.0
    if exact and float(target[:3, 2] @ z) < 0:
        alpha = math.pi
    return math.atan2(x[1], x[0]), float(local[2]), 0.0, alpha, 0.0


def _dh_rows(
    axes: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
    tip: NDArray[np.float64],
    tool0: NDArray[np.float64] | None,
    parallel_tolerance: float,
    notes: list[str],
) -> tuple[list[tuple[float, float, float, float, float]], list[NDArray[np.float64]]]:
    """The six DH rows and the frames 0..6 they build (base coordinates, q = 0)."""
    frames = [_frame_zero(*axes[0])]
    rows = []
    for i in range(1, JOINT_COUNT):
        row = _row_to_axis(frames[-1], *axes[i], parallel_tolerance)
        if row[4]:
            notes.append(f"axes {i} and {i + 1} are nearly parallel: Hayati beta_{i} = "
                         f"{row[4]:.6g} rad instead of a long common normal")
        rows.append(row)
        frames.append(frames[-1] @ dh_transform(*row[:4], beta=row[4] or None))
    z6 = frames[-1][:3, 2]
    exact = tool0 is not None and abs(float(tool0[:3, 2] @ z6)) > 1 - 1e-12 and float(
        np.linalg.norm(np.cross(tool0[:3, 3] - frames[-1][:3, 3], z6))) < 1e-9
    if exact:
        notes.append("dh_flange (DH frame 6): the URDF's tool0 (its z lies on axis 6), so tool0 "
                     "means the same")
    else:
        notes.append("dh_flange (DH frame 6): on axis 6 at the tip link's origin, x from the tip "
                     "link's x"
                     + ("" if tool0 is None else "; the URDF's tool0 is not on axis 6 and is "
                        "kept as the fixed frame urdf_tool0"))
    rows.append(_row_to_flange(frames[-1], tool0 if exact and tool0 is not None else tip, exact))
    frames.append(frames[-1] @ dh_transform(*rows[-1][:4]))
    return rows, frames


def _body(by_child: dict[str, Any], robot: Any, start: str) -> list[str]:
    """``start`` and every link fixed to it (the rigid body a joint moves)."""
    children, body, stack = _children(robot), [], [start]
    while stack:
        link = stack.pop()
        body.append(link)
        stack += [j.child for j in children.get(link, []) if j.type == "fixed"]
    return body


def _lumped_inertial(
    body: list[str], links: dict[str, Any], transforms: dict[str, NDArray[np.float64]],
    frame: NDArray[np.float64],
) -> Inertial | None:
    """Total mass (kg) and centre of mass (m, in ``frame``) of the links of ``body``."""
    mass, moment = 0.0, np.zeros(3)
    for name in body:
        inertial = getattr(links[name], "inertial", None)
        if inertial is None or not inertial.mass:
            continue
        origin = np.eye(4) if inertial.origin is None else np.asarray(inertial.origin, float)
        mass += float(inertial.mass)
        moment += float(inertial.mass) * (transforms[name] @ origin)[:3, 3]
    if mass <= 0:
        return None
    com = frame[:3, :3].T @ (moment / mass - frame[:3, 3])
    return Inertial(mass, (float(com[0]), float(com[1]), float(com[2])))


def _joints(
    movable: list[_ChainJoint],
    rows: list[tuple[float, float, float, float, float]],
    frames: list[NDArray[np.float64]],
    robot: Any,
    links: dict[str, Any],
    by_child: dict[str, Any],
    transforms: dict[str, NDArray[np.float64]],
    notes: list[str],
) -> list[DHJoint]:
    joints = []
    for i, (joint, (theta, d, a, alpha, beta)) in enumerate(zip(movable, rows, strict=True)):
        lower, upper, velocity = _limits(joint, notes)
        body = _body(by_child, robot, joint.child)
        joints.append(DHJoint(
            name=_identifier(joint.name, GENERATED_NAMES),
            theta_offset=_wrap(theta), d=_snap(d), a=_snap(a), alpha=_wrap(alpha), lower=lower,
            upper=upper, velocity=velocity, beta=beta, effort=_effort(joint),
            inertial=_lumped_inertial(body, links, transforms, frames[i + 1]),
        ))
    return joints


def _effort(joint: _ChainJoint) -> float:
    """The URDF's ``<limit effort>`` (N m; 0 when absent, negative or not finite)."""
    effort = float(getattr(joint.limit, "effort", 0.0) or 0.0)
    return effort if np.isfinite(effort) and effort > 0.0 else 0.0


def _limits(joint: _ChainJoint, notes: list[str]) -> tuple[float, float, float]:
    limit = joint.limit
    velocity = float(getattr(limit, "velocity", 0.0) or 0.0)
    if not velocity > 0:
        notes.append(f"joint {joint.name}: no velocity limit in the URDF, {DEFAULT_VELOCITY} "
                     "rad/s assumed")
        velocity = DEFAULT_VELOCITY
    if joint.kind == "continuous" or limit is None or limit.lower is None:
        notes.append(f"joint {joint.name}: continuous, given limits +-{CONTINUOUS_LIMIT:.6g} rad")
        return -CONTINUOUS_LIMIT, CONTINUOUS_LIMIT, velocity
    lower, upper = float(limit.lower), float(limit.upper)
    if lower < -CONTINUOUS_LIMIT or upper > CONTINUOUS_LIMIT:
        notes.append(f"joint {joint.name}: limits {lower:.6g}..{upper:.6g} rad clipped to "
                     f"+-{CONTINUOUS_LIMIT:.6g} rad (a model file holds at most one turn each way)")
        lower, upper = max(lower, -CONTINUOUS_LIMIT), min(upper, CONTINUOUS_LIMIT)
    return lower, upper, velocity


def _flange_frames(
    robot: Any,
    by_child: dict[str, Any],
    last_link: str,
    transforms: dict[str, NDArray[np.float64]],
    flange: NDArray[np.float64],
    joint_names: set[str],
    notes: list[str],
) -> list[FixedFrame]:
    """Every link fixed to the last moving link, as a fixed frame of ``dh_flange`` (DH frame 6)."""
    taken = set(GENERATED_NAMES) | joint_names
    frames = []
    inverse = np.linalg.inv(flange)
    for link in _body(by_child, robot, last_link):
        transform = inverse @ transforms[link]
        deviation = float(np.abs(transform - np.eye(4)).max())
        if link == "tool0" and deviation < 1e-14:
            continue  # the flange itself
        if link == "tool0" and deviation < 1e-6:
            notes.append(f"the URDF's tool0 is off axis 6 by {deviation:.1e} (rounded angles in "
                         "the file): dh_flange takes its x; it stays exact as urdf_tool0")
        name = _identifier(link, taken)
        if name != link:
            notes.append(f"link {link!r} is the fixed frame {name!r} (its name is taken)")
        taken |= {name, f"{name}_joint"}
        transform[np.abs(transform) < 1e-15] = 0.0
        frames.append(FixedFrame(name, DH_FLANGE_FRAME, transform))
    return frames


def _note_dropped(
    robot: Any, by_child: dict[str, Any], path: list[_ChainJoint], movable: list[_ChainJoint],
    base: str, transforms: dict[str, NDArray[np.float64]], notes: list[str],
) -> None:
    """Notes for every link the model cannot hold (fixed to the base or to links 1..5, or
    above the base) and for what no model file holds."""
    chain_links = {base} | {joint.child for joint in path}
    for start in [base] + [joint.child for joint in movable[:-1]]:
        for link in _body(by_child, robot, start):
            if link not in chain_links:
                notes.append(f"link {link!r} (fixed to {start!r}) is not imported: the model's "
                             "fixed frames hang off dh_flange, DH frame 6")
    above = [link.name for link in robot.links if link.name not in transforms]
    if above:
        notes.append(f"links above or beside the base are not imported: {', '.join(above)}")
    notes.append("not imported: visual and collision meshes, inertia tensors "
                 "(mass and centre of mass are kept)")


def _identifier(name: str, taken: set[str] | frozenset[str] = frozenset()) -> str:
    """``name`` as a model-file identifier, prefixed ``urdf_`` when the model generates it."""
    text = _NOT_AN_IDENTIFIER.sub("_", name) or "unnamed"
    if text[0].isdigit():
        text = f"_{text}"
    while text in taken or f"{text}_joint" in taken:
        text = f"urdf_{text}"
    return text


def _snap(value: float) -> float:
    """0 for rounding residue (below 1e-15 m or rad): no ``6e-17`` in the model file."""
    return 0.0 if abs(value) < 1e-15 else value


def _wrap(angle: float) -> float:
    """``angle`` in [-pi, pi], rounding residue snapped to 0 (FK is unchanged)."""
    return _snap(math.remainder(angle, 2 * math.pi))
