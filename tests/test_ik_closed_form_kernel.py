"""The subproblem closed-form kernel of the OPW and UR families (issue 13 item 2, issue 14): the
compiled kernel equals the interpreted one bitwise on 10,000 random inputs per arm (singular,
out-of-reach, with and without a previous configuration, seeding), its branches reproduce their
poses by the NumPy DH chain, and a one-shot solve never imports Numba."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import DATA_DIR, REPO_ROOT

from powerball_pin import Kinematics, forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, kernel_choice
from powerball_pin.ik import closed_form_equations as equations
from powerball_pin.ik.chain import chain_of
from powerball_pin.ik.closed_form import SCALAR_SOLVERS, SOLVERS, scalar_chain

COUNT = 10_000
ARMS = {"abb_irb120_type": "opw", "kuka_kr6_type": "opw", "ur5_standard_dh": "three_parallel",
        "ur10_standard_dh": "three_parallel"}


def random_inputs(model, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Poses and previous configurations: FK of random configurations inside the limits, every
    tenth one with an aligned wrist (q5 = 0), every tenth a stretched elbow (q3 = 0), every 50th
    out of reach."""
    rng = np.random.default_rng(seed)
    q = model.random_configurations(count, rng)
    kind = np.arange(count) % 10
    q[kind == 1, 4] = 0.0
    q[kind == 2, 2] = 0.0
    poses = forward_kinematics_dh(model, q)
    poses[::50, 0, 3] += 5.0  # 5 m away
    return poses, model.random_configurations(count, rng)


def interpreted(c: np.ndarray, poses: np.ndarray, previous, seeding: bool):
    """The interpreted kernel on lists of Python floats."""
    count = len(poses)
    q, flags = [0.0] * (48 * count), [0] * (8 * count)
    rows = [0.0] * 6 if previous is None else previous.reshape(-1).tolist()
    equations.batch_branches(c.tolist(), poses.reshape(-1).tolist(), rows, previous is not None,
                             seeding, q, flags)
    return np.array(q).reshape(count, 8, 6), np.array(flags).reshape(count, 8)


@pytest.mark.parametrize("name", ARMS)
def test_compiled_kernel_is_bitwise_the_interpreted_one(name):
    pytest.importorskip("numba")
    from powerball_pin.compiled import numba_available

    if not numba_available():
        pytest.skip("Numba disabled")
    from powerball_pin.ik import closed_form_kernel

    model = load_model(DATA_DIR / f"{name}.yaml")
    chain = chain_of(model, ARMS[name])
    c = scalar_chain(chain, ARMS[name]).array
    poses, previous = random_inputs(model, COUNT, seed=len(name))
    cases = [(poses, None, False), (poses, previous, False), (poses[:2000], previous[:2000], True),
             (poses[:2000], previous[0], False)]
    for targets, reference, seeding in cases:
        q, flags = closed_form_kernel.batch_branches(c, targets, reference, seeding)
        q_interpreted, flags_interpreted = interpreted(c, targets, reference, seeding)
        assert np.array_equal(flags, flags_interpreted)
        assert np.array_equal(q, q_interpreted)
        # the flags span every case: reached, failed, singular with duplicates, rough
        if not seeding:
            assert (flags & equations.FAILED_MASK).any() and (flags & equations.ROUGH).any()
            assert (flags & equations.DUPLICATE_MASK).any() and not (flags == 0).all()
    single = np.empty(48), np.empty(8, dtype=np.int64)
    for i in range(0, 2000, 7):  # the single-pose call of the compiled kernel
        closed_form_kernel.pose_branches(c, np.ascontiguousarray(poses[i]).reshape(16), 0,
                                         previous[i], True, False, *single)
        q, flags = interpreted(c, poses[i:i + 1], previous[i], False)
        assert np.array_equal(single[0], q.reshape(48)) and np.array_equal(single[1],
                                                                           flags.reshape(8))


@pytest.mark.parametrize("name", ARMS)
def test_kernel_branches_reproduce_their_poses(name):
    """Every reached branch the kernel gives (before any polish) reproduces its pose by the NumPy
    DH chain to 1e-9 (1e-7 where an arccos sits at a double root and the branch is marked rough),
    and the configuration that produced each reachable pose is among them."""
    model = load_model(DATA_DIR / f"{name}.yaml")
    chain = chain_of(model, ARMS[name])
    poses, _ = random_inputs(model, 2000, seed=3)
    q_true = model.random_configurations(2000, np.random.default_rng(3))
    branches = SOLVERS[ARMS[name]](chain, poses)
    reachable = np.ones(2000, dtype=bool)
    reachable[::50] = False
    kind = np.arange(2000) % 10
    generic = reachable & (kind > 2)
    assert not branches.valid[~reachable].any()
    # (a UR arm with an aligned wrist takes the free q6 from previous, else 0: its elbow may then
    # be out of reach, a known limit)
    assert branches.valid[reachable if ARMS[name] == "opw" else generic].any(axis=1).all()
    fk = forward_kinematics_dh(model, branches.q[branches.valid])
    error = np.abs(fk - np.repeat(poses, 8, axis=0)[branches.valid.reshape(-1)]).max(axis=(1, 2))
    rough = branches.rough[branches.valid]
    assert error[~rough].max() < 1e-9 and error.max() < 1e-7
    q_true[kind == 1, 4] = 0.0
    q_true[kind == 2, 2] = 0.0
    difference = np.abs(np.remainder(branches.q - q_true[:, None] + np.pi, 2 * np.pi) - np.pi)
    difference = difference.max(axis=2)
    difference[~branches.valid] = np.inf
    assert (difference[generic].min(axis=1) < 1e-9).all()


def test_single_pose_solves_interpreted_first_then_compiled_with_the_same_answer():
    """A solver's single poses run the interpreted kernel by default (no Numba import, checked in a
    fresh process), and forced to the compiled kernel they give the same solutions."""
    code = (
        "import sys, numpy as np\n"
        "from powerball_pin import load_model, forward_kinematics_dh\n"
        "from powerball_pin.ik import IKSolver\n"
        f"model = load_model({str(DATA_DIR / 'ur5_standard_dh.yaml')!r})\n"
        "solver = IKSolver(model)\n"
        "q = model.random_configurations(100, np.random.default_rng(0))\n"
        "targets = forward_kinematics_dh(model, q)\n"
        "solver.solve(targets[0]); solver.solve_batch(targets)\n"
        "print('numba' in sys.modules)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO_ROOT, timeout=120, check=True)
    assert done.stdout.strip() == "False"
    model = load_model(DATA_DIR / "abb_irb120_type.yaml")
    solver = IKSolver(model)
    q = model.random_configurations(50, np.random.default_rng(2))
    targets = forward_kinematics_dh(model, q)
    try:
        kernel_choice.use_compiled_kernel(False)
        slow = [solver.solve(t, respect_limits=False) for t in targets]
        kernel_choice.use_compiled_kernel(True)
        fast = [solver.solve(t, respect_limits=False) for t in targets]
    finally:
        kernel_choice.use_compiled_kernel(None)
    for a, b in zip(slow, fast, strict=True):
        assert [s.topology for s in a.all_solutions] == [s.topology for s in b.all_solutions]
        assert np.array_equal([s.q for s in a.all_solutions], [s.q for s in b.all_solutions])
        assert a.dropped == b.dropped


def test_scalar_solvers_keep_the_seeding_interface():
    """The calibrated models' refinement seeds every branch from the closed form: with
    ``seeding=True`` all eight branches come back with angles, none failed, even for a pose out of
    reach of some branches."""
    model = load_model(DATA_DIR / "kuka_kr6_type.yaml")
    constants = scalar_chain(chain_of(model, "opw"))
    pose = forward_kinematics_dh(model, np.array([[0.3, -1.2, 1.4, 0.2, 0.8, -0.4]]))[0]
    pose[0, 3] += 5.0  # beyond the elbow's reach
    exact = SCALAR_SOLVERS["opw"](constants, pose.tolist())
    seeds = SCALAR_SOLVERS["opw"](constants, pose.tolist(), None, seeding=True)
    assert all(branch.failed for branch in exact)
    assert all(branch.q is not None and not branch.failed for branch in seeds)


@pytest.mark.parametrize("name", ["ur5_standard_dh", "ur10_standard_dh"])
def test_aligned_ur_wrist_keeps_the_elbow_in_reach(name):
    """UR family with axis 6 parallel to axes 2-4 (q5 = 0): q6 is free, and the preferred value
    (previous, else 0) can leave the elbow out of reach (before the fix 74 of 400 such poses of
    the UR5 came back with no branch). Every such pose must be solved, each solution reproducing
    it by the DH chain, single pose and batch alike."""
    model = load_model(DATA_DIR / f"{name}.yaml")
    solver = IKSolver(model)
    rng = np.random.default_rng(11)
    q = rng.uniform(-2.5, 2.5, (400, 6))
    q[:, 4] = 0.0
    q[:, 2] = rng.uniform(-0.6, 0.6, 400)  # elbow near stretched: the reach matters
    poses = forward_kinematics_dh(model, q)
    batch = solver.solve_batch(poses)
    for i, pose in enumerate(poses):
        result = solver.solve(pose, respect_limits=False)
        assert result.all_solutions, (i, result.reason)
        for solution in result.all_solutions:
            assert np.abs(forward_kinematics_dh(model, solution.q) - pose).max() < 1e-9
        assert batch.valid[i].any()
        found = batch.q[i][batch.valid[i]]
        assert np.abs(forward_kinematics_dh(model, found) - pose).max() < 1e-9


def test_the_subproblem_kernel_solves_the_powerball_with_table_4_3_codes_relabelled():
    """Issue 31's premise (docs/method.md, "The thesis's closed form and the OPW subproblem
    kernel"): on the nominal Powerball the subproblem kernel's branch j is Table 4.3's branch
    j XOR 5 (the Powerball kernel's), with the same valid and singular flags and angles within
    1e-11 rad (1e-9 on the branches next to a double root, which the solver polishes), on 10,000
    random configurations inside the limits."""
    model = load_model(DATA_DIR / "powerball_lwa4p.yaml").with_base(np.eye(4))
    powerball = IKSolver(model)
    assert powerball.uses_kernel and powerball.method == "analytic"
    q = model.random_configurations(10_000, np.random.default_rng(43))
    targets = forward_kinematics_dh(model, q)
    table = powerball.solve_batch(targets)
    branches = SOLVERS["opw"](chain_of(model, "opw"), targets)
    relabel = np.arange(8) ^ 5
    assert np.array_equal(branches.valid[:, relabel], table.valid)
    assert np.array_equal(branches.singular[:, relabel], table.singular)
    difference = np.remainder(branches.q[:, relabel] - table.q + np.pi, 2 * np.pi) - np.pi
    smooth = table.valid & ~branches.rough[:, relabel]
    assert np.abs(difference[smooth]).max() < 1e-11
    assert np.abs(difference[table.valid]).max() < 1e-9  # next to a double root: polished later


def test_thesis_form_is_at_least_as_close_to_the_pose_as_the_subproblem_form_by_pinocchio():
    """Issue 31's accuracy question, against an independent truth: on 2,000 nominal Powerball poses
    (every tenth with an aligned wrist, q5 = 0) every valid branch of the Powerball kernel
    (``solve_batch``) and of the subproblem kernel (``solve_opw``, labels relabelled by j XOR 5)
    is put through Pinocchio's FK and compared with the target. The Powerball kernel reproduces
    every pose to 1e-13 (measured here 1.8e-14, and 1.7e-15 on 100,000 poses without aligned
    wrists, scripts/compare_closed_forms.py); the subproblem kernel, before the solver's Newton
    polish, to 1e-10 on the branches not marked rough (measured 7e-14) and to 1e-7 on the rough
    ones, next to a double root, where its arccos loses digits (measured 2.6e-8 at the aligned
    wrists, 5.5e-11 on random poses), and never closer in the worst case than the thesis form
    before that polish (after it, 9.1e-14 at the aligned wrists against the thesis form's 6.7e-13:
    docs/ik.md, "Issue 31: one closed form per class, measured")."""
    model = load_model(DATA_DIR / "powerball_lwa4p.yaml").with_base(np.eye(4))
    q = model.random_configurations(2000, np.random.default_rng(31))
    q[::10, 4] = 0.0
    targets = forward_kinematics_dh(model, q)
    thesis = IKSolver(model).solve_batch(targets)
    assert thesis.method == "analytic" and thesis.valid.any(axis=1).all()
    branches = SOLVERS["opw"](chain_of(model, "opw"), targets)
    relabel = np.arange(8) ^ 5
    valid = branches.valid[:, relabel]
    assert np.array_equal(valid, thesis.valid)
    kinematics = Kinematics(model)

    def errors(angles: np.ndarray) -> np.ndarray:
        reached = kinematics.transforms_frame_to_world(angles[valid])
        return np.abs(reached - np.repeat(targets, valid.sum(axis=1), axis=0)).max(axis=(1, 2))

    thesis_error = errors(thesis.q)
    subproblem_error = errors(branches.q[:, relabel])
    smooth = ~branches.rough[:, relabel][valid]
    assert thesis_error.max() < 1e-13
    assert subproblem_error[smooth].max() < 1e-10 and subproblem_error.max() < 1e-7
    assert thesis_error.max() <= subproblem_error.max()
