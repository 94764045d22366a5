"""powerball-pin: kinematics and calibration of the Schunk Powerball LWA 4P (and any 6R DH arm)."""

from .errors import PowerballError
from .model.dh_kinematics import dh_transform, forward_kinematics_dh, joint_frame_transforms
from .model.kinematics import Kinematics
from .model.model_file import ModelFileError, default_model, load_model, model_to_yaml, save_model
from .model.robot_model import DHJoint, FixedFrame, RobotModel
from .model.urdf import urdf_from_model

__version__ = "0.1.0"

__all__ = [
    "DHJoint",
    "FixedFrame",
    "Kinematics",
    "ModelFileError",
    "PowerballError",
    "RobotModel",
    "default_model",
    "dh_transform",
    "forward_kinematics_dh",
    "joint_frame_transforms",
    "load_model",
    "model_to_yaml",
    "save_model",
    "urdf_from_model",
]
