"""The refined path's fallback (powerball_pin/ik/fallback.py, issue 24): no "no solution" for a pose
a calibrated model reaches, and the configuration that produced a pose among its solutions.

Truth: the poses are the forward kinematics (`forward_kinematics_dh`, the NumPy DH chain) of known
configurations of the model, so every pose is reachable and its producing configuration is a
solution; every returned solution is checked by that FK and, for the demo's model, by Pinocchio;
where a producing configuration is missing the general 6R elimination counts the pose's solutions.

Models: the demo's calibrated Powerball (tests/data/demo_calibrated_model.yaml, written by
`powerball demo`: mm-size DH changes and a Hayati beta of 1.8 mrad on joint 2) and IRB 120-, KR 6-
and UR5-type models perturbed as a calibration finds them (every DH value within +-2 mm /
+-0.3 deg, betas of 1-1.5 mrad on the parallel axes). Here 1,500 random configurations per model
and the known hard cases; scripts/check_ik_fallback.py runs 100,000 per model (docs/ik.md quotes
it).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import DATA_DIR
from ik_peers import wrapped_difference

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver
from powerball_pin.ik.fallback import CONTINUATION, ELIMINATION, path_models, unexplained_losses
from powerball_pin.model.kinematics import Kinematics
from powerball_pin.model.perturbation import perturbed_model

DEMO_MODEL = Path(__file__).parent / "data" / "demo_calibrated_model.yaml"

ISSUE_EXAMPLE = np.array([0.317214, 0.701317, 1.549065, 0.250557, 0.679824, 1.941106])
"""Issue 24's example on the demo's model: every branch of the refinement stalled ("no solution",
smallest singular value 3.0e-4)."""

DEMO_HARD_CASES = np.array([
    ISSUE_EXAMPLE,
    [0.2253, -1.0196, -2.5362, -0.9693, 0.0613, -1.7249],  # 10 solutions, 3 refined: elimination
    [-1.7693, 1.0049, 2.3151, 0.6145, 0.0317, 0.0683],  # aligned wrist, 2 branches lost
    [-2.2433, 1.8345, -0.0137, -1.2752, -0.0112, 0.6224],  # stretched elbow, aligned wrist
])

SIGMA_FLOOR = 1e-6
"""Below this smallest singular value the producing configuration may merge with another."""

BETAS = {
    "abb_irb120_type": (0, 1.5e-3, 0, 0, 0, 0),
    "kuka_kr6_type": (0, -1.2e-3, 0, 0, 0, 0),
    "ur5_standard_dh": (0, 1.0e-3, -1.5e-3, 0, 0, 0),
}


def calibrated(name: str):
    """The demo's model, or an arm perturbed like a calibration result (fixed seed; as
    scripts/check_ik_fallback.py)."""
    if name == "demo":
        return load_model(DEMO_MODEL)
    return perturbed_model(load_model(DATA_DIR / f"{name}.yaml"), np.random.default_rng(24)
                           ).with_betas(BETAS[name])


def _smallest_singular_values(solver: IKSolver, q: np.ndarray) -> np.ndarray:
    frames, pose = solver.kinematics.frames(q)
    return np.linalg.svd(solver.kinematics.jacobian(frames, pose[:, :3, 3]),
                         compute_uv=False)[:, -1]


def test_issue_example_has_its_producing_configuration_single_pose_and_batch():
    model = load_model(DEMO_MODEL)
    solver = IKSolver(model)
    assert solver.method == "refined" and solver.fallback is not None
    target = forward_kinematics_dh(model, ISSUE_EXAMPLE)
    result = solver.solve(target, respect_limits=False)
    assert result.all_solutions, result.dropped
    assert min(wrapped_difference(s.q, ISSUE_EXAMPLE).max() for s in result.all_solutions) < 1e-9
    kinematics = Kinematics(model)
    for solution in result.all_solutions:  # Pinocchio, independent of the DH chain
        pose = kinematics.transform_frame_to_world(solution.q, "dh_flange")
        assert np.abs(pose - target).max() < 1e-10
    batch = solver.solve_batch(target[None])
    assert batch.valid[0].sum() == len(result.all_solutions)
    assert batch.q.shape == (1, 16, 6)
    assert wrapped_difference(batch.q[0][batch.valid[0]], ISSUE_EXAMPLE).max(axis=1).min() < 1e-9


NAMES = ["demo", "abb_irb120_type", "kuka_kr6_type", "ur5_standard_dh"]


def _check_batch(model, solver, q: np.ndarray) -> tuple[np.ndarray, object]:
    """Solve the FK poses of ``q`` in one batch; assert every pose has a solution, every solution
    reproduces its pose to 1e-10 (NumPy DH FK) and the producing configuration is among them
    wherever the Jacobian's smallest singular value is above 1e-6. Returns (targets, batch)."""
    targets = forward_kinematics_dh(model, q)
    batch = solver.solve_batch(targets)
    assert batch.q.shape == (len(q), 16, 6) and len(batch.topologies) == 16
    assert batch.valid.any(axis=1).all()  # every pose is FK of a configuration: reachable
    poses = forward_kinematics_dh(model, batch.q[batch.valid])
    assert np.abs(poses - np.repeat(targets, 16, axis=0)[batch.valid.reshape(-1)]).max() < 1e-10
    found = (batch.valid & (wrapped_difference(batch.q, q[:, None]).max(axis=2) < 1e-7)).any(1)
    missing = np.flatnonzero(~found & (_smallest_singular_values(solver, q) > SIGMA_FLOOR))
    assert missing.size == 0, missing
    return targets, batch


@pytest.mark.parametrize("name", NAMES)
def test_calibrated_models_never_say_no_solution_and_keep_the_producing_configuration(name):
    """1,500 random configurations (and the demo's hard cases): every pose has a solution, every
    solution reproduces its pose to 1e-10, and the producing configuration is among them wherever
    the Jacobian's smallest singular value is above 1e-6."""
    model = calibrated(name)
    solver = IKSolver(model)
    assert solver.method == "refined" and solver.fallback is not None
    q = model.random_configurations(1500, np.random.default_rng(31))
    if name == "demo":
        q = np.vstack([DEMO_HARD_CASES, q])
    targets, batch = _check_batch(model, solver, q)
    if name == "demo":  # the hard cases, single pose as batch
        for i in range(len(DEMO_HARD_CASES)):
            result = solver.solve(targets[i], respect_limits=False)
            assert len(result.all_solutions) == batch.valid[i].sum()


def _near_aligned_wrist(model, count: int, angle: float, rng) -> np.ndarray:
    """``count`` random configurations inside the limits with axes 4 and 6 (the z axes of the DH
    frames link_4 and link_6, NumPy FK) within ``angle`` (rad) of parallel or antiparallel."""
    q = model.random_configurations(40 * count, rng)
    z4 = forward_kinematics_dh(model, q, "link_4")[:, :3, 2]
    z6 = forward_kinematics_dh(model, q, "link_6")[:, :3, 2]
    keep = np.abs((z4 * z6).sum(axis=1)) > np.cos(angle)
    assert keep.sum() >= count
    return q[keep][:count]


@pytest.mark.parametrize("name", NAMES)
def test_near_the_wrist_singularity_the_extra_solutions_are_returned(name):
    """Where the refined path missed producing configurations (issue 24): a calibrated arm with the
    wrist within 0.15 rad of aligned has ten or twelve solutions at some poses, beyond the ideal
    arm's eight branches. 700 such configurations per model: no producing configuration missing
    (with eight slots 8-29 were per model), the extra solutions in slots 8-15 (codes x1..x8),
    the general 6R elimination finds no solution the batch lacks on poses with extras (two with
    more than eight solutions), and a single-pose solve returns the same solutions."""
    model = calibrated(name)
    solver = IKSolver(model)
    q = _near_aligned_wrist(model, 700, 0.15, np.random.default_rng(24))
    targets, batch = _check_batch(model, solver, q)
    with_extras = np.flatnonzero(batch.valid[:, 8:].any(axis=1))
    assert with_extras.size >= 3  # the case exists on every model
    assert batch.topologies[8:] == tuple(f"x{i}" for i in range(1, 9))
    many = with_extras[batch.valid[with_extras].sum(axis=1) > 8]
    sample = np.concatenate([with_extras[:2], many[:2]])
    assert sample.size == 4
    flange = solver.flange_in_base(targets[sample], "dh_flange")
    for i, (exact, _, _) in zip(sample, solver.fallback.general_ik.solve_many(flange),
                                strict=True):
        got = batch.q[i][batch.valid[i]]
        assert len(exact) == len(got)
        assert all(wrapped_difference(got, x).max(axis=1).min() < 1e-7 for x in exact)
        result = solver.solve(targets[i], respect_limits=False)
        assert len(result.all_solutions) == len(got)
        assert any(s.topology.startswith("x") for s in result.all_solutions)
        assert all(wrapped_difference(got, s.q).max(axis=1).min() < 1e-9
                   for s in result.all_solutions)


def test_without_the_fallback_the_issue_example_has_no_solution():
    """What the fallback changes (``solver.fallback = None`` switches it off)."""
    model = load_model(DEMO_MODEL)
    solver = IKSolver(model)
    solver.fallback = None
    target = forward_kinematics_dh(model, ISSUE_EXAMPLE)
    assert solver.solve(target, respect_limits=False).all_solutions == []
    assert not solver.solve_batch(target[None]).valid.any()


def test_the_fallback_runs_only_where_a_branch_stalled_and_marks_what_it_found():
    model = load_model(DEMO_MODEL)
    solver = IKSolver(model)
    q = model.random_configurations(400, np.random.default_rng(5))
    q = np.vstack([DEMO_HARD_CASES, q])
    flange = forward_kinematics_dh(model.with_base(np.eye(4)), q)
    seeds = solver.refined_seeds(flange, None)
    from powerball_pin.ik.refine import refine

    result = refine(solver.kinematics, flange, seeds.reshape(-1, 6), 1e-12, 1e-12,
                    merge_tolerance=1e-7)
    values, counts = result.values.copy(), result.counts.copy()
    added = solver.fallback.repair(flange, seeds, values, counts).added
    marked = np.isin(counts[:, 0], (CONTINUATION, ELIMINATION))
    assert added == marked.sum() > 0
    # untouched where the refinement had converged; what was added reproduces its pose
    kept = result.counts[:, 1] == 1
    assert np.array_equal(values[kept & ~marked], result.values[kept & ~marked])
    assert not (marked & kept & (result.counts[:, 2] < 0)).any()
    pose = forward_kinematics_dh(model.with_base(np.eye(4)), values[marked, :6])
    assert np.abs(pose - np.repeat(flange, 8, axis=0)[marked]).max() < 1e-10
    stalled_poses = ~(result.counts[:, 1].reshape(-1, 8) == 1).all(axis=1)
    assert stalled_poses[np.flatnonzero(marked) // 8].all()


def test_a_pair_that_stalled_at_one_fold_is_explained_and_a_lone_loss_is_not():
    found = np.ones((3, 8), dtype=bool)
    q = np.random.default_rng(0).uniform(-3, 3, (3, 8, 6))
    found[0, [1, 5]] = False  # elbow partners (k ^ 4), stalled at one configuration
    q[0, 5] = q[0, 1] + 0.01
    found[1, [1, 5]] = False  # elbow partners far apart
    found[2, 3] = False  # alone
    lost = unexplained_losses(found, q)
    assert not lost[0].any() and lost[1, [1, 5]].all() and lost[2].sum() == 1


def test_the_continuation_path_ends_at_the_model_and_starts_next_to_the_ideal():
    model = load_model(DEMO_MODEL)
    solver = IKSolver(model)
    ideal = solver.fallback.ideal
    path = path_models(ideal, model, 4)
    assert np.array_equal(path[-1].dh_table(), model.dh_table())
    assert [j.beta for j in path[-1].joints] == [j.beta for j in model.joints]
    step = np.remainder(path[0].dh_table() - ideal.dh_table() + np.pi, 2 * np.pi) - np.pi
    whole = np.remainder(model.dh_table() - ideal.dh_table() + np.pi, 2 * np.pi) - np.pi
    assert np.allclose(step, whole / 4, atol=1e-15)


def test_a_step_halved_to_the_end_keeps_angles_and_error_in_agreement():
    """A refiner bug the fallback's FK check found: when every halving of a step increased the
    error, the step was halved once more after its cosines were computed, so the angles reported
    moved away from the converged point (a UR5-type pose off by 1.7e-4 m, reported converged)."""
    model = calibrated("ur5_standard_dh")
    q = model.random_configurations(20000, np.random.default_rng(2024))[19431]
    target = forward_kinematics_dh(model, q)
    batch = IKSolver(model).solve_batch(target[None])
    assert batch.valid.any()
    assert np.abs(forward_kinematics_dh(model, batch.q[0][batch.valid[0]]) - target).max() < 1e-10


@pytest.mark.parametrize("name", ["powerball_lwa4p", "abb_irb120_type", "ur5_standard_dh"])
def test_family_seeds_stay_on_the_ideal_arms_circles_and_the_wrist_cosine_is_the_fk_one(name):
    """On an ideal OPW arm (closed form exact) with axes 4 and 6 exactly aligned, every family seed
    is a solution of the same pose (NumPy DH FK), for parallel and antiparallel axes alike (on the
    UR the same orientation); at random
    configurations the wrist cosine equals z_4 . z_6 of the DH frames link_4 and link_6 (FK)."""
    from powerball_pin.ik.chain import chain_of
    from powerball_pin.ik.fallback_family import family_seeds, wrist_coefficients, wrist_cosines

    model = load_model(DATA_DIR / f"{name}.yaml")
    solver = IKSolver(model)
    h = chain_of(model, solver.geometry_class).h
    coefficients = wrist_coefficients(h)
    q = model.random_configurations(200, np.random.default_rng(3))
    z4 = forward_kinematics_dh(model, q, "link_4")[:, :3, 2]
    z6 = forward_kinematics_dh(model, q, "link_6")[:, :3, 2]
    assert np.allclose(wrist_cosines(coefficients, q[:, 4]), (z4 * z6).sum(axis=1), atol=1e-12)
    for q5 in (0.0, np.pi):  # the aligned wrist: q5 where the cosine is +-1
        aligned = q[:20].copy()
        aligned[:, 4] = q5 - np.arctan2(coefficients[1], coefficients[0])
        cosines = wrist_cosines(coefficients, aligned[:, 4])
        assert np.allclose(np.abs(cosines), 1.0, atol=1e-12)
        seeds = family_seeds(aligned, cosines).reshape(20, -1, 6)
        poses = forward_kinematics_dh(model, seeds.reshape(-1, 6)).reshape(20, -1, 4, 4)
        error = np.abs(poses - forward_kinematics_dh(model, aligned)[:, None])
        assert error[..., :3, :3].max() < 1e-12  # the orientation, on every arm
        # the position too where axes 4 and 6 meet (spherical wrist); the UR's are offset by d5,
        # so there the seeds are near the circle (joints 2-4 move along it) and Newton converges
        assert error.max() < 1e-12 or solver.geometry_class == "three_parallel"
        assert (wrapped_difference(seeds[:, :, 3], aligned[:, None, 3]) > 0.7).all()
