"""Calibration view: drawn tracks against a simulated true robot, and the DIR contract round trip.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from powerball_pin.calibration.report import save_samples
from powerball_pin.calibration.synthetic import (
    ANGLE_STD,
    DEFAULT_CAMERA_POSE,
    DEFAULT_MARKER_OFFSETS,
    LENGTH_STD,
    joint_by_joint_configurations,
)
from powerball_pin.model.dh_kinematics import joint_frame_transforms
from powerball_pin.model.model_file import default_model, save_model
from powerball_pin.model.perturbation import perturbed_model
from powerball_pin.visualization.calibration_files import (
    load_calibration_view_data,
    save_calibration_view_data,
)
from powerball_pin.visualization.calibration_view import (
    ERROR_SCALE_RGB,
    AxisLine,
    CalibrationViewData,
    draw_calibration,
    error_colors,
    nice_factor,
    track_segments,
)
from powerball_pin.visualization.static_html import RecordingWindow

NOISE = 2e-4
NAMES = ("m1", "m2", "m3")


def simulated(seed: int = 3, samples_per_sweep: int = 40) -> tuple[CalibrationViewData, np.ndarray]:
    """A perturbed "true" robot seen without camera error, as the calibrated model; returns data and
    truth."""
    rng = np.random.default_rng(seed)
    nominal = default_model()
    true = perturbed_model(nominal, rng, 0.01, 0.02, distribution="gaussian")
    q = joint_by_joint_configurations(nominal, start=np.array([0, 0.5, 1.0, 0, 0.8, 0]),
                                      samples_per_sweep=samples_per_sweep)
    flange = joint_frame_transforms(true, q)[:, -1]
    exact = (
        np.einsum("nij,kj->nki", flange[:, :3, :3], DEFAULT_MARKER_OFFSETS) + flange[:, None, :3, 3]
    )
    measured = exact + rng.normal(scale=NOISE, size=exact.shape)
    measured[rng.random(measured.shape[:2]) < 0.1] = np.nan
    measured[7, 1] = exact[7, 1] + [0.02, 0.0, 0.01]  # one outlier of 22 mm
    frames = joint_frame_transforms(true, q[:1])[0]
    axes = tuple(AxisLine(j + 1, frames[j, :3, 3], frames[j, :3, 2]) for j in range(6))
    stamps = (np.arange(q.shape[0]) * 1e7).astype(np.int64)
    return CalibrationViewData(true, nominal, q, measured, NAMES, DEFAULT_MARKER_OFFSETS, axes=axes,
                               timestamps_ns=stamps), exact


def _vertices(window: RecordingWindow, path: str) -> np.ndarray:
    command = [c for c in window.commands if c.type == "set_object" and c.path == path][-1]
    attribute = command.data["object"]["geometries"][0]["data"]["attributes"]["position"]
    return np.frombuffer(attribute["array"].data, dtype=np.float32).reshape(-1, 3).astype(float)


def test_predicted_tracks_match_the_true_robot_and_the_nominal_one_does_not():
    data, exact = simulated()
    np.testing.assert_allclose(data.predicted_positions("calibrated"), exact, atol=1e-12)
    assert data.rms_error("calibrated") < 0.01  # noise plus one outlier
    assert data.rms_error("nominal") > 10 * NOISE
    with pytest.raises(ValueError, match="which must be"):
        data.predicted_positions("fitted")


def test_scene_draws_points_error_vectors_tracks_axes_and_the_animated_arm():
    data, exact = simulated()
    window = RecordingWindow()
    # x2: centimetre errors x2 stay under the vector cap and the ink budget, so every vector is
    # drawn whole (test_large_magnification_is_capped_and_thinned covers the rest)
    scene = draw_calibration(window.visualizer(), data, magnify=2.0)
    root = "/meshcat/calibration"
    seen = np.all(np.isfinite(data.measured_positions), axis=2)
    for k, name in enumerate(NAMES):
        np.testing.assert_allclose(
            _vertices(window, f"{root}/measured/{name}"),
            data.measured_positions[seen[:, k], k],
            atol=1e-6,
        )  # float32 in the scene
        calibrated = _vertices(
            window, f"{root}/calibrated/{name}"
        )  # segments: pairs of consecutive samples
        np.testing.assert_allclose(calibrated[0::2], exact[:-1, k], atol=1e-6)
        np.testing.assert_allclose(calibrated[1::2], exact[1:, k], atol=1e-6)
        nominal = _vertices(window, f"{root}/nominal/{name}")
        assert np.max(np.linalg.norm(nominal[0::2] - exact[:-1, k], axis=1)) > 0.005
        assert scene.measured_points[name] == int(seen[:, k].sum())
    # one error vector per seen marker position and model: from the measurement, 2 x (prediction -
    # measurement)
    rows, markers = np.nonzero(seen)
    measured = data.measured_positions[rows, markers]
    assert (
        scene.error_vectors == {"nominal": rows.size, "calibrated": rows.size}
        and scene.magnify == 2
    )
    vectors = _vertices(window, f"{root}/errors/calibrated")
    np.testing.assert_allclose(vectors[0::2], measured, atol=1e-6)
    np.testing.assert_allclose(
        vectors[1::2], measured + 2 * (exact[rows, markers] - measured), atol=1e-5
    )
    nominal_vectors = _vertices(window, f"{root}/errors/nominal")
    np.testing.assert_allclose(
        nominal_vectors[1::2],
        measured + 2 * (data.predicted_positions("nominal")[rows, markers] - measured),
        atol=1e-5,
    )
    frames = joint_frame_transforms(data.calibrated, data.q[:1])[0]
    for j in range(1, 7):
        pose = window.scene_transform(f"{root}/axes/joint_{j}")
        assert abs(pose[:3, 1] @ frames[j - 1, :3, 2]) == pytest.approx(
            1.0, abs=1e-12
        )  # cylinder along the axis
        offset = pose[:3, 3] - frames[j - 1, :3, 3]
        np.testing.assert_allclose(
            np.cross(offset, frames[j - 1, :3, 2]), 0, atol=1e-12
        )  # centred on the line
        assert (
            f"{root}/axes/label_{j}" in window.object_paths()
        )  # each rod carries its joint number
    animation = [c for c in window.commands if c.type == "set_animation"]
    assert len(animation) == 1 and scene.animation_frames == data.sample_count
    clips = {entry["path"]: entry["clip"] for entry in animation[0].data["animations"]}
    disc = clips["/meshcat/calibration/arm/visuals/link_6_0"]
    position = next(t for t in disc["tracks"] if t["name"] == ".position")
    assert len(position["keys"]) == data.sample_count
    last = joint_frame_transforms(data.calibrated, data.q[-1:])[
        0, 5, :3, 3
    ]  # joint 6 housing at DH frame 5
    np.testing.assert_allclose(position["keys"][-1]["value"], last, atol=1e-12)
    assert window.properties("/Axes") == {"visible": False}  # no stray world axes


def test_legend_is_beside_the_data_on_the_screen_and_states_the_magnification():
    data, _ = simulated()
    window = RecordingWindow()
    scene = draw_calibration(window.visualizer(), data)
    # the pinhole image of everything drawn (recomputed here from the drawn vertices) stays right of
    # the legend
    drawn = np.vstack(
        [
            _vertices(window, c.path)
            for c in window.commands
            if c.type == "set_object"
            and c.path.startswith("/meshcat/calibration/")
            and ("/errors/" in c.path or "/measured/" in c.path)
        ]
    )
    data_x0 = scene.camera.ndc(drawn)[:, 0].min()
    legend_x0, legend_x1, legend_y0, legend_y1 = scene.legend_ndc
    assert legend_x1 < data_x0 and -1 < legend_x0 and -1 < legend_y0 < legend_y1 < 1
    x0, x1, y0, y1 = scene.data_ndc
    assert legend_x1 < x0 and -1 < y0 and y1 < 1 and x1 < 1
    # default magnification: the typical (geometric mean of the median) errors drawn at 1-2.5 % of
    # the scene
    typical = np.sqrt(np.prod([np.median(np.linalg.norm(data.residuals(w), axis=2)[data.seen])
                               for w in ("nominal", "calibrated")]))
    assert scene.magnify in (1, 2, 5, 10, 20, 50, 100, 200, 500, 1000)
    extent = np.max(np.ptp(data.predicted_positions("calibrated").reshape(-1, 3), axis=0))
    assert 0.4 * 0.025 * extent <= scene.magnify * typical <= 0.025 * extent
    assert f"error vectors x{scene.magnify:g}" in " ".join(scene.legend_lines)
    assert f"RMS {data.rms_error('nominal') * 1e3:.3f} mm" in " ".join(scene.legend_lines)


def test_tracks_break_at_gaps_in_time_and_static_poses_are_not_joined():
    positions = np.column_stack([np.linspace(0, 1, 10), np.zeros(10), np.zeros(10)])
    stamps = np.arange(10, dtype=np.int64) * 10_000_000
    stamps[6:] += 500_000_000  # half a second without samples
    joined = track_segments(positions, stamps)
    assert joined.tolist() == [True] * 5 + [False] + [True] * 3
    static = np.repeat(np.eye(3), 4, axis=0)[:10] * 0.3  # three poses, each held for a few samples
    assert track_segments(static, None).tolist() == [
        bool(np.allclose(static[i], static[i + 1])) for i in range(9)
    ]
    poses = np.arange(10, dtype=np.int64) * 8_000_000_000  # one sample per static pose, 8 s apart
    assert not track_segments(positions, poses).any()
    data, _ = simulated()
    stamps = data.timestamps_ns.copy()
    stamps[40:] += 10**9
    window = RecordingWindow()
    scene = draw_calibration(
        window.visualizer(), replace(data, timestamps_ns=stamps), animate=False
    )
    assert scene.track_pieces == 2 * len(NAMES) * 2
    segments = _vertices(window, "/meshcat/calibration/calibrated/m1")
    assert len(segments) == 2 * (data.sample_count - 2)  # one joint dropped across the gap


def test_error_options_are_checked():
    data, _ = simulated()
    window = RecordingWindow()
    scene = draw_calibration(
        window.visualizer(), data, error_min=0.005, animate=False, max_error_vectors=10_000
    )
    assert (
        scene.error_vectors["calibrated"] == 1
    )  # only the 22 mm outlier is above 5 mm on the true robot
    assert not [c for c in window.commands if c.type == "set_animation"]
    for bad in (
        {"error_min": -1e-3},
        {"magnify": 0.0},
        {"error_min": float("nan")},
        {"color_by": "truth"},
    ):
        with pytest.raises(ValueError, match=r"error|color_by"):
            draw_calibration(RecordingWindow().visualizer(), data, **bad)


def test_error_colours_follow_the_scale():
    np.testing.assert_allclose(error_colors(np.array([0.0, 1.0, 5.0]), 1.0),
                               [ERROR_SCALE_RGB[0], ERROR_SCALE_RGB[-1], ERROR_SCALE_RGB[-1]])
    assert [nice_factor(v) for v in (0.5, 3, 47, 180, 1000)] == [1, 2, 20, 100, 1000]


def test_view_data_rejects_inconsistent_arrays():
    data, _ = simulated()
    with pytest.raises(ValueError, match=r"measured positions must have shape \(\d+, 2, 3\)"):
        replace(data, marker_names=("a", "b"))
    with pytest.raises(ValueError, match="sample 4"):
        q = data.q.copy()
        q[4, 2] = np.nan
        replace(data, q=q)
    with pytest.raises(ValueError, match="marker_offsets must be 3 finite"):
        replace(data, marker_offsets=np.zeros((2, 3)))


def test_directory_round_trip(tmp_path):
    data, _ = simulated()
    save_calibration_view_data(tmp_path, data)
    loaded = load_calibration_view_data(tmp_path)
    np.testing.assert_allclose(loaded.q, data.q)
    np.testing.assert_array_equal(
        np.isnan(loaded.measured_positions), np.isnan(data.measured_positions)
    )
    np.testing.assert_allclose(loaded.measured_positions, data.measured_positions, equal_nan=True)
    np.testing.assert_allclose(loaded.calibrated.dh_table(), data.calibrated.dh_table(), atol=1e-12)
    assert loaded.marker_names == NAMES and [a.joint for a in loaded.axes] == [1, 2, 3, 4, 5, 6]
    np.testing.assert_array_equal(loaded.timestamps_ns, data.timestamps_ns)


def test_calibrate_output_directory_with_camera_frame_samples_and_report(tmp_path):
    """The layout of powerball calibrate: model_calibrated.yaml, report.json (camera pose, offsets,
    CPA axes)."""
    data, _ = simulated()
    camera = DEFAULT_CAMERA_POSE
    positions_camera = data.measured_positions @ camera[:3, :3].T + camera[:3, 3]
    save_model(data.calibrated, tmp_path / "model_calibrated.yaml")
    axis = data.axes[1]
    report = {
        "model": {"dh_table_nominal": data.nominal.dh_table().tolist()},
        "transform_world_to_camera": camera.tolist(),
        "marker_offsets_in_flange": {
            name: data.marker_offsets[k].tolist() for k, name in enumerate(NAMES)
        },
        "circle_point_analysis": {
            "axes": {
                "joint_2": {
                    "point_in_camera_m": (camera[:3, :3] @ axis.point + camera[:3, 3]).tolist(),
                    "direction_in_camera": (camera[:3, :3] @ axis.direction).tolist(),
                }
            }
        },
    }
    (tmp_path / "report.json").write_text(json.dumps(report))
    save_samples(tmp_path / "samples.npz", data.q, positions_camera, NAMES, data.timestamps_ns)
    loaded = load_calibration_view_data(tmp_path)
    np.testing.assert_allclose(
        loaded.measured_positions, data.measured_positions, atol=1e-12, equal_nan=True
    )
    np.testing.assert_allclose(loaded.nominal.dh_table(), data.nominal.dh_table(), atol=1e-12)
    np.testing.assert_allclose(loaded.marker_offsets, data.marker_offsets)
    assert [a.joint for a in loaded.axes] == [2]
    np.testing.assert_allclose(loaded.axes[0].point, axis.point, atol=1e-12)
    np.testing.assert_allclose(loaded.axes[0].direction, axis.direction, atol=1e-12)


def test_directory_errors_name_the_file(tmp_path):
    with pytest.raises(OSError, match=r"model_calibrated\.yaml: missing"):
        load_calibration_view_data(tmp_path)
    data, _ = simulated()
    save_model(data.calibrated, tmp_path / "model_calibrated.yaml")
    with pytest.raises(OSError, match=r"samples\.npz: missing"):
        load_calibration_view_data(tmp_path)
    np.savez(
        tmp_path / "samples.npz",
        q=data.q,
        marker_names=np.array(NAMES),
        positions_camera=data.measured_positions,
    )
    with pytest.raises(ValueError, match="positions_camera needs transform_world_to_camera"):
        load_calibration_view_data(tmp_path)
    np.savez(tmp_path / "samples.npz", marker_names=np.array(NAMES))
    with pytest.raises(ValueError, match=r"samples\.npz: missing array q"):
        load_calibration_view_data(tmp_path)
    (tmp_path / "report.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"report\.json: not valid JSON"):
        load_calibration_view_data(tmp_path)


def test_view_of_a_real_calibration_result_agrees_with_its_error_figures():
    from powerball_pin.calibration.pipeline import calibrate
    from powerball_pin.calibration.synthetic import SyntheticTruth, synthetic_observations
    from powerball_pin.visualization.calibration_files import view_data_from_result

    rng = np.random.default_rng(0)
    nominal = default_model()
    truth = SyntheticTruth(
        perturbed_model(nominal, rng, LENGTH_STD, ANGLE_STD, distribution="gaussian"),
        DEFAULT_CAMERA_POSE,
        DEFAULT_MARKER_OFFSETS,
        1e-4,
    )
    q = joint_by_joint_configurations(
        nominal, start=np.array([0, 0.5, 1.0, 0, 0.8, 0]), samples_per_sweep=60
    )
    result = calibrate(synthetic_observations(truth, q, rng), nominal)
    data = view_data_from_result(result)
    # camera -> world conversion and both drawn predictions reproduce the pipeline's own errors (the
    # numbers powerball calibrate prints): nominal = nominal DH with camera and markers fitted,
    # calibrated = the fit
    assert data.rms_error("calibrated") == pytest.approx(result.errors_after.rms, rel=1e-9)
    assert data.rms_error("nominal") == pytest.approx(result.errors_before.rms, rel=1e-9)
    assert data.error_statistics("nominal").maximum == pytest.approx(
        result.errors_before.maximum, rel=1e-9
    )
    assert data.rms_error("nominal") > 5 * data.rms_error("calibrated")
    assert [a.joint for a in data.axes] == sorted(j + 1 for j in result.cpa.axes)
    for axis in data.axes:
        fit = result.cpa.axes[axis.joint - 1]
        z = joint_frame_transforms(data.calibrated, fit.q_reference[None])[0, axis.joint - 1, :3, 2]
        assert abs(axis.direction @ z) > np.cos(
            np.radians(0.5)
        )  # CPA axis along the calibrated joint axis


def test_a_compliant_calibrated_arm_is_predicted_deflected_and_drawn_sagging_magnified():
    from powerball_pin.model.kinematics import Kinematics

    data, _ = simulated(samples_per_sweep=20)
    assert data.nominal.has_inertials  # the embedded Powerball's estimated link masses
    compliant = data.calibrated.with_compliances([0, 2e-5, 3e-5, 0, 1e-5, 0])
    data = replace(data, calibrated=compliant)
    # as the calibration does: q - C g(q), g from the nominal model's masses at the joint angles as
    # given (here against Pinocchio's generalized gravity on the nominal URDF: an independent path)
    torques = np.array([Kinematics(data.nominal).gravity_torques(q) for q in data.q])
    np.testing.assert_allclose(data.gravity_torques, torques, atol=1e-9)
    effective = data.q - compliant.compliances() * torques
    flange = joint_frame_transforms(compliant, effective)[:, -1]
    expected = (
        np.einsum("nij,kj->nki", flange[:, :3, :3], data.marker_offsets) + flange[:, None, :3, 3]
    )
    np.testing.assert_allclose(data.predicted_positions("calibrated"), expected, atol=1e-12)
    assert (
        np.max(
            np.linalg.norm(
                expected
                - replace(
                    data, calibrated=data.calibrated.with_compliances(np.zeros(6))
                ).predicted_positions("calibrated"),
                axis=2,
            )
        )
        > 1e-5
    )  # the deflection matters
    window = RecordingWindow()
    scene = draw_calibration(window.visualizer(), data, deflection_magnify=100.0)
    assert scene.deflection_magnify == 100 and 1e-5 < scene.max_flange_sag_m < 5e-3
    assert any("arm under gravity x100" in line for line in scene.legend_lines)
    clips = {entry["path"]: entry["clip"] for entry in
             next(c for c in window.commands if c.type == "set_animation").data["animations"]}
    disc = clips["/meshcat/calibration/arm_deflected/visuals/link_6_0"]
    keys = next(t for t in disc["tracks"] if t["name"] == ".position")["keys"]
    magnified = data.q[-1] + 100 * (effective[-1] - data.q[-1])
    np.testing.assert_allclose(
        keys[-1]["value"],
        joint_frame_transforms(compliant, magnified[None])[0, 5, :3, 3],
        atol=1e-9,
    )
    assert np.linalg.norm(magnified - data.q[-1]) > 1e-3  # visibly sagging
    # a rigid arm gets no deflected copy
    rigid = RecordingWindow()
    assert (
        draw_calibration(
            rigid.visualizer(), replace(data, calibrated=data.nominal), animate=False
        ).deflection_magnify
        is None
    )
    assert not [p for p in rigid.object_paths() if "arm_deflected" in p]


def test_long_tracks_are_thinned_but_still_break_at_their_gaps():
    from powerball_pin.visualization import calibration_view

    data, _ = simulated()
    stamps = data.timestamps_ns.copy()
    stamps[100:] += 10**9
    window = RecordingWindow()
    limit = calibration_view.MAX_TRACK_POINTS
    try:
        calibration_view.MAX_TRACK_POINTS = 50
        draw_calibration(window.visualizer(), replace(data, timestamps_ns=stamps), animate=False)
    finally:
        calibration_view.MAX_TRACK_POINTS = limit
    segments = _vertices(window, "/meshcat/calibration/calibrated/m1")
    assert len(segments) == 2 * (
        50 - 2
    )  # 49 links between 50 kept samples, one across the gap dropped
    exact = data.predicted_positions("calibrated")[:, 0]
    gap = 0.5 * (exact[99] + exact[100])
    assert not any(
        np.linalg.norm(0.5 * (a + b) - gap) < 1e-9
        for a, b in zip(segments[0::2], segments[1::2], strict=True)
    )
    ends = {tuple(np.round(p, 6)) for p in segments}
    assert all(
        min(np.linalg.norm(exact - p, axis=1)) < 1e-6 for p in map(np.array, ends)
    )  # on the track
