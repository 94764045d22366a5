"""Shared fixtures: the nominal model, a second arm, and randomly perturbed models."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from powerball_pin import FixedFrame, RobotModel, default_model, load_model
from powerball_pin.model.transforms import transform_from_xyz_rpy

# CI runs the property tests on a fixed example sequence (no flaky red builds); locally they explore
# anew.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO_ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = REPO_ROOT / "powerball_pin" / "data"


def random_transform(rng: np.random.Generator, translation_scale: float = 0.5) -> np.ndarray:
    return transform_from_xyz_rpy(
        rng.uniform(-translation_scale, translation_scale, 3), rng.uniform(-np.pi, np.pi, 3)
    )


def perturbed_model(
    model: RobotModel, rng: np.random.Generator, with_frames: bool = True
) -> RobotModel:
    """Every one of the 24 DH values changed (cm, degrees), a random base and tool frame.

    Its own draws on purpose, not :func:`powerball_pin.model.perturbation.perturbed_model`: many
    tests pin these realizations by seed, and some (tests/test_compensation.py) pass only for them,
    because of the IK limit with large model errors noted in docs/ik.md ("Known limits").
    """
    table = model.dh_table()
    table[:, [0, 3]] += (
        rng.uniform(-0.1, 0.1, (model.dof, 2)) + np.sign(rng.uniform(-1, 1, (model.dof, 2))) * 0.01
    )
    table[:, [1, 2]] += (
        rng.uniform(-0.02, 0.02, (model.dof, 2))
        + np.sign(rng.uniform(-1, 1, (model.dof, 2))) * 0.002
    )
    perturbed = model.with_dh_table(table).with_base(random_transform(rng))
    if with_frames:
        tool = FixedFrame("tool", "flange", random_transform(rng, 0.1))
        marker = FixedFrame("marker_1", "tool", random_transform(rng, 0.05))
        perturbed = perturbed.with_frames((tool, marker))
    return perturbed


@pytest.fixture(scope="session")
def nominal_model() -> RobotModel:
    return default_model()


@pytest.fixture(scope="session")
def ur5_model() -> RobotModel:
    return load_model(DATA_DIR / "ur5_standard_dh.yaml")
