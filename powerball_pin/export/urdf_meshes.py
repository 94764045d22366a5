"""A vendor URDF's mesh visuals and collisions as references on our links (issue 29 item 1).

Each of our links (``base_link`` for the base side, ``link_i`` for the body joint i moves) is
rigid with a set of vendor links; a ``<mesh>`` of one of them keeps its file name and scale, and
its origin is moved into our link frame at the zero configuration::

    T_mesh_to_link = T_link_to_world(0)^-1 T_vendor_link_to_world(0) T_mesh_to_vendor_link

which holds at every configuration because both links move with the same joint. Primitive shapes
(box, cylinder, sphere) are counted, not kept: our URDF draws its own cylinders.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model.dh_kinematics import forward_kinematics_dh
from ..model.mesh_references import MeshReference
from ..model.robot_model import RobotModel


def link_meshes(
    links: dict[str, Any], bodies: list[tuple[str, list[str]]],
    transforms: dict[str, NDArray[np.float64]], model: RobotModel,
) -> tuple[tuple[MeshReference, ...], str]:
    """The mesh references of the vendor links rigid with each of our links.

    Args:
        links: vendor link name -> yourdfpy ``Link`` (``visuals``, ``collisions``).
        bodies: (our link, the vendor links rigid with it), base side first.
        transforms: vendor link -> (4, 4) pose at q = 0 in the model's world, m.
        model: the imported model (its link frames at q = 0).

    Returns:
        ``(references, note)``: the references in file order per link, and one line saying how
        many were kept and how many primitive shapes were not.
    """
    zero = np.zeros(model.dof)
    meshes, primitives = [], 0
    for ours, vendor_links in bodies:
        inverse = np.linalg.inv(forward_kinematics_dh(model, zero, ours))
        for name in vendor_links:
            for role, elements in (("visual", links[name].visuals),
                                   ("collision", links[name].collisions)):
                for element in elements:
                    mesh = element.geometry.mesh if element.geometry is not None else None
                    if mesh is None:
                        primitives += 1
                        continue
                    origin = np.eye(4) if element.origin is None else np.asarray(element.origin)
                    transform = inverse @ transforms[name] @ origin
                    transform[np.abs(transform) < 1e-15] = 0.0
                    scale = np.broadcast_to(
                        np.asarray(1.0 if mesh.scale is None else mesh.scale, dtype=float), (3,))
                    meshes.append(MeshReference(
                        ours, role, str(mesh.filename),
                        (float(scale[0]), float(scale[1]), float(scale[2])), transform))
    note = (f"kept {len(meshes)} visual and collision mesh references (file, scale, origin in our "
            "link frames; the files themselves are not read)"
            + (f"; not kept: {primitives} primitive shapes (box, cylinder, sphere)"
               if primitives else ""))
    return tuple(meshes), note
