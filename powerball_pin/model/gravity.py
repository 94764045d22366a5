"""Static gravity torques and the joint deflection they cause (NumPy, vectorised over N
configurations).

Gravity acts along -z of the WORLD frame, ``g_vec = (0, 0, -GRAVITY)``, so the model's
base transform matters (a wall-mounted arm loads different joints). Each link i has
mass ``m_i`` with centre of mass ``c_i`` (world), the payload sits on the flange. The
torque that holds the arm still (Pinocchio's ``computeGeneralizedGravity``: the ``g(q)``
of ``M(q) qdd + C(q, qd) qd + g(q) = tau``) is the gradient of the potential energy
``V = GRAVITY * sum_k m_k c_k,z``::

    g_j(q) = GRAVITY * sum_{k >= j} m_k [ z_{j-1} x (c_k - p_{j-1}) ]_z

where ``z_{j-1}``, ``p_{j-1}`` are the axis and a point of joint j (DH frame j-1). With
suffix sums ``M_j = sum_{k>=j} m_k`` and ``S_j = sum_{k>=j} m_k c_k`` this is one pass:
``g_j = GRAVITY * [z_{j-1} x (S_j - M_j p_{j-1})]_z``. Verified against Pinocchio in
tests/test_gravity.py (and :meth:`powerball_pin.model.kinematics.Kinematics.gravity_torques`
is the Pinocchio path itself).

Joint compliance (rad/Nm) turns this torque into a deflection: the effective angles are
``q_eff = q - C g(q)`` with ``C = diag(compliance)``, so a positive compliance lets the
arm sag under its own weight (the torque needed to hold it is not fully delivered). The
joint-angle harmonic errors (:mod:`.joint_harmonics`) join the same effective angles,
``q_eff = q + h(q) - C g(q)``, both functions of the commanded ``q``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .dh_kinematics import as_configurations, chain_columns, dh_transform
from .joint_harmonics import harmonic_error
from .robot_model import Inertial, RobotModel

GRAVITY = 9.81
"""Gravitational acceleration, m/s^2 (Pinocchio's default ``model.gravity`` magnitude)."""

LUMPED_LINEAR_DENSITY = 10.0
"""kg per metre of DH length in :func:`lumped_mass_inertials` (a rough figure for an
aluminium link with its drive; only the torque SHAPE matters, see there)."""


def _mass_distribution(model: RobotModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """(7,) masses and (7, 3) centres of mass: links 1..6 in DH frames 1..6, then the payload in
    frame 6."""
    masses = np.zeros(model.dof + 1)
    coms = np.zeros((model.dof + 1, 3))
    bodies = [joint.inertial for joint in model.joints] + [model.payload]
    for index, inertial in enumerate(bodies):
        if inertial is not None:
            masses[index] = inertial.mass
            coms[index] = inertial.com
    return masses, coms


def gravity_torques(
    model: RobotModel,
    q: ArrayLike,
    dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Generalized gravity ``g(q)``, Nm: the torque each joint must hold against gravity.

    Uses the model's link inertials (``None`` = massless) and payload. Equal to Pinocchio's
    ``computeGeneralizedGravity`` on the generated URDF.

    Args:
        model: the robot.
        q: (dof,) or (N, dof) joint angles, rad.
        dh_table: optional (dof, 4) table (theta_offset, d, a, alpha; rad, m) used instead of the
            model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        (dof,) for one configuration, (N, dof) for N, Nm.

    Raises:
        ModelError: a wrong shape or a non-finite angle.
    """
    q_array, single = as_configurations(q, model.dof)
    masses, coms = _mass_distribution(model)
    frames = chain_columns(model, q_array, dh_table, keep_frames=True, beta=beta)
    n = q_array.shape[0]
    torques = np.zeros((n, model.dof))
    if np.any(masses != 0.0):
        first_moment = np.zeros((3, n))  # S_j, (3, N)
        total_mass = 0.0  # M_j
        for j in range(model.dof, 0, -1):
            # bodies carried by joint j: link j (frame j) and, for j = 6, the payload (frame 6)
            carried = [(j - 1, frames[j])] + (
                [(model.dof, frames[model.dof])] if j == model.dof else []
            )
            for body, (x, y, z, p) in carried:
                if masses[body] != 0.0:
                    c = coms[body]
                    first_moment = first_moment + masses[body] * (
                        p + c[0] * x + c[1] * y + c[2] * z
                    )
                    total_mass += masses[body]
            _, _, axis, origin = frames[j - 1]
            lever = first_moment - total_mass * origin
            torques[:, j - 1] = GRAVITY * (axis[0] * lever[1] - axis[1] * lever[0])
    return torques[0] if single else torques


def deflected_configuration(
    model: RobotModel,
    q: ArrayLike,
    dh_table: ArrayLike | None = None,
    beta: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Effective joint angles of the arm as it stands, ``q_eff = q + h(q) - C g(q)``.

    ``C`` is the diagonal of the compliances, ``g(q)`` the gravity torques and
    ``h_j(q) = s_j sin(q_j) + c_j cos(q_j)`` the joint-angle harmonic errors
    (:mod:`.joint_harmonics`), all evaluated at the commanded ``q``.

    Args:
        model: the robot (compliances in rad/Nm, harmonics in rad; all zero gives ``q`` back).
        q: (dof,) or (N, dof) joint angles, rad.
        dh_table: optional (dof, 4) table (theta_offset, d, a, alpha; rad, m) used instead of the
            model's.
        beta: optional (dof,) Hayati betas (rad) used instead of the model's.

    Returns:
        ``q_eff``, rad, the shape of ``q``.

    Raises:
        ModelError: a wrong shape or a non-finite angle.
    """
    q_array = np.asarray(q, dtype=float)
    compliance = model.compliances()
    if not np.any(compliance):
        as_configurations(q_array, model.dof)  # same validation as the loaded path
        q_eff = q_array.copy()
    else:
        q_eff = q_array - compliance * gravity_torques(model, q_array, dh_table, beta)
    if model.has_harmonics:
        q_eff += harmonic_error(model.harmonics(), q_array)
    return q_eff


def lumped_mass_inertials(
    model: RobotModel, linear_density: float = LUMPED_LINEAR_DENSITY
) -> tuple[Inertial, ...]:
    """Lumped-mass estimate of the link inertials from the DH lengths alone.

    Link i is modelled as two thin uniform rods of ``linear_density`` kg/m: one along the
    joint axis over ``d_i`` and one along the common normal over ``a_i``, so
    ``m_i = linear_density (|d_i| + |a_i|)`` with the centre of mass at the length-weighted
    mean of the two rod midpoints, expressed in DH frame i. Links of zero length are
    massless (their mass is lumped into the neighbours by the rods' ends being at the joints).

    For calibration without inertial data: the torques then have roughly the right
    shape over the configurations but not the right size, so compliances estimated
    with them are EFFECTIVE values (compliance times the unknown mass scale), good for
    predicting the deflection, not physical stiffnesses.

    Args:
        model: the robot (its DH lengths, m).
        linear_density: mass per length of the rods, kg/m.

    Returns:
        One :class:`Inertial` per joint (kg; centre of mass in DH frame i, m).
    """
    inertials = []
    for joint in model.joints:
        length_d, length_a = abs(joint.d), abs(joint.a)
        length = length_d + length_a
        if length == 0.0:
            inertials.append(Inertial(0.0, (0.0, 0.0, 0.0)))
            continue
        c, s = np.cos(joint.theta_offset), np.sin(joint.theta_offset)
        # midpoints in frame i-1 turned by q_i (the frame that moves with link i)
        rod_d = np.array([0.0, 0.0, joint.d / 2.0])
        rod_a = np.array([joint.a * c / 2.0, joint.a * s / 2.0, joint.d])
        com_moving = (length_d * rod_d + length_a * rod_a) / length
        transform = dh_transform(joint.theta_offset, joint.d, joint.a, joint.alpha, joint.beta)
        com = transform[:3, :3].T @ (com_moving - transform[:3, 3])
        inertials.append(
            Inertial(float(linear_density * length), (float(com[0]), float(com[1]), float(com[2])))
        )
    return tuple(inertials)


def with_lumped_mass_inertials(
    model: RobotModel, linear_density: float = LUMPED_LINEAR_DENSITY
) -> RobotModel:
    """The model with :func:`lumped_mass_inertials` wherever a joint has no inertial (payload kept).

    Args:
        model: the robot.
        linear_density: mass per length of the rods, kg/m.

    Returns:
        The model with an inertial on every joint.
    """
    lumped = lumped_mass_inertials(model, linear_density)
    return model.with_inertials(
        tuple(
            joint.inertial if joint.inertial is not None else estimate
            for joint, estimate in zip(model.joints, lumped, strict=False)
        )
    )


__all__ = [
    "GRAVITY",
    "LUMPED_LINEAR_DENSITY",
    "deflected_configuration",
    "gravity_torques",
    "lumped_mass_inertials",
    "with_lumped_mass_inertials",
]
