"""Model export to other tools: URDF, MuJoCo MJCF, ROS description package, DH tables, OPW parameters.

One module per format; each is a Python API first, ``powerball export FORMAT`` is a thin
layer over it. ``mujoco`` is imported only when an MJCF is made.
"""

from .dh_table import (
    DHTable,
    DHTableError,
    dh_csv_text,
    dh_json_text,
    dh_table_from_model,
    model_from_dh_csv,
    model_from_dh_json,
    model_from_dh_table,
    read_dh_csv,
    read_dh_json,
    write_dh_csv,
    write_dh_json,
)
from .mjcf import MjcfExport, mjcf_from_model, write_mjcf
from .opw import (
    OPWNotRepresentableError,
    OPWParameters,
    flange_poses_from_opw,
    opw_forward,
    opw_from_yaml,
    opw_parameters,
    opw_yaml,
    write_opw,
)
from .ros_package import joint_limits_yaml, write_ros_package
from .urdf_export import (
    CameraFrame,
    camera_from_argument,
    camera_from_file,
    camera_from_text,
    urdf_for_export,
    write_urdf,
)

__all__ = [
    "CameraFrame",
    "DHTable",
    "DHTableError",
    "MjcfExport",
    "OPWNotRepresentableError",
    "OPWParameters",
    "camera_from_argument",
    "camera_from_file",
    "camera_from_text",
    "dh_csv_text",
    "dh_json_text",
    "dh_table_from_model",
    "flange_poses_from_opw",
    "joint_limits_yaml",
    "mjcf_from_model",
    "model_from_dh_csv",
    "model_from_dh_json",
    "model_from_dh_table",
    "opw_forward",
    "opw_from_yaml",
    "opw_parameters",
    "opw_yaml",
    "read_dh_csv",
    "read_dh_json",
    "urdf_for_export",
    "write_dh_csv",
    "write_dh_json",
    "write_mjcf",
    "write_opw",
    "write_ros_package",
    "write_urdf",
]
