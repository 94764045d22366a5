"""Joint-angle harmonic errors: the once-per-revolution error of gear and encoder eccentricity.

An eccentric gear or encoder disc makes the angle a joint really turns differ from the angle its
encoder reads by a sinusoid of one period per revolution. Per joint j, with the commanded
(encoder) angle ``q_j``::

    h_j(q) = s_j sin(q_j) + c_j cos(q_j)          (rad; s_j, c_j in rad)

is added to the joint angle before the DH chain, together with the compliance under gravity
(:mod:`.gravity`), so the arm stands at the effective angles::

    q_eff = q + h(q) - C g(q)

The harmonic is a function of the commanded angle ``q``, not of ``q - C g(q)``: the encoder
reads ``q``, and the torque ``g(q)`` is evaluated at ``q`` as well, so every term of ``q_eff`` is
a function of the reading alone (the difference, ``|s| C |g|``, is below 1e-7 rad for errors of a
few mrad and compliances of 1e-4 rad/Nm). Its derivative is diagonal,
``dh_j/dq_j = s_j cos(q_j) - c_j sin(q_j)``. The amplitude of joint j's error is
``sqrt(s_j^2 + c_j^2)``; its phase ``atan2(c_j, s_j)``
(``h_j = A_j sin(q_j + phi_j)``).

The model file keys are ``harmonic_sin`` and ``harmonic_cos`` per joint (rad, or a string with
``deg``, ``mrad``, ``arcsec``; default 0): docs/model.md.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

HARMONIC_KEYS: tuple[str, str] = ("harmonic_sin", "harmonic_cos")
"""Model-file keys (and DH-table columns) of ``s_j`` and ``c_j``, rad."""


def harmonic_error(harmonics: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """The joint-angle errors ``h_j(q) = s_j sin(q_j) + c_j cos(q_j)``.

    Args:
        harmonics: (dof, 2) of (s_j, c_j), rad.
        q: (dof,) or (N, dof) commanded joint angles, rad.

    Returns:
        The errors, rad, the shape of ``q``.
    """
    table = np.asarray(harmonics, dtype=float)
    q = np.asarray(q, dtype=float)
    return table[:, 0] * np.sin(q) + table[:, 1] * np.cos(q)


def harmonic_error_derivative(harmonics: ArrayLike, q: ArrayLike) -> NDArray[np.float64]:
    """The diagonal of ``dh/dq``: ``s_j cos(q_j) - c_j sin(q_j)``.

    Args:
        harmonics: (dof, 2) of (s_j, c_j), rad.
        q: (dof,) or (N, dof) commanded joint angles, rad.

    Returns:
        The derivatives (rad/rad), the shape of ``q``.
    """
    table = np.asarray(harmonics, dtype=float)
    q = np.asarray(q, dtype=float)
    return table[:, 0] * np.cos(q) - table[:, 1] * np.sin(q)


def harmonic_amplitudes(harmonics: ArrayLike) -> NDArray[np.float64]:
    """The largest joint-angle error each joint's harmonic makes, ``sqrt(s_j^2 + c_j^2)``.

    Args:
        harmonics: (dof, 2) of (s_j, c_j), rad.

    Returns:
        (dof,) rad.
    """
    table = np.asarray(harmonics, dtype=float)
    return np.hypot(table[:, 0], table[:, 1])


def harmonics_description(harmonics: ArrayLike) -> str:
    """One phrase naming the joints with a harmonic error and its amplitude (for the messages of
    exports that cannot hold it).

    Args:
        harmonics: (dof, 2) of (s_j, c_j), rad.

    Returns:
        e.g. ``"joint 4 up to 0.5 mrad (0.0286 deg)"``; empty without harmonics.
    """
    amplitudes = harmonic_amplitudes(harmonics)
    return ", ".join(
        f"joint {j + 1} up to {value * 1e3:.3g} mrad ({np.degrees(value):.3g} deg)"
        for j, value in enumerate(amplitudes)
        if value > 0.0
    )


__all__ = [
    "HARMONIC_KEYS",
    "harmonic_amplitudes",
    "harmonic_error",
    "harmonic_error_derivative",
    "harmonics_description",
]
