"""The model as a ``pinocchio.RobotWrapper``, the form the Pinocchio ecosystem passes robots around
in.

``load_robot(model)`` is what ``example-robot-data``'s ``load("ur5")`` and
``robot_descriptions``' ``load_robot_description(...)`` give for their robots: a
``RobotWrapper`` with ``model``, ``data``, ``visual_model``, ``collision_model`` and ``q0``.
So it goes straight into pink (``pink.Configuration(robot.model, robot.data, q)``,
``pink.visualization.start_meshcat_visualizer(robot)``) and into Pinocchio's
``MeshcatVisualizer(robot.model, robot.collision_model, robot.visual_model)``.

The kinematic model is built from :func:`urdf_from_model`, so the frame names are the URDF's:
``world``, ``base_link``, ``link_1`` .. ``link_6``, ``dh_flange`` (DH frame 6), the model's fixed
frames, and the ROS-Industrial (REP 199) ``base``, ``flange`` and ``tool0``. The visual model holds
the URDF's primitive shapes (cylinders and spheres, no mesh files). The collision model is
Pinocchio's from the URDF's ``<collision>`` elements (the same cylinders, no marker spheres) with
its collision pairs set: every pair of geometries on two links that are not joined by one joint
(:func:`~.collision_pairs.collision_models`), so ``pin.computeCollisions(robot.model, robot.data,
robot.collision_model, robot.collision_data, q, False)`` is a self-collision check.
"""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .collision_pairs import collision_models
from .model_file import default_model, load_model
from .robot_model import RobotModel
from .urdf import urdf_from_model


def load_robot(model: RobotModel | str | os.PathLike[str] | None = None) -> pin.RobotWrapper:
    """``RobotWrapper`` of ``model`` with visual and collision models (collision pairs set: every
    pair of non-adjacent links).

    ``robot.q0`` is the zero configuration (radians), inside the limits of the shipped models.

    Args:
        model: the robot: a :class:`RobotModel`, the path of a model file (YAML, read by
            :func:`~.model_file.load_model`), or None for the embedded Powerball.

    Returns:
        The wrapper, built from :func:`~.urdf.urdf_from_model`.

    Raises:
        ModelError: a model file that is missing, unreadable or malformed (one line naming the file
            and key), or ``model`` of another type.
    """
    if model is None:
        model = default_model()
    elif isinstance(model, (str, os.PathLike)):
        model = load_model(os.fspath(model))
    elif not isinstance(model, RobotModel):
        raise ModelError(
            f"load_robot takes a RobotModel or a model file path, got {type(model).__name__}"
        )
    urdf = urdf_from_model(model, meshes=False)  # Pinocchio would open the mesh files
    pin_model, collision_model = collision_models(model)
    visual_model = pin.buildGeomFromUrdfString(pin_model, urdf, pin.GeometryType.VISUAL)
    robot = pin.RobotWrapper(pin_model, collision_model, visual_model)
    robot.q0 = np.zeros(pin_model.nq)
    return robot
