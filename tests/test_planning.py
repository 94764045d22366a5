"""Campaign planning: constraints, the D-optimal selection, the files, the CLI and the virtual bus.

Truth here is independent of the planner: joint limits from the model, marker positions from the
NumPy DH chain (``positions_dh``), angles to the tracker axis computed in the test, determinants
from ``numpy.linalg.slogdet`` on the assembled information, the exact optimum by enumeration on a
small problem, and the CAN master on the simulated arm. The statistics on simulated arms (planned
against random poses, predicted against observed sigmas) are in test_planning_campaign.py.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import time

import numpy as np
import pytest

from powerball_pin import default_model
from powerball_pin.can.arm import Arm, ArmConfig
from powerball_pin.can.simulated_arm import SimulatedArm
from powerball_pin.cli import main
from powerball_pin.errors import MotionError, PlanningError
from powerball_pin.measurement.recording import read_joint_log
from powerball_pin.model.dh_kinematics import forward_kinematics_dh, positions_dh
from powerball_pin.motion.pose_sequence_file import (
    load_static_pose_sequence,
    static_pose_trajectory,
)
from powerball_pin.planning.campaign import PlanOptions, plan_campaign
from powerball_pin.planning.candidates import Tracker, pose_violations, sample_candidates
from powerball_pin.planning.optimal_design import d_optimal_design, log_det_identity_plus
from powerball_pin.planning.plan_files import load_plan_view, write_plan

BOX = (-0.6, -0.6, 0.1, 0.6, 0.6, 1.1)


@pytest.fixture(scope="module")
def constrained_plan():
    tracker = Tracker(np.array([0.5, -2.0, 0.9]), np.array([0.0, 0.0, 0.5]), math.radians(20.0))
    options = PlanOptions(markers=3, margin=math.radians(10.0), workspace=np.array(BOX),
                          tracker=tracker, candidates=1500, held_out=100, time_budget_s=0.0,
                          seed=3)
    return plan_campaign(default_model(), 12, options)


def test_planned_poses_respect_limits_margin_box_and_visibility(constrained_plan):
    plan, model = constrained_plan, default_model()
    lower, upper = model.joint_limits()
    margin = plan.options.margin
    assert np.all(plan.q >= lower + margin) and np.all(plan.q <= upper - margin)
    tracker = plan.options.tracker
    for q in (plan.q, plan.random_q):
        points = np.stack([positions_dh(model, q, m) for m in plan.options.offsets], axis=1)
        flange = forward_kinematics_dh(model, q)[:, :3, 3]
        for p in (points.reshape(-1, 3), flange):
            assert np.all(p >= np.array(BOX[:3])) and np.all(p <= np.array(BOX[3:]))
        sight = points - tracker.position
        axis = (tracker.look_at - tracker.position) / np.linalg.norm(
            tracker.look_at - tracker.position)
        angle = np.degrees(np.arccos(sight @ axis / np.linalg.norm(sight, axis=-1)))
        assert angle.max() <= 20.0
    assert pose_violations(model, plan.q, plan.options.offsets, margin, BOX, tracker) == [
        [] for _ in plan.q]


def test_pose_violations_name_what_a_pose_breaks():
    model = default_model()
    _, upper = model.joint_limits()
    q = np.zeros((1, 6))
    q[0, 2] = upper[2] - math.radians(1.0)
    tracker = Tracker(np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, 6.0]), math.radians(10.0))
    problems = pose_violations(model, q, np.zeros((1, 3)), math.radians(5.0),
                               (2.0, 2.0, 2.0, 3.0, 3.0, 3.0), tracker)[0]
    assert any(p.startswith("joint 3 at") for p in problems)
    assert "a marker or the flange is outside the workspace box" in problems
    assert "marker 1 is outside the tracker's view" in problems


def test_an_infeasible_box_is_one_clear_error():
    with pytest.raises(PlanningError, match="inside the workspace box"):
        sample_candidates(default_model(), 10, np.random.default_rng(0), np.zeros((1, 3)),
                          workspace=(5.0, 5.0, 5.0, 6.0, 6.0, 6.0))
    with pytest.raises(PlanningError, match="x_min"):
        PlanOptions(workspace=np.array([1.0, 0.0, 0.0, 0.0, 1.0, 1.0]))
    with pytest.raises(PlanningError, match="unknown term 'betta'"):
        PlanOptions(terms=("geometry", "betta"))


def test_batched_log_det_matches_numpy():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 6, 4))
    w = a @ a.transpose(0, 2, 1)
    expected = np.linalg.slogdet(np.eye(6) + w)[1]
    np.testing.assert_allclose(log_det_identity_plus(np.ascontiguousarray(
        w.transpose(1, 2, 0))), expected, rtol=1e-12)


def test_greedy_and_exchange_find_the_enumerated_optimum_of_a_small_problem():
    rng = np.random.default_rng(7)
    rows = rng.normal(size=(14, 3, 5)) * rng.uniform(0.2, 2.0, size=(14, 1, 1))

    def log_det(indices):
        block = rows[list(indices)].reshape(-1, 5)
        return np.linalg.slogdet(block.T @ block)[1]

    best = max(itertools.combinations(range(14), 3), key=log_det)
    greedy = d_optimal_design(rows, 3, time_budget_s=0.0)
    design = d_optimal_design(rows, 3, time_budget_s=30.0)
    assert len(set(design.indices)) == 3
    assert design.log_det == pytest.approx(log_det(design.indices), abs=1e-4)
    assert design.log_det >= greedy.log_det - 1e-9
    assert log_det(design.indices) == pytest.approx(log_det(best), abs=1e-6)
    with pytest.raises(PlanningError, match="cannot determine"):
        d_optimal_design(rows[:, :1], 3, time_budget_s=0.0)


def test_plan_files_round_trip_and_the_sequence_visits_the_poses(constrained_plan, tmp_path):
    plan = constrained_plan
    write_plan(plan, tmp_path)
    table = np.loadtxt(tmp_path / "poses.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(table[:, 1:7], plan.q, atol=1e-9)
    np.testing.assert_allclose(table[:, 7:13], np.degrees(plan.q), atol=1e-6)
    assert table[:, 0].tolist() == list(range(1, plan.q.shape[0] + 1))
    report = json.loads((tmp_path / "report.json").read_text())
    assert report["planned"]["pose_count"] == 12 and report["terms"] == ["geometry"]
    assert set(report["planned"]["sigma"]) == set(plan.problem.free_names)
    trajectory = static_pose_trajectory(default_model(), load_static_pose_sequence(
        tmp_path / "sequence.json"))
    dwells = [s.q_start for s in trajectory.segments if s.kind == "dwell"]
    np.testing.assert_allclose(np.array(dwells), plan.q, atol=1e-12)
    assert all(s.duration == pytest.approx(2.0) for s in trajectory.segments if s.kind == "dwell")
    view = load_plan_view(tmp_path)
    np.testing.assert_allclose(view.poses, plan.q)
    assert view.tracker is not None and view.workspace is not None


def test_a_sequence_file_with_a_pose_outside_the_limits_is_refused(tmp_path):
    path = tmp_path / "sequence.json"
    path.write_text(json.dumps({"format": "powerball-pin static-pose sequence", "version": 1,
                                "dwell_s": 1.0, "velocity_scale": 0.5,
                                "poses_rad": [[0, 0, 0, 0, 0, 0], [0, 0, 9.0, 0, 0, 0]]}))
    with pytest.raises(MotionError, match="pose 2: joint 3"):
        static_pose_trajectory(default_model(), load_static_pose_sequence(path))
    path.write_text('{"format": "powerball-pin static-pose sequence", "version": 1, '
                    '"dwell_s": 1, "velocity_scale": 0.5, "poses_rad": [[0, 0, 0]]}')
    with pytest.raises(MotionError, match="poses_rad row 0 must be 6 numbers"):
        load_static_pose_sequence(path)


def test_cli_plan_writes_the_files_and_bad_input_is_one_line(tmp_path, capsys):
    out = tmp_path / "plan"
    code = main(["plan", "--count", "8", "--candidates", "400", "--time-budget", "0",
                 "--workspace=" + ",".join(map(str, BOX)), "-o", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["sequence.json", "poses.csv", "random_poses.csv", "report.json", "report.txt"])
    assert "held-out RMS mm" in printed and "condition number" in printed
    for argv, message in (
        (["--tracker-at", "1,2,3"], "--tracker-at and --view-cone go together"),
        (["--workspace=1,0,0,0,1,1"], "x_min 1 m is not below x_max 0 m"),
        (["--terms", "geometry,betta"], "unknown term 'betta'"),
        (["--markers", "0"], "marker count must be 1..12"),
    ):
        code = main(["plan", "--count", "8", "--candidates", "400", *argv,
                     "-o", str(tmp_path / "bad")])
        err = capsys.readouterr().err
        assert code == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "bad").exists()


def test_the_planned_sequence_runs_on_the_virtual_bus_without_a_limit_trip(constrained_plan,
                                                                           tmp_path):
    model = default_model()
    fast = dataclasses.replace(model, joints=tuple(
        dataclasses.replace(j, velocity=math.radians(360.0)) for j in model.joints))
    plan = constrained_plan
    sequence = load_static_pose_sequence(write_plan(plan, tmp_path)[0])
    short = dataclasses.replace(sequence, poses=sequence.poses[:3], dwell_s=0.1)
    trajectory = static_pose_trajectory(fast, short, velocity_scale=1.0)
    channel = f"pytest-plan-{time.monotonic_ns()}"
    with (
        SimulatedArm(channel=channel, initial_positions=short.poses[0]),
        # generous timeouts: this test is about the planned poses and limits, not about the
        # master's timing on a saturated machine (SDO answers then come late)
        Arm(fast, ArmConfig(interface="virtual", channel=channel, feedback_limit_s=1.0,
                            heartbeat_timeout_s=2.0, consumer_heartbeat_ms=2000,
                            sync_loss_timeout_ms=2000, sdo_timeout_s=2.0,
                            state_timeout_s=3.0)) as arm,
    ):
        arm.enable()
        arm.run_trajectory(trajectory, record=tmp_path / "joints.csv")
        final = arm.positions()
    # the run completed (a limit trip raises), every recorded position inside the limits, and the
    # arm ended at the last pose (loosely: on a saturated machine the simulated drives lag)
    log = read_joint_log(tmp_path / "joints.csv")
    assert np.all(fast.within_limits(log.q))
    np.testing.assert_allclose(final, short.poses[-1], atol=math.radians(2.0))


def test_view_plan_draws_numbered_translucent_arms_tracker_and_cone(constrained_plan, tmp_path):
    from browser import require_chromium, screenshot

    from powerball_pin.visualization.plan_view import pose_color

    require_chromium()
    (tmp_path / "plan").mkdir()
    write_plan(constrained_plan, tmp_path / "plan")
    html = tmp_path / "plan.html"
    assert main(["view", "plan", str(tmp_path / "plan"), "--html", str(html), "--quiet"]) == 0
    image = screenshot(html, tmp_path / "plan.png").astype(float)
    flat = image.reshape(-1, 3)
    # the tracker's dark box, and arms in at least half of the pose colours (blended, so near)
    assert np.sum(np.all(flat < 60, axis=1)) > 200
    seen = 0
    for n in range(constrained_plan.q.shape[0]):
        rgb = 255 * np.array(pose_color(n, constrained_plan.q.shape[0]))
        seen += np.sum(np.linalg.norm(flat - rgb, axis=1) < 40) > 30
    assert seen >= constrained_plan.q.shape[0] // 2


def test_run_sequence_refuses_a_bad_sequence_file_before_the_bus(tmp_path, capsys):
    path = tmp_path / "sequence.json"
    path.write_text(json.dumps({"format": "powerball-pin static-pose sequence", "version": 1,
                                "dwell_s": 1.0, "velocity_scale": 0.5,
                                "poses_rad": [[0, 0, 0, 0, 0, 0], [0, 0, 9.0, 0, 0, 0]]}))
    code = main(["arm", "run-sequence", "--interface", "no-such-interface", "--sequence",
                 str(path)])
    err = capsys.readouterr().err
    assert code == 2 and "pose 2: joint 3 at 9.0000 rad is outside its limits" in err, err
    assert err.count("\n") == 1
