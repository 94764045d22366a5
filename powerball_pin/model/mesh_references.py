"""References to mesh files a model's links are drawn or collide with (kept from a vendor URDF).

A :class:`MeshReference` names a link of the generated URDF (``base_link``, ``link_1`` ..
``link_6``, ``dh_flange``), a role (``visual`` or ``collision``), the mesh file as the vendor wrote
it (a ``package://`` URI or a path; never opened here), its per-axis scale and the pose of the mesh
in that link's frame (``T_mesh_to_link``, metres). The model file holds them under ``meshes``
(docs/model.md, "Mesh references"; read and written by :func:`.model_file_values.meshes_from_list`
and :func:`.model_file_values.meshes_to_list`); :func:`powerball_pin.model.urdf.urdf_from_model`
writes them as ``<mesh filename=... scale=...>`` in place of that link's cylinders for that role,
and leaves them out (cylinders only) where the consumer would have to open the files
(``meshes=False``: Pinocchio geometry for the views and collision pairs, MuJoCo).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MESH_ROLES = ("visual", "collision")


@dataclass(frozen=True, eq=False)
class MeshReference:
    """One ``<visual>`` or ``<collision>`` mesh of a link.

    Attributes:
        link: the generated URDF's link it is fixed to (``base_link``, ``link_i``, ``dh_flange``).
        role: ``visual`` or ``collision``.
        filename: the mesh file as the source wrote it (``package://...`` or a path).
        scale: (3,) per-axis scale (unitless; 1 1 1 is the file's own units, metres in URDF).
        transform_mesh_to_link: (4, 4) pose of the mesh in the link frame, m.
    """

    link: str
    role: str
    filename: str
    scale: tuple[float, float, float]
    transform_mesh_to_link: NDArray[np.float64]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, MeshReference):
            return NotImplemented
        return (self.link, self.role, self.filename, self.scale) == (
            other.link, other.role, other.filename, other.scale
        ) and np.array_equal(self.transform_mesh_to_link, other.transform_mesh_to_link)

    def __hash__(self) -> int:
        return hash((self.link, self.role, self.filename, self.scale,
                     tuple(np.asarray(self.transform_mesh_to_link).ravel().tolist())))


def mesh_links(dof: int) -> list[str]:
    """The links a mesh may be fixed to.

    Args:
        dof: the number of joints.

    Returns:
        ``base_link``, ``link_1`` .. ``link_<dof>``, ``dh_flange``.
    """
    return ["base_link", *(f"link_{i + 1}" for i in range(dof)), "dh_flange"]
