"""Issue 29 item 1: joint efforts, collision cylinders and estimated inertia tensors in the model
and its URDF, collision pairs in ``load_robot``, efforts kept by the URDF import.

Truth is independent of the writer: the URDF is parsed by yourdfpy / Pinocchio, the inertia tensor
is checked against a Monte Carlo integral over the solid cylinder, and vendor efforts against the
vendor's own file text.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from powerball_pin import default_model, load_robot  # noqa: E402
from powerball_pin.errors import PowerballError  # noqa: E402
from powerball_pin.export.urdf_import import model_from_urdf  # noqa: E402
from powerball_pin.model.model_file import model_from_yaml, model_to_yaml  # noqa: E402
from powerball_pin.model.urdf import Cylinder, cylinder_inertia, urdf_from_model  # noqa: E402

VENDOR = Path(__file__).parent / "data" / "vendor_urdf"
POWERBALL_EFFORTS = [370.0, 370.0, 176.0, 176.0, 41.6, 20.1]


def test_powerball_efforts_reach_the_urdf_and_survive_the_model_file():
    model = default_model()
    assert [j.effort for j in model.joints] == POWERBALL_EFFORTS
    pin_model = pin.buildModelFromXML(urdf_from_model(model))
    np.testing.assert_array_equal(pin_model.effortLimit, POWERBALL_EFFORTS)
    assert model_from_yaml(model_to_yaml(model)) == model
    text = model_to_yaml(model).replace("effort: 370.0", "effort: 370 Nm", 1)
    assert model_from_yaml(text).joints[0].effort == 370.0


@pytest.mark.parametrize("value, problem", [("-5 Nm", "must not be negative"),
                                            ("5 kg", "is not a torque unit"),
                                            (1e7, "beyond")])
def test_bad_efforts_are_one_line_naming_the_key(value, problem):
    text = model_to_yaml(default_model())
    bad = text.replace("effort: 370.0", f"effort: {value!r}" if isinstance(value, str)
                       else f"effort: {value}", 1)
    with pytest.raises(PowerballError, match=re.escape("joints[0].limits.effort")) as error:
        model_from_yaml(bad)
    assert problem in str(error.value) and "\n" not in str(error.value)


def test_inertia_tensor_is_the_solid_cylinders():
    """Monte Carlo integral of r x r over a tilted solid cylinder against the closed form."""
    cylinder = Cylinder(0.04, 0.35, (0.1, 0.0, 0.2), (0.3, -1.1, 0.7), "m")
    rng = np.random.default_rng(5)
    n = 1_000_000
    radius = cylinder.radius * np.sqrt(rng.uniform(size=n))
    angle = rng.uniform(0, 2 * np.pi, n)
    local = np.stack([radius * np.cos(angle), radius * np.sin(angle),
                      rng.uniform(-0.5, 0.5, n) * cylinder.length], axis=1)
    from powerball_pin.model.transforms import rotation_from_rpy

    points = local @ rotation_from_rpy(cylinder.rpy).T
    mass = 2.1
    sampled = mass * (np.eye(3) * np.mean(np.sum(points**2, axis=1))
                      - points.T @ points / n)
    # Monte Carlo error ~5e-5; writing 3 r^2 as r^2 or swapping axial and transverse moves >5e-4
    np.testing.assert_allclose(cylinder_inertia(mass, cylinder), sampled, atol=1.5e-4)


def test_urdf_inertias_are_not_isotropic_and_collision_cylinders_are_there():
    model = default_model()
    urdf = urdf_from_model(model)
    pin_model = pin.buildModelFromXML(urdf)
    for joint_id in range(1, 7):
        inertia = pin_model.inertias[joint_id].inertia
        eigenvalues = np.linalg.eigvalsh(inertia)
        assert eigenvalues[0] > 0 and eigenvalues[-1] / eigenvalues[0] > 1.05  # not a sphere
    collision = pin.buildGeomFromUrdfString(pin_model, urdf, pin.GeometryType.COLLISION)
    visual = pin.buildGeomFromUrdfString(pin_model, urdf, pin.GeometryType.VISUAL)
    link_of = {g.name.rsplit("_", 1)[0] for g in collision.geometryObjects}
    assert link_of == {"base_link", "dh_flange"} | {f"link_{i}" for i in range(1, 7)}
    assert collision.ngeoms == urdf.count("<collision>")
    assert visual.ngeoms == collision.ngeoms  # the bundled model has no marker frames


def test_load_robot_collision_pairs_detect_a_folded_wrist():
    robot = load_robot()
    assert len(robot.collision_model.collisionPairs) > 20
    names = {(robot.collision_model.geometryObjects[p.first].name.rsplit("_", 1)[0],
              robot.collision_model.geometryObjects[p.second].name.rsplit("_", 1)[0])
             for p in robot.collision_model.collisionPairs}
    assert ("link_1", "link_2") not in names and ("link_5", "link_6") not in names  # adjacent

    def colliding(q):
        return pin.computeCollisions(robot.model, robot.data, robot.collision_model,
                                     robot.collision_data, np.asarray(q, dtype=float), True)

    assert colliding([0, 0, 0, 0, 0, 0])  # link_2-link_4 touch at the elbow in every pose
    folded = [0, 0, 0, 0, np.radians(140), 0]
    from powerball_pin.model.collision_pairs import link_collision_counts

    counts = link_collision_counts(default_model(), np.array([[0.0] * 6, folded]))
    assert counts[("link_4", "dh_flange")] == 1  # the flange hits the forearm only when folded


def test_urdf_import_keeps_vendor_efforts():
    path = VENDOR / "ur5_universal_robot.urdf"
    vendor = [float(v) for v in re.findall(r'effort="([^"]+)"', path.read_text())]
    imported = model_from_urdf(path).model
    assert [j.effort for j in imported.joints] == vendor[:6] == [150.0] * 3 + [28.0] * 3
    assert all(j.effort == 0.0 for j in model_from_urdf(VENDOR / "kuka_kr16_2.urdf").model.joints)
