"""An OPW arm's DH table in the thesis form with offsets, and its closed form (one kernel).

The OPW family (Brandstoetter, Angerer, Hofbaur 2014: spherical wrist, axes 2 and 3 parallel) in
the DH convention of thesis eq. 4.1 with the OPW offsets added::

    joint 1: (o1, d1, a1, -pi/2)      joint 4: (o4, d4, 0,  pi/2)
    joint 2: (o2, d2, a2,  pi  )      joint 5: (o5, 0,  0, -pi/2)
    joint 3: (o3, d3, a3, -pi/2)      joint 6: (o6, d6, a6, 0   )

a1 the shoulder offset, a3 the elbow offset, ``b = d2 - d3`` the lateral offset along axis 2, a6 a
flange offset; the Powerball is a1 = a3 = b = a6 = 0 (Table 4.1). :func:`opw_geometry` brings any
DH table of the family into this form by turning DH frames by pi about their x or z axis (a frame
``i`` turned about x: ``alpha_i + pi``, and joint ``i + 1`` counts the other way, ``(o, d, a,
alpha) -> (-o, -d, a, alpha - pi)``; about z: ``(o + pi, d, -a, -alpha)`` and ``o_{i+1} - pi``), so
joint j of the model is ``q_j = s_j q'_j`` of the thesis-form joint ``q'_j``, ``s_j = +-1``. The
closed form is then the thesis kernel (:func:`powerball_pin.ik.nominal_equations.pose_branches`)
with the elbow offset folded into the forearm (``d4' = hypot(a3, d4)``, ``o3' = o3 -
atan2(a3, d4)``: the wrist centre's distance from the elbow) and a1, b, a6 in its constants; on
the Powerball every sign is +1 and the kernel evaluates exactly the thesis form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .analytic import kernel_constants
from .geometry import NOMINAL_ALPHA, NominalGeometry
from .nominal_equations import constants_array, pose_branches

OPW_TOLERANCE = 1e-12
"""Largest deviation (m, rad) of a DH entry from the form for which the closed form is exact."""


@dataclass(frozen=True)
class OpwGeometry:
    """An OPW arm in the thesis form with offsets (see the module).

    Attributes:
        folded: the thesis-form geometry with the elbow offset folded into d4 and o3.
        a1: shoulder offset along x1, m.
        b: lateral offset along axis 2 (d2 - d3), m.
        a3: elbow offset, m.
        a6: flange offset along x6, m.
        elbow_angle: ``atan2(a3, d4)``, rad (the fold of o3).
        signs: (6,) +-1, model joint ``q_j = signs_j q'_j`` of the thesis-form joint.
    """

    folded: NominalGeometry
    a1: float
    b: float
    a3: float
    a6: float
    elbow_angle: float
    signs: tuple[float, ...]

    def constants(self, lower: NDArray[np.float64] | None = None,
                  upper: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """The kernel's constants array for the model's joint limits.

        Args:
            lower: (6,) the model's lower joint limits (rad), or None.
            upper: (6,) the model's upper joint limits (rad), or None.

        Returns:
            :func:`~powerball_pin.ik.nominal_equations.constants_array` of the thesis-form joints
            (a limit of a joint counted the other way is mirrored: ``[-upper, -lower]``).
        """
        signs = np.asarray(self.signs)
        if lower is not None and upper is not None:
            low, high = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
            lower, upper = np.where(signs > 0, low, -high), np.where(signs > 0, high, -low)
        return constants_array(kernel_constants(self.folded), lower, upper,
                               (self.a1, self.b, self.a6, self.elbow_angle))

    def branches(self, constants: NDArray[np.float64] | list[float], pose: NDArray[np.float64],
                 previous: NDArray[np.float64] | None = None, seeding: bool = False,
                 keep_twins: bool = False) -> tuple[int, NDArray[np.float64], NDArray[np.int64]]:
        """The eight branches of one flange pose in the base frame, in the model's joints
        (interpreted kernel).

        Args:
            constants: :meth:`constants` (an array, or its ``tolist()``: faster).
            pose: (4, 4) flange pose in the base frame, metres.
            previous: (6,) model joint angles (rad) fixing the free angles, or None.
            seeding: seeds for a refinement (:func:`pose_branches`).
            keep_twins: keep coinciding branches (:func:`pose_branches`).

        Returns:
            ``(status, q, flags)``: the kernel's status (REACHABLE, UNREACHABLE_POSE, BAD_POSE,
            BAD_PREVIOUS), (8, 6) joint angles (rad, in [-pi, pi], Table 4.3 branch order) and (8,)
            branch flags (bits of :mod:`powerball_pin.ik.analytic`).
        """
        signs = np.asarray(self.signs)
        values = constants.tolist() if isinstance(constants, np.ndarray) else constants
        q, flags = [0.0] * 48, [0] * 8
        reference = [0.0] * 6 if previous is None else (signs * np.asarray(previous)).tolist()
        status = pose_branches(values, np.asarray(pose, dtype=float).reshape(16).tolist(), 0,
                               reference, previous is not None, seeding, keep_twins, q, flags,
                               [0.0] * 44, 1, 0)
        return status, np.array(q).reshape(8, 6) * signs, np.array(flags, dtype=np.int64)


def _turn_x(rows: list[list[float]], signs: list[float], i: int) -> None:
    rows[i][3] += math.pi
    o, d, a, alpha = rows[i + 1]
    rows[i + 1] = [-o, -d, a, alpha - math.pi]
    signs[i + 1] = -signs[i + 1]


def _turn_z(rows: list[list[float]], i: int) -> None:
    o, d, a, alpha = rows[i]
    rows[i] = [o + math.pi, d, -a, -alpha]
    rows[i + 1][0] -= math.pi


def _same(angle: float, target: float) -> bool:
    return abs(math.remainder(angle - target, 2.0 * math.pi)) <= OPW_TOLERANCE


def opw_geometry(model: RobotModel) -> OpwGeometry | None:
    """The model's DH table in the thesis form with OPW offsets, if it is one of the family.

    Args:
        model: a 6-joint arm (plain DH rows: no extra parameters are read).

    Returns:
        Its :class:`OpwGeometry`, or None when the table is not of the family within
        :data:`OPW_TOLERANCE` (twists not multiples of pi/2 as required, a4, a5, d5 not 0, a2 <= 0
        or d4 <= 0 after the turns, or a turn of the flange frame needed).
    """
    if model.dof != 6:
        return None
    rows = [[float(x) for x in row] for row in model.dh_table()[:, :4]]
    signs = [1.0] * 6
    for i, target in enumerate(NOMINAL_ALPHA):
        alpha = rows[i][3]
        if _same(alpha, target):
            continue
        if i == 5:
            return None  # the flange frame would turn: not handled (the pose's tool)
        if target != 0.0 and _same(-alpha, target) and abs(target) != math.pi:
            _turn_z(rows, i)
        elif _same(alpha + math.pi, target):
            _turn_x(rows, signs, i)
        else:
            return None
    if rows[1][2] < 0.0:
        _turn_z(rows, 1)  # alpha2 = pi stays pi (mod 2 pi)
    (o1, d1, a1, _), (o2, d2, a2, _), (o3, d3, a3, _), (o4, d4, a4, _), (o5, d5, a5, _), (
        o6, d6, a6, _) = rows
    if max(abs(a4), abs(a5), abs(d5)) > OPW_TOLERANCE or a2 <= 0.0 or d4 <= 0.0:
        return None
    folded = NominalGeometry(d1=d1, a2=a2, d4=math.hypot(a3, d4), d6=d6, theta_offsets=tuple(
        math.remainder(x, 2.0 * math.pi) for x in (o1, o2, o3 - math.atan2(a3, d4), o4, o5, o6)))
    return OpwGeometry(folded, a1=a1, b=d2 - d3, a3=a3, a6=a6, elbow_angle=math.atan2(a3, d4),
                       signs=tuple(signs))
