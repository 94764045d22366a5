"""Independent IK references for the tests and the benchmark: ik-geo and py-opw-kinematics.

Both are test-only dependencies (the ``test`` extra). Their conventions are checked by forward
kinematics
before use (:func:`check_conventions`): ik-geo takes the POE axes ``H`` (6, 3) and offsets ``P`` (7,
    3) and assumes the flange rotation at q = 0 is the identity, and its Python binding reads the
    rotation matrix transposed (row-major buffer read as column-major); py-opw-kinematics takes the
    OPW parameters, radians with ``degrees=False``, and its flange differs from ours by a fixed
    rotation ``flange_correction`` found by FK.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from powerball_pin.ik.chain import chain_of, classify
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.robot_model import RobotModel

# OPW parameters of the model files (a1, a2, b, c1, c2, c3, c4), offsets and flip_axes, found by FK
OPW_PARAMETERS = {
    "schunk_powerball_lwa4p": (dict(a1=0.0, a2=0.0, b=0.0, c1=0.205, c2=0.35, c3=0.305, c4=0.075),
                               (0.0,) * 6, (False, False, True, False, True, False)),
    "abb_irb120_type": (dict(a1=0.0, a2=-0.07, b=0.0, c1=0.29, c2=0.27, c3=0.302, c4=0.072),
                        (0.0, 0.0, -np.pi / 2, 0.0, 0.0, np.pi), (False,) * 6),
    "kuka_kr6_type": (dict(a1=0.025, a2=-0.035, b=0.0, c1=0.4, c2=0.455, c3=0.42, c4=0.08),
                      (0.0, 0.0, -np.pi / 2, 0.0, 0.0, 0.0), (False,) * 6),
}


def wrapped_difference(a, b):
    return np.abs(np.remainder(np.asarray(a) - np.asarray(b) + np.pi, 2 * np.pi) - np.pi)


class IKGeo:
    """ik-geo's solver for the model's class (``spherical_two_parallel``,
    ``three_parallel_two_intersecting`` or ``gen_six_dof``), on flange poses in the base frame."""

    FACTORIES: ClassVar[dict[str, str]] = {"opw": "spherical_two_parallel",
                                           "three_parallel": "three_parallel_two_intersecting",
                                           "general": "gen_six_dof"}

    def __init__(self, model: RobotModel) -> None:
        import ik_geo

        geometry_class = classify(model).geometry_class if classify(model).exact else "general"
        self.chain = chain_of(model, geometry_class)
        self.robot = getattr(ik_geo.Robot, self.FACTORIES[geometry_class])(self.chain.h.tolist(),
                                                                            self.chain.p.tolist())

    def forward(self, q) -> np.ndarray:
        rotation, position = self.robot.forward_kinematics(list(map(float, q)))
        pose = np.eye(4)
        pose[:3, :3] = (
            np.array(rotation).T @ self.chain.rotation_tool
        )  # the binding's transposed rotation
        pose[:3, 3] = position
        return pose

    def solve(self, pose: np.ndarray) -> np.ndarray:
        """(K, 6) exact (not least-squares) solutions."""
        rotation = pose[:3, :3] @ self.chain.rotation_tool.T
        solutions = self.robot.get_ik(rotation.T.tolist(), pose[:3, 3].tolist())
        return np.array([q for q, least_squares in solutions if not least_squares]).reshape(-1, 6)


class PyOPW:
    """py-opw-kinematics for an OPW model file of :data:`OPW_PARAMETERS` (radians)."""

    def __init__(self, model: RobotModel) -> None:
        import py_opw_kinematics as opw

        parameters, offsets, flips = OPW_PARAMETERS[model.name]
        self.robot = opw.Robot(
            opw.KinematicModel(**parameters, offsets=offsets, flip_axes=flips), degrees=False
        )
        self.transform = opw.RigidTransform
        q = np.zeros(6)
        self.flange_correction = np.linalg.inv(self.forward_raw(q)) @ forward_kinematics_dh(
            model, q
        )

    def forward_raw(self, q) -> np.ndarray:
        return self.robot.forward(np.asarray(q, dtype=float)).as_matrix()

    def forward(self, q) -> np.ndarray:
        return self.forward_raw(q) @ self.flange_correction

    def solve(self, pose: np.ndarray) -> np.ndarray:
        target = self.transform.from_matrix(pose @ np.linalg.inv(self.flange_correction))
        return np.array(self.robot.inverse(target)).reshape(-1, 6)


def check_conventions(peer, model: RobotModel, count: int = 20, seed: int = 0) -> None:
    """The peer's FK equals ours on random configurations (else its IK answers would mean nothing).
    """
    q = model.random_configurations(count, np.random.default_rng(seed))
    ours = forward_kinematics_dh(model.with_base(np.eye(4)), q)
    theirs = np.array([peer.forward(x) for x in q])
    assert np.abs(theirs - ours).max() < 1e-12


def same_solution_sets(ours: np.ndarray, theirs: np.ndarray, tolerance: float = 1e-6) -> bool:
    """Every solution of each set (K, 6) has one in the other within ``tolerance`` rad (modulo 2
    pi)."""
    if len(ours) == 0 or len(theirs) == 0:
        return len(ours) == len(theirs)
    difference = wrapped_difference(ours[:, None], theirs[None]).max(axis=2)
    return bool(
        (difference.min(axis=1) < tolerance).all() and (difference.min(axis=0) < tolerance).all()
    )
