"""The array views of a single-pose IK result (issue 26 item 2): ``all_q``, ``all_topologies`` and
``all_within_limits`` equal what the solution objects hold, read before or after them, and each
row reaches the target (FK, independent truth)."""

from __future__ import annotations

import numpy as np
import pytest

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver


@pytest.mark.parametrize("name", ["powerball_lwa4p", "ur5"])
def test_array_views_equal_the_objects_and_reach_the_pose(name: str) -> None:
    model = load_model(name)
    solver = IKSolver(model)
    q = model.random_configurations(120, np.random.default_rng(11))
    q[:20, 4] = 0.0  # wrist singularity: duplicate branches dropped
    q[20:30, 2] = 0.0
    lower, upper = model.joint_limits()
    for target in forward_kinematics_dh(model, q):
        arrays_first = solver.solve(target)
        all_q = arrays_first.all_q
        codes, within = arrays_first.all_topologies, arrays_first.all_within_limits
        solutions = solver.solve(target).all_solutions
        assert codes == tuple(s.topology for s in solutions)
        np.testing.assert_array_equal(all_q, np.array([s.q for s in solutions]).reshape(-1, 6))
        np.testing.assert_array_equal(within, [s.within_limits for s in solutions])
        assert all_q.shape == (len(codes), 6) and len(codes) >= 1
        reached = forward_kinematics_dh(model, all_q)
        assert np.abs(reached - target).max() < 1e-9
        inside = np.all((all_q >= lower - 1e-9) & (all_q <= upper + 1e-9), axis=1)
        np.testing.assert_array_equal(within, inside)
