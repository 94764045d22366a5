"""MuJoCo MJCF, compiled by MuJoCo's own URDF importer from our URDF.

The URDF of :func:`~powerball_pin.export.urdf_export.urdf_for_export` gets a
``<mujoco><compiler .../></mujoco>`` extension element (``fusestatic="false"`` so the
flange, marker and camera links survive as bodies; ``discardvisual="false"`` so the
visual primitives survive as non-colliding geoms; ``boundmass``/``boundinertia`` because
MuJoCo refuses massless moving bodies and links without inertial data have none).
Link inertials (mass, centre of mass) and the payload come through the URDF's ``<inertial>``
elements (with its solid-cylinder inertia estimates); ``inertiafromgeom="false"`` so no geom adds
mass, and the mass bounds are set only when a moving link has no mass, so for a model with
inertials MuJoCo's gravity (``qfrc_bias`` at rest) is Pinocchio's ``computeGeneralizedGravity``
(tests: 1e-9 N m). Each joint gets a ``<position>`` actuator (ctrlrange = the joint limits, rad;
forcerange = +-effort, N m, when known; ``kp`` from :func:`position_gain`, critically damped), the
``base`` and ``tool0`` bodies get sites, and the adjacent link pairs and those whose collision
cylinders touch in every pose get a ``<contact><exclude>``; the integrator is ``implicitfast``.
Joint compliance does not (an MJCF
joint ``stiffness`` is a spring towards a reference angle, not the same model) and is noted. MuJoCo
compiles it (``MjModel.from_xml_string``) and writes it back (``mj_saveLastXML``). That writer
prints numbers with 6 significant digits, which would cost ~1e-7 m; so the body ``pos``/``quat`` and
joint ``pos``/``axis``/``range`` are then restored to full double precision from the compiled
``MjModel`` and the result is reloaded and compared. Each fixed frame body gets a ``site`` of the
same name at its origin.

``mujoco`` is imported lazily: the rest of the package works without it.
"""

from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..atomic_output import write_text_atomic
from ..errors import ExportError
from ..model.robot_model import (
    DH_FLANGE_FRAME,
    ROS_BASE_FRAME,
    ROS_FLANGE_FRAME,
    ROS_TOOL_FRAME,
    RobotModel,
)
from ..model.urdf import xml_comment_text
from .urdf_export import CameraFrame, urdf_for_export

BOUND_MASS = 1e-3
"""Placeholder mass (kg) MuJoCo gives each body: the model is kinematic only."""
BOUND_INERTIA = 1e-6
"""Placeholder rotational inertia (kg m^2)."""
FULL_EFFORT_ERROR = 0.1
"""Position error (rad) at which a position actuator gives the joint's full effort."""
DEFAULT_GAIN = 100.0
"""Position actuator stiffness (N m/rad) of a joint whose effort is unknown."""
EXCLUDE_SAMPLES = 1000
"""Random configurations on which the always-touching link pairs are found."""


@dataclass(frozen=True)
class MjcfExport:
    """The MJCF text and what the format could not carry (one line each)."""

    xml: str
    notes: tuple[str, ...]


def _mujoco():
    try:
        import mujoco
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ExportError(
            "MJCF export needs the optional 'mjcf' extra: pip install 'powerball-pin[mjcf]' "
            "(it installs mujoco)"
        ) from error
    return mujoco


def _num(value: float) -> str:
    value = float(value)
    return "0" if value == 0.0 else repr(value)


def _vector(values) -> str:
    return " ".join(_num(v) for v in values)


def mujoco_extension(bounds: bool = True) -> str:
    """The ``<mujoco>`` element inserted into the URDF for MuJoCo's URDF compiler.

    Args:
        bounds: give every body at least :data:`BOUND_MASS` kg and :data:`BOUND_INERTIA` kg m^2
            (needed when a moving link has no mass; it then adds placeholder masses to gravity).

    Returns:
        The element (angles in radians, static bodies kept, visuals kept, inertia never inferred
        from the geoms' volume, the bounds when asked), one line.
    """
    bound = (f' boundmass="{_num(BOUND_MASS)}" boundinertia="{_num(BOUND_INERTIA)}"'
             if bounds else "")
    return (
        '  <mujoco><compiler angle="radian" fusestatic="false" discardvisual="false" '
        f'strippath="false" inertiafromgeom="false"{bound}/></mujoco>\n'
    )


def _compile(xml: str):
    mujoco = _mujoco()
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as error:
        raise ExportError(f"MuJoCo could not compile the model: {error}") from None


def mjcf_from_model(
    model: RobotModel, include_frames: bool = True, camera: CameraFrame | None = None
) -> MjcfExport:
    """MJCF of ``model`` compiled by MuJoCo from the URDF (joint limits carried over; see the module
    docstring).

    Args:
        model: the robot.
        include_frames: add the model's fixed frames (tools, markers) as links.
        camera: an extra camera (tracker) link, or None.

    Returns:
        The MJCF text (numbers at full double precision, a site per fixed frame) and the notes of
        what MJCF cannot carry (velocity limits, placeholder inertias, compliances).

    Raises:
        ExportError: ``mujoco`` is not installed, or the written text would not compile to the
            same kinematics.
    """
    mujoco = _mujoco()
    urdf = urdf_for_export(model, include_frames, camera, meshes=False)
    closing = urdf.rindex("</robot>")
    bounds = not all(j.inertial is not None and j.inertial.mass > 0 for j in model.joints)
    compiled = _compile(urdf[:closing] + mujoco_extension(bounds) + urdf[closing:])
    with tempfile.TemporaryDirectory() as directory:
        path = Path(directory) / "model.xml"
        mujoco.mj_saveLastXML(str(path), compiled)
        root = ET.fromstring(path.read_text())
    for element in root.iter("body"):
        body = compiled.body(element.get("name"))
        element.set("pos", _vector(compiled.body_pos[body.id]))
        element.set("quat", _vector(compiled.body_quat[body.id]))
        inertial = element.find("inertial")
        if inertial is not None:
            inertial.set("pos", _vector(compiled.body_ipos[body.id]))
            inertial.set("mass", _num(compiled.body_mass[body.id]))
            inertial.set("quat", _vector(compiled.body_iquat[body.id]))
            inertial.set("diaginertia", _vector(compiled.body_inertia[body.id]))
    for element in root.iter("joint"):
        joint = compiled.joint(element.get("name"))
        element.set("pos", _vector(compiled.jnt_pos[joint.id]))
        element.set("axis", _vector(compiled.jnt_axis[joint.id]))
        if compiled.jnt_limited[joint.id]:
            element.set("range", _vector(compiled.jnt_range[joint.id]))
    fixed_frames = [ROS_BASE_FRAME, DH_FLANGE_FRAME, ROS_FLANGE_FRAME, ROS_TOOL_FRAME] + (
        [f.name for f in model.frames] if include_frames else [])
    if camera is not None:
        fixed_frames.append(camera.name)
    bodies = {element.get("name"): element for element in root.iter("body")}
    for name in fixed_frames:
        site = ET.Element("site", {"name": name, "pos": "0 0 0", "size": "0.005", "group": "2"})
        children = list(bodies[name])
        bodies[name].insert(len(children), site)
    _add_actuators(root, model)
    option = root.find("option")
    if option is None:
        option = ET.Element("option")
        root.insert(1, option)
    option.set("integrator", "implicitfast")  # the stiff, light wrist's actuators stay stable
    _add_contact_excludes(root, model)
    ET.indent(root, space="  ")
    notes = _export_notes(model, bounds)
    header = (
        "<!-- Generated by powerball_pin.export.mjcf from the DH model "
        f"{xml_comment_text(model.name)} through "
        "MuJoCo "
        f"{mujoco.mj_versionString()}'s URDF compiler; numbers restored to full double precision.\n"
        + "".join(f"     Note: {xml_comment_text(note, 1000)}\n" for note in notes)
        + "-->\n"
    )
    xml = header + ET.tostring(root, encoding="unicode") + "\n"
    _check_reload(compiled, xml)
    return MjcfExport(xml, notes)


def _export_notes(model: RobotModel, bounds: bool) -> tuple[str, ...]:
    """What the MJCF does not hold or holds differently (velocity limits, mass placeholders,
    compliance), one line each, for the header and :class:`MjcfExport`."""
    velocities = ", ".join(f"{j.name} {j.velocity!r} rad/s" for j in model.joints)
    notes: tuple[str, ...] = (
        f"joint velocity limits are not representable in MJCF and were dropped ({velocities})",
    )
    if not bounds:
        notes += (
            "link masses and centres of mass are the model's (gravity as the model's); inertia "
            "tensors are the URDF's solid-cylinder estimates; bodies without mass data stay "
            "massless",
        )
    elif model.has_inertials:
        notes += (
            "link masses and centres of mass are the model's; inertia tensors are the URDF's "
            "estimates, and bodies without mass data get boundmass "
            f"{BOUND_MASS} kg (a link without mass makes MuJoCo need it; gravity then includes "
            "these placeholders)",
        )
    else:
        notes += (
            f"masses and inertias are placeholders (boundmass {BOUND_MASS} kg, boundinertia "
            f"{BOUND_INERTIA} "
            "kg m^2): the model has no dynamics (do not simulate the position actuators on it; "
            "add inertials to the model file first)",
        )
    if model.meshes:
        notes += (
            f"the model's {len(model.meshes)} mesh references are not written (MuJoCo would need "
            "the files; the MJCF keeps the cylinders)",
        )
    if any(model.compliances()):
        notes += (
            "joint compliances (rad/Nm) are not carried: an MJCF joint stiffness is a spring to a "
            "reference "
            "angle, not a deflection under load",
        )
    return notes


def position_gain(effort: float) -> float:
    """Stiffness ``kp`` (N m/rad) of a joint's position actuator: the joint's effort at
    :data:`FULL_EFFORT_ERROR` rad of error, or :data:`DEFAULT_GAIN` when the effort is unknown (0).

    Args:
        effort: the joint's torque limit, N m.

    Returns:
        ``kp``, N m/rad.
    """
    return effort / FULL_EFFORT_ERROR if effort > 0.0 else DEFAULT_GAIN


def _add_actuators(root: ET.Element, model: RobotModel) -> None:
    """One ``<position>`` actuator per joint: ctrlrange = the joint limits (rad), forcerange =
    +-effort (N m) when known, critically damped (``dampratio="1"``)."""
    actuator = root.find("actuator")
    if actuator is None:
        actuator = ET.SubElement(root, "actuator")
    for joint in model.joints:
        attributes = {"name": joint.name, "joint": joint.name,
                      "kp": _num(position_gain(joint.effort)), "dampratio": "1",
                      "ctrllimited": "true", "ctrlrange": _vector((joint.lower, joint.upper))}
        if joint.effort > 0.0:
            attributes.update(forcelimited="true",
                              forcerange=_vector((-joint.effort, joint.effort)))
        ET.SubElement(actuator, "position", attributes)


def _add_contact_excludes(root: ET.Element, model: RobotModel) -> None:
    """``<contact><exclude>`` for the adjacent link pairs and those whose cylinders touch in every
    pose (the elbow and wrist housings; :func:`~..model.collision_pairs.disabled_collision_pairs`,
    ``Adjacent`` and ``Always``); MuJoCo's own parent-child filter misses ``base_link``-``link_1``
    (a body welded to the world)."""
    from ..model.collision_pairs import disabled_collision_pairs

    always = [p for p in disabled_collision_pairs(model, EXCLUDE_SAMPLES) if p.reason != "Never"]
    if not always:
        return
    contact = root.find("contact")
    if contact is None:
        contact = ET.SubElement(root, "contact")
    for pair in always:
        ET.SubElement(contact, "exclude", {"body1": pair.link1, "body2": pair.link2})


def _check_reload(compiled, xml: str) -> None:
    """The written text must compile to the same kinematics as MuJoCo's own compile."""
    reloaded = _compile(xml)
    checks = {
        "body_pos": (compiled.body_pos, reloaded.body_pos),
        "body_quat": (compiled.body_quat, reloaded.body_quat),
        "jnt_range": (compiled.jnt_range, reloaded.jnt_range),
        "jnt_axis": (compiled.jnt_axis, reloaded.jnt_axis),
    }
    for name, (before, after) in checks.items():
        if before.shape != after.shape or not np.allclose(before, after, rtol=0.0, atol=1e-14):
            raise ExportError(f"MJCF round trip changed {name}; refusing to write a lossy model")


def write_mjcf(model: RobotModel, path: str | Path, include_frames: bool = True,
               camera: CameraFrame | None = None) -> MjcfExport:
    """Write :func:`mjcf_from_model` of ``model`` to ``path`` atomically.

    Args:
        model: the robot.
        path: the file to write.
        include_frames: add the model's fixed frames (tools, markers) as links.
        camera: an extra camera (tracker) link, or None.

    Returns:
        The export (text and notes).

    Raises:
        ExportError: as :func:`mjcf_from_model`.
        OSError: the file cannot be written.
    """
    exported = mjcf_from_model(model, include_frames, camera)
    write_text_atomic(path, exported.xml)
    return exported
