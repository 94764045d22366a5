"""Standard-DH model to URDF text.

Chain (``A_i`` is eq. 4.1 evaluated at ``theta = theta_offset_i``)::

    world --base_joint(T_base_to_world)--> base_link
          --joint_1(origin I,      axis z)--> link_1
          --joint_i(origin A_{i-1}, axis z)--> link_i          (i = 2..6)
          --dh_flange_joint(origin A_6)--> dh_flange (DH frame 6) --fixed--> tool / marker frames
    base_link --fixed--> base;  dh_flange --fixed--> flange --fixed--> tool0   (REP 199)

``flange`` and ``tool0`` are ROS-Industrial's (REP 199): ``tool0`` z out of the flange
(``dh_flange`` itself, or turned half a revolution about x), ``flange`` x out of the flange and
``tool0 = flange * rpy(pi/2, 0, pi/2)``, so code ported from a ROS-Industrial description finds
both where it expects them.

Because ``Rz(q) Rz(theta_offset) = Rz(theta_offset) Rz(q)``, moving each
offset into the next joint's origin gives exactly eq. 4.2; the origin of
``A_i`` is ``xyz = (a cos th, a sin th, d)``, ``rpy = (alpha, 0, th)``. A nonzero
Hayati ``beta_i`` is folded into the same origin (``A_i`` times ``Ry(beta_i)``,
written through its roll-pitch-yaw angles).
Numbers are written with ``repr`` so the text carries full double precision.

Geometry: a link with mesh references (:mod:`.mesh_references`, kept from a vendor URDF) gets those
``<mesh>`` elements in place of its cylinders, role by role (``meshes=False`` leaves them out).
Otherwise each link carries the same cylinders (:func:`link_cylinders`) as ``<visual>`` and as
``<collision>``: a joint housing and a tube per nonzero ``d`` / ``a``; ``base_link`` a base disc,
``dh_flange`` a flange disc. Marker and tool frames get a visual sphere only (no collision).

Inertials: link i carries ``<inertial>`` when joint i has one, with the centre of mass
moved from DH frame i into the URDF link frame (``A_i com``) and the payload goes on the
``dh_flange`` link (Pinocchio lumps it into joint 6's body). The model carries no inertia tensor
(static gravity does not depend on it), so the URDF's is an ESTIMATE from the link geometry: a
uniform solid cylinder of the link's mass shaped like its longest primitive (the tube, or the
housing for a link without one), about the centre of mass (:func:`cylinder_inertia`). The
payload, whose shape is unknown, gets a solid sphere of radius :data:`INERTIA_SPHERE_RADIUS`
(``2/5 m r^2``). Joint ``effort`` is the model's torque limit (N m; 0 when unknown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .dh_kinematics import (
    TRANSFORM_ROS_FLANGE_TO_TOOL0,
    dh_transform,
    transform_ros_flange_to_dh_flange,
    transform_tool0_to_flange,  # noqa: F401  (importable from here, as before)
)
from .mesh_references import MeshReference
from .robot_model import (
    DH_FLANGE_FRAME,
    ROS_BASE_FRAME,
    ROS_FLANGE_FRAME,
    ROS_TOOL_FRAME,
    DHJoint,
    Inertial,
    RobotModel,
)
from .transforms import invert_transform, rotation_from_rpy, rpy_from_rotation

GENERATOR = "powerball_pin.model.urdf"
INERTIA_SPHERE_RADIUS = 0.05
"""Radius (m) of the solid sphere whose inertia tensor the URDF gives the payload (placeholder, see
above)."""


_XML_ATTRIBUTE_ESCAPES = {
    "&": "&amp;",
    "<": "&lt;",
    ">": "&gt;",
    '"': "&quot;",
    "\n": "&#10;",
    "\r": "&#13;",
    "\t": "&#9;",
}


def _quoted_attribute(text: str) -> str:
    """``text`` as a double-quoted XML attribute value (``xml.sax.saxutils.quoteattr`` would load
    urllib)."""
    return '"' + "".join(_XML_ATTRIBUTE_ESCAPES.get(c, c) for c in text) + '"'


def xml_comment_text(text: object, limit: int = 200) -> str:
    """``str(text)`` safe inside an XML comment: one line, no ``--`` and no trailing ``-``.

    XML forbids ``--`` inside a comment, so a model name ``a--b`` made the URDF and MJCF not
    well-formed, and ``-->`` ended the comment early and let the name inject markup (a DOCTYPE
    with entity declarations before ``<robot>``). Every run of hyphens is cut to one, control
    characters become spaces, and the text is cut to ``limit`` characters.

    Args:
        text: any object (a model name read from a file).
        limit: the longest result, characters.

    Returns:
        The comment-safe text.
    """
    line = "".join(char if char.isprintable() else " " for char in str(text))
    while "--" in line:
        line = line.replace("--", "-")
    line = line if len(line) <= limit else line[: limit - 3] + "..."
    return line.rstrip("-")


def _num(value: float) -> str:
    value = float(value)
    if value == 0.0:
        return "0.0"
    return repr(value)


def _triple(values) -> str:
    return " ".join(_num(v) for v in values)


def _origin(xyz, rpy) -> str:
    return f'<origin xyz="{_triple(xyz)}" rpy="{_triple(rpy)}"/>'


def _origin_of_transform(transform: np.ndarray) -> str:
    return _origin(transform[:3, 3], rpy_from_rotation(transform[:3, :3]))


def dh_origin(theta_offset: float, d: float, a: float, alpha: float) -> tuple[tuple, tuple]:
    """URDF origin of ``Rz(theta_offset) Tz(d) Tx(a) Rx(alpha)``.

    Args:
        theta_offset: rad.
        d: m.
        a: m.
        alpha: rad.

    Returns:
        ``(xyz, rpy)``: ``(a cos theta, a sin theta, d)`` m and ``(alpha, 0, theta)`` rad.
    """
    return (
        (a * math.cos(theta_offset), a * math.sin(theta_offset), d),
        (alpha, 0.0, theta_offset),
    )


def joint_origin(joint: DHJoint) -> str:
    """URDF ``<origin>`` of joint i's constant transform ``A_i`` (with beta when nonzero).

    Args:
        joint: the joint.

    Returns:
        The ``<origin xyz=... rpy=.../>`` element text.
    """
    if joint.beta == 0.0:
        return _origin(*dh_origin(*joint.dh()))
    return _origin_of_transform(dh_transform(*joint.dh(), joint.beta))


@dataclass(frozen=True)
class Cylinder:
    """A solid cylinder in a link's frame: ``radius`` and ``length`` (m), centre ``xyz`` (m), axis
    the z axis of ``Rz(yaw) Ry(pitch) Rx(roll)`` with ``rpy`` (rad), and its material name."""

    radius: float
    length: float
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    material: str


def link_cylinders(theta_offset: float, d: float, a: float, radius: float,
                   material: str) -> list[Cylinder]:
    """The primitives of a link (visual and collision geometry alike).

    A joint housing about z at the link origin (radius ``1.25 r``, length ``2.5 r``), then a tube
    of radius ``r`` along z for ``d`` and one along ``x'`` (``Rz(theta_offset)`` x) for ``a``.

    Args:
        theta_offset: the joint's DH offset, rad.
        d: m.
        a: m.
        radius: the tube radius ``r``, m.
        material: the tubes' material name.

    Returns:
        The housing first, then the tubes whose length exceeds 1 nm.
    """
    shapes = [Cylinder(1.25 * radius, 2.5 * radius, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                       "joint_housing")]
    if abs(d) > 1e-9:
        shapes.append(Cylinder(radius, abs(d), (0.0, 0.0, d / 2), (0.0, 0.0, 0.0), material))
    if abs(a) > 1e-9:
        c, s = math.cos(theta_offset), math.sin(theta_offset)
        rpy = (0.0, math.pi / 2 if a > 0 else -math.pi / 2, theta_offset)
        shapes.append(Cylinder(radius, abs(a), (a * c / 2, a * s / 2, d), rpy, material))
    return shapes


def cylinder_inertia(mass: float, cylinder: Cylinder) -> NDArray[np.float64]:
    """Inertia tensor (kg m^2) of a uniform solid cylinder of ``mass``, in the link frame.

    About its own axis ``m r^2 / 2``, about a diameter ``m (3 r^2 + L^2) / 12``; rotated into the
    link frame, ``I = R diag(I_t, I_t, I_a) R^T`` with ``R`` the cylinder's orientation.

    Args:
        mass: kg.
        cylinder: the shape (its orientation; its centre plays no part).

    Returns:
        The symmetric 3x3 tensor about the centre of mass.
    """
    r, length = cylinder.radius, cylinder.length
    axial = 0.5 * mass * r * r
    transverse = mass * (3.0 * r * r + length * length) / 12.0
    rotation = rotation_from_rpy(cylinder.rpy)
    tensor = rotation @ np.diag([transverse, transverse, axial]) @ rotation.T
    tensor[np.abs(tensor) < 1e-12 * transverse] = 0.0  # rounding of the rotation, not inertia
    return tensor


def _inertial(inertial: Inertial | None, tensor: NDArray[np.float64],
              transform_frame_to_link: np.ndarray | None = None) -> str:
    """``<inertial>`` of a body whose com is given in a frame ``transform_frame_to_link`` of the
    link, with the inertia ``tensor`` (kg m^2, link axes, about the com)."""
    if inertial is None or inertial.mass == 0.0:
        return ""
    com = np.asarray(inertial.com, dtype=float)
    if transform_frame_to_link is not None:
        com = transform_frame_to_link[:3, :3] @ com + transform_frame_to_link[:3, 3]
    entries = " ".join(
        f'{name}="{_num(tensor[i, j])}"'
        for name, i, j in (("ixx", 0, 0), ("ixy", 0, 1), ("ixz", 0, 2), ("iyy", 1, 1),
                           ("iyz", 1, 2), ("izz", 2, 2))
    )
    return (
        f'    <inertial>{_origin(com, (0, 0, 0))}<mass value="{_num(inertial.mass)}"/>'
        f"<inertia {entries}/></inertial>\n"
    )


def _link_inertia(mass: float, shapes: list[Cylinder]) -> NDArray[np.float64]:
    """The estimate for a link: a solid cylinder shaped like its longest primitive."""
    return cylinder_inertia(mass, max(shapes, key=lambda shape: shape.length))


def _sphere_inertia(mass: float) -> NDArray[np.float64]:
    return np.eye(3) * 0.4 * mass * INERTIA_SPHERE_RADIUS**2


def _cylinder(name_material: str, radius: float, length: float, xyz, rpy) -> str:
    return (
        f"    <visual>{_origin(xyz, rpy)}<geometry><cylinder radius=\"{_num(radius)}\" "
        f"length=\"{_num(length)}\"/></geometry><material name=\"{name_material}\"/></visual>\n"
    )


def _shape_elements(shapes: list[Cylinder], meshes: list[MeshReference] | None = None) -> str:
    """``<visual>`` then ``<collision>`` of each primitive; a role with mesh references gets the
    meshes instead of the primitives."""
    meshes = meshes or []
    visuals = [mesh for mesh in meshes if mesh.role == "visual"]
    collisions = [mesh for mesh in meshes if mesh.role == "collision"]
    text = "".join(_mesh_element(mesh, shapes[0].material if shapes else "link_grey")
                   for mesh in visuals)
    for shape in shapes if not visuals else []:
        text += _cylinder(shape.material, shape.radius, shape.length, shape.xyz, shape.rpy)
    text += "".join(_mesh_element(mesh, "") for mesh in collisions)
    for shape in shapes if not collisions else []:
        text += (
            f"    <collision>{_origin(shape.xyz, shape.rpy)}<geometry><cylinder "
            f'radius="{_num(shape.radius)}" length="{_num(shape.length)}"/></geometry>'
            "</collision>\n"
        )
    return text


def _mesh_element(mesh: MeshReference, material: str) -> str:
    """A ``<visual>`` (with ``material``) or ``<collision>`` (``material`` empty) of a mesh file."""
    tag = "visual" if mesh.role == "visual" else "collision"
    colour = f'<material name="{material}"/>' if tag == "visual" else ""
    return (
        f"    <{tag}>{_origin_of_transform(mesh.transform_mesh_to_link)}<geometry><mesh "
        f"filename={_quoted_attribute(mesh.filename)} scale=\"{_triple(mesh.scale)}\"/>"
        f"</geometry>{colour}</{tag}>\n"
    )


def _sphere(name_material: str, radius: float, xyz) -> str:
    return (
        f"    <visual>{_origin(xyz, (0, 0, 0))}<geometry><sphere radius=\"{_num(radius)}\"/>"
        f"</geometry><material name=\"{name_material}\"/></visual>\n"
    )


def visual_scale(model: RobotModel) -> float:
    """Characteristic length of the arm for sizing the visuals.

    Args:
        model: the robot.

    Returns:
        The sum of ``|a| + |d|`` over the joints, at least 0.1, m.
    """
    table = model.dh_table()
    return max(0.1, float(np.sum(np.abs(table[:, 1]) + np.abs(table[:, 2]))))


def urdf_from_model(model: RobotModel, meshes: bool = True) -> str:
    """URDF text of ``model``, the chain of the module docstring (eq. 4.1 / 4.2 as fixed origins).

    Deterministic: the same model gives the same bytes; numbers carry full double precision.

    Args:
        model: the robot (DH table, Hayati betas, base, fixed frames, limits, inertials).
        meshes: write the model's mesh references in place of the cylinders of their links and
            roles; False for consumers that would open the files (Pinocchio geometry, MuJoCo).

    Returns:
        The URDF document as text (metres, radians), loadable by Pinocchio and yourdfpy.
    """
    table = model.dh_table()
    radius = 0.045 * visual_scale(model)
    by_link: dict[str, list[MeshReference]] = {}
    for mesh in model.meshes if meshes else ():
        by_link.setdefault(mesh.link, []).append(mesh)
    lines = [
        '<?xml version="1.0"?>',
        f"<!-- Generated by {GENERATOR} from the DH model {xml_comment_text(model.name)}; do not "
        "edit. -->",
        f"<robot name={_quoted_attribute(model.name)}>",
        '  <material name="link_orange"><color rgba="0.93 0.55 0.14 1.0"/></material>',
        '  <material name="link_grey"><color rgba="0.55 0.57 0.6 1.0"/></material>',
        '  <material name="joint_housing"><color rgba="0.2 0.22 0.25 1.0"/></material>',
        '  <material name="frame_marker"><color rgba="0.1 0.7 0.3 1.0"/></material>',
        '  <link name="world"/>',
        '  <link name="base_link">',
        _shape_elements(
            [Cylinder(1.6 * radius, 0.6 * radius, (0, 0, 0.3 * radius), (0, 0, 0), "link_grey")],
            by_link.get("base_link"),
        ).rstrip("\n"),
        "  </link>",
        '  <joint name="base_joint" type="fixed"><parent link="world"/><child link="base_link"/>'
        f"{_origin_of_transform(model.transform_base_to_world)}</joint>",
    ]
    parent = "base_link"
    for i, joint in enumerate(model.joints):
        link = f"link_{i + 1}"
        material = "link_orange" if i % 2 == 0 else "link_grey"
        lines.append(f'  <link name="{link}">')
        shapes = link_cylinders(table[i, 0], table[i, 1], table[i, 2], radius, material)
        lines.append(_shape_elements(shapes, by_link.get(link)).rstrip("\n"))
        mass = 0.0 if joint.inertial is None else joint.inertial.mass
        inertial = _inertial(
            joint.inertial, _link_inertia(mass, shapes), dh_transform(*joint.dh(), joint.beta)
        )
        if inertial:
            lines.append(inertial.rstrip("\n"))
        lines.append("  </link>")
        if i == 0:
            origin = _origin((0, 0, 0), (0, 0, 0))
        else:
            origin = joint_origin(model.joints[i - 1])
        lines.append(
            f"  <joint name={_quoted_attribute(joint.name)} type=\"revolute\">"
            f'<parent link="{parent}"/><child '
            f'link="{link}"/>'
            f'{origin}<axis xyz="0 0 1"/>'
            f'<limit lower="{_num(joint.lower)}" upper="{_num(joint.upper)}" '
            f'velocity="{_num(joint.velocity)}" effort="{_num(joint.effort)}"/></joint>'
        )
        parent = link
    lines += [
        f'  <link name="{DH_FLANGE_FRAME}">',
        _shape_elements(
            [Cylinder(0.9 * radius, 0.2 * radius, (0, 0, -0.1 * radius), (0, 0, 0),
                      "joint_housing")],
            by_link.get(DH_FLANGE_FRAME),
        ).rstrip("\n"),
    ]
    if model.payload is not None and model.payload.mass != 0.0:
        lines.append(_inertial(model.payload, _sphere_inertia(model.payload.mass)).rstrip("\n"))
    lines += [
        "  </link>",
        f'  <joint name="{DH_FLANGE_FRAME}_joint" type="fixed"><parent link="{parent}"/><child '
        f'link="{DH_FLANGE_FRAME}"/>'
        f"{joint_origin(model.joints[-1])}</joint>",
    ]
    for frame in model.frames:
        lines += [
            f"  <link name={_quoted_attribute(frame.name)}>",
            _sphere("frame_marker", 0.2 * radius, (0, 0, 0)).rstrip("\n"),
            "  </link>",
            f"  <joint name={_quoted_attribute(frame.name + '_joint')} type=\"fixed\">"
            f"<parent link={_quoted_attribute(frame.parent)}/>"
            f"<child link={_quoted_attribute(frame.name)}/>"
            f"{_origin_of_transform(frame.transform_frame_to_parent)}</joint>",
        ]
    lines += _ros_industrial_frames(model)
    lines.append("</robot>")
    return "\n".join(lines) + "\n"


def _ros_industrial_frames(model: RobotModel) -> list[str]:
    """REP 199 / ROS-Industrial frames: ``base`` (the robot's base, z up along axis 1, x forward: DH
    frame 0, so identical to ``base_link``), ``flange`` (x out of the flange) and ``tool0`` on it
    (z out of the flange, ``rpy(pi/2, 0, pi/2)`` from ``flange`` as in ROS-Industrial's
    descriptions)."""
    return [
        f'  <link name="{ROS_BASE_FRAME}"/>',
        f'  <joint name="base_link-base_fixed_joint" type="fixed"><parent link="base_link"/>'
        f'<child link="{ROS_BASE_FRAME}"/>{_origin((0, 0, 0), (0, 0, 0))}</joint>',
        f'  <link name="{ROS_FLANGE_FRAME}"/>',
        f'  <joint name="{DH_FLANGE_FRAME}-{ROS_FLANGE_FRAME}" type="fixed"><parent '
        f'link="{DH_FLANGE_FRAME}"/><child link="{ROS_FLANGE_FRAME}"/>'
        f"{_origin_of_transform(transform_ros_flange_to_dh_flange(model))}</joint>",
        f'  <link name="{ROS_TOOL_FRAME}"/>',
        f'  <joint name="flange-tool0" type="fixed"><parent link="{ROS_FLANGE_FRAME}"/><child '
        f'link="{ROS_TOOL_FRAME}"/>'
        f"{_origin_of_transform(invert_transform(TRANSFORM_ROS_FLANGE_TO_TOOL0))}</joint>",
    ]
