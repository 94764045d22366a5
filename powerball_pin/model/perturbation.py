"""A robot that differs from its model: the DH table plus random errors (simulated "true" robots).

One implementation for the simulator (:mod:`powerball_pin.measurement.simulator`,
uniform errors within manufacturing tolerances), the in-memory synthetic data
(:mod:`powerball_pin.calibration.synthetic`, Gaussian errors) and the tests.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from ..errors import ModelError
from .robot_model import RobotModel

Distribution = Literal["uniform", "gaussian"]
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "gaussian")
LENGTH_TOLERANCE = 2e-3
"""Default DH length error (m): +-2 mm, a machining tolerance."""
ANGLE_TOLERANCE = math.radians(0.3)
"""Default DH angle error (rad): +-0.3 degrees."""


def perturbed_model(
    model: RobotModel,
    rng: np.random.Generator,
    length_error: float = LENGTH_TOLERANCE,
    angle_error: float = ANGLE_TOLERANCE,
    *,
    distribution: Distribution = "uniform",
    mask: ArrayLike | None = None,
) -> RobotModel:
    """``model`` with random errors added to its DH table (base, frames and limits unchanged).

    The error of each entry is ``scale * u``: ``u`` uniform on [-1, 1]
    (``distribution="uniform"``: every error within +-``scale``) or standard normal
    (``"gaussian"``: ``scale`` is the standard deviation); ``scale`` is
    ``angle_error`` for the columns theta_offset and alpha and ``length_error`` for
    d and a. The (dof, 4) draw comes from ``rng`` in one call, so a seed gives one
    robot.

    Args:
        model: the robot whose DH table is perturbed.
        rng: the random generator (its state advances by one (dof, 4) draw).
        length_error: half-width (uniform) or standard deviation (gaussian) of the
            d and a errors, metres.
        angle_error: the same for theta_offset and alpha, radians.
        distribution: ``"uniform"`` or ``"gaussian"``.
        mask: optional (dof, 4) booleans in DH column order (theta_offset, d, a,
            alpha); entries that are False keep their nominal value.

    Returns:
        A new :class:`RobotModel` with the perturbed DH table.

    Raises:
        ModelError: (a ValueError) for an unknown distribution, a negative or non-finite error,
            or a mask of the wrong shape.
    """
    if distribution not in DISTRIBUTIONS:
        raise ModelError(
            f"unknown distribution {distribution!r}; use one of {', '.join(DISTRIBUTIONS)}"
        )
    for name, value in (("length_error", length_error), ("angle_error", angle_error)):
        if not (math.isfinite(value) and value >= 0.0):
            raise ModelError(f"{name} must be a finite number >= 0, got {value!r}")
    shape = (model.dof, 4)
    unit = rng.uniform(-1.0, 1.0, shape) if distribution == "uniform" else rng.normal(size=shape)
    delta = unit * np.array([angle_error, length_error, length_error, angle_error])
    if mask is not None:
        keep = np.asarray(mask, dtype=bool)
        if keep.shape != shape:
            raise ModelError(
                f"mask must have shape {shape} (joints x theta_offset, d, a, alpha), got "
                f"{keep.shape}"
            )
        delta = np.where(keep, delta, 0.0)
    return model.with_dh_table(model.dh_table() + delta)
