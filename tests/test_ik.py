"""Inverse kinematics (issue 3): analytic solutions against Pinocchio FK, Table 4.3, limits,
nearest selection, degenerate and unreachable cases, batch, refinement on non-nominal models."""

from __future__ import annotations

import math
import pickle
from dataclasses import fields, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from powerball_pin import FixedFrame, Kinematics, default_model, forward_kinematics_dh
from powerball_pin.ik import (
    TOPOLOGIES,
    IKResult,
    IKSolver,
    branch_index,
    geometry_deviation,
    nearest_nominal_geometry,
    nominal_geometry,
    solve_ik,
    solve_ik_batch,
    topology_code,
)
from powerball_pin.model.transforms import transform_from_xyz_rpy

TABLE_4_2 = np.array([-1.950, -0.717, -2.081, 2.575, 1.634, 0.938])
# thesis Table 4.3: columns are solutions 1..8, rows theta1..theta6, then the topology code
TABLE_4_3 = {
    "111": (1.191, 0.717, 2.081, -0.566, 1.634, 0.938),
    "110": (-1.951, 1.130, 2.081, 0.715, 2.186, -1.699),
    "011": (1.191, 0.717, 2.081, 2.575, -1.634, -2.203),
    "010": (-1.951, 1.130, 2.081, -2.427, -2.186, 1.443),
    "101": (1.191, -1.130, -2.081, -2.427, 2.186, -1.699),
    "100": (-1.951, -0.717, -2.081, 2.575, 1.634, 0.938),
    "001": (1.191, -1.130, -2.081, 0.714, -2.186, 1.443),
    "000": (-1.9506, -0.717, -2.0807, -0.567, -1.634, -2.203),
}


def angle_difference(a, b):
    return np.abs(np.remainder(np.asarray(a) - np.asarray(b) + np.pi, 2 * np.pi) - np.pi)


@pytest.fixture(scope="module")
def model():
    return default_model()


@pytest.fixture(scope="module")
def kinematics(model):
    return Kinematics(model)


def assert_reproduces(kinematics, solutions, target, frame="dh_flange", tolerance=1e-9):
    assert solutions
    for solution in solutions:
        pose = kinematics.transform_frame_to_world(solution.q, frame)
        assert np.abs(pose - target).max() < tolerance, solution.topology
        assert np.all(np.isfinite(solution.q))


# ------------------------------------------------------------------ topology codes, Table 4.3
def test_topology_codes_follow_table_4_3_order():
    assert TOPOLOGIES == ("111", "110", "011", "010", "101", "100", "001", "000")
    for k, code in enumerate(TOPOLOGIES):
        assert code == topology_code(
            shoulder_right=k % 2 == 0, elbow_up=k < 4, wrist_up=k in (0, 1, 4, 5)
        )
        assert branch_index(code) == k
    with pytest.raises(ValueError, match="unknown topology"):
        branch_index("121")


def test_table_4_3_reproduced_from_table_4_2(model, kinematics):
    target = kinematics.transform_frame_to_world(TABLE_4_2)
    result = solve_ik(model, target, respect_limits=False)
    assert result.method == "analytic"
    assert [s.topology for s in result.all_solutions] == list(TOPOLOGIES)
    for solution in result.all_solutions:
        assert np.abs(solution.q - TABLE_4_3[solution.topology]).max() < 2e-3, solution.topology
        assert not solution.singular
    assert_reproduces(kinematics, result.all_solutions, target)
    # the Table 4.2 configuration itself is "100" (shoulder left, elbow down, wrist up)
    assert np.abs(result.by_topology("100").q - TABLE_4_2).max() < 1e-12
    # all eight are inside the symmetric limits of appendix A
    assert len(result.solutions) == 8 and not result.dropped and result.reason is None


# ------------------------------------------------------------------ 10,000 random configurations
def test_ten_thousand_random_configurations(model, kinematics):
    rng = np.random.default_rng(20240503)
    q_true = model.random_configurations(10_000, rng)
    targets = forward_kinematics_dh(model, q_true)
    batch = solve_ik_batch(model, targets)
    assert batch.q.shape == (10_000, 8, 6) and batch.method == "analytic"
    assert batch.valid.all() and np.all(np.isfinite(batch.q))
    assert np.array_equal(batch.within_limits, model.within_limits(batch.q, 1e-10))
    # the original configuration is among the eight, and inside the limits
    difference = angle_difference(batch.q, q_true[:, None, :]).max(axis=2)
    found = difference.min(axis=1) < 1e-8
    assert found.all()
    assert batch.within_limits[np.arange(10_000), difference.argmin(axis=1)].all()
    # every solution reproduces the pose through Pinocchio
    flat = batch.q.reshape(-1, 6)
    poses = kinematics.transforms_frame_to_world(flat).reshape(10_000, 8, 4, 4)
    assert np.abs(poses - targets[:, None]).max() < 1e-9
    # the single-pose path gives the same solutions (first 300 poses)
    solver = IKSolver(model)
    for i in range(300):
        result = solver.solve(targets[i], respect_limits=False)
        assert len(result.all_solutions) == 8
        for solution in result.all_solutions:
            k = branch_index(solution.topology)
            assert angle_difference(solution.q, batch.q[i, k]).max() < 1e-9
        assert {s.topology for s in result.all_solutions if s.within_limits} == {
            TOPOLOGIES[k] for k in np.flatnonzero(batch.within_limits[i])
        }


def test_configuration_at_a_limit_near_singularities_is_within_limits(model, kinematics):
    """Found by hypothesis: q exactly at a limit next to the wrist / shoulder singularity comes back
    outside the limit by round-off (1e-10 .. 1e-6 rad); the limit check allows for the conditioning.
    """
    upper = model.joint_limits()[1]
    cases = [
        [0, 0, 1.35263017, 0, 2.44346095e-06, upper[5]],  # wrist near-singular, q6 at its limit
        [0, 0, upper[2], 0, 2.44346095e-06, upper[5]],  # and q3 at its limit
        [
            0,
            0,
            2.70526034e-06,
            upper[3],
            4.77238467e-03,
            0,
        ],  # wrist centre 0.8 um from axis 1, q4 at limit
        [0, 0, 2.70526034e-06, upper[3], 2.44346095e-06, 0],  # both
    ]
    for q in np.array(cases):
        target = kinematics.transform_frame_to_world(q)
        result = solve_ik(model, target, previous=q)
        assert result.nearest is not None, result.dropped
        assert angle_difference(result.nearest.q, q).max() < 1e-5
        assert_reproduces(kinematics, result.solutions, target)
        batch = solve_ik_batch(model, target[None])
        assert batch.within_limits[0, branch_index(result.nearest.topology)]


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=6, max_size=6))
def test_property_fk_of_ik_is_identity(model, kinematics, fractions):
    lower, upper = model.joint_limits()
    q = lower + (np.array(fractions) + 1.0) / 2.0 * (upper - lower)
    target = kinematics.transform_frame_to_world(q)
    result = solve_ik(model, target, previous=q)
    assert_reproduces(kinematics, result.all_solutions, target)
    sigma_min = np.linalg.svd(kinematics.frame_jacobian(q), compute_uv=False)[-1]
    if result.nearest is None:
        # q is inside the limits, so a solution within them is found, also at the triple
        # singularity (upright candle: q1 and q4 from previous, q6 follows). Accepted only within
        # round-off of two or three singularities at once with q at a limit (1e-7 rad from the
        # candle, measured on 40,000 such configurations: 16 misses, all with sigma_min < 2e-13):
        # there the angles are determined only to ~1e-7 rad and the limit check cannot tell
        assert sigma_min < 1e-12, f"no solution within limits for q = {q.tolist()}"
        return
    # the original configuration is found; at a singularity (a continuum) the nearest one may differ
    # from it, and close to one (hypothesis likes q at a limit with q3 or q5 ~ 1e-6) IK is only
    # determined to round-off amplified by 1 / sigma_min(J), compounded when two singularities are
    # near: there check the pose only
    if sigma_min > 1e-3:
        assert result.nearest.singular or angle_difference(result.nearest.q, q).max() < 1e-7
        assert (
            min(angle_difference(s.q, q).max() for s in result.all_solutions) < 1e-6
            or result.nearest.singular
        )


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=3, max_size=3),
    st.lists(st.floats(-math.pi, math.pi, allow_nan=False), min_size=3, max_size=3),
)
def test_property_arbitrary_poses_solved_or_explained(model, kinematics, xyz, rpy):
    target = transform_from_xyz_rpy(np.array(xyz) * 0.9 + (0.0, 0.0, 0.2), rpy)
    result = solve_ik(model, target, respect_limits=False)
    if result.all_solutions:
        assert_reproduces(kinematics, result.all_solutions, target)
    else:
        assert result.reason.startswith("unreachable")
        assert set(result.dropped) == set(TOPOLOGIES)


# ------------------------------------------------------------------ options: limits, nearest
def test_nearest_solution_and_sorting(model, kinematics):
    target = kinematics.transform_frame_to_world(TABLE_4_2)
    for code, angles in TABLE_4_3.items():
        previous = np.array(angles) + 0.05
        result = solve_ik(model, target, previous=previous)
        assert result.nearest.topology == code
        distances = [s.distance_to_previous for s in result.solutions]
        assert distances == sorted(distances)
        assert distances[0] == pytest.approx(np.linalg.norm(result.nearest.q - previous))
    assert solve_ik(model, target).nearest is None
    assert solve_ik(model, target).solutions[0].distance_to_previous is None


def test_joint_limit_filtering_reports_dropped(model, kinematics):
    rng = np.random.default_rng(7)
    solver = IKSolver(model)
    checked = 0
    for q in model.random_configurations(200, rng):
        target = kinematics.transform_frame_to_world(q)
        result = solver.solve(target)
        outside = [s for s in result.all_solutions if not s.within_limits]
        if not outside:
            continue
        checked += 1
        for solution in outside:
            assert not model.within_limits(solution.q)
            assert result.dropped[solution.topology].startswith("outside joint limits")
            assert solution not in result.solutions
        assert all(model.within_limits(s.q, 1e-10) for s in result.solutions)
        unfiltered = solver.solve(target, respect_limits=False)
        assert len(unfiltered.solutions) == len(unfiltered.all_solutions) == 8
    assert checked > 20


def test_dropped_reasons_formatted_on_read_name_the_joints_outside(model, kinematics):
    """The analytic path formats the "outside joint limits" reasons only when ``dropped`` is read.
    """
    lower, upper = model.joint_limits()
    checked = 0
    for q in model.random_configurations(40, np.random.default_rng(13)):
        result = solve_ik(model, kinematics.transform_frame_to_world(q))
        for solution in result.all_solutions:
            if solution.within_limits:
                assert solution.topology not in result.dropped
                continue
            checked += 1
            outside = [
                i for i in range(6) if not lower[i] - 1e-10 <= solution.q[i] <= upper[i] + 1e-10
            ]
            assert outside and result.dropped[
                solution.topology
            ] == "outside joint limits: " + "; ".join(
                f"{model.joint_names[i]} = {solution.q[i]:.4f} rad not in [{lower[i]:.4f}, "
                f"{upper[i]:.4f}]"
                for i in outside)
        assert list(result.dropped) == [code for code in TOPOLOGIES if code in result.dropped]
        # the same object as the dataclass constructor builds, and it pickles with its reasons
        rebuilt = IKResult(**{f.name: getattr(result, f.name) for f in fields(IKResult)})
        assert rebuilt.to_dict() == result.to_dict()
        unread = solve_ik(model, kinematics.transform_frame_to_world(q))
        assert pickle.loads(pickle.dumps(unread)).dropped == result.dropped
    assert checked > 20


def test_all_solutions_outside_limits_gives_reason(model, kinematics):
    target = kinematics.transform_frame_to_world(TABLE_4_2)
    joints = tuple(
        replace(j, lower=0.0, upper=0.1) if i == 4 else j for i, j in enumerate(model.joints)
    )
    narrow = replace(model, joints=joints)  # same geometry, joint 5 limited to [0, 0.1] rad
    result = solve_ik(narrow, target)
    assert result.solutions == [] and len(result.all_solutions) == 8
    assert result.reason == "all 8 solutions are outside the joint limits"
    assert all(
        reason.startswith("outside joint limits: joint_5") for reason in result.dropped.values()
    )


def test_angles_wrapped_into_wide_joint_ranges(model):
    joints = list(model.joints)
    joints[0] = replace(joints[0], lower=0.0, upper=2 * math.pi)  # joint 1 only in [0, 2 pi]
    joints[5] = replace(
        joints[5], lower=-3 * math.pi, upper=-math.pi
    )  # joint 6 only in [-3 pi, -pi]
    wide = replace(model, joints=tuple(joints))
    kinematics = Kinematics(wide)
    target = kinematics.transform_frame_to_world(TABLE_4_2)
    result = solve_ik(wide, target)
    assert len(result.solutions) == 8
    for solution in result.solutions:
        assert 0.0 <= solution.q[0] <= 2 * math.pi and -3 * math.pi <= solution.q[5] <= -math.pi
    assert_reproduces(kinematics, result.solutions, target)
    batch = solve_ik_batch(wide, target[None])
    assert batch.within_limits.all()
    assert np.all((batch.q[..., 0] >= 0.0) & (batch.q[..., 5] <= -math.pi))


# ------------------------------------------------------------------ degenerate and unreachable
# cases
def test_unreachable_far_pose_gives_empty_result_with_reason(model):
    target = transform_from_xyz_rpy([2.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    result = solve_ik(model, target)
    assert result.solutions == [] and result.all_solutions == [] and not result.found
    assert result.reason.startswith("unreachable: the wrist centre is")
    assert set(result.dropped) == set(TOPOLOGIES)
    batch = solve_ik_batch(model, np.stack([target, forward_kinematics_dh(model, TABLE_4_2)]))
    assert not batch.valid[0].any() and batch.valid[1].all()
    assert np.all(batch.q[0] == 0.0) and np.all(np.isfinite(batch.q))


def test_unreachable_inside_the_folded_elbow(model):
    # wrist centre 1 cm above the shoulder: closer than |a2 - d4| = 4.5 cm
    target = np.eye(4)
    target[:3, 3] = (0.0, 0.0, 0.205 + 0.01 + 0.075)
    result = solve_ik(model, target)
    assert not result.found and result.reason.startswith("unreachable")


def test_wrist_singularity_keeps_theta4_from_previous(model, kinematics):
    q = np.array([0.4, 0.3, 1.1, 0.0, 0.0, 0.0])
    q[3], q[5] = 0.9, -0.2  # only q4 + q6 = 0.7 is determined when q5 = 0
    target = kinematics.transform_frame_to_world(q)
    for previous_q4 in (0.9, -1.3, 0.0):
        previous = np.array([0.4, 0.3, 1.1, previous_q4, 0.1, 0.0])
        result = solve_ik(model, target, previous=previous, respect_limits=False)
        singular = [s for s in result.all_solutions if s.singular]
        assert singular and len(result.all_solutions) == 8 - len(singular)
        for solution in (
            singular
        ):  # q5 = 0: q4 kept from previous, the wrist-down twin is the same configuration
            assert abs(solution.q[4]) < 1e-9 and "wrist" in solution.singularity
            assert solution.q[3] == pytest.approx(previous_q4, abs=1e-12)
            twin = ("0" if solution.topology[0] == "1" else "1") + solution.topology[1:]
            assert result.dropped[twin].startswith(f"same configuration as {solution.topology}")
        assert result.nearest.singular and result.nearest.q[3] == pytest.approx(
            previous_q4, abs=1e-12
        )
        assert result.nearest.q[3] + result.nearest.q[5] == pytest.approx(0.7, abs=1e-9)
        assert_reproduces(kinematics, result.all_solutions, target)
    without = solve_ik(model, target, respect_limits=False)  # no previous: q4 = 0
    assert all(s.q[3] == 0.0 for s in without.all_solutions if s.singular)


def test_shoulder_singularity_keeps_theta1_from_previous(model, kinematics):
    # wrist centre on axis 1: a2 sin q2 = d4 sin(q3 - q2), tan q2 = d4 sin q3 / (a2 + d4 cos q3)
    q3 = 1.0
    q2 = math.atan2(0.305 * math.sin(q3), 0.350 + 0.305 * math.cos(q3))
    rotation = transform_from_xyz_rpy([0, 0, 0], [0.3, -0.4, 0.2])
    wrist = kinematics.transform_frame_to_world([0.7, q2, q3, 0.0, 0.0, 0.0])
    target = np.eye(4)
    target[:3, :3] = rotation[:3, :3]
    target[:3, 3] = wrist[:3, 3] - 0.075 * wrist[:3, 2] + 0.075 * rotation[:3, 2]
    previous = np.array([0.7, q2, q3, 0.0, 0.5, 0.0])
    result = solve_ik(model, target, previous=previous, respect_limits=False)
    assert len(result.all_solutions) == 4
    for solution in result.all_solutions:
        assert solution.q[0] == pytest.approx(0.7, abs=1e-12)
        assert solution.singular and "shoulder" in solution.singularity
    assert all(
        result.dropped[code].startswith("same configuration as")
        for code in ("110", "010", "100", "000")
    )
    assert_reproduces(kinematics, result.all_solutions, target)


def test_stretched_elbow_reported_once(model, kinematics):
    q = np.array([0.3, 0.4, 0.0, 0.5, 0.6, 0.7])
    target = kinematics.transform_frame_to_world(q)
    result = solve_ik(model, target, respect_limits=False)
    assert len(result.all_solutions) == 4
    assert {s.topology[1] for s in result.all_solutions} == {"1"}  # elbow-up codes only
    for code in ("101", "100", "001", "000"):
        assert (
            result.dropped[code].startswith("same configuration as")
            and "elbow stretched" in result.dropped[code]
        )
    assert all(s.singular and abs(s.q[2]) < 1e-6 for s in result.all_solutions)
    assert_reproduces(kinematics, result.all_solutions, target)
    assert min(angle_difference(s.q, q).max() for s in result.all_solutions) < 1e-6


# ------------------------------------------------------------------ base transform and tool frame
def test_tool_frame_and_base_transform(model):
    tool = FixedFrame(
        "tool", "dh_flange", transform_from_xyz_rpy([0.01, -0.02, 0.12], [0.1, 0.2, -0.3])
    )
    moved = model.with_base(
        transform_from_xyz_rpy([0.5, -0.2, 0.8], [math.pi, 0.1, 0.4])
    ).with_frames((tool,))
    kinematics = Kinematics(moved)
    rng = np.random.default_rng(11)
    for q in moved.random_configurations(20, rng):
        target = kinematics.transform_frame_to_world(q, "tool")
        result = solve_ik(moved, target, frame="tool", previous=q)
        assert result.method == "analytic" and result.frame == "tool"
        assert_reproduces(kinematics, result.solutions, target, "tool")
        assert angle_difference(result.nearest.q, q).max() < 1e-8
    batch = solve_ik_batch(
        moved,
        kinematics.transforms_frame_to_world(moved.random_configurations(50, rng), "tool"),
        frame="tool",
    )
    assert batch.valid.all()
    with pytest.raises(KeyError, match="unknown frame"):
        solve_ik(moved, target, frame="camera")


def test_any_theta_offsets_stay_on_the_exact_analytic_path(model):
    """A nominal-type geometry with theta offsets on all six joints (not multiples of pi/2): the
    kernels fold them into their atan2 arguments; every branch reproduces the pose and the single
    and batch paths agree."""
    table = model.dh_table()
    table[:, 0] = (0.3, -0.2 - math.pi / 2, 0.7, 0.4, -0.5, 1.1)
    shifted = model.with_dh_table(table)
    kinematics = Kinematics(shifted)
    solver = IKSolver(shifted)
    assert solver.method == "analytic"
    q_true = shifted.random_configurations(200, np.random.default_rng(17))
    targets = forward_kinematics_dh(shifted, q_true)
    batch = solver.solve_batch(targets)
    assert batch.valid.all()
    assert (angle_difference(batch.q, q_true[:, None]).max(axis=2).min(axis=1) < 1e-8).all()
    poses = kinematics.transforms_frame_to_world(batch.q.reshape(-1, 6)).reshape(200, 8, 4, 4)
    assert np.abs(poses - targets[:, None]).max() < 1e-9
    assert np.array_equal(batch.within_limits, shifted.within_limits(batch.q, 1e-10))
    for i in range(0, 200, 10):
        result = solver.solve(targets[i], respect_limits=False)
        assert len(result.all_solutions) == 8
        for solution in result.all_solutions:
            assert (
                angle_difference(solution.q, batch.q[i, branch_index(solution.topology)]).max()
                < 1e-9
            )
            assert solution.within_limits == batch.within_limits[i, branch_index(solution.topology)]


# ------------------------------------------------------------------ non-nominal models: refinement
def test_geometry_classification(model):
    assert geometry_deviation(model) == 0.0 and nominal_geometry(model) is not None
    table = model.dh_table()
    table[2, 2] = 0.03  # a3 offset
    offset = model.with_dh_table(table)
    assert nominal_geometry(offset) is None
    seed = nearest_nominal_geometry(offset)
    assert seed.d4 == pytest.approx(math.hypot(0.305, 0.03))


@pytest.mark.parametrize("case", ["calibrated", "a3_offset"])
def test_refinement_reaches_tolerance(model, case):
    rng = np.random.default_rng(5)
    table = model.dh_table()
    if case == "calibrated":  # mm and mrad errors on all 24 DH values, like a calibrated arm
        table += rng.normal(0.0, 1e-3, table.shape)
    else:  # a second 6R arm with an elbow offset a3 and a longer forearm
        table[2, 2], table[3, 1] = 0.04, 0.33
    other = model.with_dh_table(table).with_base(
        transform_from_xyz_rpy([0.1, 0.0, 0.3], [0.0, 0.0, 0.5])
    )
    kinematics = Kinematics(other)
    solver = IKSolver(other)
    # an elbow offset a3 keeps the arm in the OPW family: closed form since issue 13
    method = "refined" if case == "calibrated" else "analytic"
    assert solver.method == method
    q_true = other.random_configurations(12, rng)
    for q in q_true:
        target = kinematics.transform_frame_to_world(q)
        result = solver.solve(target, previous=q, respect_limits=False)
        assert result.method == method
        for solution in result.all_solutions:
            pose = kinematics.transform_frame_to_world(solution.q)
            assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) < 1e-10
            if method == "refined":
                assert solution.position_error < 1e-10 and solution.rotation_error < 1e-10
            assert (
                np.abs(forward_kinematics_dh(other, solution.q) - target).max() < 1e-9
            )  # independent FK
        assert angle_difference(result.nearest.q, q).max() < 1e-7
        for code, reason in result.dropped.items():
            assert code in TOPOLOGIES and reason.startswith(
                ("unreachable", "merges with", "same configuration")
            )
    batch = solve_ik_batch(other, forward_kinematics_dh(other, q_true))
    assert batch.method == method
    flat = batch.q[batch.valid]
    assert (
        np.abs(
            forward_kinematics_dh(other, flat)
            - np.repeat(forward_kinematics_dh(other, q_true), batch.q.shape[1],
                        axis=0)[batch.valid.reshape(-1)]
        ).max()
        < 1e-9
    )
    assert (angle_difference(batch.q, q_true[:, None]).max(axis=2).min(axis=1) < 1e-7).all()


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize("bad, message", [
    (np.eye(3), "4x4"),
    (np.full((4, 4), np.nan), "NaN"),
    (np.diag([1.0, 1.0, 2.0, 1.0]), "not a rotation"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), "reflection"),
    (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1.0]]), "last row"),
])
def test_bad_target_rejected(model, bad, message):
    with pytest.raises(ValueError, match=message):
        solve_ik(model, bad)
    with pytest.raises(ValueError, match=message):
        solve_ik_batch(model, np.stack([np.eye(4), bad]) if bad.shape == (4, 4) else bad[None])


def test_bad_pose_in_a_later_block_is_named(model):
    """The batch checks poses block by block as it solves them; the error still names the first bad
    pose."""
    targets = forward_kinematics_dh(
        model, model.random_configurations(5000, np.random.default_rng(19))
    )
    targets[4321, :3, :3] *= 1.01
    targets[4500, 3, 3] = np.inf
    with pytest.raises(ValueError, match="target pose 4500 contains NaN"):
        solve_ik_batch(model, targets)
    targets[4500, 3, 3] = 1.0
    with pytest.raises(ValueError, match="target pose 4321: the 3x3 block is not a rotation"):
        solve_ik_batch(model, targets)
    targets[4321, :3, :3] /= 1.01
    targets[4999, :3, 2] *= -1.0
    with pytest.raises(ValueError, match="target pose 4999: the 3x3 block is a reflection"):
        solve_ik_batch(model, targets)


def test_bad_previous_rejected(model):
    with pytest.raises(ValueError, match="6 joint angles"):
        solve_ik(model, forward_kinematics_dh(model, TABLE_4_2), previous=[0.0] * 5)
    with pytest.raises(ValueError, match="NaN"):
        solve_ik(model, forward_kinematics_dh(model, TABLE_4_2), previous=[0.0] * 5 + [np.nan])
