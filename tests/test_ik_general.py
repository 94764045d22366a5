"""General 6R IK by polynomial elimination (issue 13 item 3), against independent truth: the
model's forward kinematics (NumPy DH chain and Pinocchio), a dense random multi-start Newton (every
solution it converges to must be ours), ik-geo's ``gen_six_dof`` (its answers, polished, must be
ours) and arms whose solution sets are known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import DATA_DIR
from general_arms import SIXTEEN_DH, SIXTEEN_POSE, dh_arm, random_general_arm
from ik_peers import IKGeo, check_conventions, same_solution_sets, wrapped_difference

from powerball_pin import Kinematics, RobotModel, forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, solve_ik_batch
from powerball_pin.ik.elimination import (
    GENERAL_TOPOLOGIES,
    GRID,
    Formulation,
    GeneralIK,
    lhs_coefficients,
    line_features,
    rhs_coefficients,
    rotations_z,
)
from powerball_pin.ik.refine import ChainKinematics, refine


def arm(name: str) -> RobotModel:
    return load_model(DATA_DIR / f"{name}.yaml")


def dense_solutions(kinematics: ChainKinematics, target, rng, seeds: int = 1500) -> np.ndarray:
    """Every distinct solution a damped Newton from ``seeds`` uniform random starts converges to."""
    result = refine(kinematics, target[None], rng.uniform(-np.pi, np.pi, (seeds, 6)), 1e-13, 1e-13,
                    60, 60)
    q = np.remainder(result.q[result.converged] + np.pi, 2 * np.pi) - np.pi
    distinct: list[np.ndarray] = []
    for x in q:
        if not any(wrapped_difference(x, y).max() < 1e-6 for y in distinct):
            distinct.append(x)
    return np.array(distinct).reshape(-1, 6)


def check_solution_set(model: RobotModel, found: np.ndarray, target: np.ndarray, q=None) -> None:
    """Every solution reproduces the pose to 1e-9 (the model's DH FK), none is listed twice, the
    generating configuration (if given) is among them."""
    assert 0 < len(found) <= 16
    assert np.abs(forward_kinematics_dh(model, found) - target).max() < 1e-9
    distance = wrapped_difference(found[:, None], found[None]).max(axis=2) + 10 * np.eye(len(found))
    assert distance.min() > 1e-6
    if q is not None:
        assert wrapped_difference(found, q).max(axis=1).min() < 1e-8


def test_the_fourteen_equations_have_the_linear_form_the_elimination_assumes():
    """``P(f3) X45`` and ``Q X12 + c`` (coefficients fitted on the 3-point grids) equal the 14 line
    quantities evaluated directly at random angles, for every closure of a random arm."""
    rng = np.random.default_rng(3)
    model = random_general_arm(rng)
    kinematics = ChainKinematics(model)
    pose = kinematics.pose(model.random_configurations(1, rng))[0]

    def basis(x):
        return np.array([1.0, np.sin(x), np.cos(x)])

    for shift in range(12):  # every closure, forward and reversed
        links, target = Formulation(shift).links(kinematics.constants, pose)
        lhs, rhs = lhs_coefficients(links), rhs_coefficients(links[0], target)
        for f1, f2, f3, f4, f5 in rng.uniform(-np.pi, np.pi, (5, 5)):
            chain = links[1] @ rotations_z(f3) @ links[2] @ rotations_z(f4) @ links[3]
            chain = chain @ rotations_z(f5) @ links[4]
            direct = line_features(chain[:3, 3], chain[:3, 2])
            x45 = np.outer(basis(f4), basis(f5)).reshape(9)
            assert np.abs(np.tensordot(basis(f3), lhs, axes=1) @ x45 - direct).max() < 1e-12
            back = rotations_z(-f2) @ np.linalg.inv(links[0]) @ rotations_z(-f1) @ target
            direct = line_features(back[:3, 3], back[:3, 2])
            x12 = np.outer(basis(f1), basis(f2)).reshape(9)
            assert np.abs(rhs.T @ x12 - direct).max() < 1e-12
    assert GRID.shape == (3,)


def test_random_general_arms_against_fk_ik_geo_and_pinocchio():
    """200 poses on 10 random arms: the generating configuration is found, every solution is exact,
    the count is even (real roots of a real polynomial with the spurious ones removed), ik-geo's
    answers (polished by Newton: its 2-D search returns approximate ones) are all among ours."""
    rng = np.random.default_rng(21)
    compared = 0
    for _ in range(10):
        model = random_general_arm(rng)
        solver = IKSolver(model)
        assert solver.method == "search" and solver.geometry_class == "general"
        geo = IKGeo(model)
        check_conventions(geo, model)
        kinematics = ChainKinematics(model)
        pinocchio = Kinematics(model)
        for q in model.random_configurations(20, rng):
            target = forward_kinematics_dh(model, q)
            result = solver.solve(target, respect_limits=False)
            found = np.array([s.q for s in result.all_solutions])
            check_solution_set(model, found, target, q)
            assert len(found) % 2 == 0
            assert [s.topology for s in result.all_solutions] == list(
                GENERAL_TOPOLOGIES[: len(found)])
            assert np.abs(pinocchio.transform_frame_to_world(found[0]) - target).max() < 1e-9
            theirs = geo.robot.get_ik((target[:3, :3] @ geo.chain.rotation_tool.T).T.tolist(),
                                      target[:3, 3].tolist())
            if theirs:
                polished = refine(kinematics, target[None], np.array([x for x, _ in theirs]),
                                  1e-13, 1e-13, 30)
                for x in polished.q[polished.converged]:
                    assert wrapped_difference(found, x).max(axis=1).min() < 1e-6
                    compared += 1
    assert compared > 100


def test_every_solution_a_dense_multi_start_finds_is_found():
    """Completeness against a probabilistic but independent method: 1500 random starts per pose."""
    rng = np.random.default_rng(8)
    total = 0
    for _ in range(3):
        model = random_general_arm(rng)
        general = GeneralIK(ChainKinematics(model))
        for q in model.random_configurations(4, rng):
            target = forward_kinematics_dh(model, q)
            found = general.solve(target)[0]
            dense = dense_solutions(general.kinematics, target, rng)
            assert same_solution_sets(found, dense)
            total += len(found)
    assert total >= 24


def special(name: str, row: int, column: int, change: float) -> RobotModel:
    model = arm(name)
    table = model.dh_table()
    table[row, column] += change
    return model.with_dh_table(table)


@pytest.mark.parametrize(
    "model",
    [
        special("abb_irb120_type", 4, 2, 0.08),  # wrist offset a5: axes 2, 3 stay parallel
        special("abb_irb120_type", 1, 3, 0.3),  # spherical wrist, axes 2, 3 twisted
        special("ur5_standard_dh", 4, 2, 0.08),  # axes 2, 3, 4 parallel, 5 and 6 apart
        special("powerball_lwa4p", 1, 3, 0.3),  # spherical wrist, axes 2, 3 twisted
    ],
    ids=["irb120_a5", "irb120_twist", "ur5_a5", "powerball_twist"],
)
def test_special_general_arms_choose_a_closure_that_works(model):
    """Arms with intersecting or parallel axes (degenerate for some closures: a double root shared
    by a wrist flip, a rank-deficient Q): the closure chosen recovers every test configuration,
    and on other poses every solution the dense multi-start finds."""
    solver = IKSolver(model)
    assert solver.geometry_class == "general"
    general = solver.general_ik()
    assert general.score is not None and general.score.recovered == general.score.poses
    rng = np.random.default_rng(4)
    for k, q in enumerate(model.random_configurations(12, rng)):
        target = forward_kinematics_dh(model, q)
        found = general.solve(target)[0]
        check_solution_set(model, found, target, q)
        if k < 2:
            assert same_solution_sets(found, dense_solutions(general.kinematics, target, rng))


@pytest.mark.parametrize(
    "name", ["powerball_lwa4p", "abb_irb120_type", "kuka_kr6_type", "ur5_standard_dh"]
)
def test_closed_form_arms_solved_as_general_give_the_closed_form_sets(name):
    """The most degenerate arms for the elimination (spherical wrists, parallel axes; a reversed
    closure is chosen for some): the same sets as their closed forms."""
    model = arm(name)
    general = GeneralIK(ChainKinematics(model))
    for q in model.random_configurations(6, np.random.default_rng(9)):
        target = forward_kinematics_dh(model, q)
        closed = solve_ik_batch(model, target[None])
        assert same_solution_sets(general.solve(target)[0], closed.q[0][closed.valid[0]])


def test_hayati_beta_on_a_general_arm():
    """A general arm with Hayati betas (not a pure DH chain): solved on its own chain, exact on the
    model's FK with beta."""
    rng = np.random.default_rng(12)
    model = random_general_arm(rng).with_betas(rng.uniform(-0.2, 0.2, 6))
    solver = IKSolver(model)
    assert solver.geometry_class == "general"
    for q in model.random_configurations(10, rng):
        target = forward_kinematics_dh(model, q)
        found = np.array([s.q for s in solver.solve(target, respect_limits=False).all_solutions])
        check_solution_set(model, found, target, q)


def test_joint_at_pi_and_near_double_roots():
    """Every joint at exactly pi in turn (where a half-angle tangent is infinite), and a
    configuration next to a singularity (two solutions closer than 1e-3 rad), both found."""
    rng = np.random.default_rng(14)
    model = random_general_arm(rng)
    general = GeneralIK(ChainKinematics(model))
    offsets = model.dh_table()[:, 0]
    for joint in range(6):
        q = model.random_configurations(1, rng)[0]
        q[joint] = np.pi - offsets[joint]  # the DH angle q + offset is pi
        target = forward_kinematics_dh(model, q)
        check_solution_set(model, general.solve(target)[0], target, q)
    # a singular configuration (det J = 0, by bisection along a line), then a step of 1e-4 rad off
    # it: two solutions about 2e-4 rad apart (a fold), both must be found, not merged
    kinematics = general.kinematics

    def determinant(x):
        frames, pose = kinematics.frames(x[None])
        return np.linalg.det(kinematics.jacobian(frames, pose[:, :3, 3])[0])

    start, direction = model.random_configurations(1, rng)[0], rng.normal(size=6)
    direction /= np.linalg.norm(direction)
    steps = np.linspace(0.0, 3.0, 61)
    values = [determinant(start + t * direction) for t in steps]
    k = next(i for i in range(60) if values[i] * values[i + 1] < 0)
    low, high = steps[k], steps[k + 1]
    for _ in range(60):
        middle = 0.5 * (low + high)
        if determinant(start + middle * direction) * values[k] > 0:
            low = middle
        else:
            high = middle
    singular = start + low * direction
    q = singular + 1e-4 * direction
    target = forward_kinematics_dh(model, q)
    found = general.solve(target)[0]
    check_solution_set(model, found, target, q)
    near = found[wrapped_difference(found, singular).max(axis=1) < 1e-2]
    assert len(near) == 2 and len(found) % 2 == 0


def test_an_arm_with_sixteen_real_solutions_gives_sixteen():
    model = dh_arm(SIXTEEN_DH)
    result = IKSolver(model).solve(SIXTEEN_POSE, respect_limits=False)
    found = np.array([s.q for s in result.all_solutions])
    assert len(found) == 16 and result.all_solutions[-1].topology == "g16"
    check_solution_set(model, found, SIXTEEN_POSE)
    dense = dense_solutions(ChainKinematics(model), SIXTEEN_POSE, np.random.default_rng(2), 3000)
    assert len(dense) == 16 and same_solution_sets(found, dense)


def test_batch_equals_single_pose_and_keeps_the_shape():
    rng = np.random.default_rng(31)
    model = random_general_arm(rng)
    solver = IKSolver(model)
    q = model.random_configurations(6, rng)
    targets = forward_kinematics_dh(model, q)
    batch = solver.solve_batch(targets)
    assert batch.q.shape == (6, 16, 6) and batch.valid.shape == (6, 16)
    assert batch.method == "search" and batch.topologies == GENERAL_TOPOLOGIES
    for i, target in enumerate(targets):
        single = np.array([s.q for s in solver.solve(target, respect_limits=False).all_solutions])
        assert same_solution_sets(batch.q[i][batch.valid[i]], single, 1e-9)
        assert wrapped_difference(batch.q[i][batch.valid[i]], q[i]).max(axis=1).min() < 1e-8


def test_cli_names_the_elimination(tmp_path, capsys):
    import json

    from powerball_pin.cli import main
    from powerball_pin.model.model_file import save_model

    model = dh_arm(SIXTEEN_DH)
    path = tmp_path / "sixteen.yaml"
    save_model(model, path)
    matrix = [repr(float(x)) for x in SIXTEEN_POSE.reshape(-1)]
    assert main(["ik", "--model", str(path), "--matrix", *matrix, "--all", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["method"] == "search" and data["geometry_class"] == "general"
    assert "polynomial elimination" in data["solver"]
    assert len(data["solutions"]) == 16


def test_unreachable_pose_gives_the_reason_for_every_code():
    model = random_general_arm(np.random.default_rng(40))
    target = np.eye(4)
    target[:3, 3] = [5.0, 0.0, 0.0]  # far beyond the reach (links of at most ~0.5 m)
    result = IKSolver(model).solve(target)
    assert result.solutions == [] and result.all_solutions == []
    assert set(result.dropped) == set(GENERAL_TOPOLOGIES)
    assert "unreachable" in result.reason and "no real root" in result.reason
    batch = IKSolver(model).solve_batch(target[None])
    assert not batch.valid.any()
