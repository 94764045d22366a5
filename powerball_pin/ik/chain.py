"""Product-of-exponentials description of a 6R DH chain, and its geometry class.

With the base frame fixed, joint ``i`` turns about the z axis of DH frame
``i-1``. At the zero configuration (``q = 0``, DH angles equal to the theta
offsets) this axis has the unit direction ``h_i`` and passes through the point
``c_i`` (the origin of frame ``i-1``), all in the base frame. The flange pose is
then (Paden-Kahan / IK-Geo form, ``R_i = rot(h_i, q_i)``, ``R_0i = R_1 ... R_i``)::

    R = R_06 R_6T
    p = p_01 + R_01 p_12 + R_02 p_23 + ... + R_06 p_6T

with ``p_01 = c_1``, ``p_i,i+1 = c_{i+1} - c_i``, ``p_6T`` the flange origin
minus ``c_6`` and ``R_6T`` the flange rotation, both at q = 0. The points may
slide along their axes; :func:`chain_of` moves them to the intersections where
axes meet, so a spherical wrist has ``p_45 = p_56 = 0``. The frames come from
:func:`powerball_pin.model.dh_kinematics.joint_frame_transforms`, so any extra
DH parameter that function honours is honoured here too.

Geometry classes (:func:`classify`), tested on these axes with a tolerance:

* ``"opw"``: spherical wrist (axes 4, 5, 6 meet in one point) and axes 2 and 3
  parallel, axis 1 not parallel to axis 2: the OPW family with any shoulder
  offset, elbow offset and signs (Powerball, ABB IRB 120, KUKA KR 6, ...).
* ``"three_parallel"``: axes 2, 3, 4 parallel, axis 1 not parallel to them,
  axes 5 and 6 meeting (the UR family).
* ``"general"``: any other 6R arm.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import IKError
from ..model.robot_model import RobotModel
from .subproblems import cross

CLASS_TOLERANCE = 1e-9
"""Axes count as parallel or meeting when they are within this (rad, m) of it: the closed form is
exact."""

CLASSES = ("opw", "three_parallel", "general")

CLASS_DESCRIPTIONS = {
    "opw": "spherical wrist with parallel axes 2 and 3 (OPW family)",
    "three_parallel": "parallel axes 2, 3 and 4, axes 5 and 6 meeting (UR family)",
    "general": "general 6R",
}


@dataclass(frozen=True)
class Chain:
    """The POE chain of a 6R arm in the base frame (see the module for the equations).

    Attributes:
        h: unit joint axis directions ``h_1 .. h_6`` (6, 3).
        p: offsets ``p_01 .. p_6T`` (7, 3), metres.
        rotation_tool: the flange rotation ``R_6T`` at q = 0 (3, 3).
    """

    h: NDArray[np.float64]
    p: NDArray[np.float64]
    rotation_tool: NDArray[np.float64]

    def forward(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Flange poses by the POE form, ``R = R_06 R_6T``, ``p = p_01 + sum_i R_0i p_i,i+1``.

        The check of the POE form against the DH forward kinematics.

        Args:
            q: joint angles (N, 6) or (6,), rad.

        Returns:
            Flange poses (N, 4, 4) in the base frame, metres.
        """
        q = np.atleast_2d(q)
        n = q.shape[0]
        rotation = np.broadcast_to(np.eye(3), (n, 3, 3))
        position = np.broadcast_to(self.p[0], (n, 3))
        for i in range(6):
            rotation = rotation @ rotations(self.h[i], q[:, i])
            position = position + rotation @ self.p[i + 1]
        pose = np.zeros((n, 4, 4))
        pose[:, :3, :3] = rotation @ self.rotation_tool
        pose[:, :3, 3] = position
        pose[:, 3, 3] = 1.0
        return pose


def rotations(axis: NDArray[np.float64], angle: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rodrigues' formula, ``R = I + sin(angle) K + (1 - cos(angle)) K^2`` with ``K = [axis]x``.

    Args:
        axis: unit rotation axis (3,).
        angle: rotation angles (N,), rad.

    Returns:
        Rotation matrices (N, 3, 3).
    """
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    angle = np.asarray(angle, dtype=float)[:, None, None]
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def _closest_points(c1, h1, c2, h2) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """Closest points of two lines (point, unit direction) and their distance (parallel lines: c1
    and its foot)."""
    w = c1 - c2
    b = float(h1 @ h2)
    denominator = 1.0 - b * b
    if denominator < 1e-18:
        foot = c2 + float(w @ h2) * h2
        return c1, foot, float(np.linalg.norm(c1 - foot))
    d, e = float(h1 @ w), float(h2 @ w)
    s = (b * e - d) / denominator
    t = (e - b * d) / denominator
    x1, x2 = c1 + s * h1, c2 + t * h2
    return x1, x2, float(np.linalg.norm(x1 - x2))


def _angle_between(h1, h2) -> float:
    """Angle (rad) between two lines' directions, 0 when parallel or antiparallel."""
    return float(np.arcsin(min(1.0, float(np.linalg.norm(cross(h1, h2))))))


@dataclass(frozen=True)
class Classification:
    """Geometry class of a chain and how far (m or rad) it is from being exactly of that class.

    ``deviation`` is 0 up to round-off for a model of the class; ``deviations`` names each
    condition's figure (e.g. ``{"axes 2-3 parallel": 0.0, "wrist axes 4-5 meet": 2e-3}``) for the
    nearest class.
    """

    geometry_class: str
    deviation: float
    deviations: dict[str, float]

    @property
    def exact(self) -> bool:
        """The chain is of the class up to :data:`CLASS_TOLERANCE` (the closed form is exact)."""
        return self.deviation <= CLASS_TOLERANCE

    def describe(self) -> str:
        """One line for people, e.g. ``"nearest ... (OPW family), 2.00e-03 m off (wrist axes 4-5
        meet)"`` (the unit of the worst condition: m for a distance, rad for an angle).

        Returns:
            The class's description, and for an inexact class the deviation and its worst
            condition.
        """
        text = CLASS_DESCRIPTIONS[self.geometry_class]
        if self.exact:
            return f"{text}, within {CLASS_TOLERANCE:g}"
        worst = max(self.deviations, key=self.deviations.__getitem__)
        unit = "rad" if "parallel" in worst else "m"  # an angle between axes, else a distance
        return f"nearest {text}, {self.deviation:.2e} {unit} off ({worst})"


def axes_at_zero(
    model: RobotModel,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The joint axes and the flange at the zero configuration, in the base frame.

    Axis ``i`` is the z axis of DH frame ``i-1``: its direction ``h_i`` and the frame's origin
    ``c_i`` (from :func:`powerball_pin.model.dh_kinematics.joint_frame_transforms`).

    Args:
        model: the arm (its base transform is ignored: the base frame is the world).

    Returns:
        Axis directions ``h`` (6, 3), points on them ``c`` (6, 3) in metres, and the flange pose
        (4, 4).
    """
    from ..model.dh_kinematics import joint_frame_transforms

    frames = joint_frame_transforms(model.with_base(np.eye(4)), np.zeros((1, model.dof)))[0]
    return frames[:-1, :3, 2].copy(), frames[:-1, :3, 3].copy(), frames[-1]


def opw_deviations(h, c) -> dict[str, float]:
    """Figures of the OPW conditions: wrist axes meeting in one point, axes 2 and 3 parallel.

    Args:
        h: joint axis directions (6, 3) (from :func:`axes_at_zero`).
        c: points on the axes (6, 3), metres.

    Returns:
        Each condition's name and how far the chain is from it: distances between axes (m), the
        spread of their closest points (m), the angle between axes 2 and 3 (rad); 0 when met.
    """
    _, _, d45 = _closest_points(c[3], h[3], c[4], h[4])
    _, _, d56 = _closest_points(c[4], h[4], c[5], h[5])
    w45, _, _ = _closest_points(c[3], h[3], c[4], h[4])
    w56, _, _ = _closest_points(c[4], h[4], c[5], h[5])
    return {"wrist axes 4-5 meet": d45, "wrist axes 5-6 meet": d56,
            "wrist axes meet in one point": float(np.linalg.norm(w45 - w56)),
            "axes 2-3 parallel": _angle_between(h[1], h[2])}


def three_parallel_deviations(h, c) -> dict[str, float]:
    """Figures of the UR-family conditions: axes 2, 3, 4 parallel, axes 5 and 6 meeting.

    Args:
        h: joint axis directions (6, 3) (from :func:`axes_at_zero`).
        c: points on the axes (6, 3), metres.

    Returns:
        Each condition's name and how far the chain is from it: angles between axes (rad), the
        distance between axes 5 and 6 (m); 0 when met.
    """
    _, _, d56 = _closest_points(c[4], h[4], c[5], h[5])
    return {
        "axes 2-3 parallel": _angle_between(h[1], h[2]),
        "axes 3-4 parallel": _angle_between(h[2], h[3]),
        "axes 5-6 meet": d56,
    }


def classify(model: RobotModel) -> Classification:
    """Geometry class of the model's chain: the exact class if any, else the nearest one.

    A class's deviation is the largest figure of its conditions (:func:`opw_deviations`,
    :func:`three_parallel_deviations`); an arm whose axes 1 and 2 are parallel is ``"general"``.

    Args:
        model: a 6-joint arm.

    Returns:
        The class with its deviation (m or rad, 0 up to round-off when exact; infinite for
        ``"general"``) and each condition's figure.

    Raises:
        IKError: the model does not have 6 joints.
    """
    if model.dof != 6:
        raise IKError(f"the IK needs a 6-joint arm, the model has {model.dof} joints")
    h, c, _ = axes_at_zero(model)
    candidates = []
    if _angle_between(h[0], h[1]) > 1e-3:  # axis 1 must cross axis 2's direction
        for name, figures in (
            ("opw", opw_deviations(h, c)),
            ("three_parallel", three_parallel_deviations(h, c)),
        ):
            candidates.append(Classification(name, max(figures.values()), figures))
    exact = [x for x in candidates if x.exact]
    if exact:
        return exact[0]
    if candidates:
        return min(candidates, key=lambda x: x.deviation)
    return Classification("general", float("inf"), {"axes 1-2 not parallel": 0.0})


def chain_of(model: RobotModel, geometry_class: str = "general") -> Chain:
    """The POE chain of the model (base frame), points moved to where the class's axes meet.

    For ``"opw"`` the points of joints 4, 5, 6 are the wrist centre (so p_45 = p_56 = 0); for
    ``"three_parallel"`` those of joints 5 and 6 are the meeting point of axes 5 and 6 (p_56 = 0).

    Args:
        model: the arm.
        geometry_class: ``"opw"``, ``"three_parallel"`` or ``"general"`` (points left at the DH
            frame origins).

    Returns:
        The chain: ``p_01 = c_1``, ``p_i,i+1 = c_{i+1} - c_i``, ``p_6T`` = flange origin minus
        ``c_6`` (metres), the flange rotation ``R_6T`` at q = 0.
    """
    h, c, flange = axes_at_zero(model)
    c = c.copy()
    if geometry_class == "opw":
        w45, _, _ = _closest_points(c[3], h[3], c[4], h[4])
        c[3] = c[4] = c[5] = w45
    elif geometry_class == "three_parallel":
        w56, _, _ = _closest_points(c[4], h[4], c[5], h[5])
        c[4] = c[5] = w56
    p = np.empty((7, 3))
    p[0] = c[0]
    p[1:6] = c[1:] - c[:-1]
    p[6] = flange[:3, 3] - c[5]
    return Chain(h, p, flange[:3, :3].copy())


def _snap_parallel(alpha: float) -> float:
    """The twist 0 or pi nearest ``alpha`` (consecutive axes parallel)."""
    return (
        0.0
        if abs(np.remainder(alpha + np.pi / 2, 2 * np.pi) - np.pi / 2) <= np.pi / 2
        else float(np.pi)
    )


def nearest_ideal_model(model: RobotModel, geometry_class: str) -> RobotModel:
    """The model with the DH values that break ``geometry_class`` set to the class's ideal values.

    OPW: twist alpha2 to 0 or pi (axes 2, 3 parallel), a4 = a5 = d5 = 0 (axes 4, 5, 6 meet in one
        point).
    UR family: alpha2 and alpha3 to 0 or pi (axes 2, 3, 4 parallel), a5 = 0 (axes 5 and 6 meet). Any
        other DH parameter beyond the four (e.g. a Hayati ``beta``) is set to 0. Used to seed the
        refinement of a calibrated model; the caller checks that the result classifies exactly.

    Args:
        model: the (calibrated) arm.
        geometry_class: ``"opw"`` or ``"three_parallel"``; any other value changes only the extra
            parameters.

    Returns:
        A new model; the input is not changed.
    """
    from dataclasses import fields, replace

    table = model.dh_table()
    if geometry_class == "opw":
        table[1, 3] = _snap_parallel(table[1, 3])
        table[3, 2] = table[4, 2] = table[4, 1] = 0.0
    elif geometry_class == "three_parallel":
        table[1, 3] = _snap_parallel(table[1, 3])
        table[2, 3] = _snap_parallel(table[2, 3])
        table[4, 2] = 0.0
    ideal = model.with_dh_table(table)
    extra = [f.name for f in fields(ideal.joints[0]) if f.name == "beta"]
    if extra:
        ideal = replace(ideal, joints=tuple(replace(joint, beta=0.0) for joint in ideal.joints))
    return ideal
