"""ROS-Industrial frames (REP 199, issue 29 item 5) and the migration of the old ``flange``.

Truth is a real ROS-Industrial description: Universal Robots' ROS 2 ``ur_description`` for the
UR5, flattened by xacro (tests/data/vendor_urdf/README.md), whose ``flange`` (x out of the
flange) and ``tool0 = flange * rpy(pi/2, 0, pi/2)`` Pinocchio reads from the file itself. Our
URDF, ``Kinematics``, the NumPy chain and the IK must give the same two poses. Old model files,
DH tables, report.json marker offsets and ``--frame flange`` must keep their meaning (DH frame 6,
now ``dh_flange``) or be refused in one line naming it.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from powerball_pin import default_model, load_model  # noqa: E402
from powerball_pin.export.dh_csv import dh_csv_text, model_from_dh_csv  # noqa: E402
from powerball_pin.export.urdf_export import marker_frames_from_file  # noqa: E402
from powerball_pin.export.urdf_import import model_from_urdf  # noqa: E402
from powerball_pin.ik import solve_ik  # noqa: E402
from powerball_pin.model.dh_kinematics import forward_kinematics_dh  # noqa: E402
from powerball_pin.model.kinematics import Kinematics  # noqa: E402
from powerball_pin.model.model_file import (  # noqa: E402
    ModelFileError,
    model_from_yaml,
    model_to_yaml,
)
from powerball_pin.model.perturbation import perturbed_model  # noqa: E402
from powerball_pin.model.robot_model import FixedFrame  # noqa: E402
from powerball_pin.model.transforms import rotation_from_rpy  # noqa: E402
from powerball_pin.model.urdf import urdf_from_model  # noqa: E402

VENDOR = Path(__file__).parent / "data" / "vendor_urdf" / "ur5_ros2_description.urdf"
UR_JOINTS = ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint"]


def _pinocchio_frames(model: pin.Model, joint_names, frames, Q) -> np.ndarray:
    """(N, len(frames), 4, 4) world poses of named frames, Pinocchio on a URDF model."""
    data = model.createData()
    index = [model.joints[model.getJointId(name)].idx_q for name in joint_names]
    ids = [model.getFrameId(name) for name in frames]
    assert all(i < model.nframes for i in ids), frames
    poses = np.empty((len(Q), len(frames), 4, 4))
    for n, q in enumerate(Q):
        configuration = pin.neutral(model)
        configuration[index] = q
        pin.framesForwardKinematics(model, data, configuration)
        poses[n] = [data.oMf[i].homogeneous for i in ids]
    return poses


def test_the_vendor_description_is_rep199():
    """The file itself: tool0 = flange * rpy(pi/2, 0, pi/2) and x of flange out of the flange."""
    vendor = pin.buildModelFromUrdf(str(VENDOR))
    Q = np.random.default_rng(0).uniform(-3, 3, (5, 6))
    flange, tool0 = np.moveaxis(_pinocchio_frames(vendor, UR_JOINTS, ["flange", "tool0"], Q), 1, 0)
    relative = np.linalg.inv(flange) @ tool0
    np.testing.assert_allclose(relative[:, :3, :3],
                               np.broadcast_to(rotation_from_rpy((np.pi / 2, 0, np.pi / 2)),
                                               (5, 3, 3)), atol=1e-15)
    np.testing.assert_allclose(flange[:, :3, 0], tool0[:, :3, 2], atol=1e-15)


def test_imported_ur5_gives_the_vendors_flange_and_tool0():
    """Import the description, then Pinocchio on both files: the same flange and tool0 (world and
    relative to the wrist link) for the same joint angles, to 1e-12; NumPy and Kinematics too."""
    imported = model_from_urdf(VENDOR)
    model = imported.model
    assert imported.tip_link == "wrist_3_link"
    assert "urdf_flange" not in model.frame_names  # the vendor's flange is ours, not a copy
    assert any("flange is REP 199's" in note for note in imported.notes)
    Q = model.random_configurations(200, np.random.default_rng(1))
    names = ["flange", "tool0", "wrist_3_link"]
    truth = _pinocchio_frames(pin.buildModelFromUrdf(str(VENDOR)), UR_JOINTS, names, Q)
    ours = _pinocchio_frames(pin.buildModelFromXML(urdf_from_model(model)), model.joint_names,
                             names, Q)
    np.testing.assert_allclose(ours, truth, rtol=0, atol=1e-12)
    for k in (0, 1):  # relative to the wrist link, as code ported from the description uses them
        np.testing.assert_allclose(np.linalg.inv(ours[:, 2]) @ ours[:, k],
                                   np.linalg.inv(truth[:, 2]) @ truth[:, k], rtol=0, atol=1e-12)
    kinematics = Kinematics(model)
    for k, name in enumerate(names[:2]):
        np.testing.assert_allclose(forward_kinematics_dh(model, Q, name), truth[:, k], atol=1e-12)
        np.testing.assert_allclose(kinematics.transforms_frame_to_world(Q, name), truth[:, k],
                                   atol=1e-12)


def test_bundled_ur5_gives_the_vendors_flange_and_tool0_in_base():
    """The bundled UR5 model (its DH table, not an import): flange and tool0 in REP 199's ``base``
    equal the vendor's to 1e-9 (its kinematics file rounds angles to 1e-9 rad)."""
    model = load_model("ur5")
    Q = model.random_configurations(100, np.random.default_rng(2))
    truth = _pinocchio_frames(pin.buildModelFromUrdf(str(VENDOR)), UR_JOINTS,
                              ["base", "flange", "tool0"], Q)
    kinematics = Kinematics(model)
    for k, name in ((1, "flange"), (2, "tool0")):
        ours = np.linalg.inv(kinematics.transforms_frame_to_world(Q, "base")) @ \
            kinematics.transforms_frame_to_world(Q, name)
        np.testing.assert_allclose(ours, np.linalg.inv(truth[:, 0]) @ truth[:, k], atol=1e-9)


@pytest.mark.parametrize("which", ["nominal", "perturbed"])
def test_our_frames_keep_rep199_and_dh_flange_is_dh_frame_6(which: str):
    model = default_model()
    if which == "perturbed":
        model = perturbed_model(model, np.random.default_rng(3))
    Q = model.random_configurations(50, np.random.default_rng(4))
    poses = _pinocchio_frames(pin.buildModelFromXML(urdf_from_model(model)), model.joint_names,
                              ["dh_flange", "flange", "tool0"], Q)
    dh6, flange, tool0 = np.moveaxis(poses, 1, 0)
    np.testing.assert_allclose(dh6, forward_kinematics_dh(model, Q), atol=1e-12)  # eq. 4.2
    np.testing.assert_allclose(tool0, dh6, atol=1e-12)  # the Powerball's DH z is out of the flange
    np.testing.assert_allclose(np.linalg.inv(flange) @ tool0,
                               np.broadcast_to(_rpy(np.pi / 2, 0, np.pi / 2), (50, 4, 4)),
                               atol=1e-12)


def _rpy(roll: float, pitch: float, yaw: float) -> np.ndarray:
    transform = np.eye(4)
    transform[:3, :3] = rotation_from_rpy((roll, pitch, yaw))
    return transform


@pytest.mark.parametrize("frame", ["flange", "tool0", "dh_flange"])
def test_ik_of_rep199_frames_reaches_the_target_in_pinocchio(frame: str):
    model = perturbed_model(default_model(), np.random.default_rng(5))
    reference = pin.buildModelFromXML(urdf_from_model(model))
    Q = model.random_configurations(10, np.random.default_rng(6))
    targets = _pinocchio_frames(reference, model.joint_names, [frame], Q)[:, 0]
    for q, target in zip(Q, targets, strict=True):
        result = solve_ik(model, target, frame=frame)
        assert result.solutions
        reached = _pinocchio_frames(reference, model.joint_names, [frame],
                                    np.array([s.q for s in result.solutions]))[:, 0]
        np.testing.assert_allclose(reached, np.broadcast_to(target, reached.shape), atol=1e-9)
        assert min(np.abs(np.angle(np.exp(1j * (s.q - q)))).max()
                   for s in result.solutions) < 1e-7


FORMAT_1 = """
name: old_arm
joints:
{joints}
frames:
  tool: {{parent: flange, xyz: [0.01, 0.02, 0.15], rpy: [0.1, 0.2, 0.3]}}
  marker_1: {{xyz: [0.0, 0.05, 0.1]}}
  marker_2: {{parent: tool, xyz: [0.0, 0.0, 0.02]}}
"""


def _format_1_text() -> str:
    """A model file as written before format 2 (no ``format`` key, frames on ``flange``)."""
    text = model_to_yaml(default_model())
    joints = text[text.index("joints:") + len("joints:"):].rstrip("\n")
    return FORMAT_1.format(joints=joints)


def test_format_1_frames_on_flange_keep_their_place():
    """Read as hanging on DH frame 6 (meaning kept): positions equal DH-6 FK times the file's
    offsets, computed here from the numbers in the file."""
    model = model_from_yaml(_format_1_text())
    assert [f.parent for f in model.frames] == ["dh_flange", "dh_flange", "tool"]
    Q = model.random_configurations(20, np.random.default_rng(7))
    dh6 = forward_kinematics_dh(model, Q, "dh_flange")
    np.testing.assert_allclose(forward_kinematics_dh(model, Q, "marker_1")[:, :3, 3],
                               dh6[:, :3, :3] @ [0.0, 0.05, 0.1] + dh6[:, :3, 3], atol=1e-14)
    np.testing.assert_allclose(forward_kinematics_dh(model, Q, "tool")[:, :3, 3],
                               dh6[:, :3, :3] @ [0.01, 0.02, 0.15] + dh6[:, :3, 3], atol=1e-14)
    rewritten = model_to_yaml(model)
    assert "format: 2" in rewritten and "parent: dh_flange" in rewritten
    assert "parent: flange" not in rewritten
    np.testing.assert_allclose(forward_kinematics_dh(model_from_yaml(rewritten), Q, "marker_2"),
                               forward_kinematics_dh(model, Q, "marker_2"), atol=1e-15)


def test_the_checked_in_calibrated_model_keeps_its_markers():
    """tests/data/demo_calibrated_model.yaml (format 1, markers on ``flange``) loads unchanged."""
    path = Path(__file__).parent / "data" / "demo_calibrated_model.yaml"
    text = path.read_text()
    assert "format:" not in text and "parent: flange" in text
    model = load_model(path)
    assert {f.parent for f in model.frames} == {"dh_flange"}


@pytest.mark.parametrize("parent", ["flange", "tool0"])
def test_format_2_frames_on_rep199_frames_are_refused_in_one_line(parent: str):
    text = "format: 2\n" + _format_1_text().replace("parent: flange", f"parent: {parent}")
    with pytest.raises(ModelFileError) as error:
        model_from_yaml(text)
    message = str(error.value)
    assert "frames.tool.parent" in message and "dh_flange" in message and "\n" not in message


def test_unknown_format_is_refused():
    with pytest.raises(ModelFileError, match="format"):
        model_from_yaml("format: 3\n" + _format_1_text())


def test_code_built_frame_on_flange_is_refused_naming_dh_flange():
    model = default_model().with_frames((FixedFrame("tool", "flange", np.eye(4)),))
    with pytest.raises(KeyError, match="dh_flange"):
        forward_kinematics_dh(model, np.zeros(6), "tool")


def test_dh_table_version_1_frames_on_flange_keep_their_place(tmp_path: Path):
    model = model_from_yaml(_format_1_text())
    text = dh_csv_text(model)
    assert "version 2" in text and "parent=dh_flange" in text
    old = text.replace("version 2", "version 1").replace("parent=dh_flange", "parent=flange")
    (tmp_path / "old.csv").write_text(old)
    back = model_from_dh_csv(tmp_path / "old.csv")
    assert [f.parent for f in back.frames] == [f.parent for f in model.frames]
    Q = model.random_configurations(5, np.random.default_rng(8))
    np.testing.assert_allclose(forward_kinematics_dh(back, Q, "marker_2"),
                               forward_kinematics_dh(model, Q, "marker_2"), atol=1e-15)


def test_report_marker_offsets_hang_on_dh_flange(tmp_path: Path):
    """report.json's ``marker_offsets_in_flange`` are DH-6 coordinates, in old and new reports."""
    path = tmp_path / "report.json"
    path.write_text(json.dumps({"marker_offsets_in_flange": {"m1": [0.0, 0.01, 0.1]}}))
    (marker,) = marker_frames_from_file(path)
    assert marker.parent == "dh_flange"
    model = default_model().with_frames((marker,))
    q = np.array([0.3, -0.5, 1.1, 0.2, 0.9, -1.3])
    dh6 = forward_kinematics_dh(model, q)
    np.testing.assert_allclose(forward_kinematics_dh(model, q, "m1")[:3, 3],
                               dh6[:3, :3] @ [0.0, 0.01, 0.1] + dh6[:3, 3], atol=1e-15)


def _fk(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powerball_pin", "fk", *"0.1 -0.4 0.8 0.2 0.6 -0.9"
                           .split(), "--json", *args], capture_output=True, text=True, timeout=300)


def test_cli_frame_flange_is_refused_and_the_default_is_dh_frame_6():
    refused = _fk("--frame", "flange")
    assert refused.returncode == 2 and refused.stdout == ""
    assert refused.stderr.count("\n") == 1 and "--frame dh_flange" in refused.stderr
    default, dh6 = _fk(), _fk("--frame", "dh_flange")
    assert default.returncode == 0 and default.stdout == dh6.stdout
    q = np.array([0.1, -0.4, 0.8, 0.2, 0.6, -0.9])
    printed = json.loads(default.stdout)
    assert printed["frame"] == "dh_flange"
    np.testing.assert_allclose(printed["transform_frame_to_world"],
                               forward_kinematics_dh(default_model(), q), atol=1e-12)


def _mesh_poses(path_or_text: str, Q: np.ndarray, joint_names) -> dict:
    """(role, filename) -> (N, 4, 4) world poses of each mesh (link FK by Pinocchio, origins and
    scales as yourdfpy parses the file; the mesh files are not opened)."""
    yourdfpy = pytest.importorskip("yourdfpy")
    import io

    text = Path(path_or_text).read_text() if path_or_text.endswith(".urdf") else path_or_text
    urdf = yourdfpy.URDF.load(io.StringIO(text), build_scene_graph=False, load_meshes=False,
                              load_collision_meshes=False)
    elements = [(link.name, role, element) for link in urdf.robot.links
                for role, group in (("visual", link.visuals), ("collision", link.collisions))
                for element in group if element.geometry.mesh is not None]
    model = pin.buildModelFromXML(text)
    links = sorted({name for name, _, _ in elements})
    poses = dict(zip(links, np.moveaxis(_pinocchio_frames(model, joint_names, links, Q), 1, 0),
                     strict=True))
    out = {}
    for name, role, element in elements:
        origin = np.eye(4) if element.origin is None else element.origin
        scale = element.geometry.mesh.scale
        out[(role, element.geometry.mesh.filename)] = (poses[name] @ origin,
                                                       np.broadcast_to(1.0 if scale is None
                                                                       else scale, 3))
    return out


def test_import_keeps_the_vendors_meshes_and_the_urdf_writes_them_back(tmp_path: Path):
    """Every mesh of the UR5 description: same file, scale and world pose (1e-12) in the URDF we
    write from the imported model, also after the model file round trip."""
    imported = model_from_urdf(VENDOR)
    assert len(imported.model.meshes) == 14  # visual and collision of 7 bodies
    assert any("kept 14 visual and collision mesh references" in n for n in imported.notes)
    reread = model_from_yaml(model_to_yaml(imported.model))
    assert [m.filename for m in reread.meshes] == [m.filename for m in imported.model.meshes]
    Q = imported.model.random_configurations(30, np.random.default_rng(9))
    truth = _mesh_poses(str(VENDOR), Q, UR_JOINTS)
    for model in (imported.model, reread):
        ours = _mesh_poses(urdf_from_model(model), Q, model.joint_names)
        assert set(ours) == set(truth)
        for key, (pose, scale) in truth.items():
            np.testing.assert_allclose(ours[key][0], pose, atol=1e-12, err_msg=str(key))
            np.testing.assert_array_equal(ours[key][1], scale)
    assert "<mesh" not in urdf_from_model(imported.model, meshes=False)
    assert "<mesh" not in Kinematics(imported.model).full_urdf  # Pinocchio never opens them


def test_bad_mesh_entries_are_one_line():
    text = model_to_yaml(model_from_urdf(VENDOR).model)
    for old, new, key in (("role: visual", "role: drawing", "meshes[0].role"),
                          ("link: base_link", "link: wrist", "meshes[0].link"),
                          ("scale: [1.0, 1.0, 1.0]", "scale: [1.0, -1.0, 1.0]", "meshes[0].scale")):
        with pytest.raises(ModelFileError) as error:
            model_from_yaml(text.replace(old, new, 1))
        assert key in str(error.value) and "\n" not in str(error.value)


def test_ros_package_of_an_imported_arm_depends_on_the_mesh_package(tmp_path: Path):
    from powerball_pin.export.ros_package import write_ros_package

    model = model_from_urdf(VENDOR).model
    write_ros_package(model, tmp_path / "ur5_imported")
    root = tmp_path / "ur5_imported"
    package_xml = (root / "package.xml").read_text()
    assert "<exec_depend>ur_description</exec_depend>" in package_xml
    urdf = next((root / "urdf").glob("*.urdf")).read_text()
    assert urdf.count("package://ur_description/meshes/ur5/") == 14
    assert '<link name="flange"/>' in urdf and '<link name="tool0"/>' in urdf


def test_mjcf_of_an_imported_arm_keeps_cylinders_and_says_so():
    mujoco = pytest.importorskip("mujoco")
    from powerball_pin.export.mjcf import mjcf_from_model

    model = model_from_urdf(VENDOR).model
    export = mjcf_from_model(model)
    assert "ur_description" not in export.xml
    assert any("14 mesh references are not written" in note for note in export.notes)
    compiled = mujoco.MjModel.from_xml_string(export.xml)
    sites = {compiled.site(i).name for i in range(compiled.nsite)}
    assert {"dh_flange", "flange", "tool0"} <= sites


def test_dh_json_version_1_frames_on_flange_keep_their_place(tmp_path: Path):
    from powerball_pin.export.dh_json import dh_json_text, model_from_dh_json

    model = model_from_yaml(_format_1_text())
    data = json.loads(dh_json_text(model))
    assert data["version"] == 2 and {f["parent"] for f in data["frames"]} == {"dh_flange", "tool"}
    data["version"] = 1
    for frame in data["frames"]:
        frame["parent"] = "flange" if frame["parent"] == "dh_flange" else frame["parent"]
    back = model_from_dh_json(text=json.dumps(data))
    Q = model.random_configurations(5, np.random.default_rng(10))
    np.testing.assert_allclose(forward_kinematics_dh(back, Q, "marker_2"),
                               forward_kinematics_dh(model, Q, "marker_2"), atol=1e-15)
    data["version"] = 2  # a version-2 table on 'flange' is refused, naming dh_flange
    with pytest.raises(ValueError, match="dh_flange"):
        model_from_dh_json(text=json.dumps(data))
