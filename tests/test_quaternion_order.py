"""Quaternion order is named wherever one is read or written; transforms.py is the one place that
converts."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
import yaml
from scipy.spatial.transform import Rotation

from powerball_pin import default_model, load_model
from powerball_pin.cli import build_parser, main
from powerball_pin.export.urdf_export import camera_from_data
from powerball_pin.measurement.recording import read_tracker_log
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.model_file import model_from_dict, model_to_yaml
from powerball_pin.model.transforms import (
    quaternion_from_rotation,
    quaternion_from_wxyz,
    quaternion_to_wxyz,
    rotation_from_quaternion,
)

ROTATION = Rotation.from_rotvec([0.3, -0.7, 1.1])


def test_the_two_orders_match_scipy_and_pinocchio():
    xyzw = ROTATION.as_quat()  # scipy: scalar last
    wxyz = quaternion_to_wxyz(xyzw, "xyzw")
    np.testing.assert_allclose(rotation_from_quaternion(wxyz), ROTATION.as_matrix(), atol=1e-15)
    np.testing.assert_allclose(quaternion_from_wxyz(wxyz, "xyzw"), xyzw, atol=0)
    np.testing.assert_allclose(
        quaternion_from_wxyz(wxyz, "xyzw"),
        pin.Quaternion(ROTATION.as_matrix()).coeffs() * np.sign(xyzw[3]),
        atol=1e-15,
    )
    np.testing.assert_allclose(quaternion_to_wxyz(wxyz, "wxyz"), wxyz, atol=0)
    with pytest.raises(ValueError, match="order must be one of wxyz, xyzw"):
        quaternion_to_wxyz(wxyz, "zyxw")


def test_every_quaternion_flag_names_its_order():
    parser = build_parser()
    ik = next(action for action in parser._subparsers._group_actions[0].choices["ik"]._actions
              if "--quat-wxyz" in action.option_strings)
    assert "--quat" in ik.option_strings and "w x y z" in ik.help
    xyzw = next(action for action in parser._subparsers._group_actions[0].choices["ik"]._actions
                if "--quat-xyzw" in action.option_strings)
    assert "x y z w" in xyzw.help


def test_ik_accepts_either_order_with_the_same_result(capsys):
    target = forward_kinematics_dh(default_model(), np.array([0.2, -0.5, 0.8, 0.3, 0.6, -0.4]))
    xyz = [repr(v) for v in target[:3, 3].tolist()]
    wxyz = quaternion_from_rotation(target[:3, :3])
    results = []
    for flag, values in (
        ("--quat-wxyz", wxyz),
        ("--quat-xyzw", Rotation.from_matrix(target[:3, :3]).as_quat()),
        ("--quat", wxyz),
    ):
        assert (
            main(["ik", "--xyz", *xyz, flag, *map(repr, list(map(float, values))), "--json"]) == 0
        )
        results.append(
            np.array(
                [solution["q"] for solution in json.loads(capsys.readouterr().out)["solutions"]]
            )
        )
    assert len(results[0]) >= 4
    np.testing.assert_allclose(results[1], results[0], atol=1e-12)  # scipy's quaternion, ROS order
    np.testing.assert_array_equal(results[2], results[0])  # --quat is --quat-wxyz
    assert main(["ik", "--xyz", *xyz, "--quat-xyzw", "0", "0", "0", "2", "--json"]) == 2
    assert "--quat-xyzw must be a unit quaternion (x y z w)" in capsys.readouterr().err


def _model_with_marker(quaternion_key, values):
    data = yaml.safe_load(model_to_yaml(default_model()))
    data["frames"] = {"marker_1": {"xyz": [0.05, 0, 0.1], quaternion_key: list(values)}}
    return model_from_dict(data)


def test_model_files_name_the_order_and_write_wxyz(tmp_path):
    wxyz = quaternion_to_wxyz(ROTATION.as_quat(), "xyzw")
    by_wxyz = _model_with_marker("quaternion_wxyz", wxyz)
    by_xyzw = _model_with_marker("quaternion_xyzw", ROTATION.as_quat())
    by_bare = _model_with_marker("quaternion", wxyz)
    for model in (by_xyzw, by_bare):
        np.testing.assert_allclose(
            model.transform_frame_to_flange("marker_1"),
            by_wxyz.transform_frame_to_flange("marker_1"),
            atol=1e-15,
        )
    np.testing.assert_allclose(
        by_wxyz.transform_frame_to_flange("marker_1")[:3, :3], ROTATION.as_matrix(), atol=1e-15
    )
    text = model_to_yaml(by_xyzw)
    assert "quaternion_wxyz" in text and "Quaternions: quaternion_wxyz = w x y z" in text
    path = tmp_path / "model.yaml"
    path.write_text(text)
    np.testing.assert_allclose(load_model(path).transform_frame_to_flange("marker_1"),
                               by_wxyz.transform_frame_to_flange("marker_1"), atol=1e-15)
    with pytest.raises(ValueError, match="give only one of"):
        data = yaml.safe_load(text)
        data["frames"]["marker_1"]["quaternion_xyzw"] = list(ROTATION.as_quat())
        model_from_dict(data)


def test_camera_pose_files_take_either_order():
    xyzw = ROTATION.as_quat()
    a = camera_from_data({"xyz": [1, 2, 3], "quaternion_xyzw": list(xyzw)})
    b = camera_from_data(
        {"xyz": [1, 2, 3], "quaternion_wxyz": list(quaternion_to_wxyz(xyzw, "xyzw"))}
    )
    np.testing.assert_allclose(
        a.transform_camera_to_parent, b.transform_camera_to_parent, atol=1e-15
    )
    np.testing.assert_allclose(
        a.transform_camera_to_parent[:3, :3], ROTATION.as_matrix(), atol=1e-15
    )
    with pytest.raises(ValueError, match="give only one of"):
        camera_from_data(
            {"xyz": [1, 2, 3], "quaternion_xyzw": list(xyzw), "quaternion": [1, 0, 0, 0]}
        )


def test_recordings_name_each_component_so_ros_column_order_reads_the_same(tmp_path):
    xyzw = ROTATION.as_quat()
    wxyz = quaternion_to_wxyz(xyzw, "xyzw")
    ours = tmp_path / "ours.csv"
    ours.write_text("timestamp_ns,m_x,m_y,m_z,m_qw,m_qx,m_qy,m_qz\n"
                    f"1,0.1,0.2,0.3,{','.join(map(str, wxyz.tolist()))}\n")
    ros = tmp_path / "ros.csv"
    ros.write_text(
        "timestamp_ns,m_x,m_y,m_z,m_qx,m_qy,m_qz,m_qw\n"
        f"1,0.1,0.2,0.3,{','.join(map(str, xyzw.tolist()))}\n"
    )
    np.testing.assert_allclose(
        read_tracker_log(ros).quaternions, read_tracker_log(ours).quaternions, atol=0
    )
    np.testing.assert_allclose(read_tracker_log(ours).quaternions[0, 0], wxyz, atol=1e-15)
