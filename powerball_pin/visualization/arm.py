"""An arm in a Meshcat scene: the generated URDF's visual geometry through Pinocchio.

The geometry model is ``pinocchio.buildGeomFromUrdfString(model, urdf,
GeometryType.VISUAL)`` of :attr:`Kinematics.urdf` (cylinders along each DH
``d`` and ``a``, joint housings about each joint axis), drawn by
``pinocchio.visualize.MeshcatVisualizer`` under ``<root>/visuals``. Meshcat
and ``pinocchio.visualize`` are imported only when an arm is drawn.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike, NDArray

from ..model.kinematics import Kinematics
from ..model.robot_model import RobotModel

Rgba = tuple[float, float, float, float]

JOINT_HOUSING_RGB = (0.2, 0.22, 0.25)
"""The URDF's ``joint_housing`` material: kept when an arm is recoloured, so joints stay visible."""


def visual_geometry(kinematics: Kinematics) -> pin.GeometryModel:
    """Pinocchio VISUAL geometry model of the generated URDF."""
    return pin.buildGeomFromUrdfString(kinematics.model, kinematics.urdf, pin.GeometryType.VISUAL)


def hex_color(rgb: Sequence[float]) -> int:
    """0xRRGGBB of an RGB triple in [0, 1] (Meshcat's material colour)."""
    r, g, b = (round(255 * min(1.0, max(0.0, float(c)))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _is_joint_housing(geometry: pin.GeometryObject) -> bool:
    return bool(np.allclose(np.asarray(geometry.meshColor)[:3], JOINT_HOUSING_RGB, atol=1e-3))


class ArmVisual:
    """One arm drawn under the scene path ``root`` (a ``meshcat.Visualizer`` path string).

    ``color`` (RGBA in [0, 1]) recolours the links (joint housings keep their
    dark colour, with the same opacity); ``None`` keeps the URDF materials.
    ``transform_world_to_scene`` places the whole arm in the scene (e.g. a grid cell).
    """

    def __init__(self, viewer, model: RobotModel | Kinematics, root: str = "arm",
                 color: Rgba | None = None,
                 transform_world_to_scene: ArrayLike | None = None) -> None:
        from pinocchio.visualize import MeshcatVisualizer

        self.kinematics = model if isinstance(model, Kinematics) else Kinematics(model)
        self.root = root.strip("/")
        self.viewer = viewer
        self.geometry = visual_geometry(self.kinematics)
        self._geometry_data = self.geometry.createData()
        self.visualizer = MeshcatVisualizer(self.kinematics.model, None, self.geometry)
        self.visualizer.initViewer(viewer=viewer[self.root])
        self.visualizer.viewerRootNodeName = ""
        self.visualizer.viewerVisualGroupName = "visuals"
        for geometry in self.geometry.geometryObjects:
            rgba = None
            if color is not None:
                rgba = color if not _is_joint_housing(geometry) else (*JOINT_HOUSING_RGB, color[3])
            self.visualizer.loadViewerGeometryObject(geometry, pin.GeometryType.VISUAL, rgba)
        self.visualizer.display_visuals = True
        self.visualizer.display_collisions = False
        self.visualizer.display_frames = False
        self.set_placement(
            np.eye(4) if transform_world_to_scene is None else transform_world_to_scene
        )

    @property
    def geometry_names(self) -> list[str]:
        return [g.name for g in self.geometry.geometryObjects]

    def set_placement(self, transform_world_to_scene: ArrayLike) -> None:
        """Pose of the arm's world frame in the scene (4x4)."""
        self.viewer[self.root].set_transform(np.asarray(transform_world_to_scene, dtype=float))

    def display(self, q: ArrayLike) -> None:
        """Place every link at configuration ``q`` (radians)."""
        self.visualizer.display(self.kinematics.configuration(q))

    def link_transforms(self, q: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """Scene-node name (relative to ``root``) -> 4x4 pose in the arm's world frame at ``q``."""
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        model, data = self.kinematics.model, self.kinematics.data
        geometry_data = self._geometry_data
        pin.forwardKinematics(model, data, self.kinematics.configuration(q))
        pin.updateGeometryPlacements(model, data, self.geometry, geometry_data)
        return {
            f"visuals/{g.name}": applyScalingOnHomegeneousTransform(
                geometry_data.oMg[i].homogeneous, g.meshScale
            )
            for i, g in enumerate(self.geometry.geometryObjects)
        }

    def animation_frames(self, animation, q_trajectory: ArrayLike, frame_step: int = 1) -> None:
        """Key frames of ``q_trajectory`` (N, 6) into a ``meshcat.animation.Animation``, one per
        sample."""
        q_trajectory = np.atleast_2d(np.asarray(q_trajectory, dtype=float))
        for k, q in enumerate(q_trajectory):
            with animation.at_frame(self.viewer[self.root], k * frame_step) as frame:
                for name, transform in self.link_transforms(q).items():
                    frame[name].set_transform(transform)
