"""The refiner's compiled kernel (powerball_pin/ik/refine_kernel.py and refine_linalg.py, issue 13
item 4).

Truth: LAPACK (NumPy's solve and SVD), Rodrigues' formula, the independent DH forward kinematics
(`forward_kinematics_dh`) and the same kernel source run interpreted in a fresh interpreter
(POWERBALL_PIN_NO_NUMBA=1).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA_DIR
from ik_peers import wrapped_difference

from powerball_pin import RobotModel, forward_kinematics_dh, load_model
from powerball_pin.ik import TOPOLOGIES, IKSolver, refined_kernels
from powerball_pin.ik import refine_kernel as rk
from powerball_pin.ik import refine_linalg as linalg
from powerball_pin.ik.refine import ChainKinematics, refine
from powerball_pin.model.transforms import transform_from_xyz_rpy

ROOT = Path(__file__).resolve().parents[1]


def calibrated_like(model: RobotModel, rng: np.random.Generator, beta: float = 0.0) -> RobotModel:
    """~2 mm on every DH length, ~0.3 deg on every DH angle, optionally a Hayati beta on joint 2."""
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, math.radians(0.3), (6, 2))
    calibrated = model.with_dh_table(table)
    return calibrated.with_betas([0.0, beta, 0.0, 0.0, 0.0, 0.0]) if beta else calibrated


@pytest.fixture(scope="module")
def powerball() -> RobotModel:
    return load_model(DATA_DIR / "powerball_lwa4p.yaml")


def rodrigues(vector: np.ndarray) -> np.ndarray:
    angle = np.linalg.norm(vector)
    x, y, z = vector
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    k /= angle
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def test_the_refinement_reads_the_kernel_layout():
    from powerball_pin.ik import refine as refiner

    for name in ("POSITION", "ROTATION", "SIGMA", "ITERATIONS", "CONVERGED", "MERGED"):
        assert getattr(refiner, name) == getattr(rk, name)


def test_linear_algebra_of_the_kernel_equals_lapack():
    """Newton step (3x3 blocks with the Schur complement, and LU), damped step (Cholesky) and
    smallest singular value on Jacobians of a real chain (well and badly conditioned: wrist
    near-singular) and on random matrices."""
    rng = np.random.default_rng(3)
    model = load_model(DATA_DIR / "powerball_lwa4p.yaml")  # nominal: an exactly singular wrist
    kinematics = ChainKinematics(model)
    q = model.random_configurations(200, rng)
    q[:60, 4] = np.logspace(-1, -9, 60) - model.dh_table()[4, 0]  # wrist near-singular
    frames, pose = kinematics.frames(q)
    jacobians = np.concatenate(
        [kinematics.jacobian(frames, pose[:, :3, 3]), rng.normal(size=(100, 6, 6))]
    )
    work, pivots, step = np.empty((6, 6)), np.empty(6, dtype=np.intp), np.empty(6)
    exact = np.linalg.svd(jacobians, compute_uv=False)
    newton_taken = schur_taken = screened = 0
    for jacobian, singular_values in zip(jacobians, exact, strict=True):
        error = rng.normal(0.0, 1e-3, 6)
        damping = 1e-3 * float(error @ error) + 1e-14
        condition = singular_values[0] / singular_values[-1]
        if linalg.newton_factor(jacobian, damping, work, pivots):
            linalg.lu_solve(work, pivots, error, step)
            newton_taken += 1
            reference = np.linalg.solve(jacobian, error)
            assert np.abs(step - reference).max() <= 1e-14 * condition * np.abs(reference).max()
        determinant = linalg.schur_factor(jacobian, damping, work)
        if determinant:
            schur_taken += 1
            linalg.schur_solve(jacobian, work, error, step)
            reference = np.linalg.solve(jacobian, error)
            assert np.abs(step - reference).max() <= 1e-13 * condition * np.abs(reference).max()
            assert determinant == pytest.approx(np.linalg.det(jacobian), rel=1e-10)
        normal = jacobian.T @ jacobian + damping * np.eye(6)
        assert linalg.damped_step(jacobian, error, damping, work, step)
        reference = np.linalg.solve(normal, jacobian.T @ error)
        assert np.abs(step - reference).max() <= 1e-15 * np.linalg.cond(normal) * np.abs(
            reference
        ).max() + 1e-300
        sigma = linalg.smallest_singular_value(jacobian, work, pivots)
        bound = np.prod(singular_values) / np.sqrt((singular_values**2).sum()) ** 5
        if bound < 0.99 * linalg.SCREEN_BOUND:  # the exact value (Jacobi), to round-off of |J|
            screened += 1
            assert abs(sigma - singular_values[-1]) <= 1e-14 * singular_values[0]
        elif bound > 1.01 * linalg.SCREEN_BOUND:  # the lower bound |det J| / |J|_F^5
            assert sigma <= singular_values[-1] * (1 + 1e-12)
            assert sigma == pytest.approx(bound, rel=1e-9)
    assert newton_taken > 150 and screened > 20 and 60 < schur_taken < newton_taken
    singular = jacobians[0].copy()
    singular[:, 5] = singular[:, 3]  # exactly rank 5: no Newton step, sigma_min 0 (to round-off)
    assert not linalg.newton_factor(singular, 1e-14, work, pivots)
    assert not linalg.schur_factor(singular, 1e-14, work)
    assert linalg.smallest_singular_value(singular, work, pivots) < 1e-15 * exact[0, 0]


def test_seed_cosines_and_sines_equal_libm():
    """The kernel's own cos/sin of the seed angles (quadrant reduction and series) against libm,
    within 2 ulp of 1, on 200,000 angles in [-10, 10] rad and at the quadrant boundaries; NaN and
    infinite angles give NaN."""
    rng = np.random.default_rng(11)
    angles = np.concatenate([rng.uniform(-10.0, 10.0, 100_000), np.linspace(-7.0, 7.0, 100_001),
                             np.arange(-8, 9) * (math.pi / 4), [1e5, -3e7]])
    worst = 0.0
    for angle in angles:
        cosine, sine = rk.cos_sin(angle)
        worst = max(worst, abs(cosine - math.cos(angle)), abs(sine - math.sin(angle)))
    assert worst <= 2.3e-16
    for bad in (math.nan, math.inf, -math.inf):
        assert all(math.isnan(x) for x in rk.cos_sin(bad))
    assert all(math.isnan(x) for x in rk.cos_sin.py_func(math.inf))


def test_rotation_error_is_the_log_map_up_to_pi():
    """The rotation error of the kernel is the axis-angle vector for every angle, including within
    1e-9 rad of pi (where the skew part alone loses the axis)."""
    rng = np.random.default_rng(4)
    out = np.empty(6)
    for angle in [1e-9, 0.3, 2.0, 3.0, math.pi - 1e-4, math.pi - 1e-7, math.pi - 1e-9]:
        for _ in range(20):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            m = rodrigues(angle * axis)
            rk.rotation_vector(*m.reshape(-1), out)
            assert np.abs(out[3:] - angle * axis).max() < 1e-9 + 1e-13 * angle / (math.pi - angle)


def _random_inputs(rng: np.random.Generator):
    """7 calibrated-like Powerballs (one with beta), 1,120 seeds: nominal-kernel seeds of reachable
    targets, random seeds (some far, some singular) and unreachable targets."""
    nominal = load_model(DATA_DIR / "powerball_lwa4p.yaml")
    cases = []
    for i in range(7):
        model = calibrated_like(nominal, rng, beta=0.002 if i == 0 else 0.0)
        solver = IKSolver(model)
        targets = forward_kinematics_dh(model, model.random_configurations(20, rng))
        targets[-2:, :3, 3] *= 4.0  # out of reach
        seeds = solver.refined_seeds(targets, None).reshape(-1, 6)
        seeds[-40:-20] = rng.uniform(-np.pi, np.pi, (20, 6))  # far seeds
        seeds[-20:-16, 4] = 0.0  # wrist-singular seeds
        kinematics = solver.kinematics
        cases.append((kinematics.end_frames, kinematics.dh_rows, kinematics.offsets, targets,
                      seeds))
    return cases


TOLERANCES, LIMITS = (1e-12, 1e-12, 1e-7), (30, 8)
NAMES = ("frames", "rows", "offsets", "targets", "seeds")

INTERPRETED = """
import sys
import numpy as np
from powerball_pin.ik import refine_kernel as rk
from powerball_pin.ik import refine_linalg as linalg
from powerball_pin.ik import refined_kernels
data = np.load(sys.argv[1])
results = {}
for i in range(int(data["count"])):
    case = [data[f"{name}{i}"] for name in ("frames", "rows", "offsets", "targets", "seeds")]
    limits = tuple(int(x) for x in data["limits"])
    values, counts = rk.run(*case, tuple(data["tolerances"]), limits)
    results[f"values{i}"], results[f"counts{i}"] = values, counts
np.savez(sys.argv[2], **results)
"""


def test_compiled_kernel_equals_the_interpreted_source(tmp_path):
    """The Numba-compiled kernel and the same source interpreted (a fresh interpreter with
    POWERBALL_PIN_NO_NUMBA=1) give the same convergence, iterations, merges and angles to
    round-off on 1,120 seeds (nominal, far and singular seeds; reachable and unreachable targets).
    """
    pytest.importorskip("numba")
    from powerball_pin.compiled import numba_available

    if not numba_available():
        pytest.skip("Numba switched off")
    assert hasattr(rk.refine_seeds, "signatures")  # really the compiled dispatcher
    cases = _random_inputs(np.random.default_rng(7))
    arrays = {f"{name}{i}": array for i, case in enumerate(cases)
              for name, array in zip(NAMES, case, strict=True)}
    inputs, outputs = tmp_path / "inputs.npz", tmp_path / "outputs.npz"
    np.savez(inputs, count=len(cases), tolerances=np.array(TOLERANCES), limits=np.array(LIMITS),
             **arrays)
    done = subprocess.run(
        [sys.executable, "-c", INTERPRETED, str(inputs), str(outputs)], cwd=ROOT,
        env={**os.environ, "POWERBALL_PIN_NO_NUMBA": "1"}, capture_output=True, text=True,
        timeout=900, check=False)
    assert done.returncode == 0, done.stderr
    interpreted = np.load(outputs)
    compared = 0
    for i, case in enumerate(cases):
        values, counts = rk.run(*case, TOLERANCES, LIMITS)
        assert np.array_equal(counts, interpreted[f"counts{i}"])
        assert np.abs(values[:, :6] - interpreted[f"values{i}"][:, :6]).max() < 1e-12
        assert np.allclose(values[:, 6:], interpreted[f"values{i}"][:, 6:], rtol=1e-6, atol=1e-15)
        converged = counts[:, rk.CONVERGED] == 1
        assert converged.sum() > len(values) // 2 and (~converged).sum() > 16
        compared += len(values)
    assert compared >= 1000


def test_every_converged_seed_reproduces_its_target_by_independent_fk(powerball):
    """refine() on 20 calibrated-like models: converged seeds hit the target to the tolerance by
    the independent DH FK (with a Hayati beta and a tool and base transform too)."""
    rng = np.random.default_rng(8)
    for i in range(20):
        model = calibrated_like(powerball, rng, beta=0.0018 if i % 2 else 0.0)
        tool = transform_from_xyz_rpy(rng.normal(0, 0.05, 3), rng.normal(0, 0.5, 3))
        base = transform_from_xyz_rpy(rng.normal(0, 0.2, 3), rng.normal(0, 0.5, 3))
        kinematics = ChainKinematics(model.with_base(base), tool)
        q_true = model.random_configurations(10, rng)
        targets = forward_kinematics_dh(model.with_base(base), q_true) @ tool
        seeds = q_true + rng.normal(0.0, 0.02, q_true.shape)
        result = refine(kinematics, targets, seeds, 1e-12, 1e-12)
        assert result.converged.all()
        poses = forward_kinematics_dh(model.with_base(base), result.q) @ tool
        assert np.abs(poses[:, :3, 3] - targets[:, :3, 3]).max() < 1e-11
        assert np.abs(poses[:, :3, :3] - targets[:, :3, :3]).max() < 1e-11
        assert (result.position_error < 1e-12).all() and (result.rotation_error < 1e-12).all()
        assert wrapped_difference(result.q, q_true).max() < 1e-8


def test_hostile_cases_give_reasons_not_nan(powerball):
    """Unreachable targets, seeds at singularities and non-finite seeds: finite figures or a
    reason, never NaN; the solver explains every code."""
    rng = np.random.default_rng(9)
    model = calibrated_like(powerball, rng)
    solver = IKSolver(model)
    far = transform_from_xyz_rpy([3.0, 0.0, 0.5], [0.0, 0.0, 0.0])
    result = solver.solve(far)
    assert not result.found and set(result.dropped) == set(TOPOLOGIES)
    assert all(reason.startswith("unreachable") for reason in result.dropped.values())
    assert "nan" not in result.reason.lower()
    batch = solver.solve_batch(np.stack([far, far]))
    assert not batch.valid.any() and np.all(batch.q == 0.0)
    # seeds exactly at the wrist and elbow singularities, and all-zero (the upright candle)
    q_true = model.random_configurations(8, rng)
    targets = forward_kinematics_dh(model, q_true)
    seeds = q_true.copy()
    seeds[:4, 4] = 0.0
    seeds[4:, 2] = -math.pi / 2 - model.dh_table()[2, 0]
    seeds[7] = 0.0
    refined = refine(solver.kinematics, targets, seeds, 1e-12, 1e-12)
    assert np.isfinite(refined.q).all() and np.isfinite(refined.position_error).all()
    assert np.isfinite(refined.smallest_singular_value).all()
    poses = forward_kinematics_dh(model, refined.q[refined.converged])
    assert np.abs(poses - targets[refined.converged]).max() < 1e-11
    assert refined.converged.sum() >= 6
    bad = refine(solver.kinematics, targets[:1], np.full((1, 6), np.nan))
    assert not bad.converged[0] and bad.position_error[0] == np.inf
    assert bad.smallest_singular_value[0] == 0.0
    with pytest.raises(ValueError, match="cannot be split evenly"):
        refine(solver.kinematics, targets[:3], seeds[:4])
    with pytest.raises(ValueError, match=r"seeds must be \(M, 6\)"):  # never read out of bounds
        refine(solver.kinematics, targets[:1], np.zeros((2, 5)))
    # a pose at the calibrated arm's own singularity (wrist aligned): reasons or solutions, no NaN
    q_singular = q_true[0].copy()
    q_singular[4] = 0.0
    target = forward_kinematics_dh(model, q_singular)
    result = solver.solve(target, respect_limits=False)
    codes = {s.topology for s in result.all_solutions} | set(result.dropped)
    assert codes == set(TOPOLOGIES)
    for solution in result.all_solutions:
        assert np.abs(forward_kinematics_dh(model, solution.q) - target).max() < 1e-10
    assert np.isfinite(solver.solve_batch(target[None]).q).all()


def test_single_pose_and_batch_give_the_same_branches(powerball):
    """One refiner for both paths: the same codes and angles (to round-off) on 300 poses
    of a calibrated-like Powerball with a Hayati beta, and every merge named with its partner."""
    rng = np.random.default_rng(10)
    model = calibrated_like(powerball, rng, beta=0.0018)
    solver = IKSolver(model)
    assert solver.method == "refined"
    q = model.random_configurations(300, rng)
    q[:30, 4] = rng.normal(0.0, 1e-3, 30)  # near the wrist singularity
    targets = forward_kinematics_dh(model, q)
    batch = solver.solve_batch(targets)
    for i, target in enumerate(targets):
        single = solver.solve(target, respect_limits=False)
        assert {s.topology for s in single.all_solutions} == {
            solver.topologies[k] for k in np.flatnonzero(batch.valid[i])}
        for solution in single.all_solutions:
            k = solver.topologies.index(solution.topology)
            # the seeds (scalar and vectorised closed form) agree to round-off, amplified near the
            # wrist singularity (joints 4 and 6 coupled)
            assert wrapped_difference(solution.q, batch.q[i, k]).max() < 1e-10
        found = {s.topology: s for s in single.all_solutions}
        for code, reason in single.dropped.items():
            assert reason.startswith(("unreachable", "merges with")), (code, reason)
            if reason.startswith("merges with"):  # the partner is a solution at the same angles
                partner = found[reason.split()[2].rstrip(":")]
                assert np.abs(forward_kinematics_dh(model, partner.q) - target).max() < 1e-10
    assert (batch.valid.sum(axis=1) == 8).mean() > 0.5


def test_wrist_margin_kernel_equals_the_numpy_formula():
    """The wrist margin of the refine kernel (compiled and its interpreted source) on 4,000 random
    seeds equals the NumPy formula ``t5 = (q5 + o5 + pi) mod 2 pi - pi``, ``max(t5, margin)`` on
    the wrist-up branches (0, 1, 4, 5), ``min(t5, -margin)`` on the others, bitwise."""
    from powerball_pin.ik.analytic import SEED_ELBOW_MARGIN

    rng = np.random.default_rng(11)
    seeds = rng.uniform(-4.0, 4.0, (500, 8, 6))
    seeds[:50, :, 4] = rng.normal(0.0, 1e-3, (50, 8))  # near the aligned wrist
    offset = 0.37
    t5 = np.remainder(seeds[..., 4] + offset + np.pi, 2 * np.pi) - np.pi
    up = np.array([k in (0, 1, 4, 5) for k in range(8)])
    expected = seeds.copy()
    expected[..., 4] = np.where(up, np.maximum(t5, SEED_ELBOW_MARGIN),
                                np.minimum(t5, -SEED_ELBOW_MARGIN)) - offset
    for function in (refined_kernels.wrist_margin, refined_kernels.wrist_margin.py_func):
        out = seeds.copy().reshape(-1, 6)
        function(out, offset, SEED_ELBOW_MARGIN)
        assert np.array_equal(out.reshape(seeds.shape), expected)
    assert (np.abs(t5) < SEED_ELBOW_MARGIN).sum() > 100  # the margin really moved seeds


def test_refined_path_with_compiled_seeds_equals_interpreted_seeds(powerball):
    """The refined path seeds a calibrated Powerball from the compiled Powerball kernel (single
    pose and batch); with the kernel forced interpreted (single pose: the pure-Python kernel,
    batch: the NumPy batch) the answers are the same on 1,200 poses (near-singular, with a previous
    configuration, out of reach): bitwise for one pose, to round-off for the batch, same branches,
    same reasons; every solution reproduces its target by the independent DH FK."""
    from powerball_pin.compiled import numba_available
    from powerball_pin.ik.kernel_choice import use_compiled_kernel

    rng = np.random.default_rng(12)
    model = calibrated_like(powerball, rng, beta=0.0015)
    solver = IKSolver(model)
    assert solver.method == "refined" and solver.uses_kernel
    q = model.random_configurations(1200, rng)
    q[:100, 4] = rng.normal(0.0, 1e-3, 100)  # near the wrist singularity
    q[100:150, 2] = -math.pi / 2 - model.dh_table()[2, 0] + rng.normal(0.0, 1e-3, 50)  # elbow
    targets = forward_kinematics_dh(model, q)
    targets[-20:, :3, 3] *= 1.6  # out of reach
    previous = model.random_configurations(1200, rng)
    calls = [(targets[i], previous[i] if i % 3 == 0 else None) for i in range(len(targets))]
    try:
        use_compiled_kernel(None)
        compiled = [solver.solve(t, previous=p, respect_limits=False).to_dict() for t, p in calls]
        batch = solver.solve_batch(targets)
        use_compiled_kernel(False)
        interpreted = [solver.solve(t, previous=p, respect_limits=False).to_dict()
                       for t, p in calls]
        reference = solver.solve_batch(targets)
    finally:
        use_compiled_kernel(None)
    assert compiled == interpreted
    assert np.array_equal(batch.valid, reference.valid)
    assert np.array_equal(batch.within_limits, reference.within_limits)
    assert np.array_equal(batch.singular, reference.singular)
    assert wrapped_difference(batch.q[batch.valid], reference.q[batch.valid]).max() < 1e-10
    found = [s for result in compiled for s in result["solutions"]]
    assert len(found) > 6000 and any(result["dropped"] for result in compiled)
    reached = forward_kinematics_dh(model, np.array([s["q"] for s in found]))
    aims = np.array([targets[i] for i, result in enumerate(compiled)
                     for _ in result["solutions"]])
    assert np.abs(reached - aims).max() < 1e-10
    if numba_available():  # really two paths: the compiled seed kernel was used
        from powerball_pin.ik.kernel_choice import seed_kernel

        assert seed_kernel()[1]


def test_batch_masks_kernel_equals_the_numpy_masks():
    """The refined batch's one-pass masks (compiled and interpreted) on 8,000 refiner outputs
    (converged, merged, unconverged; inside, outside and just outside the limits; singular) equal
    the NumPy formulas: valid = converged and not merged, q zeroed where not valid, within =
    inside ``[lower - 1e-10, upper + 1e-10]``, rechecked = valid, not within and at most 1e-5 rad
    past a limit, singular = valid and sigma_min below 1e-9."""
    from powerball_pin.ik.limits import LIMIT_TOLERANCE, MAX_ROUNDOFF_TOLERANCE
    from powerball_pin.ik.refine import SINGULAR_VALUE_TOLERANCE

    rng = np.random.default_rng(13)
    m = 8000
    lower = -np.array([2.9, 2.0, 2.5, 3.1, 2.4, 3.0])
    upper = np.array([2.9, 2.1, 2.4, 3.1, 2.4, 2.9])
    values = np.empty((m, 9))
    values[:, :6] = rng.uniform(-np.pi, np.pi, (m, 6))
    edge = rng.integers(0, 6, 600)  # at a limit, within the tolerances or just past them
    offsets = rng.choice([-1e-11, 1e-11, 5e-7, 2e-5, -3e-6], 600)
    values[np.arange(600), edge] = upper[edge] + offsets
    values[:, 6:8] = 0.0
    values[:, 8] = 10.0 ** rng.uniform(-12, 0, m)
    counts = np.zeros((m, 3), dtype=np.intp)
    counts[:, 1] = rng.random(m) < 0.9
    counts[:, 2] = np.where(rng.random(m) < 0.1, rng.integers(0, 8, m), -1)
    valid = (counts[:, 1] == 1) & (counts[:, 2] < 0)
    q = np.where(valid[:, None], values[:, :6], 0.0)
    within = valid & np.all((q >= lower - LIMIT_TOLERANCE) & (q <= upper + LIMIT_TOLERANCE), axis=1)
    excess = np.maximum(lower - q, q - upper).max(axis=1)
    near = valid & ~within & (excess <= MAX_ROUNDOFF_TOLERANCE)
    singular = valid & (values[:, 8] < SINGULAR_VALUE_TOLERANCE)
    limits = np.stack([lower - LIMIT_TOLERANCE, upper + LIMIT_TOLERANCE, lower, upper])
    for function in (refined_kernels.batch_masks, refined_kernels.batch_masks.py_func):
        out = [np.empty((m, 6))] + [np.empty(m, dtype=bool) for _ in range(4)]
        function(values, counts, limits, MAX_ROUNDOFF_TOLERANCE, SINGULAR_VALUE_TOLERANCE, *out)
        assert np.array_equal(out[0], q)
        for got, expected in zip(out[1:], (valid, within, singular, near), strict=True):
            assert np.array_equal(got, expected)
    assert near.sum() > 50 and (valid & ~within & ~near).sum() > 50 and singular.sum() > 50
