"""Issue 27's checks on simulated arms: planned poses calibrate better than random ones, and the
predicted sigmas match the spread of the estimates.

A compliant Powerball (geometry, Hayati beta of the parallel axes 2 and 3, joint compliances) and
an IRB 120-type arm (geometry), 20 seeds each, tracker noise 0.03 mm, 3 markers. Per seed a new
true arm (Gaussian DH errors on the planned free entries, the calibration's synthetic sizes), a
calibration (:func:`powerball_pin.calibration.pipeline.calibrate`, explicit terms) from the 30
planned poses and one from 30 random poses as ``static_pose_sequence`` draws them (the central 70 %
of each joint range less the margin), each scored against the truth on 300 held-out poses drawn
uniformly inside the limits less the margin. The plan is made once per arm at the nominal model
(greedy only, so it does not depend on the machine's speed).

Statistics: with the prediction right, the RMS over 20 seeds of (estimate - truth) / sigma of one
parameter is sqrt(chi^2_20 / 20), inside [0.7, 1.3] with probability 0.95; so the test asks for
the median over the parameters inside 30 % and at least 80 % of them inside 30 % (the seeds are
fixed, the outcome is deterministic).
"""

from __future__ import annotations

import numpy as np
import pytest

from powerball_pin import default_model
from powerball_pin.calibration.synthetic import DEFAULT_CAMERA_POSE
from powerball_pin.model.model_file import load_model
from powerball_pin.planning.campaign import RANDOM_RANGE_FRACTION, PlanOptions, plan_campaign
from powerball_pin.planning.candidates import sample_candidates
from powerball_pin.planning.verification import calibrate_simulated, simulated_arm

SEEDS = 20
NOISE = 3e-5
POSES = 30
COMPLIANCE = np.array([0.0, 1.0e-4, 1.5e-4, 0.0, 0.0, 0.0])  # rad/Nm, shoulder and elbow
BETA = np.array([0.0, 1.5e-3, 0.0, 0.0, 0.0, 0.0])  # rad, axis 3 tilted 0.09 deg
ARMS = {
    "compliant Powerball": (default_model, ("geometry", "beta", "compliance"), COMPLIANCE, BETA),
    "IRB 120-type": (lambda: load_model_file("abb_irb120_type.yaml"), ("geometry",), None, None),
}


def load_model_file(name: str):
    from importlib import resources

    with resources.as_file(resources.files("powerball_pin.data") / name) as path:
        return load_model(path)


@pytest.fixture(scope="module", params=list(ARMS))
def campaign(request):
    make, terms, compliance, beta = ARMS[request.param]
    nominal = make()
    plan = plan_campaign(nominal, POSES, PlanOptions(terms=terms, candidates=3000, held_out=300,
                                                     time_budget_s=0.0, noise_std=NOISE))
    offsets = plan.options.offsets
    outcome: dict[str, list] = {"planned": [], "random": [], "errors": [], "names": []}
    for seed in range(SEEDS):
        rng = np.random.default_rng(1000 + seed)
        true = simulated_arm(nominal, rng, plan.problem.free_names, compliance, beta)
        held_out = sample_candidates(nominal, 300, rng, offsets)
        random_q = sample_candidates(nominal, POSES, rng, offsets,
                                     range_fraction=RANDOM_RANGE_FRACTION)
        for kind, q in (("planned", plan.q), ("random", random_q)):
            result = calibrate_simulated(nominal, true, q, held_out, offsets, DEFAULT_CAMERA_POSE,
                                         NOISE, rng, terms)
            outcome[kind].append(result.holdout_rms_m)
            if kind == "planned":
                outcome["errors"].append(result.errors)
                outcome["names"].append(result.names)
    return request.param, plan, outcome


def test_planned_poses_give_a_held_out_rms_at_least_20_percent_below_random_poses(campaign):
    arm, plan, outcome = campaign
    planned, random = np.mean(outcome["planned"]), np.mean(outcome["random"])
    print(f"{arm}: held-out RMS {planned * 1e3:.4f} mm planned, {random * 1e3:.4f} mm random "
          f"(predicted {plan.planned.holdout_rms_model_m * 1e3:.4f} / "
          f"{plan.random.holdout_rms_model_m * 1e3:.4f})")
    assert planned <= 0.8 * random
    # and the plan predicted it: the simulated held-out RMS within 25 % of the prediction
    assert planned == pytest.approx(plan.planned.holdout_rms_model_m, rel=0.25)
    assert random == pytest.approx(plan.random.holdout_rms_model_m, rel=0.25)


def test_predicted_sigmas_are_within_30_percent_of_the_spread_over_seeds(campaign):
    arm, plan, outcome = campaign
    # the calibration fitted exactly the parameter set the plan optimised, on every seed
    assert all(names == plan.problem.free_names for names in outcome["names"])
    spread = np.sqrt(np.mean(np.square(outcome["errors"]), axis=0))
    ratio = spread / plan.planned.sigma
    print(f"{arm}: spread / predicted sigma median {np.median(ratio):.3f}, "
          f"{np.mean(np.abs(ratio - 1) <= 0.3):.0%} within 30 %, range "
          f"{ratio.min():.2f}..{ratio.max():.2f}")
    assert abs(np.median(ratio) - 1.0) <= 0.3
    assert np.mean(np.abs(ratio - 1.0) <= 0.3) >= 0.8
