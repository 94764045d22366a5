"""``powerball serve`` answers what the Python API answers, to three real clients (issue 28).

The service runs for real on a free loopback port (tests/service_client.py) with a
calibrated-looking compliant arm (DH errors within +-2 mm / +-0.3 deg, a tool frame, masses,
joint compliances: the IK takes its refined path and the deflection is not zero), loaded from a
model file as ``powerball serve --model FILE`` loads it. Python (urllib), ``curl`` and Octave
(``webwrite`` / ``jsondecode``) ask for FK, Jacobians, IK, batch FK / IK and compensation; every
number equals the in-process API's (:class:`Kinematics`, :func:`solve_ik`,
:func:`solve_ik_compensated`, ...) to 1e-12, and the IK solutions' FK (the service's own
``/v1/fk``) is the target. The OpenAPI document the service serves is the checked-in
docs/openapi.json, and every answer holds exactly the keys it documents.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import jsonschema
import numpy as np
import pytest
from service_client import call, running_service
from test_compensation import calibrated_compliant_model

from powerball_pin.ik import solve_ik, solve_ik_batch
from powerball_pin.ik.compensation import compensate_deflection, solve_ik_compensated
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.model_file import default_model, load_model, model_from_yaml, save_model
from powerball_pin.model.urdf import urdf_from_model
from powerball_pin.service.openapi import ENDPOINTS, GET_ENDPOINTS, openapi_document

ROOT = Path(__file__).resolve().parent.parent
TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(url, model as the service loaded it, its Kinematics, random configurations)."""
    rng = np.random.default_rng(28)
    path = tmp_path_factory.mktemp("serve") / "calibrated.yaml"
    save_model(calibrated_compliant_model(default_model(), rng), path)
    model = load_model(path)
    with running_service(path) as running:
        yield running.url, model, Kinematics(model), model.random_configurations(12, rng)


def _close(a, b, tolerance=TOLERANCE) -> bool:
    return bool(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)))
                <= tolerance)


def test_fk_and_jacobians_equal_the_python_api(served):
    url, _, kinematics, qs = served
    for k, q in enumerate(qs):
        frame = ("dh_flange", "tool", "link_3")[k % 3]
        for deflected in (False, True):
            status, answer = call(url, "/v1/fk", {"q_rad": q.tolist(), "frame": frame,
                                                  "deflected": deflected})
            assert status == 200, answer
            expected = kinematics.transform_frame_to_world(q, frame, deflected)
            assert _close(answer["matrix_m"], expected)
            assert _close(answer["position_m"], expected[:3, 3])
            w, x, y, z = answer["quaternion_wxyz"]  # w x y z: the rotation it names is the FK's
            assert _close(2 * np.array([x * y - w * z, x * z + w * y]),
                          expected[[0, 0], [1, 2]], 1e-12)
            for reference in ("local_world_aligned", "local"):
                status, answer = call(url, "/v1/jacobian", {
                    "q_rad": q.tolist(), "frame": frame, "reference": reference,
                    "deflected": deflected})
                assert status == 200, answer
                jacobian = kinematics.frame_jacobian(q, frame, reference, deflected)
                assert _close(answer["linear_m_per_rad"], jacobian[:3])
                assert _close(answer["angular_rad_per_rad"], jacobian[3:])
    status, answer = call(url, "/v1/fk/batch", {"q_rad": qs.tolist(), "deflected": True})
    assert status == 200
    assert _close(answer["matrix_m"], kinematics.transforms_frame_to_world(qs, "dh_flange", True))


def test_ik_equals_the_python_api_and_reaches_the_target(served):
    url, model, kinematics, qs = served
    for q in qs:
        target = kinematics.transform_frame_to_world(q, "tool")
        status, answer = call(url, "/v1/ik", {"pose": {"matrix_m": target.tolist()},
                                              "frame": "tool", "previous_q_rad": q.tolist(),
                                              "respect_limits": False})
        assert status == 200, answer
        expected = solve_ik(model, target, "tool", q, respect_limits=False)
        assert answer["method"] == expected.method == "refined"
        by_code = {s.topology: s for s in expected.all_solutions}
        assert sorted(s["topology"] for s in answer["solutions"]) == sorted(by_code)
        for solution in answer["solutions"]:
            assert _close(solution["q_rad"], by_code[solution["topology"]].q)
            assert solution["within_limits"] == by_code[solution["topology"]].within_limits
            status, reached = call(url, "/v1/fk", {"q_rad": solution["q_rad"], "frame": "tool"})
            assert _close(reached["matrix_m"], target, 1e-9)  # IK vs FK
        nearest = answer["solutions"][0]
        assert _close(nearest["q_rad"], q, 1e-9)  # the producing configuration is the nearest
        status, only = call(url, "/v1/ik", {"pose": {"matrix_m": target.tolist()},
                                            "frame": "tool", "previous_q_rad": q.tolist(),
                                            "nearest_only": True, "respect_limits": False})
        assert [s["q_rad"] for s in only["solutions"]] == [nearest["q_rad"]]
    targets = kinematics.transforms_frame_to_world(qs, "dh_flange")
    status, answer = call(url, "/v1/ik/batch", {"poses": {"matrix_m": targets.tolist()}})
    assert status == 200
    expected = solve_ik_batch(model, targets)
    assert answer["valid"] == expected.valid.tolist()
    assert answer["within_limits"] == expected.within_limits.tolist()
    for n, b in np.argwhere(expected.valid):
        assert _close(answer["q_rad"][n][b], expected.q[n, b])
    assert all(answer["q_rad"][n][b] is None for n, b in np.argwhere(~expected.valid))


def test_compensation_and_deflection_equal_the_python_api(served):
    url, model, kinematics, qs = served
    for q in qs[:4]:
        target = kinematics.transform_frame_to_world(q, "dh_flange", deflected=True)
        position = target[:3, 3].tolist()
        quaternion_xyzw = _quaternion_xyzw(target)
        status, answer = call(url, "/v1/ik/compensated", {
            "pose": {"position_m": position, "quaternion_xyzw": quaternion_xyzw},
            "previous_q_rad": q.tolist(), "respect_limits": False})
        assert status == 200, answer
        pose_sent = _pose_from_position_xyzw(position, quaternion_xyzw)
        expected = solve_ik_compensated(model, pose_sent, "dh_flange", q, respect_limits=False)
        assert [s["topology"] for s in answer["solutions"]] == [s.topology for s in expected]
        for got, want in zip(answer["solutions"], expected, strict=True):
            assert _close(got["q_commanded_rad"], want.q_commanded)
            assert _close(got["q_effective_rad"], want.q_effective)
        assert _close(answer["solutions"][0]["q_commanded_rad"], q, 1e-9)  # the producing one
        status, answer = call(url, "/v1/deflection", {"q_rad": q.tolist()})
        assert _close(answer["q_effective_rad"], kinematics.deflected_configuration(q))
        assert _close(answer["gravity_torques_nm"], kinematics.gravity_torques(q))
        status, back = call(url, "/v1/deflection/compensate",
                            {"q_effective_rad": answer["q_effective_rad"]})
        assert _close(back["q_commanded_rad"],
                      compensate_deflection(model, answer["q_effective_rad"]))
        assert _close(back["q_commanded_rad"], q, 1e-12)


def _quaternion_xyzw(transform) -> list[float]:
    from powerball_pin.model.transforms import quaternion_from_rotation

    w, x, y, z = quaternion_from_rotation(transform[:3, :3])
    return [x, y, z, w]


def _pose_from_position_xyzw(position, quaternion_xyzw):
    """What the service computes from such a pose: the same public functions."""
    from powerball_pin.model.transforms import quaternion_to_wxyz, transform_from_xyz_quaternion

    q = np.array(quaternion_xyzw)
    return transform_from_xyz_quaternion(position, quaternion_to_wxyz(q / np.linalg.norm(q),
                                                                      "xyzw"))


def test_model_urdf_limits_and_frames(served):
    url, model, _, _ = served
    status, text = call(url, "/v1/model.yaml")
    assert status == 200 and model_from_yaml(text).dh_table().tolist() == model.dh_table().tolist()
    status, text = call(url, "/v1/model.urdf")
    assert text == urdf_from_model(model)
    status, answer = call(url, "/v1/model")
    assert answer["joints"][1]["d"] == model.joints[1].d
    status, answer = call(url, "/v1/limits")
    lower, upper = model.joint_limits()
    assert answer["lower_rad"] == lower.tolist() and answer["upper_rad"] == upper.tolist()
    status, answer = call(url, "/v1/frames")
    assert {"dh_flange", "tool", "link_3"} <= set(answer["frames"])
    assert "flange" not in answer["frames"]  # refused in requests (REP 199 changed its meaning)
    assert answer["ik_frames"] == model.frame_names


def test_the_openapi_document_is_checked_in_and_names_every_answer_key(served):
    url, _, kinematics, qs = served
    status, served_document = call(url, "/openapi.json")
    checked_in = json.loads((ROOT / "docs" / "openapi.json").read_text())
    assert served_document == checked_in == json.loads(json.dumps(openapi_document())), (
        "docs/openapi.json is stale: python -c 'import json; from powerball_pin.service.openapi "
        "import openapi_document as d; print(json.dumps(d(), indent=1))' > docs/openapi.json")
    q = qs[0].tolist()
    target = {"matrix_m": kinematics.transform_frame_to_world(qs[0]).tolist()}
    bodies = {"/v1/fk": {"q_rad": q}, "/v1/fk/batch": {"q_rad": [q]},
              "/v1/jacobian": {"q_rad": q}, "/v1/ik": {"pose": target},
              "/v1/ik/batch": {"poses": [target]}, "/v1/ik/compensated": {"pose": target},
              "/v1/deflection": {"q_rad": q}, "/v1/deflection/compensate": {"q_effective_rad": q},
              "/v1/view/arm_poses": {"q_rad": [q]}}
    assert set(bodies) == set(ENDPOINTS)
    components = {"components": served_document["components"]}  # where the $refs point
    for path, body in bodies.items():
        status, answer = call(url, path, body)
        assert status == 200, (path, answer)
        operation = served_document["paths"][path]["post"]
        request = operation["requestBody"]["content"]["application/json"]["schema"]
        schema = operation["responses"]["200"]["content"]["application/json"]["schema"]
        jsonschema.Draft202012Validator.check_schema({**schema, **components})
        jsonschema.validate(body, {**request, **components})  # JSON Schema 2020-12 (OpenAPI 3.1)
        jsonschema.validate(answer, {**schema, **components})
        documented = schema["properties"]
        assert set(answer) == set(documented), path
        assert all("description" in field for field in documented.values())
    status, error = call(url, "/v1/fk", {"q_rad": [1]})
    error_schema = served_document["paths"]["/v1/fk"]["post"]["responses"]["400"]["content"][
        "application/json"]["schema"]
    jsonschema.validate(error, {**error_schema, **components})
    for path, (_, _, keys) in GET_ENDPOINTS.items():
        status, answer = call(url, path)
        assert status == 200, path
        if keys:
            assert set(answer) == set(keys), path


def test_curl_gets_the_same_numbers(served):
    url, model, kinematics, qs = served
    curl = shutil.which("curl")
    if curl is None:
        pytest.skip("curl is not installed")
    q = qs[1]
    body = json.dumps({"q_rad": q.tolist(), "frame": "tool", "deflected": True})
    completed = subprocess.run(
        [curl, "-sS", "-H", "Content-Type: application/json", "-d", body, url + "/v1/fk"],
        capture_output=True, text=True, timeout=60, check=True)
    assert _close(json.loads(completed.stdout)["matrix_m"],
                  kinematics.transform_frame_to_world(q, "tool", deflected=True))
    target = kinematics.transform_frame_to_world(q, "dh_flange")
    body = json.dumps({"pose": {"matrix_m": target.tolist()}, "previous_q_rad": q.tolist(),
                       "nearest_only": True, "respect_limits": False})
    completed = subprocess.run(
        [curl, "-sS", "-H", "Content-Type: application/json", "-d", body, url + "/v1/ik"],
        capture_output=True, text=True, timeout=60, check=True)
    expected = solve_ik(model, target, previous=q, respect_limits=False).solutions[0]
    assert _close(json.loads(completed.stdout)["solutions"][0]["q_rad"], expected.q)
    completed = subprocess.run(  # an error is one line of JSON with its status
        [curl, "-sS", "-w", "\n%{http_code}", "-H", "Content-Type: application/json", "-d",
         '{"q_rad": [1, 2]}', url + "/v1/fk"], capture_output=True, text=True, timeout=60)
    text, code = completed.stdout.rsplit("\n", 1)
    assert code == "400" and "\n" not in text and "q_rad" in json.loads(text)["error"]


OCTAVE_SCRIPT = r"""
opts = weboptions('Timeout', 60);  %% Octave's webwrite posts forms only: one field json=TEXT
q = [%(q)s];
fk = webwrite('%(url)s/v1/fk', 'json', jsonencode(struct('q_rad', q, 'frame', 'tool', ...
                                                 'deflected', true)), opts);
if ischar(fk), fk = jsondecode(fk); end
printf('FK %%.17g\n', fk.matrix_m');
ik = webwrite('%(url)s/v1/ik', 'json', jsonencode(struct( ...
              'pose', struct('matrix_m', fk.matrix_m), 'frame', 'tool', ...
              'previous_q_rad', q, 'respect_limits', false)), opts);
if ischar(ik), ik = jsondecode(ik); end
s = ik.solutions;
if iscell(s), s = s{1}; else, s = s(1); end
printf('IK %%.17g\n', s.q_rad);
"""


def test_octave_gets_the_same_numbers(served):
    url, model, kinematics, qs = served
    octave = shutil.which("octave-cli") or shutil.which("octave")
    if octave is None:
        message = "Octave is not installed (apt-get install octave; .ci/run installs it)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    q = qs[2]
    script = OCTAVE_SCRIPT % {"url": url, "q": ", ".join(repr(float(x)) for x in q)}
    completed = subprocess.run([octave, "--no-gui", "--norc", "--quiet", "--eval", script],
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-2000:]
    lines = completed.stdout.split("\n")
    fk = [float(line.split()[1]) for line in lines if line.startswith("FK ")]
    ik = [float(line.split()[1]) for line in lines if line.startswith("IK ")]
    target = kinematics.transform_frame_to_world(q, "tool", deflected=True)
    assert _close(np.reshape(fk, (4, 4)), target)
    expected = solve_ik(model, target, "tool", q, respect_limits=False).solutions[0]
    assert _close(ik, expected.q)


@pytest.mark.parametrize("arm", ["ur5", "general"])
def test_other_geometry_classes_answer_as_the_python_api(tmp_path, arm):
    """A UR-family arm (closed form of the three-parallel class) and a general 6R arm (polynomial
    elimination, up to 16 branch codes) through the same endpoints."""
    from general_arms import random_general_arm

    rng = np.random.default_rng(11)
    if arm == "ur5":
        model = load_model(ROOT / "powerball_pin" / "data" / "ur5_standard_dh.yaml")
    else:
        path = tmp_path / "general.yaml"
        save_model(random_general_arm(rng), path)
        model = load_model(path)
    path = tmp_path / "model.yaml"
    save_model(model, path)
    model = load_model(path)
    kinematics = Kinematics(model)
    with running_service(path) as running:
        status, info = call(running.url, "/v1/info")
        assert info["geometry_class"] == solve_ik(model, np.eye(4)).geometry_class
        for q in model.random_configurations(3, rng):
            target = kinematics.transform_frame_to_world(q)
            status, answer = call(running.url, "/v1/ik", {
                "pose": {"matrix_m": target.tolist()}, "previous_q_rad": q.tolist(),
                "respect_limits": False})
            assert status == 200, answer
            expected = solve_ik(model, target, previous=q, respect_limits=False)
            by_code = {s.topology: s.q for s in expected.all_solutions}
            assert {s["topology"] for s in answer["solutions"]} == set(by_code)
            for solution in answer["solutions"]:
                assert _close(solution["q_rad"], by_code[solution["topology"]])
            assert _close(answer["solutions"][0]["q_rad"], q, 1e-8)  # IK vs FK: the producer
