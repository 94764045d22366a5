"""IK for every 6R arm (issue 13): geometry classes, closed forms of the OPW and UR families,
calibrated models, general 6R arms, each against forward kinematics (Pinocchio and the DH chain) and
the peers ik-geo and py-opw-kinematics (conventions checked by FK first)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import DATA_DIR
from ik_peers import IKGeo, PyOPW, check_conventions, same_solution_sets, wrapped_difference

from powerball_pin import Kinematics, RobotModel, forward_kinematics_dh, load_model
from powerball_pin.cli import main
from powerball_pin.ik import TOPOLOGIES, IKSolver, classify, solve_ik, solve_ik_batch
from powerball_pin.ik.elimination import GeneralIK
from powerball_pin.ik.refine import ChainKinematics
from powerball_pin.model.robot_model import DHJoint
from powerball_pin.model.transforms import transform_from_xyz_rpy

ARMS = {"powerball_lwa4p": "opw", "abb_irb120_type": "opw", "kuka_kr6_type": "opw",
        "ur5_standard_dh": "three_parallel", "ur10_standard_dh": "three_parallel"}


def arm(name: str) -> RobotModel:
    return load_model(DATA_DIR / f"{name}.yaml")


def calibrated_like(model: RobotModel, rng: np.random.Generator) -> RobotModel:
    """Every DH length moved by ~2 mm and every DH angle by ~0.3 deg (normal), like a calibrated
    arm."""
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, math.radians(0.3), (6, 2))
    return model.with_dh_table(table)


def random_general_arm(rng: np.random.Generator) -> RobotModel:
    joints = tuple(
        DHJoint(
            f"joint_{i + 1}",
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-0.3, 0.3),
            rng.uniform(0.05, 0.4),
            rng.uniform(-math.pi, math.pi),
            -math.pi,
            math.pi,
            1.0,
        )
        for i in range(6)
    )
    return RobotModel("random_6r", joints)


@pytest.mark.parametrize("name", ARMS)
def test_model_files_are_classified_exactly(name):
    classification = classify(arm(name))
    assert classification.geometry_class == ARMS[name] and classification.exact
    assert classification.deviation < 1e-12
    solver = IKSolver(arm(name))
    assert solver.method == "analytic" and solver.geometry_class == ARMS[name]
    assert (solver.geometry is not None) == (
        name == "powerball_lwa4p"
    )  # the Powerball keeps its kernel


def test_calibrated_and_general_arms_are_classified_with_their_deviation():
    rng = np.random.default_rng(1)
    calibrated = calibrated_like(arm("abb_irb120_type"), rng)
    classification = classify(calibrated)
    assert classification.geometry_class == "opw" and not classification.exact
    assert 1e-4 < classification.deviation < 0.05 and "nearest" in classification.describe()
    assert IKSolver(calibrated).method == "refined"
    general = random_general_arm(rng)
    assert IKSolver(general).method == "search" and IKSolver(general).geometry_class == "general"


@pytest.mark.parametrize("name", ARMS)
def test_peer_conventions_verified_by_forward_kinematics(name):
    model = arm(name)
    check_conventions(IKGeo(model), model)
    if ARMS[name] == "opw":
        check_conventions(PyOPW(model), model)


@pytest.mark.parametrize("name", ARMS)
def test_ten_thousand_configurations_against_fk_and_the_peers(name):
    """Batch path: the original configuration is found, every branch reproduces its pose through
    Pinocchio to 1e-9, and per pose the set of solutions equals ik-geo's (and py-opw-kinematics' for
    the OPW arms)."""
    model = arm(name)
    q_true = model.random_configurations(10_000, np.random.default_rng(13))
    targets = forward_kinematics_dh(model, q_true)
    batch = solve_ik_batch(model, targets)
    assert batch.q.shape == (10_000, 8, 6) and np.isfinite(batch.q).all()
    assert batch.valid.any(axis=1).all()
    difference = wrapped_difference(batch.q, q_true[:, None]).max(axis=2)
    difference[~batch.valid] = np.inf
    assert (difference.min(axis=1) < 1e-6).all()
    flat = batch.q[batch.valid]
    poses = Kinematics(model).transforms_frame_to_world(flat)
    expected = np.repeat(targets[:, None], 8, axis=1)[batch.valid]
    assert np.abs(poses - expected).max() < 1e-9
    assert np.array_equal(batch.within_limits, batch.valid & model.within_limits(batch.q, 1e-10))
    peers = [IKGeo(model)] + ([PyOPW(model)] if ARMS[name] == "opw" else [])
    for peer in peers:
        mismatched = []
        for i in range(0, 10_000, 10):
            theirs = peer.solve(targets[i])
            theirs = theirs[np.isfinite(theirs).all(axis=1)]
            if (
                not same_solution_sets(batch.q[i][batch.valid[i]], theirs)
                and not batch.singular[i].any()
            ):
                mismatched.append(i)
        assert not mismatched, (type(peer).__name__, mismatched[:5])


@pytest.mark.parametrize("name", ARMS)
def test_single_pose_path_equals_the_batch_and_explains_every_branch(name):
    model = arm(name)
    q_true = model.random_configurations(60, np.random.default_rng(3))
    targets = forward_kinematics_dh(model, q_true)
    batch = solve_ik_batch(model, targets)
    solver = IKSolver(model)
    for i in range(60):
        result = solver.solve(targets[i], previous=q_true[i], respect_limits=True)
        assert result.method == "analytic" and result.geometry_class == ARMS[name] and result.solver
        assert wrapped_difference(result.nearest.q, q_true[i]).max() < 1e-6 \
            or result.nearest.singular
        codes = {s.topology for s in result.all_solutions}
        assert codes == {TOPOLOGIES[k] for k in np.flatnonzero(batch.valid[i])}
        for solution in result.all_solutions:
            k = TOPOLOGIES.index(solution.topology)
            assert wrapped_difference(solution.q, batch.q[i, k]).max() < 1e-9
            assert np.abs(forward_kinematics_dh(model, solution.q) - targets[i]).max() < 1e-12 * 100
        # completeness: every code is a solution or dropped with a reason, never a "same
        # configuration" of two distinct branches (only at a singularity, where the branches meet)
        usable = {s.topology for s in result.solutions}
        assert usable | set(result.dropped) == set(TOPOLOGIES) and not usable & set(result.dropped)
        for reason in result.dropped.values():
            assert (
                reason.startswith(("unreachable", "outside joint limits")) or "singular" in reason
            ), reason


def test_offset_arm_branches_the_old_solver_missed_are_found():
    """The issue's cases: IRB 120 and KR 6 poses whose producing configuration the Powerball-shaped
    IK missed."""
    for name in ("abb_irb120_type", "kuka_kr6_type"):
        model = arm(name)
        for q in model.random_configurations(20, np.random.default_rng(8)):
            result = solve_ik(model, forward_kinematics_dh(model, q), respect_limits=False)
            assert min(wrapped_difference(s.q, q).max() for s in result.all_solutions) < 1e-8
            assert not any("same configuration" in reason for reason in result.dropped.values())


def test_tool_frame_and_base_on_a_ur5(ur5_model):
    moved = ur5_model.with_base(transform_from_xyz_rpy([0.3, 0.1, 0.8], [math.pi, 0.0, 0.4]))
    kinematics = Kinematics(moved)
    for q in moved.random_configurations(10, np.random.default_rng(4)):
        target = kinematics.transform_frame_to_world(q, "tool")
        result = solve_ik(moved, target, frame="tool", previous=q, respect_limits=False)
        assert wrapped_difference(result.nearest.q, q).max() < 1e-8
        for solution in result.all_solutions:
            assert (
                np.abs(kinematics.transform_frame_to_world(solution.q, "tool") - target).max()
                < 1e-12
            )


def test_ur5_wrist_singularity_takes_q6_from_previous(ur5_model):
    """q5 = 0: axes 4 and 6 align (only q2+q3+q4+-q6 is fixed); the wrist branches meet and are
    reported once."""
    q = np.array([0.3, -1.0, 1.2, 0.4, 0.0, 0.9])
    target = forward_kinematics_dh(ur5_model, q)
    result = solve_ik(ur5_model, target, previous=q, respect_limits=False)
    singular = [s for s in result.all_solutions if s.singular]
    assert singular and any("same configuration as" in reason and "singular" in reason
                            for reason in result.dropped.values())
    assert result.nearest.singular and abs(result.nearest.q[5] - 0.9) < 1e-9
    for solution in result.all_solutions:
        assert np.abs(forward_kinematics_dh(ur5_model, solution.q) - target).max() < 1e-10


def test_unreachable_pose_on_every_class_gives_reasons():
    far = transform_from_xyz_rpy([3.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    for name in ARMS:
        result = solve_ik(arm(name), far)
        assert not result.found and result.reason.startswith("unreachable")
        assert set(result.dropped) == set(TOPOLOGIES)
        batch = solve_ik_batch(arm(name), far[None])
        assert not batch.valid.any() and np.all(batch.q == 0.0)


# ------------------------------------------------------------------ calibrated-like models
@pytest.mark.parametrize("name", ["powerball_lwa4p", "abb_irb120_type", "ur5_standard_dh"])
def test_calibrated_models_keep_every_branch_of_the_nominal_arm(name):
    """20 random 2 mm / 0.3 deg perturbations: per pose, the producing configuration is found (away
    from singularities) and every branch the nominal arm has at that pose is found on the calibrated
    arm to 1e-10 (single pose and batch) when the nominal branches are well conditioned (smallest
    singular value of the Jacobian above 0.05, so centimetres inside the reach: the mm-size change
    cannot remove them; nearer the boundary a branch may truly be lost, and is reported
    unreachable)."""
    nominal = arm(name)
    nominal_kinematics = ChainKinematics(nominal)
    rng = np.random.default_rng(21)
    compared = 0
    for _ in range(20):
        model = calibrated_like(nominal, rng)
        solver = IKSolver(model)
        assert solver.method == "refined"
        q_true = model.random_configurations(5, rng)
        targets = forward_kinematics_dh(model, q_true)
        reference = solve_ik_batch(nominal, targets)
        batch = solver.solve_batch(targets)
        frames, pose = solver.kinematics.frames(q_true)
        conditioning = np.linalg.svd(
            solver.kinematics.jacobian(frames, pose[:, :3, 3]), compute_uv=False
        )[:, -1]
        for i, target in enumerate(targets):
            result = solver.solve(target, previous=q_true[i], respect_limits=False)
            if (
                conditioning[i] > 0.05
            ):  # near a singularity the calibrated arm's branches reorganise
                assert wrapped_difference(result.nearest.q, q_true[i]).max() < 1e-7
            for solution in result.all_solutions:
                pose = forward_kinematics_dh(model, solution.q)
                assert np.linalg.norm(pose[:3, 3] - target[:3, 3]) < 1e-10
                assert solution.position_error < 1e-10 and solution.rotation_error < 1e-10
            assert batch.valid[i].sum() == len(result.all_solutions)
            branches = reference.q[i][reference.valid[i]]
            frames, pose = nominal_kinematics.frames(branches)
            sigma = (
                np.linalg.svd(
                    nominal_kinematics.jacobian(frames, pose[:, :3, 3]), compute_uv=False
                )[:, -1]
                if len(branches)
                else np.zeros(1)
            )
            if len(branches) and sigma.min() > 0.05:
                compared += 1
                assert {s.topology for s in result.all_solutions} >= {
                    TOPOLOGIES[k] for k in np.flatnonzero(reference.valid[i])}, result.dropped
        flat = batch.q[batch.valid]
        assert (
            np.abs(
                forward_kinematics_dh(model, flat)
                - np.repeat(targets, batch.q.shape[1], axis=0)[batch.valid.reshape(-1)]
            ).max()
            < 1e-10
        )
    assert compared > 30


# ------------------------------------------------------------------ general 6R
def test_general_arms_all_solutions_found_and_exact():
    rng = np.random.default_rng(5)
    for _ in range(3):
        model = random_general_arm(rng)
        geo = IKGeo(model)
        check_conventions(geo, model)
        for q in model.random_configurations(3, rng):
            target = forward_kinematics_dh(model, q)
            result = solve_ik(model, target, respect_limits=False)
            assert (
                result.method == "search"
                and result.topologies[0] == "g01"
                and len(result.topologies) == 16
            )
            assert [s.topology for s in result.all_solutions] == list(
                result.topologies[: len(result.all_solutions)]
            )
            found = np.array([s.q for s in result.all_solutions])
            assert (
                len(found) % 2 == 0 and len(found) <= 16
            )  # real roots of a degree-16 polynomial come in pairs
            assert wrapped_difference(found, q).max(axis=1).min() < 1e-8
            assert np.abs(forward_kinematics_dh(model, found) - target).max() < 1e-12 * 100
            assert (
                wrapped_difference(found[:, None], found[None]).max(axis=2) + np.eye(len(found))
            ).min() > 1e-6
            exact = geo.solve(
                target
            )  # ik-geo's 2-D search: keep its exact answers, all of which we must have
            exact = (
                exact[np.abs(forward_kinematics_dh(model, exact) - target).max(axis=(1, 2)) < 1e-9]
                if len(exact)
                else exact
            )
            for solution in exact:
                assert wrapped_difference(found, solution).max(axis=1).min() < 1e-6


def test_search_finds_the_closed_form_solution_set_of_an_opw_arm():
    """The general method on arms whose solution set is known in closed form: the same sets."""
    for name in ("abb_irb120_type", "ur5_standard_dh"):
        model = arm(name)
        general = GeneralIK(ChainKinematics(model))
        for q in model.random_configurations(5, np.random.default_rng(9)):
            target = forward_kinematics_dh(model, q)
            closed = solve_ik_batch(model, target[None])
            found = general.solve(target)[0]
            assert same_solution_sets(found, closed.q[0][closed.valid[0]])


# ------------------------------------------------------------------ CLI
def test_cli_names_the_solver_for_each_class(tmp_path, capsys):
    model_file = DATA_DIR / "kuka_kr6_type.yaml"
    model = load_model(model_file)
    target = forward_kinematics_dh(model, [0.3, 0.2, -0.4, 0.5, 0.6, 0.7])
    matrix = [str(x) for x in target.reshape(-1)]
    assert main(["ik", "--model", str(model_file), "--matrix", *matrix, "--all", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert (
        data["method"] == "analytic"
        and data["geometry_class"] == "opw"
        and "subproblems" in data["solver"]
    )
    assert main(["ik", "--model", str(model_file), "--matrix", *matrix, "--all"]) == 0
    out = capsys.readouterr().out
    assert "solver:" in out and "OPW family" in out


def test_hayati_beta_is_honoured():
    """A nominal DH table with beta on joint 2 (axes 2 and 3 no longer parallel) is not solved by
    the closed form
    alone: the refined path, on the model's own FK with beta, reaches every pose to 1e-10."""
    model = arm("powerball_lwa4p").with_betas([0.0, 0.002, 0.0, 0.0, 0.0, 0.0])
    classification = classify(model)
    assert not classification.exact and classification.deviations[
        "axes 2-3 parallel"
    ] == pytest.approx(0.002)
    solver = IKSolver(model)
    assert solver.method == "refined"
    q_true = model.random_configurations(10, np.random.default_rng(6))
    targets = forward_kinematics_dh(model, q_true)
    kinematics = Kinematics(model)
    for q, target in zip(q_true, targets, strict=True):
        result = solver.solve(target, previous=q, respect_limits=False)
        assert wrapped_difference(result.nearest.q, q).max() < 1e-7
        for solution in result.all_solutions:
            assert np.abs(kinematics.transform_frame_to_world(solution.q) - target).max() < 1e-10
    batch = solver.solve_batch(targets)
    assert (
        np.abs(
            forward_kinematics_dh(model, batch.q[batch.valid])
            - np.repeat(targets, batch.q.shape[1], axis=0)[batch.valid.reshape(-1)]
        ).max()
        < 1e-10
    )


@pytest.mark.parametrize(
    "name", ["abb_irb120_type", "kuka_kr6_type", "ur5_standard_dh", "ur10_standard_dh"]
)
def test_closed_form_kernel_equals_the_numpy_reference(name):
    """The closed-form kernel (one pose, interpreted, and N poses, compiled when Numba is there)
    gives the branches, flags and duplicates of the independent NumPy closed form kept as a test
    reference (tests/closed_form_reference.py), on random poses and on wrist-singular ones (q5 =
    0)."""
    from closed_form_reference import SOLVERS as REFERENCE

    from powerball_pin.ik.chain import chain_of
    from powerball_pin.ik.closed_form import SCALAR_SOLVERS, SOLVERS, scalar_chain

    model = arm(name)
    geometry_class = ARMS[name]
    chain = chain_of(model, geometry_class)
    q = model.random_configurations(400, np.random.default_rng(10))
    q[:40, 4] = 0.0  # aligned wrist
    targets = forward_kinematics_dh(model, q)
    reference = REFERENCE[geometry_class](chain, targets)
    batch = SOLVERS[geometry_class](chain, targets)
    # UR family at an aligned wrist: where the reference's q6 = 0 leaves the elbow out of reach,
    # the kernel moves the free q6 to where it reaches (closed_form_equations._reachable_free_q6):
    # a superset of the reference's branches there, each reproducing the pose
    improved = (batch.valid != reference.valid).any(axis=1)
    assert not improved[40:].any()
    for i in np.flatnonzero(improved):
        assert (batch.valid[i] >= reference.valid[i]).all()
        found = batch.q[i][batch.valid[i]]
        error = np.abs(forward_kinematics_dh(model, found) - targets[i]).max(axis=(1, 2))
        # unpolished kernel output: a double root (here q5 = 0) is only determined to sqrt(eps)
        assert (error < np.where(batch.rough[i][batch.valid[i]], 1e-7, 1e-9)).all()
    same = ~improved
    batch_valid, reference_valid = batch.valid[same], reference.valid[same]
    assert (batch_valid == reference_valid).all()
    assert (batch.failed[same] == reference.failed[same]).all()
    assert (batch.singular[same] == reference.singular[same]).all()
    assert ((batch.duplicate_of == reference.duplicate_of) | ~batch.singular)[same].all()
    assert batch.singular.sum() >= 40
    for i in np.flatnonzero(same):
        branches = SCALAR_SOLVERS[geometry_class](scalar_chain(chain), targets[i].tolist())
        for k, branch in enumerate(branches):
            assert (branch.q is not None) == reference.valid[i, k]
            assert branch.failed == reference.failed[i, k]
            assert branch.duplicate_of == batch.duplicate_of[i, k]
            if branch.q is not None:
                assert branch.singular == reference.singular[i, k]
                assert branch.rough == batch.rough[i, k]
                # at a double root arccos is only determined to sqrt(eps) (both are polished
                # afterwards)
                tolerance = 1e-7 if branch.rough else 1e-9
                assert wrapped_difference(branch.q, reference.q[i, k]).max() < tolerance
                assert wrapped_difference(branch.q, batch.q[i, k]).max() < 1e-15


def test_calibrated_model_with_beta_finds_the_producing_configuration_near_singularities_too():
    """Like `powerball demo`'s calibrated model (mm/mrad DH changes and a Hayati beta on joint 2):
    the batch finds the configuration that produced each of 300 poses, also the near-singular ones
    (smallest singular value down to 5e-3, where the damped Newton has slow phases), every branch to
    1e-10, as the single-pose path."""
    model = calibrated_like(arm("powerball_lwa4p"), np.random.default_rng(30)).with_betas(
        [0, 0.0018, 0, 0, 0, 0]
    )
    solver = IKSolver(model)
    q = model.random_configurations(300, np.random.default_rng(0))
    targets = forward_kinematics_dh(model, q)
    batch = solver.solve_batch(targets)
    frames, pose = solver.kinematics.frames(q)
    conditioning = np.linalg.svd(
        solver.kinematics.jacobian(frames, pose[:, :3, 3]), compute_uv=False
    )[:, -1]
    difference = np.where(
        batch.valid, wrapped_difference(batch.q, q[:, None]).max(axis=2), np.inf
    ).min(axis=1)
    assert (difference[conditioning > 5e-3] < 1e-7).all()
    assert (
        np.abs(
            forward_kinematics_dh(model, batch.q[batch.valid])
            - np.repeat(targets, batch.q.shape[1], axis=0)[batch.valid.reshape(-1)]
        ).max()
        < 1e-10
    )
    for i in range(0, 300, 30):
        assert (
            len(solver.solve(targets[i], respect_limits=False).all_solutions)
            == batch.valid[i].sum()
        )
