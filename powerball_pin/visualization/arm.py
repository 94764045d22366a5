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
    """Pinocchio VISUAL geometry model of the generated URDF, fixed frames included.

    Args:
        kinematics: the arm's Pinocchio model and URDF (its :meth:`~Kinematics.full_model`).

    Returns:
        The geometry model (meshes in the URDF's link frames).
    """
    return pin.buildGeomFromUrdfString(
        kinematics.full_model()[0], kinematics.full_urdf, pin.GeometryType.VISUAL
    )


def hex_color(rgb: Sequence[float]) -> int:
    """0xRRGGBB of an RGB triple (Meshcat's material colour).

    Args:
        rgb: red, green, blue in [0, 1] (clipped; a fourth value is ignored).

    Returns:
        The colour as an integer.
    """
    r, g, b = (round(255 * min(1.0, max(0.0, float(c)))) for c in rgb[:3])
    return (r << 16) | (g << 8) | b


def _is_joint_housing(geometry: pin.GeometryObject) -> bool:
    return bool(np.allclose(np.asarray(geometry.meshColor)[:3], JOINT_HOUSING_RGB, atol=1e-3))


class ArmVisual:
    """One arm drawn under the scene path ``root`` (a ``meshcat.Visualizer`` path string).

    Args:
        viewer: the ``meshcat.Visualizer`` to draw in.
        model: the robot, or its :class:`~powerball_pin.model.kinematics.Kinematics`.
        root: the scene path of the arm.
        color: RGBA in [0, 1] that recolours the links (joint housings keep their dark colour,
            with the same opacity); None keeps the URDF materials.
        transform_world_to_scene: (4, 4) pose of the arm's world frame in the scene (e.g. a grid
            cell), m; default identity.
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
        self.visualizer = MeshcatVisualizer(self.kinematics.full_model()[0], None, self.geometry)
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
        """Names of the visual geometry objects, as Pinocchio loaded them."""
        return [g.name for g in self.geometry.geometryObjects]

    def set_placement(self, transform_world_to_scene: ArrayLike) -> None:
        """Pose of the arm's world frame in the scene.

        Args:
            transform_world_to_scene: (4, 4), m.
        """
        self.viewer[self.root].set_transform(np.asarray(transform_world_to_scene, dtype=float))

    def display(self, q: ArrayLike) -> None:
        """Place every link at a configuration.

        Args:
            q: (dof,) joint angles, rad.
        """
        self.visualizer.display(self.kinematics.configuration(q))

    def link_transforms(self, q: ArrayLike) -> dict[str, NDArray[np.float64]]:
        """The pose of every visual at ``q``, with the mesh scale applied.

        Args:
            q: (dof,) joint angles, rad.

        Returns:
            Scene-node name (relative to ``root``) -> (4, 4) pose in the arm's world frame, m.
        """
        from pinocchio.visualize.meshcat_visualizer import applyScalingOnHomegeneousTransform

        model, data = self.kinematics.full_model()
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
        """Key frames of a joint trajectory into a ``meshcat.animation.Animation``, one per sample.

        Args:
            animation: the animation to add to.
            q_trajectory: (N, dof) joint angles, rad.
            frame_step: animation frames between two samples.
        """
        q_trajectory = np.atleast_2d(np.asarray(q_trajectory, dtype=float))
        for k, q in enumerate(q_trajectory):
            with animation.at_frame(self.viewer[self.root], k * frame_step) as frame:
                for name, transform in self.link_transforms(q).items():
                    frame[name].set_transform(transform)
