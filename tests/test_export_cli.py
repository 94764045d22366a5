"""``powerball export`` through the real entry point, and the URDF export with frames and camera."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml
from conftest import DATA_DIR, perturbed_model

from powerball_pin.cli import main
from powerball_pin.export import (
    camera_from_file,
    model_from_dh_csv,
    model_from_dh_json,
    opw_from_yaml,
)
from powerball_pin.export.opw import flange_error
from powerball_pin.model.model_file import load_model, save_model
from powerball_pin.model.transforms import transform_from_xyz_rpy
from powerball_pin.model.urdf import urdf_from_model

CAMERA = transform_from_xyz_rpy([1.5, -0.3, 1.2], [0.2, -0.4, 2.5])


@pytest.fixture()
def calibrated_file(nominal_model, tmp_path):
    path = tmp_path / "calibrated.yaml"
    save_model(
        perturbed_model(nominal_model, np.random.default_rng(9)), path, "test calibrated model"
    )
    return path


def _camera_pose_from_urdf(urdf_path, model):
    """Pinocchio pose of the 'camera' frame of an exported URDF."""
    import pinocchio as pin

    pin_model = pin.buildModelFromUrdf(str(urdf_path))
    data = pin_model.createData()
    pin.framesForwardKinematics(pin_model, data, np.zeros(model.dof))
    return data.oMf[pin_model.getFrameId("camera")].homogeneous


def test_urdf_default_equals_powerball_urdf_with_frames(calibrated_file, tmp_path):
    out = tmp_path / "robot.urdf"
    assert main(["export", "urdf", "--model", str(calibrated_file), "-o", str(out)]) == 0
    model = load_model(calibrated_file)
    assert out.read_text() == urdf_from_model(model)
    assert (
        main(["export", "urdf", "--model", str(calibrated_file), "--no-frames", "-o", str(out)])
        == 0
    )
    assert out.read_text() == urdf_from_model(model.with_frames(()))
    assert 'name="marker_1"' not in out.read_text()


def test_camera_inline_matrix_and_report_and_pose_file(calibrated_file, tmp_path):
    model = load_model(calibrated_file)
    out = tmp_path / "robot.urdf"
    inline = " ".join(repr(float(v)) for v in CAMERA.ravel())
    assert (
        main(
            [
                "export",
                "urdf",
                "--model",
                str(calibrated_file),
                "--with-camera",
                inline,
                "-o",
                str(out),
            ]
        )
        == 0
    )
    np.testing.assert_allclose(_camera_pose_from_urdf(out, model), CAMERA, atol=1e-12)

    report = tmp_path / "report.json"
    report.write_text(
        json.dumps({"rms_after": 0.001, "camera": {"transform_camera_to_base": CAMERA.tolist()}})
    )
    assert (
        main(
            [
                "export",
                "urdf",
                "--model",
                str(calibrated_file),
                "--with-camera",
                str(report),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    np.testing.assert_allclose(
        _camera_pose_from_urdf(out, model), model.transform_base_to_world @ CAMERA, atol=1e-12
    )

    pose = tmp_path / "camera.yaml"
    pose.write_text("xyz: [1500 mm, 0, 2 m]\nrpy: [0, 90 deg, 0]\nparent: world\nname: tracker\n")
    camera = camera_from_file(pose)
    assert camera.name == "tracker" and camera.parent == "world"
    np.testing.assert_allclose(
        camera.transform_camera_to_parent, transform_from_xyz_rpy([1.5, 0, 2], [0, np.pi / 2, 0])
    )


def test_bad_camera_inputs_are_clear(capsys, tmp_path):
    assert main(["export", "urdf", "--with-camera", "1 2 3", "-o", str(tmp_path / "x.urdf")]) == 2
    assert "expected 16 numbers" in capsys.readouterr().err
    bad = tmp_path / "bad.yaml"
    bad.write_text("matrix: [[1, 0, 0, 0], [0, 2, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]\n")
    assert main(["export", "urdf", "--with-camera", str(bad), "-o", str(tmp_path / "x.urdf")]) == 2
    assert "not a rigid transform" in capsys.readouterr().err
    assert (
        main(["export", "urdf", "--with-camera", "nofile.yaml", "-o", str(tmp_path / "x.urdf")])
        == 2
    )
    assert "neither a file nor 16 numbers" in capsys.readouterr().err


def test_dh_directory_csv_and_json(calibrated_file, tmp_path):
    model = load_model(calibrated_file)
    assert main(["export", "dh", "--model", str(calibrated_file), "-o", str(tmp_path / "dh")]) == 0
    for read, name in (
        (model_from_dh_csv, "dh_parameters.csv"),
        (model_from_dh_json, "dh_parameters.json"),
    ):
        again = read(tmp_path / "dh" / name)
        assert again.joints == model.joints
        np.testing.assert_array_equal(again.transform_base_to_world, model.transform_base_to_world)
    assert main(["export", "dh", "-o", str(tmp_path / "dh.txt")]) == 2


def test_opw_nominal_refusal_and_approximate(capsys, calibrated_file, nominal_model, tmp_path):
    out = tmp_path / "opw.yaml"
    assert main(["export", "opw", "-o", str(out)]) == 0
    params = opw_from_yaml(out.read_text())
    assert (
        max(
            flange_error(
                nominal_model,
                params,
                nominal_model.random_configurations(100, np.random.default_rng(0)),
            )
        )
        < 1e-12
    )

    ur5 = DATA_DIR / "ur5_standard_dh.yaml"
    assert main(["export", "opw", "--model", str(ur5), "-o", str(tmp_path / "ur5.yaml")]) == 2
    err = capsys.readouterr().err
    assert "cannot be represented by OPW parameters" in err and "wrist not spherical" in err
    assert not (tmp_path / "ur5.yaml").exists()

    assert main(["export", "opw", "--model", str(calibrated_file), "-o", str(out)]) == 2
    assert "cannot be represented" in capsys.readouterr().err
    assert (
        main(["export", "opw", "--model", str(calibrated_file), "--approximate", "-o", str(out)])
        == 0
    )
    err = capsys.readouterr().err
    assert (
        "warning:" in err
        and "opw_kinematics_* keys alone" in err
        and "with transform_opw_base_to_world" in err
    )
    data = yaml.safe_load(out.read_text())
    assert data["approximate"] is True and data["dropped"]


def test_mjcf_and_ros_package_commands(capsys, tmp_path):
    pytest.importorskip("mujoco")
    assert main(["export", "mjcf", "-o", str(tmp_path / "arm.xml")]) == 0
    assert "velocity limits" in capsys.readouterr().err
    assert (tmp_path / "arm.xml").read_text().count("<joint ") == 6
    # the package is named after its directory ...
    assert main(["export", "ros-package", "-o", str(tmp_path / "lwa4p_description")]) == 0
    assert (
        "<name>lwa4p_description</name>"
        in (tmp_path / "lwa4p_description" / "package.xml").read_text()
    )
    # ... or, with --name, created inside the output directory (a workspace's src/)
    assert main(["export", "ros-package", "-o", str(tmp_path / "src"), "--name", "arm_description",
                 "--ros2-control"]) == 0
    text = (tmp_path / "src" / "arm_description" / "package.xml").read_text()
    assert (
        "<name>arm_description</name>" in text
        and "<exec_depend>hardware_interface</exec_depend>" in text
    )
    assert main(["export", "ros-package", "-o", str(tmp_path / "lwa4p_description")]) == 2
    assert "not empty" in capsys.readouterr().err
    assert main(["export", "ros-package", "-o", str(tmp_path / "Bad-Name")]) == 2
    assert "is not a ROS package name" in capsys.readouterr().err


def test_options_for_the_wrong_format_are_refused(capsys, tmp_path):
    assert main(["export", "dh", "--no-frames", "-o", str(tmp_path / "dh.csv")]) == 2
    assert "apply to urdf, mjcf and ros-package" in capsys.readouterr().err
    assert main(["export", "dh", "--approximate", "-o", str(tmp_path / "x.csv")]) == 2
    assert "not dh" in capsys.readouterr().err


def test_exported_urdf_fk_matches_with_camera_link(nominal_model):
    from powerball_pin.export import CameraFrame, urdf_for_export

    text = urdf_for_export(nominal_model, camera=CameraFrame(CAMERA))
    assert text.startswith(urdf_from_model(nominal_model)[: -len("</robot>\n")])
    assert (
        text.count('<link name="camera">') == 1
        and '<parent link="world"/><child link="camera"/>' in text
    )
    with pytest.raises(ValueError, match="already a link"):
        urdf_for_export(nominal_model, camera=CameraFrame(CAMERA, name="flange"))


def test_camera_from_the_report_powerball_calibrate_writes(tmp_path):
    """``powerball calibrate`` writes transform_world_to_camera; the exported camera link is its
    inverse."""
    from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
    from powerball_pin.model.transforms import invert_transform

    data, calibration = tmp_path / "data", tmp_path / "calibration"
    simulate_dataset(SimulationSettings(seed=2, sequence="static-poses", pose_count=40)).write(data)
    assert main(["calibrate", str(data), "-o", str(calibration), "--no-plots", "--quiet"]) == 0
    report = json.loads((calibration / "report.json").read_text())
    out = tmp_path / "robot.urdf"
    model_file = calibration / "model_calibrated.yaml"
    assert (
        main(
            [
                "export",
                "urdf",
                "--model",
                str(model_file),
                "--with-camera",
                str(calibration / "report.json"),
                "-o",
                str(out),
            ]
        )
        == 0
    )
    expected = invert_transform(np.array(report["transform_world_to_camera"]))
    np.testing.assert_allclose(
        _camera_pose_from_urdf(out, load_model(model_file)), expected, atol=1e-12
    )
