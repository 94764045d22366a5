"""The one perturbed-robot helper (:func:`powerball_pin.model.perturbation.perturbed_model`)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from powerball_pin.model.model_file import default_model
from powerball_pin.model.perturbation import perturbed_model

MODEL = default_model()
SCALE = np.array([math.radians(0.3), 2e-3, 2e-3, math.radians(0.3)])


def _errors(distribution: str, seeds: range, **kwargs) -> np.ndarray:
    return np.array(
        [
            perturbed_model(
                MODEL,
                np.random.default_rng(seed),
                2e-3,
                math.radians(0.3),
                distribution=distribution,
                **kwargs,
            ).dh_table()
            - MODEL.dh_table()
            for seed in seeds
        ]
    )


def test_uniform_errors_stay_within_the_tolerance_and_fill_it() -> None:
    errors = _errors("uniform", range(200)) / SCALE  # (200, 6, 4), in units of the tolerance
    assert np.all(np.abs(errors) <= 1.0) and np.all(errors != 0.0)
    assert np.all(errors.max(axis=0) > 0.9) and np.all(errors.min(axis=0) < -0.9)
    assert abs(errors.var() - 1.0 / 3.0) < 0.02  # variance of U(-1, 1)


def test_gaussian_errors_have_the_standard_deviation_asked_for() -> None:
    errors = _errors("gaussian", range(400)) / SCALE
    assert abs(errors.std() - 1.0) < 0.03
    assert np.abs(errors).max() > 2.5  # not clipped to a band


def test_mask_keeps_entries_and_seed_gives_one_robot() -> None:
    mask = np.ones((6, 4), bool)
    mask[0, :2] = mask[5, :] = False
    errors = _errors("uniform", range(3), mask=mask)
    assert np.all(errors[:, ~mask] == 0.0) and np.all(errors[:, mask] != 0.0)
    np.testing.assert_array_equal(
        _errors("gaussian", range(5, 6)), _errors("gaussian", range(5, 6))
    )
    perturbed = perturbed_model(MODEL, np.random.default_rng(0))
    assert perturbed.frames == MODEL.frames and np.array_equal(
        perturbed.joint_limits(), MODEL.joint_limits()
    )


@pytest.mark.parametrize(("kwargs", "message"), [
    (dict(distribution="normal"), "unknown distribution 'normal'"),
    (dict(length_error=-1e-3), "length_error must be"),
    (dict(angle_error=math.nan), "angle_error must be"),
    (dict(mask=np.ones((6, 3), bool)), r"mask must have shape \(6, 4\)"),
])
def test_bad_arguments_name_the_problem(kwargs: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        perturbed_model(MODEL, np.random.default_rng(0), **kwargs)
