"""Bounded-jerk profile (eq. 5.1): integrals, peaks, inverses, derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import quad

from powerball_pin.motion.profiles import BoundedJerkProfile


@given(
    displacement=st.floats(-3.0, 3.0).filter(lambda x: abs(x) > 1e-3),
    duration=st.floats(0.2, 20.0),
)
@settings(max_examples=60, deadline=None)
def test_velocity_integrates_to_displacement_and_peaks(
    displacement: float, duration: float
) -> None:
    profile = BoundedJerkProfile(displacement, duration)
    integral, _ = quad(lambda t: float(profile.velocity(t)), 0.0, duration, limit=200)
    assert integral == pytest.approx(displacement, rel=1e-9, abs=1e-12)
    assert float(profile.position(duration)) == pytest.approx(displacement, rel=1e-12, abs=1e-15)
    assert float(profile.position(0.0)) == 0.0
    t = np.linspace(0.0, duration, 20001)
    velocity = profile.velocity(t)
    acceleration = profile.acceleration(t)
    assert np.max(np.abs(velocity)) == pytest.approx(2 * abs(displacement) / duration, rel=1e-6)
    assert np.max(np.abs(acceleration)) == pytest.approx(
        2 * math.pi * abs(displacement) / duration**2, rel=1e-6
    )
    assert float(profile.velocity(duration / 2)) == pytest.approx(profile.peak_velocity, rel=1e-12)
    # the velocity never changes sign: the move is monotonic in the direction of R
    assert np.all(velocity * np.sign(displacement) >= -1e-15)


def test_derivatives_are_consistent_by_finite_differences() -> None:
    profile = BoundedJerkProfile(-1.3, 2.7)
    t = np.linspace(0.05, 2.65, 400)
    h = 1e-6
    for lower, higher in (
        (profile.position, profile.velocity),
        (profile.velocity, profile.acceleration),
        (profile.acceleration, profile.jerk),
    ):
        numeric = (lower(t + h) - lower(t - h)) / (2 * h)
        np.testing.assert_allclose(numeric, higher(t), rtol=1e-5, atol=1e-6)
    # acceleration integrates to zero velocity change, jerk to zero acceleration change
    assert quad(lambda x: float(profile.acceleration(x)), 0, 2.7)[0] == pytest.approx(
        0.0, abs=1e-10
    )


def test_rest_outside_the_move() -> None:
    profile = BoundedJerkProfile(0.8, 2.0)
    t = np.array([-1.0, -1e-9, 2.0 + 1e-9, 5.0])
    np.testing.assert_array_equal(profile.velocity(t), 0.0)
    np.testing.assert_array_equal(profile.acceleration(t), 0.0)
    np.testing.assert_allclose(profile.position(t), [0.0, 0.0, 0.8, 0.8])


def test_inverse_from_velocity_and_acceleration_limits() -> None:
    profile = BoundedJerkProfile.from_velocity_limit(-1.2, 0.6)
    assert profile.duration == pytest.approx(4.0)
    assert np.max(
        np.abs(profile.velocity(np.linspace(0, profile.duration, 10001)))
    ) == pytest.approx(0.6, rel=1e-6)
    profile = BoundedJerkProfile.from_acceleration_limit(0.5, 2.0)
    assert profile.duration == pytest.approx(math.sqrt(2 * math.pi * 0.5 / 2.0))
    assert np.max(profile.acceleration(np.linspace(0, profile.duration, 10001))) == pytest.approx(
        2.0, rel=1e-6
    )
    both = BoundedJerkProfile.from_limits(0.5, velocity_limit=10.0, acceleration_limit=2.0)
    assert both.duration == pytest.approx(profile.duration)  # the acceleration limit binds
    both = BoundedJerkProfile.from_limits(0.5, velocity_limit=0.1, acceleration_limit=2.0)
    assert both.duration == pytest.approx(10.0)  # the velocity limit binds


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (lambda: BoundedJerkProfile(1.0, 0.0), "duration"),
        (lambda: BoundedJerkProfile(float("nan"), 1.0), "displacement"),
        (lambda: BoundedJerkProfile.from_velocity_limit(1.0, -1.0), "velocity limit"),
        (lambda: BoundedJerkProfile.from_acceleration_limit(1.0, 0.0), "acceleration limit"),
        (lambda: BoundedJerkProfile.from_velocity_limit(0.0, 1.0), "zero displacement"),
    ],
)
def test_bad_profile_arguments(call, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        call()
