"""Shared fixtures: the nominal model, a second arm, and randomly perturbed models."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings

from powerball_pin import FixedFrame, RobotModel, default_model, load_model
from powerball_pin.model.perturbation import perturbed_model as dh_perturbed_model
from powerball_pin.model.transforms import transform_from_xyz_rpy

# CI runs the property tests on a fixed example sequence (no flaky red builds); locally they explore
# anew.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

REPO_ROOT = Path(__file__).resolve().parents[1]
DATA_DIR = REPO_ROOT / "powerball_pin" / "data"


def random_transform(rng: np.random.Generator, translation_scale: float = 0.5) -> np.ndarray:
    """A rigid transform: translation uniform in +-``translation_scale`` (m), roll, pitch, yaw
    uniform in +-pi."""
    return transform_from_xyz_rpy(
        rng.uniform(-translation_scale, translation_scale, 3), rng.uniform(-np.pi, np.pi, 3)
    )


DH_LENGTH_ERROR = 0.02
"""Half-width of the d and a errors of :func:`perturbed_model` (m): 2 cm, far beyond a tolerance."""
DH_ANGLE_ERROR = 0.1
"""Half-width of its theta_offset and alpha errors (rad): about 5.7 degrees."""


def perturbed_model(
    model: RobotModel, rng: np.random.Generator, with_frames: bool = True
) -> RobotModel:
    """A grossly different arm: every DH value off by up to 2 cm / 0.1 rad, a random base and
    (``with_frames``) a tool and a marker frame.

    The DH draw is the package's one :func:`powerball_pin.model.perturbation.perturbed_model`
    (uniform, :data:`DH_LENGTH_ERROR`, :data:`DH_ANGLE_ERROR`); then the base, then the frames.
    For tests whose truth does not depend on the size of the errors (FK against Pinocchio, URDF,
    exports and file round trips). Not for IK completeness: errors this large are far outside the
    premise of the calibrated-model IK (docs/ik.md: millimetres and tenths of a degree), which
    then loses branches; IK tests draw calibrated-size errors
    (``perturbation.perturbed_model(model, rng)``, +-2 mm / +-0.3 deg).
    """
    perturbed = dh_perturbed_model(model, rng, DH_LENGTH_ERROR, DH_ANGLE_ERROR).with_base(
        random_transform(rng)
    )
    if with_frames:
        tool = FixedFrame("tool", "dh_flange", random_transform(rng, 0.1))
        marker = FixedFrame("marker_1", "tool", random_transform(rng, 0.05))
        perturbed = perturbed.with_frames((tool, marker))
    return perturbed


@pytest.fixture(scope="session")
def nominal_model() -> RobotModel:
    return default_model()


@pytest.fixture(scope="session")
def ur5_model() -> RobotModel:
    return load_model(DATA_DIR / "ur5_standard_dh.yaml")
