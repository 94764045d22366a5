"""Pose types, Jacobian references, ``load_robot(path)`` and model equality (issue 24).

Poses: a 4x4 array, ``pin.SE3``, scipy ``RigidTransform`` and :class:`Pose` (position and a named
quaternion order) give the same IK; the quaternions come from Pinocchio and scipy, not from our
conversion.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import perturbed_model as gross_model

from powerball_pin import default_model, load_model, save_model
from powerball_pin.errors import ModelError
from powerball_pin.ik import solve_ik, solve_ik_batch
from powerball_pin.ik.compensation import solve_ik_compensated
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.robot_wrapper import load_robot
from powerball_pin.model.transforms import Pose, as_transform

Q = np.array([-1.950, -0.717, -2.081, 2.575, 1.634, 0.938])  # thesis Table 4.2


def _rigid_transform():
    transform = pytest.importorskip("scipy.spatial.transform")
    if not hasattr(transform, "RigidTransform"):
        pytest.skip("scipy < 1.16 has no RigidTransform")
    return transform.RigidTransform


@pytest.fixture(scope="module")
def model():
    return default_model()


@pytest.fixture(scope="module")
def target(model):
    return Kinematics(model).transform_frame_to_world(Q)


def _solutions(result):
    return np.array([solution.q for solution in result.solutions])


def _pose_forms(target):
    """The same pose in every accepted form, with quaternions from Pinocchio and scipy."""
    from scipy.spatial.transform import Rotation

    se3 = pin.SE3(target)
    xyzw_pin = pin.Quaternion(target[:3, :3]).coeffs()  # Eigen's coeffs(): x, y, z, w
    xyzw_scipy = Rotation.from_matrix(target[:3, :3]).as_quat()  # scipy: x, y, z, w
    forms = {
        "list of lists": target.tolist(),
        "pin.SE3": se3,
        "Pose wxyz (pin)": Pose(target[:3, 3], quaternion_wxyz=np.roll(xyzw_pin, 1)),
        "Pose xyzw (pin coeffs)": Pose(se3.translation, quaternion_xyzw=xyzw_pin),
        "Pose xyzw (scipy)": Pose(target[:3, 3].tolist(), quaternion_xyzw=xyzw_scipy.tolist()),
    }
    try:
        forms["RigidTransform"] = _rigid_transform().from_matrix(target)
    except pytest.skip.Exception:
        pass
    return forms


def test_every_pose_form_gives_the_same_ik(model, target):
    reference = _solutions(solve_ik(model, target))
    assert len(reference) == 8
    for label, pose in _pose_forms(target).items():
        np.testing.assert_allclose(as_transform(pose), target, atol=1e-12, err_msg=label)
        np.testing.assert_allclose(_solutions(solve_ik(model, pose)), reference, atol=1e-9,
                                   err_msg=label)


def test_rigid_transform_single_and_stacked(model):
    rigid_transform = _rigid_transform()
    kinematics = Kinematics(model)
    q = model.random_configurations(6, np.random.default_rng(5))
    targets = kinematics.transforms_frame_to_world(q)
    single = solve_ik(model, rigid_transform.from_matrix(targets[0]))
    np.testing.assert_allclose(_solutions(single), _solutions(solve_ik(model, targets[0])))
    batch = solve_ik_batch(model, rigid_transform.from_matrix(targets))
    np.testing.assert_array_equal(batch.valid, solve_ik_batch(model, targets).valid)


def test_batched_poses_list_of_se3_and_batched_pose(model):
    kinematics = Kinematics(model)
    q = model.random_configurations(8, np.random.default_rng(6))
    targets = kinematics.transforms_frame_to_world(q)
    reference = solve_ik_batch(model, targets)
    quaternions_xyzw = np.array([pin.Quaternion(t[:3, :3]).coeffs() for t in targets])
    for label, poses in {
        "list of pin.SE3": [pin.SE3(t) for t in targets],
        "batched Pose": Pose(targets[:, :3, 3], quaternion_xyzw=quaternions_xyzw),
        "list of Pose": [Pose(t[:3, 3], quaternion_xyzw=x)
                         for t, x in zip(targets, quaternions_xyzw, strict=True)],
    }.items():
        batch = solve_ik_batch(model, poses)
        np.testing.assert_array_equal(batch.valid, reference.valid, err_msg=label)
        np.testing.assert_allclose(batch.q[batch.valid], reference.q[reference.valid], atol=1e-9,
                                   err_msg=label)


def test_compensated_ik_takes_the_pose_types(target):
    compliant = default_model().with_compliances(np.full(6, 1e-4))
    matrix = solve_ik_compensated(compliant, target)
    for pose in (pin.SE3(target), Pose(target[:3, 3], quaternion_xyzw=pin.Quaternion(
            target[:3, :3]).coeffs())):
        other = solve_ik_compensated(compliant, pose)
        assert [s.topology for s in other] == [s.topology for s in matrix]
        np.testing.assert_allclose([s.q_commanded for s in other],
                                   [s.q_commanded for s in matrix], atol=1e-9)


def test_ambiguous_or_bad_poses_are_refused_in_one_line(model, target):
    position, quaternion = target[:3, 3], pin.Quaternion(target[:3, :3]).coeffs()
    cases = [
        ((position, quaternion), "does not name the quaternion order"),
        ((position.tolist(), quaternion.tolist()), "does not name the quaternion order"),
        ("a string", "must be a 4x4"),
    ]
    for pose, message in cases:
        with pytest.raises(ModelError, match=message) as caught:
            solve_ik(model, pose)
        assert "\n" not in str(caught.value)
    from scipy.spatial.transform import Rotation

    with pytest.raises(ModelError, match="a rotation alone is not a pose"):
        solve_ik(model, Rotation.from_matrix(target[:3, :3]))
    with pytest.raises(ModelError, match="one quaternion"):
        Pose(position, quaternion_wxyz=quaternion, quaternion_xyzw=quaternion)
    with pytest.raises(ModelError, match="one quaternion"):
        Pose(position)
    with pytest.raises(ModelError, match="unit quaternion, its norm is 2"):
        Pose(position, quaternion_xyzw=2 * quaternion)
    with pytest.raises(ModelError, match="shape"):
        Pose(position[:2], quaternion_wxyz=quaternion)
    with pytest.raises(ModelError, match="NaN"):
        Pose([np.nan, 0, 0], quaternion_wxyz=[1, 0, 0, 0])


def test_pose_orders_are_not_interchangeable(target):
    """The same four numbers read in the two orders are two different rotations (the keyword
    matters)."""
    xyzw = pin.Quaternion(target[:3, :3]).coeffs()
    right = Pose(target[:3, 3], quaternion_xyzw=xyzw).transform()
    wrong = Pose(target[:3, 3], quaternion_wxyz=xyzw).transform()
    np.testing.assert_allclose(right, target, atol=1e-12)
    assert np.abs(wrong - target).max() > 0.1


def test_jacobian_references_match_pinocchio():
    model = gross_model(default_model(), np.random.default_rng(7))
    kinematics = Kinematics(model)
    full = pin.buildModelFromXML(kinematics.full_urdf)  # every frame a Pinocchio frame
    data = full.createData()
    q = model.random_configurations(1, np.random.default_rng(8))[0]
    names = {"local": pin.LOCAL, "world": pin.WORLD, "local_world_aligned": pin.LOCAL_WORLD_ALIGNED}
    for frame in ("dh_flange", "tool0", "marker_1", "link_3"):
        frame_id = full.getFrameId(frame)
        pin.computeJointJacobians(full, data, q)
        pin.updateFramePlacements(full, data)
        for name, value in names.items():
            truth = pin.getFrameJacobian(full, data, frame_id, value)
            for reference in (name, value):
                np.testing.assert_allclose(kinematics.frame_jacobian(q, frame, reference), truth,
                                           atol=1e-12, err_msg=f"{frame} {reference}")
                np.testing.assert_allclose(
                    kinematics.frame_jacobian_reference(q, frame, reference), truth, atol=1e-12)
        # "world" is the velocity at the world origin, not at the frame origin:
        # v_world = v_origin - omega x p (the documented relation)
        world = kinematics.frame_jacobian(q, frame, "world")
        aligned = kinematics.frame_jacobian(q, frame, "local_world_aligned")
        p = kinematics.transform_frame_to_world(q, frame)[:3, 3]
        np.testing.assert_allclose(world[3:], aligned[3:], atol=1e-12)
        np.testing.assert_allclose(world[:3], aligned[:3] - np.cross(aligned[3:].T, p).T,
                                   atol=1e-12)
        assert np.abs(world - aligned).max() > 1e-3
    with pytest.raises(ModelError, match="reference must be one of local, local_world_aligned"):
        kinematics.frame_jacobian(q, "dh_flange", "global")


def test_load_robot_takes_a_model_or_a_path(tmp_path):
    model = gross_model(default_model(), np.random.default_rng(9))
    path = tmp_path / "arm.yaml"
    save_model(model, path)
    from_model, from_path, from_text = load_robot(model), load_robot(path), load_robot(str(path))
    q = model.random_configurations(1, np.random.default_rng(10))[0]
    for robot in (from_path, from_text):
        assert [f.name for f in robot.model.frames] == [f.name for f in from_model.model.frames]
        for frame in ("marker_1", "tool0", "link_4"):
            np.testing.assert_allclose(
                robot.framePlacement(q, robot.model.getFrameId(frame)).homogeneous,
                from_model.framePlacement(q, from_model.model.getFrameId(frame)).homogeneous,
                atol=1e-12,
            )
    with pytest.raises(ModelError, match="RobotModel or a model file path, got int"):
        load_robot(3)  # type: ignore[arg-type]
    with pytest.raises(ModelError, match=r"missing\.yaml"):
        load_robot(tmp_path / "missing.yaml")


def test_robot_model_value_equality_and_hash(tmp_path):
    rng = np.random.default_rng(11)
    model = gross_model(default_model(), rng)
    rebuilt = model.with_dh_table(model.dh_table().copy()).with_base(
        model.transform_base_to_world.copy()
    )
    assert rebuilt is not model and rebuilt == model and hash(rebuilt) == hash(model)
    assert default_model() == default_model() and hash(default_model()) == hash(default_model())
    path = tmp_path / "arm.yaml"
    save_model(model, path)
    loaded = load_model(path)  # (the file's base is roll-pitch-yaw: not the same bits as ``model``)
    assert load_model(path) == loaded and hash(load_model(path)) == hash(loaded)
    moved = model.transform_base_to_world.copy()
    moved[0, 3] += 1e-12  # one entry, by 1e-12 m
    different = [
        model.with_base(moved),
        model.with_frames(model.frames[:1]),
        model.with_compliances(np.full(6, 1e-5)),
        model.with_betas(np.r_[0.0, 1e-9, 0.0, 0.0, 0.0, 0.0]),
    ]
    for other in different:
        assert other != model
    table = {model: "gross", default_model(): "nominal"}
    assert table[rebuilt] == "gross" and len({model, rebuilt, default_model()}) == 2
    assert model.frames[0] == rebuilt.frames[0] and hash(model.frames[0]) == hash(rebuilt.frames[0])
    assert model != "a model" and (model == 3) is False


def test_docs_ik_frames_example_runs():
    """docs/ik.md's "Frames and pose types" example runs as written, and its forms agree."""
    from conftest import REPO_ROOT

    document = (REPO_ROOT / "docs" / "ik.md").read_text()
    section = document.split("### Frames and pose types", 1)[1]
    code = section.split("```python\n", 1)[1].split("```", 1)[0]
    namespace: dict = {}
    exec(compile(code, "docs/ik.md (frames and pose types)", "exec"), namespace)
    reference = _solutions(namespace["by_matrix"])
    assert len(reference) == 8
    for name in ("by_se3", "by_pose", "by_scipy"):
        np.testing.assert_allclose(_solutions(namespace[name]), reference, atol=1e-9)
    assert namespace["batch"].valid.any(axis=1).all()


def test_with_base_takes_the_pose_types(target):
    model = default_model()
    xyzw = pin.Quaternion(target[:3, :3]).coeffs()
    for base in (pin.SE3(target), Pose(target[:3, 3], quaternion_xyzw=xyzw), target.tolist()):
        placed = model.with_base(base)
        np.testing.assert_allclose(placed.transform_base_to_world, target, atol=1e-12)
        np.testing.assert_allclose(Kinematics(placed).transform_frame_to_world(np.zeros(6), "base"),
                                   target, atol=1e-12)
    with pytest.raises(ModelError, match=r"one 4x4 transform, got shape \(2, 4, 4\)"):
        model.with_base([target, target])
