"""What the calibration view's legend and labels say (issue 30): the DH values changed beyond
3 sigma and the chosen terms with their values, tracks labelled by the joint that moved, no
tracks for static poses, hidden nodes not listed, a large magnification capped; the IK view
names the model and the method. Each measured from the scene and legend data drawn."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from test_visualization_calibration import simulated

from powerball_pin.calibration.joint_motion import moving_joint_runs
from powerball_pin.visualization.calibration_data import ParameterChange, parameter_changes
from powerball_pin.visualization.calibration_legend import changed_dh_lines
from powerball_pin.visualization.calibration_view import draw_calibration
from powerball_pin.visualization.static_html import RecordingWindow


def _draw(data, **options):
    window = RecordingWindow()
    return window, draw_calibration(window.visualizer(), data, animate=False, **options)


def test_changed_dh_values_beyond_three_sigma_are_listed_per_joint():
    parameters = parameter_changes(
        ["a_2", "alpha_2", "d_4", "theta_offset_5", "camera_x", "marker_1_x", "d_1"],
        ["m", "rad", "m", "rad", "m", "m", "m"],
        [0.2604, 0.002, 0.1, 0.3, 1.0, 0.1, 0.2],
        [0.26, 0.0, 0.1000001, 0.3, 0.5, 0.0, 0.2],
        [1e-5, 2e-4, 1e-6, None, 1e-4, 1e-5, float("nan")],
    )
    # a_2: 0.4 mm / 0.01 mm = 40 sigma; alpha_2: 10 sigma; d_4: 0.1 sigma (not listed);
    # theta_offset_5 fixed; camera and markers are the set-up, not the arm
    assert changed_dh_lines(parameters) == [
        "  J2: a +0.400 mm (40 sigma), alpha +0.00200 rad (10 sigma)"
    ]
    assert math.isnan(ParameterChange("d_1", "m", 0.1, float("nan")).sigmas)


def test_legend_of_a_calibration_lists_its_changes_and_chosen_terms():
    data, _ = simulated(samples_per_sweep=20)
    compliant = data.calibrated.with_compliances([0, 2e-5, 0, 0, 0, 0]).with_betas(
        [0, 1.5e-3, 0, 0, 0, 0])
    changes = parameter_changes(["a_3", "compliance_2", "beta_2"], ["m", "rad/Nm", "rad"],
                                [0.35, 2e-5, 1.5e-3], [0.3499, 0.0, 0.0], [2e-6, 1e-6, 5e-5])
    _, scene = _draw(replace(data, calibrated=compliant, parameters=changes))
    text = "\n".join(scene.legend_lines)
    assert "J2 compliance 2e-05 +- 1e-06 rad/Nm (stiffness 5e+04 Nm/rad)" in text
    assert "J2 Hayati beta +0.00150 +- 5e-05 rad" in text
    assert "DH changes beyond 3 sigma" in text and "J3: a +0.100 mm (50 sigma)" in text
    _, rigid = _draw(data)
    assert "terms beyond the DH geometry: none (no compliance, no beta)" in rigid.legend_lines


def test_tracks_are_labelled_by_the_joint_that_moved():
    data, _ = simulated(samples_per_sweep=20)
    window, scene = _draw(data)
    runs = moving_joint_runs(data.q)  # joint_by_joint_configurations: one sweep per joint
    assert scene.track_labels == [f"J{j}" for j in range(1, 7)] == [r.label for r in runs]
    paths = window.object_paths()
    assert all(f"/meshcat/calibration/track_labels/run_{k}" in paths for k in range(6))
    # each label sits beside the calibrated track at the middle of its run
    predicted = data.predicted_positions("calibrated")
    for k, run in enumerate(runs):
        where = window.scene_transform(f"/meshcat/calibration/track_labels/run_{k}")[:3, 3]
        middle = (run.start + run.stop) // 2
        assert np.min(np.linalg.norm(predicted[middle] - where, axis=1)) < 0.15
    assert any("the joint that moved: J1, J2, J3, J4, J5, J6" in line
               for line in scene.legend_lines)


def test_static_poses_get_no_tracks_no_track_legend_and_no_pieces(tmp_path, capsys):
    data, _ = simulated(samples_per_sweep=20)
    poses = np.arange(data.sample_count, dtype=np.int64) * 8_000_000_000  # 8 s apart: not joined
    window, scene = _draw(replace(data, timestamps_ns=poses))
    assert not scene.tracks_drawn and scene.track_labels == []
    text = "\n".join(scene.legend_lines)
    assert "track" not in text and "static poses" in scene.legend_lines[-1]
    assert not [p for p in window.object_paths() if "track_labels" in p]


def test_hiding_the_arm_hides_the_deflected_arm_and_leaves_it_out_of_the_legend():
    data, _ = simulated(samples_per_sweep=20)
    data = replace(data, calibrated=data.calibrated.with_compliances([0, 2e-5, 3e-5, 0, 1e-5, 0]))
    window, shown = _draw(data)
    assert any("arm under gravity" in line for line in shown.legend_lines)
    window, scene = _draw(data, hidden=["arm", "errors"])
    assert scene.hidden == ("arm", "arm_deflected", "errors")
    for node in scene.hidden:
        assert window.properties(f"/meshcat/calibration/{node}") == {"visible": False}
    text = "\n".join(scene.legend_lines)
    assert "arm under gravity" not in text and "error vectors" not in text


def test_large_magnification_is_capped_and_thinned():
    data, _ = simulated(samples_per_sweep=20)
    window, scene = _draw(data, magnify=200.0, error_min=5e-4)
    span = scene.vector_cap_m / 0.25
    for which in ("nominal", "calibrated"):
        command = [c for c in window.commands if c.type == "set_object"
                   and c.path == f"/meshcat/calibration/errors/{which}"][-1]
        attribute = command.data["object"]["geometries"][0]["data"]["attributes"]["position"]
        vertices = np.frombuffer(attribute["array"].data, dtype=np.float32).reshape(-1, 3)
        lengths = np.linalg.norm(vertices[1::2] - vertices[0::2], axis=1)
        assert lengths.max() <= scene.vector_cap_m * (1 + 1e-5)
        assert lengths.sum() <= 100 * span * (1 + 1e-5)  # the ink budget
    assert scene.capped_vectors["nominal"] > 0
    assert any("capped at" in line for line in scene.legend_lines)


@pytest.mark.parametrize("perturb", [False, True])
def test_ik_view_names_the_model_and_the_method(perturb):
    from powerball_pin.ik import solve_ik
    from powerball_pin.model.dh_kinematics import forward_kinematics_dh
    from powerball_pin.model.model_file import default_model
    from powerball_pin.model.perturbation import perturbed_model
    from powerball_pin.visualization.ik_view import draw_ik_solutions, method_title

    model = default_model()
    if perturb:
        rng = np.random.default_rng(1)
        model = perturbed_model(model, rng, 1e-3, 1e-3, distribution="gaussian")
    q = np.array([0.2, 0.5, 1.0, 0.3, 0.6, -0.4])
    target = forward_kinematics_dh(model, q)
    result = solve_ik(model, target)
    scene = draw_ik_solutions(RecordingWindow().visualizer(), model, result, target)
    assert result.method == ("refined" if perturb else "analytic")
    assert scene.legend_lines[0] == f"model {model.name}, solved by {method_title(result.method)}"
    assert ("refinement" if perturb else "closed form") in scene.legend_lines[0]
