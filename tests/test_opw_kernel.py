"""Issue 31 option (c): the thesis closed form generalised to the OPW parameter set
(:mod:`powerball_pin.ik.opw_geometry`) as the one OPW kernel.

Truths: the Powerball's answers bitwise equal to main's kernel
(``tests/data/powerball_kernel_reference.npz``, frozen from main 8fa7d8f by
``scripts/freeze_powerball_kernel.py``:
400 poses incl. stretched elbows, aligned wrists, the candle, the wrist centre on axis 1 and
out-of-reach poses, in five kernel modes); every branch of the IRB 120, KR 6 and 32 synthetic OPW
arms (every twist sign pattern, with shoulder, lateral, elbow and flange offsets) reproduces its
pose through Pinocchio's FK, and the configuration that made the pose is among them; the branches
are py-opw-kinematics' solution set; the compiled kernel is bitwise the interpreted one.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
from general_arms import dh_arm
from ik_peers import PyOPW, check_conventions, same_solution_sets, wrapped_difference

from powerball_pin import Kinematics, default_model, forward_kinematics_dh, load_model
from powerball_pin.ik.analytic import SHOULDER, SINGULAR_MASK, UNREACHABLE, WRIST
from powerball_pin.ik.chain import classify
from powerball_pin.ik.opw_geometry import opw_geometry

REFERENCE = Path(__file__).parent / "data" / "powerball_kernel_reference.npz"
HALF_PI = np.pi / 2


def synthetic_arms() -> list:
    """32 OPW arms: every sign of alpha1, alpha3, alpha4, alpha5 and alpha2 in {0, pi}, with
    a1 = 0.05, b = d2 = 0.11, a3 = -0.04, a6 = 0.02 m and random theta offsets."""
    rng = np.random.default_rng(5)
    arms = []
    for s1, s2, s3, s4, s5 in itertools.product([1, -1], [0, 1], [1, -1], [1, -1], [1, -1]):
        o = rng.uniform(-3.0, 3.0, 6)
        arms.append(dh_arm(np.array([
            [o[0], 0.30, 0.05, -HALF_PI * s1], [o[1], 0.11, 0.40, np.pi * s2],
            [o[2], 0.0, -0.04, -HALF_PI * s3], [o[3], 0.35, 0.0, HALF_PI * s4],
            [o[4], 0.0, 0.0, -HALF_PI * s5], [o[5], 0.08, 0.02, 0.0]])))
    return arms


def test_powerball_is_bitwise_mains_kernel():
    """Main's frozen answers (angles as bytes, flags, status) on 400 poses x 5 modes."""
    reference = np.load(REFERENCE)
    model = default_model()
    geometry = opw_geometry(model)
    assert geometry is not None and geometry.signs == (1.0,) * 6
    constants = geometry.constants(reference["lower"], reference["upper"]).tolist()
    from powerball_pin.ik.nominal_equations import pose_branches

    checked = 0
    for v, (has_previous, seeding, twins) in enumerate(reference["variants"]):
        for i, pose in enumerate(reference["poses"]):
            q, flags = [0.0] * 48, [0] * 8
            previous = reference["previous"][i].tolist() if has_previous else [0.0] * 6
            status = pose_branches(constants, pose.reshape(16).tolist(), 0, previous,
                                   bool(has_previous), bool(seeding), bool(twins), q, flags,
                                   [0.0] * 44, 1, 0)
            assert status == reference["status"][v, i]
            if status == 0:
                assert np.array(q).tobytes() == reference["q"][v, i].tobytes(), (v, i)
                assert flags == reference["flags"][v, i].tolist(), (v, i)
                checked += 1
    assert checked > 1900


def _check_arm(model, count: int, seed: int) -> int:
    """Every branch of FK(q) for random q (a tenth with DH theta5 = 0: that branch and its twin
    flagged wrist-singular) reproduces the pose by Pinocchio to 1e-12 m (1e-9 singular), and q is
    among them."""
    geometry = opw_geometry(model)
    assert geometry is not None
    constants = geometry.constants().tolist()
    kinematics = Kinematics(model)
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (count, 6))
    q[::10, 4] = -model.dh_table()[4, 0]  # aligned wrist: DH theta5 = 0
    poses = forward_kinematics_dh(model, q)
    branches = 0
    for i in range(count):
        status, solutions, flags = geometry.branches(constants, poses[i], previous=q[i])
        assert status == 0
        reached = (flags & UNREACHABLE) == 0
        for x, bits in zip(solutions[reached], flags[reached], strict=True):
            error = kinematics.transform_frame_to_world(x, "dh_flange") - poses[i]
            # a singular branch fixes a near-zero sin(theta5) or double root (error <= 1e-10)
            assert np.abs(error).max() < (1e-9 if bits & SINGULAR_MASK else 1e-12)
        assert wrapped_difference(solutions[reached], q[i]).max(axis=1).min() < 1e-9
        if i % 10 == 0:
            assert (flags[reached] & WRIST).any()
        branches += int(reached.sum())
    return branches


@pytest.mark.parametrize("name", ["powerball_lwa4p", "abb_irb120", "kuka_kr6"])
def test_bundled_opw_arms_against_pinocchio(name):
    model = load_model(name)
    assert classify(model).geometry_class == "opw"
    assert _check_arm(model, 150, 1) > 150 * 6


def test_synthetic_opw_arms_of_every_sign_pattern_against_pinocchio():
    arms = synthetic_arms()
    for model in arms:
        assert classify(model).geometry_class == "opw"
        assert _check_arm(model, 20, 2) > 20 * 4


def test_shoulder_singular_poses():
    """The wrist centre on axis 1 (Powerball: q1 free, the two shoulders coincide and q1 is the
    previous one) and, with a lateral offset b, on the cylinder of radius |b| (a double root)."""
    model = default_model()
    geometry = opw_geometry(model)
    constants = geometry.constants().tolist()
    q = np.array([0.7, 0.0, 0.0, 0.4, 0.9, -0.3])  # upright arm: wrist centre on axis 1
    pose = forward_kinematics_dh(model, q)
    status, solutions, flags = geometry.branches(constants, pose, previous=q)
    assert status == 0 and (flags & SHOULDER).all()
    assert np.abs(solutions[:, 0] - 0.7).max() < 1e-12
    assert np.abs(forward_kinematics_dh(model, solutions) - pose).max() < 1e-12
    lateral = dh_arm(np.array([[0.0, 0.3, 0.0, -HALF_PI], [-HALF_PI, 0.1, 0.4, np.pi],
                               [-HALF_PI, 0.0, 0.0, -HALF_PI], [0.0, 0.35, 0.0, HALF_PI],
                               [0.0, 0.0, 0.0, -HALF_PI], [0.0, 0.08, 0.0, 0.0]]))
    geometry = opw_geometry(lateral)
    constants = geometry.constants().tolist()
    pose = forward_kinematics_dh(lateral, np.array([0.3, 0.0, 0.0, 0.2, 0.6, 0.1]))
    status, solutions, flags = geometry.branches(constants, pose)
    assert status == 0 and (flags & SHOULDER).all()
    assert np.abs(forward_kinematics_dh(lateral, solutions) - pose).max() < 1e-9
    inside = pose.copy()
    inside[:3, 3] = [0.0, 0.0, 0.5]  # wrist centre nearer axis 1 than |b|: no theta1
    assert geometry.branches(constants, inside)[0] == 1


@pytest.mark.parametrize("name", ["abb_irb120", "kuka_kr6"])
def test_solution_sets_are_py_opw_kinematics(name):
    model = load_model(name)
    peer = PyOPW(model)
    check_conventions(peer, model)
    geometry = opw_geometry(model)
    constants = geometry.constants().tolist()
    q = model.random_configurations(200, np.random.default_rng(3))
    poses = forward_kinematics_dh(model.with_base(np.eye(4)), q)
    for i in range(len(q)):
        status, solutions, flags = geometry.branches(constants, poses[i])
        ours = solutions[(flags & UNREACHABLE) == 0]
        assert status == 0
        if (flags & SINGULAR_MASK).any():
            continue
        assert same_solution_sets(ours, peer.solve(poses[i]), 1e-9), i


def test_compiled_kernel_is_bitwise_the_interpreted_one_with_offsets():
    pytest.importorskip("numba")
    from powerball_pin.compiled import numba_available

    if not numba_available():
        pytest.skip("Numba disabled (POWERBALL_PIN_NO_NUMBA)")
    from powerball_pin.ik.nominal_equations import pose_branches
    from powerball_pin.ik.nominal_kernel import pose_branches as compiled

    for model in [load_model("kuka_kr6"), *synthetic_arms()[:4]]:
        geometry = opw_geometry(model)
        constants = geometry.constants(*model.joint_limits())
        q = np.random.default_rng(4).uniform(-np.pi, np.pi, (200, 6))
        q[::7, 4] = 0.0
        poses = forward_kinematics_dh(model, q)
        for i in range(len(q)):
            seeding, twins = i % 3 == 1, i % 4 == 1
            out, flags = np.empty(48), np.empty(8, dtype=np.int64)
            status = compiled(constants, poses[i].reshape(16), 0, q[i], True, seeding, twins,
                              out, flags, np.zeros(44), 1, 0)
            listed, listed_flags = [0.0] * 48, [0] * 8
            expected = pose_branches(constants.tolist(), poses[i].reshape(16).tolist(), 0,
                                     q[i].tolist(), True, seeding, twins, listed, listed_flags,
                                     [0.0] * 44, 1, 0)
            assert status == expected == 0
            assert out.tobytes() == np.array(listed).tobytes() and flags.tolist() == listed_flags


@pytest.mark.parametrize(("name", "relabel"), [("powerball_lwa4p", 5), ("abb_irb120", 1),
                                               ("kuka_kr6", 1)])
def test_branch_labels_against_the_subproblem_kernel(name, relabel):
    """Today's OPW path labels branches by the subproblem roots: the generalised kernel's branch k
    is its branch ``k XOR relabel`` (what the dispatch will map), with equal valid and singular
    masks and angles within 1e-9 rad (random and aligned-wrist poses)."""
    from powerball_pin.ik.chain import chain_of
    from powerball_pin.ik.closed_form import solve_opw

    model = load_model(name)
    geometry = opw_geometry(model)
    constants = geometry.constants().tolist()
    q = model.random_configurations(300, np.random.default_rng(6))
    q[::3, 4] = -model.dh_table()[4, 0]
    poses = forward_kinematics_dh(model.with_base(np.eye(4)), q)
    theirs = solve_opw(chain_of(model, "opw"), poses)
    order = np.arange(8) ^ relabel
    for i, pose in enumerate(poses):
        status, solutions, flags = geometry.branches(constants, pose, keep_twins=True)
        assert status == 0
        valid = (flags & UNREACHABLE) == 0
        assert np.array_equal(valid, theirs.valid[i, order])
        assert np.array_equal((flags & SINGULAR_MASK) != 0, theirs.singular[i, order])
        if not (flags & WRIST).any():  # aligned wrists: each form splits q4 + q6 its own way
            assert wrapped_difference(solutions[valid], theirs.q[i, order][valid]).max() < 1e-9
