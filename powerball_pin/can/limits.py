"""Joint position, velocity and acceleration limits applied to every set-point (last line of
defence).

Pure NumPy, no bus: the SYNC loop (:mod:`.sync_loop`) calls
:meth:`SetpointLimiter.limit` once per SYNC period ``dt`` with the wished
set-point and the explicit state of the previous cycle (set-point ``q_k`` and
its velocity ``v_k = (q_k - q_{k-1}) / dt``). The limits are applied in the
one order in which no later step can undo an earlier one:

1. **Allowed box.** ``[lo, hi] = [min(lower, q_k), max(upper, q_k)]``: the
   model's joint range, widened to include the current set-point so that an arm
   already outside its range (only possible after an explicit recovery enable)
   never moves *further* out but is not yanked back either. The wish is clipped
   into the box.
2. **Approach without overshoot** (shapes the wish, no limit yet). The wished
   velocity is ``(q_wish - q_k) / dt``. It may exceed the wish's own velocity
   ``w`` (catching up after a stalled cycle, or a target that jumped) only as far
   as the set-point could still stop on the wish (the braking speed of step 5 for
   the distance to the wish), so it closes the gap without overshooting a wish
   that stops. On a trajectory that is followed the wished velocity is ``w`` and
   this step changes nothing. ``w`` is the source's own velocity at this instant
   when it knows it (a trajectory's ``dq``: 0 once a move has ended), else the
   wish's change since the previous cycle over ``dt``. Not that change when the
   host was late: after a stall of the control loop the wish has moved several
   periods' worth in one cycle, and that change over ``dt`` looked like a fast
   wish, which let the set-point jump onto a wish that had already stopped at a
   speed it could not brake from (0.7 deg past the end of a 9 deg move in
   simulation, 0.4 deg seen on the simulated arm at load 8).
3. **Acceleration.** The velocity is clipped to ``[v_k - a dt, v_k + a dt]``.
4. **Velocity.** Then to ``[-v_max, v_max]`` (hard).
5. **Braking distance.** Then to the largest speed from which the joint can
   still stop inside the box losing at most ``a dt`` of speed per SYNC period,
   ``d`` being the distance to the box edge in the direction of motion (the
   discrete form of ``v^2 <= 2 a d``, see :meth:`SetpointLimiter._braking_speed`).
6. **Position.** ``q_{k+1} = clip(q_k + v dt, lo, hi)`` (hard). Because the box
   contains ``q_k``, this clip only shortens the step, so it cannot raise the
   speed above step 4's bound.

Steps 4 and 6 are hard guarantees; the acceleration bound of step 3 holds
except when step 5 must brake harder to keep step 6 (which only happens if the
set-point was already moving towards the limit faster than it could stop, e.g.
right after a recovery enable).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..errors import CanError, CanSettingError

TOLERANCE_RAD = 1e-9
"""A set-point that differs from its wish by more than this counts as clamped."""


class OutOfLimitsError(CanError):
    """A joint is outside the model's position limits; the message names the joint, value and range.
    """


@dataclass
class LimiterState:
    """Explicit state of the limiter between SYNC periods: set-point (rad) and its velocity (rad/s).
    """

    setpoint: NDArray[np.float64]
    velocity: NDArray[np.float64]
    wish: NDArray[np.float64] | None = None
    """The previous cycle's wish (rad, clipped into the box); ``None`` = the set-point."""

    @classmethod
    def at_rest(cls, q: ArrayLike) -> LimiterState:
        """The state of an arm standing still at ``q``.

        Args:
            q: (dof,) joint angles, rad.

        Returns:
            Set-point ``q``, velocity 0, wish ``q``.
        """
        q = np.array(q, dtype=float)
        return cls(q, np.zeros_like(q), q.copy())


@dataclass(frozen=True)
class SetpointLimiter:
    """Position (rad), velocity (rad/s) and acceleration (rad/s^2) limits per joint; see the module
    docstring."""

    lower: NDArray[np.float64]
    upper: NDArray[np.float64]
    velocity: NDArray[np.float64]
    acceleration: NDArray[np.float64]

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "velocity", "acceleration"):
            object.__setattr__(self, name, np.asarray(getattr(self, name), dtype=float).reshape(-1))
        if not (
            self.lower.shape == self.upper.shape == self.velocity.shape == self.acceleration.shape
        ):
            raise CanSettingError(
                "limiter: lower, upper, velocity and acceleration limits need one value per joint"
            )
        if not np.all(self.lower <= self.upper):
            raise CanSettingError("limiter: every lower position limit must be <= its upper limit")
        if not (np.all(self.velocity > 0) and np.all(self.acceleration > 0)):
            raise CanSettingError("limiter: velocity and acceleration limits must be positive")

    def limit(
        self,
        wish: NDArray[np.float64],
        state: LimiterState,
        dt: float,
        wish_velocity: NDArray[np.float64] | None = None,
    ) -> LimiterState:
        """The next set-point and its velocity from the wished set-point, ``dt`` seconds on.

        Args:
            wish: (dof,) wished set-point, rad (non-finite entries hold the joint).
            state: the limiter state after the previous SYNC period.
            dt: the SYNC period, s.
            wish_velocity: (dof,) the wish's own velocity at this instant, rad/s (step 2), if
                the source knows it; None: the wish's change since the previous cycle over
                ``dt``.

        Returns:
            The new state: set-point within the position limits, reached within the velocity and
            acceleration limits and able to brake before a limit.
        """
        q, v_prev = state.setpoint, state.velocity
        lo, hi = np.minimum(self.lower, q), np.maximum(self.upper, q)
        wish = np.where(np.isfinite(wish), wish, q)
        clipped = (wish < lo) | (wish > hi)
        wish = np.clip(wish, lo, hi)
        if wish_velocity is None:
            previous_wish = q if state.wish is None else state.wish
            wish_velocity = (wish - previous_wish) / dt
        # the wish's own velocity (none where the wish was clipped into the box)
        w = np.where(clipped, 0.0,
                     np.clip(np.nan_to_num(wish_velocity), -self.velocity, self.velocity))
        error = wish - q
        v = error / dt
        v = np.where(error >= 0.0, np.minimum(v, np.maximum(w, self._braking_speed(error, dt))),
                     np.maximum(v, np.minimum(w, -self._braking_speed(-error, dt))))
        a_dt = self.acceleration * dt
        v = np.clip(v, v_prev - a_dt, v_prev + a_dt)
        v = np.clip(v, -self.velocity, self.velocity)
        v = np.clip(v, -self._braking_speed(q - lo, dt), self._braking_speed(hi - q, dt))
        q_next = np.clip(q + v * dt, lo, hi)
        return LimiterState(q_next, (q_next - q) / dt, wish)

    def _braking_speed(self, distance: NDArray[np.float64], dt: float) -> NDArray[np.float64]:
        """Largest speed (rad/s) that can still stop within ``distance`` (rad) losing at most ``a
        dt`` per period.

        In units of ``a dt`` (speed) and ``a dt^2`` (distance ``D``): from speed ``x`` the shortest
        stop takes the steps ``x, x - 1, ..., x - m`` with ``x - m`` in ``(0, 1]``, a distance
        ``S(x) = (m + 1) x - m (m + 1) / 2``; ``S`` is increasing and piecewise linear, so its
        inverse is ``x = (D + m (m + 1) / 2) / (m + 1)`` with ``m = floor(sqrt(2 D + 1/4) - 1/2)``.
        """
        a_dt = self.acceleration * dt
        d = np.maximum(distance, 0.0) / (a_dt * dt)
        m = np.floor(np.sqrt(2.0 * d + 0.25) - 0.5)
        return a_dt * (d + 0.5 * m * (m + 1.0)) / (m + 1.0)

    def violations(
        self, q: ArrayLike, names: list[str], tolerance: float = TOLERANCE_RAD
    ) -> list[str]:
        """One text per joint of ``q`` outside ``[lower, upper]`` (or not finite).

        Args:
            q: (dof,) joint angles, rad.
            names: joint names.
            tolerance: how far outside still counts as inside, rad.

        Returns:
            The texts (joint, value and range in degrees); empty when all are inside.
        """
        q = np.asarray(q, dtype=float).reshape(-1)
        out = []
        for joint in np.flatnonzero(
            (q < self.lower - tolerance) | (q > self.upper + tolerance) | ~np.isfinite(q)
        ):
            out.append(
                f"{names[joint]} at {np.degrees(q[joint]):.2f} deg is outside its limits "
                f"[{np.degrees(self.lower[joint]):.2f}, {np.degrees(self.upper[joint]):.2f}] deg"
            )
        return out
