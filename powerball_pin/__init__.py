"""powerball-pin: kinematics and calibration of the Schunk Powerball LWA 4P (and any 6R DH arm).

The names below are loaded on first use (PEP 562 module ``__getattr__``), so
``import powerball_pin.can.arm`` or ``powerball --help`` does not load Pinocchio,
YAML or SciPy; ``from powerball_pin import Kinematics`` loads only what it needs.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# public name -> module (relative to this package) that defines it
_LAZY_NAMES: dict[str, str] = {
    "PowerballError": ".errors",
    "DHJoint": ".model.robot_model",
    "FixedFrame": ".model.robot_model",
    "RobotModel": ".model.robot_model",
    "Kinematics": ".model.kinematics",
    "ModelFileError": ".model.model_file",
    "default_model": ".model.model_file",
    "load_model": ".model.model_file",
    "model_to_yaml": ".model.model_file",
    "save_model": ".model.model_file",
    "dh_transform": ".model.dh_kinematics",
    "forward_kinematics_dh": ".model.dh_kinematics",
    "joint_frame_transforms": ".model.dh_kinematics",
    "urdf_from_model": ".model.urdf",
    "load_robot": ".model.robot_wrapper",
    "Pose": ".model.transforms",
    "frame_names": ".model.dh_kinematics",
}

__all__ = [
    "DHJoint",
    "FixedFrame",
    "Kinematics",
    "ModelFileError",
    "Pose",
    "PowerballError",
    "RobotModel",
    "default_model",
    "dh_transform",
    "forward_kinematics_dh",
    "frame_names",
    "joint_frame_transforms",
    "load_robot",
    "load_model",
    "model_to_yaml",
    "save_model",
    "urdf_from_model",
]  # the keys of _LAZY_NAMES (a test checks)

if TYPE_CHECKING:  # for type checkers and IDEs; at run time the names load lazily
    from .errors import PowerballError
    from .model.dh_kinematics import (
        dh_transform,
        forward_kinematics_dh,
        frame_names,
        joint_frame_transforms,
    )
    from .model.kinematics import Kinematics
    from .model.model_file import (
        ModelFileError,
        default_model,
        load_model,
        model_to_yaml,
        save_model,
    )
    from .model.robot_model import DHJoint, FixedFrame, RobotModel
    from .model.robot_wrapper import load_robot
    from .model.transforms import Pose
    from .model.urdf import urdf_from_model


def __getattr__(name: str) -> Any:
    """Load a public name on first access (PEP 562); AttributeError for unknown names."""
    module_name = _LAZY_NAMES.get(name)
    if module_name is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(module_name, __name__), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_NAMES))
