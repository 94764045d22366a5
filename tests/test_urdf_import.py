"""URDF import (issue 29 item 1): vendor descriptions no one here wrote, as standard-DH model files.

Truth is Pinocchio on the original URDF: the imported model's FK (our NumPy DH chain, and the
model file written and read back) equals it to 1e-12 m / rad for the tip link and every link
fixed to it, over random configurations inside the limits. The files are ROS-Industrial's and
example-robot-data's (tests/data/vendor_urdf/README.md: sources, commits, licences).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from powerball_pin.export.urdf_import import UrdfImportError, model_from_urdf  # noqa: E402
from powerball_pin.model.dh_kinematics import forward_kinematics_dh  # noqa: E402
from powerball_pin.model.model_file import model_from_yaml, model_to_yaml  # noqa: E402

VENDOR = Path(__file__).parent / "data" / "vendor_urdf"
FILES = sorted(VENDOR.glob("*.urdf"))


def _pinocchio_poses(path: Path, joint_names: list[str], links: list[str], Q: np.ndarray):
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    index = [model.joints[model.getJointId(name)].idx_q for name in joint_names]
    frames = [model.getFrameId(link) for link in links]
    poses = np.empty((len(Q), len(links), 4, 4))
    for n, q in enumerate(Q):
        configuration = pin.neutral(model)
        configuration[index] = q
        pin.framesForwardKinematics(model, data, configuration)
        poses[n] = [data.oMf[f].homogeneous for f in frames]
    return poses


def _imported_poses(model, names: list[str], Q: np.ndarray) -> np.ndarray:
    flange = forward_kinematics_dh(model, Q)
    return np.stack([flange @ model.transform_frame_to_flange(name) for name in names], axis=1)


def test_the_vendor_files_are_there():
    assert {f.stem for f in FILES} >= {"abb_irb2400", "fanuc_m10ia", "kuka_kr16_2",
                                        "ur5_universal_robot", "ur5_example_robot_data"}


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_imported_fk_equals_the_urdf_fk(path: Path):
    imported = model_from_urdf(path)
    model = imported.model
    # every imported fixed frame is a URDF link (renamed urdf_X when our model generates X)
    links = [frame.name.removeprefix("urdf_") for frame in model.frames]
    assert imported.tip_link in links or "tool0" in links
    Q = model.random_configurations(300, np.random.default_rng(7))
    truth = _pinocchio_poses(path, model.joint_names, links, Q)
    ours = _imported_poses(model, [frame.name for frame in model.frames], Q)
    np.testing.assert_allclose(ours, truth, rtol=0, atol=1e-12)
    # the model file holds it exactly
    reread = model_from_yaml(model_to_yaml(model))
    np.testing.assert_allclose(forward_kinematics_dh(reread, Q), forward_kinematics_dh(model, Q),
                               rtol=0, atol=1e-15)
    lower, upper = model.joint_limits()
    assert np.all(lower < upper) and np.all(model.velocity_limits() > 0)


@pytest.mark.parametrize("stem", ["abb_irb2400", "fanuc_m10ia", "kuka_kr16_2",
                                  "ur5_example_robot_data"])
def test_tool0_of_the_import_is_the_vendors(stem: str):
    """Where the URDF's tool0 lies on axis 6, the model's flange (and so its tool0) is it."""
    imported = model_from_urdf(VENDOR / f"{stem}.urdf")
    Q = imported.model.random_configurations(50, np.random.default_rng(1))
    truth = _pinocchio_poses(VENDOR / f"{stem}.urdf", imported.model.joint_names, ["tool0"], Q)
    np.testing.assert_allclose(forward_kinematics_dh(imported.model, Q), truth[:, 0], atol=1e-9)


def test_imported_arms_are_solved_by_their_closed_form():
    from powerball_pin.ik import solve_ik

    for stem in ("abb_irb2400", "kuka_kr16_2", "ur5_universal_robot"):
        model = model_from_urdf(VENDOR / f"{stem}.urdf").model
        rng = np.random.default_rng(3)
        for q in model.random_configurations(20, rng):
            result = solve_ik(model, forward_kinematics_dh(model, q))
            assert min(np.abs(np.angle(np.exp(1j * (s.q - q)))).max()
                       for s in result.solutions) < 1e-8, stem


def test_nearly_parallel_axes_become_a_hayati_beta(tmp_path: Path):
    text = (VENDOR / "abb_irb2400.urdf").read_text()
    # tilt joint 3's frame by 2e-4 rad about x: axes 2 and 3 are no longer exactly parallel
    tilted = text.replace('<origin rpy="0 0 0" xyz="0 0 0.705"/>',
                          '<origin rpy="0.0002 0 0" xyz="0 0 0.705"/>')
    assert tilted != text
    path = tmp_path / "tilted.urdf"
    path.write_text(tilted)
    imported = model_from_urdf(path)
    assert abs(imported.model.betas()[1]) == pytest.approx(2e-4, rel=1e-6)
    assert any("Hayati beta_2" in note for note in imported.notes)
    Q = imported.model.random_configurations(100, np.random.default_rng(2))
    names = [frame.name for frame in imported.model.frames]
    truth = _pinocchio_poses(path, imported.model.joint_names,
                             [n.removeprefix("urdf_") for n in names], Q)
    np.testing.assert_allclose(_imported_poses(imported.model, names, Q), truth, atol=1e-12)


def test_chains_that_are_not_6r_are_refused_in_one_line(tmp_path: Path):
    text = (VENDOR / "kuka_kr16_2.urdf").read_text()
    prismatic = text.replace('name="joint_a3" type="revolute"', 'name="joint_a3" type="prismatic"')
    (tmp_path / "prismatic.urdf").write_text(prismatic)
    with pytest.raises(UrdfImportError, match=r"chains of six revolute joints|prismatic"):
        model_from_urdf(tmp_path / "prismatic.urdf")
    with pytest.raises(UrdfImportError, match="no link 'gripper'"):
        model_from_urdf(VENDOR / "kuka_kr16_2.urdf", tip_link="gripper")
    with pytest.raises(UrdfImportError, match="3 revolute joints"):
        model_from_urdf(VENDOR / "kuka_kr16_2.urdf", tip_link="link_3")
    (tmp_path / "broken.urdf").write_text("<robot name='x'><link name='a'>")
    with pytest.raises(UrdfImportError, match="not a readable URDF"):
        model_from_urdf(tmp_path / "broken.urdf")


def _run(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "powerball_pin", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_import_calibrate_and_export_back(tmp_path: Path):
    """The issue's end-to-end check on the KUKA: import, simulate a perturbed arm (30 static
    poses, 0.03 mm), calibrate, export the URDF, load it in Pinocchio and yourdfpy."""
    yourdfpy = pytest.importorskip("yourdfpy")
    urdf = str(VENDOR / "kuka_kr16_2.urdf")
    done = _run("import", "urdf", urdf, "-o", "kr16.yaml", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert "urdf_tool0" in (tmp_path / "kr16.yaml").read_text()
    assert _run("import", "urdf", urdf, "--tip", "link_3", "-o", "x.yaml",
                cwd=tmp_path).stderr.count("\n") == 1
    done = _run("simulate", "-o", "data", "--model", "kr16.yaml", "--sequence", "static-poses",
                "--poses", "30", "--noise-mm", "0.03", "--dropout", "0", "--seed", "4",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    done = _run("calibrate", "data", "-o", "cal", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    report = json.loads((tmp_path / "cal" / "report.json").read_text())
    held_out = report["held_out"]  # poses the fit never saw: 8 mm nominal, noise floor after
    assert held_out["after"]["rms_m"] < 0.1 * held_out["before"]["rms_m"]
    assert held_out["after"]["rms_m"] < 1e-4
    done = _run("export", "urdf", "--model", "cal/model_calibrated.yaml", "-o", "back.urdf",
                cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    back = pin.buildModelFromUrdf(str(tmp_path / "back.urdf"))
    assert back.nq == 6 and back.existFrame("urdf_tool0")
    assert len(yourdfpy.URDF.load(str(tmp_path / "back.urdf"), load_meshes=False,
                                  build_scene_graph=False).robot.joints) >= 6
