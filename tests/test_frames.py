"""Every frame Pinocchio's model knows, through the one frame resolution
(:func:`powerball_pin.model.dh_kinematics.frame_attachment`): NumPy FK against Pinocchio, IK of the
frames rigid to the flange against Pinocchio's FK of that frame, the frames IK refuses, and
``powerball fk / ik --frame``."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import DATA_DIR, random_transform
from conftest import perturbed_model as gross_model

from powerball_pin import FixedFrame, default_model, load_model
from powerball_pin.cli import main
from powerball_pin.errors import ModelError, UnknownNameError
from powerball_pin.ik import solve_ik, solve_ik_batch
from powerball_pin.model.dh_kinematics import (
    forward_kinematics_dh,
    frame_attachment,
    frame_names,
    transform_frame_to_flange,
)
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.model.urdf import transform_tool0_to_flange

RIGID = ("dh_flange", "flange", "tool0", "link_6", "tool", "marker_1")
MOVING = ("world", "base_link", "base", "link_1", "link_2", "link_3", "link_4", "link_5")


def _with_frames(model, rng):
    """``model`` on a random base with a tool and a marker on the tool."""
    tool = FixedFrame("tool", "dh_flange", random_transform(rng, 0.1))
    marker = FixedFrame("marker_1", "tool", random_transform(rng, 0.05))
    return model.with_base(random_transform(rng)).with_frames((tool, marker))


def _flipped_flange(model):
    """``model`` with d6 negated: the DH flange z points into the arm, so ``tool0`` is turned half a
    revolution about x (the shipped models all have tool0 = flange)."""
    table = model.dh_table()
    table[5, 1] = -table[5, 1]
    flipped = model.with_dh_table(table)
    assert not np.allclose(transform_tool0_to_flange(flipped), np.eye(4))
    return flipped


@pytest.fixture(scope="module")
def arms():
    rng = np.random.default_rng(24)
    nominal = default_model()
    ur5 = load_model(DATA_DIR / "ur5_standard_dh.yaml")
    return {
        "UR5, flange z into the wrist": _flipped_flange(ur5),
        "gross Powerball": gross_model(nominal, rng),
        "calibrated Powerball": _with_frames(perturbed_model(nominal, rng), rng),
        "UR5 on a base": _with_frames(ur5, rng),
        "nominal Powerball": nominal,
    }


def test_frame_names_are_pinocchios_body_frames(arms):
    for model in arms.values():
        full, _ = Kinematics(model).full_model()  # fixed frames as Pinocchio frames (issue 25)
        body = {f.name for f in full.frames if f.type == pin.FrameType.BODY}
        assert set(frame_names(model)) == body
        assert len(frame_names(model)) == len(body)


def test_forward_kinematics_dh_every_frame_matches_pinocchio(arms):
    rng = np.random.default_rng(1)
    for label, model in arms.items():
        kinematics = Kinematics(model)
        q = model.random_configurations(50, rng)
        for frame in frame_names(model):
            numpy_poses = forward_kinematics_dh(model, q, frame)
            pinocchio_poses = kinematics.transforms_frame_to_world(q, frame)
            assert np.abs(numpy_poses - pinocchio_poses).max() < 1e-12, (label, frame)
            single = forward_kinematics_dh(model, q[0], frame)
            assert single.shape == (4, 4)
            assert np.abs(single - pinocchio_poses[0]).max() < 1e-12, (label, frame)


def test_link_frames_follow_an_overriding_dh_table(arms):
    """With ``dh_table=`` the link frames (and tool0) come from that table, as the chain does."""
    model = arms["nominal Powerball"]
    other = arms["gross Powerball"]
    q = model.random_configurations(5, np.random.default_rng(2))
    for frame in ("link_3", "link_6", "tool0"):
        overridden = forward_kinematics_dh(
            model.with_base(other.transform_base_to_world), q, frame, dh_table=other.dh_table(),
            beta=other.betas(),
        )
        truth = Kinematics(other.with_frames(())).transforms_frame_to_world(q, frame)
        assert np.abs(overridden - truth).max() < 1e-12, frame


def test_attachment_of_each_kind(arms):
    model = arms["UR5 on a base"]
    assert frame_attachment(model, "world")[0] == -1
    assert frame_attachment(model, "base")[0] == frame_attachment(model, "base_link")[0] == 0
    assert frame_attachment(model, "link_4")[0] == 4
    k, tool0 = frame_attachment(model, "tool0")
    assert k == 6
    np.testing.assert_array_equal(tool0, transform_tool0_to_flange(model))
    with pytest.raises(UnknownNameError, match="known frames: world, base_link, base, link_1"):
        frame_attachment(model, "link_7")
    with pytest.raises(UnknownNameError, match="unknown frame 'link_01'"):
        frame_attachment(model, "link_01")


def test_ik_of_every_rigid_frame_reaches_the_target_in_pinocchio(arms):
    """solve_ik(frame=F): Pinocchio's FK of F at each solution is the target, and the solutions
    are those of the flange target the frame implies (a peer: the flange IK)."""
    rng = np.random.default_rng(3)
    for label in ("calibrated Powerball", "UR5 on a base", "UR5, flange z into the wrist",
                  "nominal Powerball"):
        model = arms[label]
        kinematics = Kinematics(model)
        for q in model.random_configurations(4, rng):
            flange_result = solve_ik(model, kinematics.transform_frame_to_world(q, "dh_flange"))
            for frame in RIGID:
                if frame not in frame_names(model):
                    continue
                target = kinematics.transform_frame_to_world(q, frame)
                result = solve_ik(model, target, frame=frame)
                assert result.found, (label, frame)
                assert len(result.solutions) == len(flange_result.solutions), (label, frame)
                for solution in result.solutions:
                    reached = kinematics.transform_frame_to_world(np.array(solution.q), frame)
                    assert np.abs(reached - target).max() < 1e-9, (label, frame)


def test_ik_batch_of_rigid_frames(arms):
    rng = np.random.default_rng(4)
    model = arms["calibrated Powerball"]
    kinematics = Kinematics(model)
    q = model.random_configurations(20, rng)
    for frame in ("tool0", "link_6", "marker_1"):
        targets = kinematics.transforms_frame_to_world(q, frame)
        batch = solve_ik_batch(model, targets, frame=frame)
        assert batch.valid.any(axis=1).all(), frame
        n, b = np.nonzero(batch.valid)
        reached = forward_kinematics_dh(model, batch.q[n, b], frame)
        assert np.abs(reached - targets[n]).max() < 1e-9, frame


def test_ik_refuses_frames_that_move_with_fewer_joints(arms):
    model = arms["calibrated Powerball"]
    target = forward_kinematics_dh(model, np.zeros(6))
    for frame in MOVING:
        for solve in (solve_ik, solve_ik_batch):
            with pytest.raises(ModelError) as caught:
                solve(model, target, frame=frame)
            message = str(caught.value)
            assert "\n" not in message and repr(frame) in message
            assert "rigid to the flange" in message and "tool0" in message and "marker_1" in message
    with pytest.raises(KeyError, match="unknown frame 'camera'"):
        solve_ik(model, target, frame="camera")
    np.testing.assert_allclose(
        transform_frame_to_flange(model, "marker_1"), model.transform_frame_to_flange("marker_1")
    )


def test_cli_fk_and_ik_with_frames(arms, capsys, tmp_path):
    from powerball_pin import save_model

    model = arms["UR5, flange z into the wrist"]  # tool0 is turned: not the flange
    path = tmp_path / "ur5.yaml"
    save_model(model, path)
    q = [0.3, -1.2, 1.1, -0.4, 1.3, 0.2]
    kinematics = Kinematics(model)
    for frame in ("tool0", "link_3", "base", "world"):
        assert main(["fk", *map(str, q), "--model", str(path), "--frame", frame, "--json"]) == 0
        pose = np.array(json.loads(capsys.readouterr().out)["transform_frame_to_world"])
        np.testing.assert_allclose(pose, kinematics.transform_frame_to_world(q, frame), atol=1e-12)
    target = kinematics.transform_frame_to_world(q, "tool0")
    matrix = [repr(float(x)) for x in target.reshape(-1)]
    model_args = ["--model", str(path)]
    assert main(["ik", "--matrix", *matrix, *model_args, "--frame", "tool0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["frame"] == "tool0" and data["solutions"]
    for solution in data["solutions"]:
        reached = kinematics.transform_frame_to_world(solution["q"], "tool0")
        np.testing.assert_allclose(reached, target, atol=1e-9)
    assert main(["ik", "--matrix", *matrix, "--model", str(path), "--frame", "link_2"]) == 2
    error = capsys.readouterr().err.strip()
    assert len(error.splitlines()) == 1 and "'link_2' moves with joints 1-2 only" in error
    assert main(["fk", *map(str, q), "--frame", "gripper"]) == 2
    assert "known frames: world, base_link" in capsys.readouterr().err
