"""The joint-angle harmonic errors as a candidate family of the calibration.

Per joint j the harmonic error ``h_j(q) = s_j sin(q_j) + c_j cos(q_j)`` (rad, the
once-per-revolution error of gear and encoder eccentricity;
:mod:`powerball_pin.model.joint_harmonics`) adds two parameters, ``harmonic_sin_j`` and
``harmonic_cos_j`` (:class:`~.parameters.ParameterSpace` with ``harmonics=True``).
What the option asks:

* ``none``: the family is not in the parameter space at all (unless the nominal model carries
  harmonics, which then stay fixed at its values);
* ``auto``: one candidate group per joint (its sin and cos), each kept only by the model
  selection (:mod:`.model_selection`, the same held-out test as beta and compliance): a joint
  either has an eccentricity error worth its two parameters or not;
* ``all`` or joint numbers: estimated without a test (on the joints the identifiability analysis
  leaves free).

A joint whose angle spans little of a revolution cannot separate its harmonic from its theta
offset; the identifiability analysis (:mod:`.identifiability`) fixes it then, as it fixes any
parameter the data do not determine.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..model.robot_model import RobotModel
from .parameters import ParameterSpace

HARMONIC_GROUP_PREFIX = "harmonics_"
"""Candidate groups of ``auto`` are named ``harmonics_<joint>`` (1-based)."""


def harmonics_in_space(choice: str | tuple[int, ...], nominal: RobotModel) -> bool:
    """Whether the parameter space carries the harmonic block.

    Args:
        choice: ``CalibrationOptions.harmonics`` (auto, none, all or 1-based joints).
        nominal: the nominal model (a model with harmonics keeps its block, fixed under ``none``).

    Returns:
        True unless the option is ``none`` and the nominal model has no harmonics.
    """
    return choice != "none" or nominal.has_harmonics


def harmonic_reasons(space: ParameterSpace, choice: str | tuple[int, ...]) -> dict[str, str]:
    """Reasons for the harmonic entries fixed before the identifiability analysis.

    Args:
        space: the parameter space.
        choice: auto, none, all or the 1-based joints to estimate.

    Returns:
        Parameter name -> reason (switched off, or not among the joints given).
    """
    part = space.harmonic_slice
    if part is None:
        return {}
    reasons = {}
    for index in range(part.start, part.stop):
        joint = (index - part.start) // 2 + 1
        if choice == "none":
            reasons[space.names[index]] = "harmonic errors switched off (--harmonics none)"
        elif not isinstance(choice, str) and joint not in choice:
            reasons[space.names[index]] = "not among the joints given to --harmonics"
    return reasons


def harmonic_groups(
    space: ParameterSpace, free: NDArray[np.bool_], choice: str | tuple[int, ...]
) -> dict[str, NDArray[np.intp]]:
    """The candidate groups of ``auto``: per joint, its free harmonic entries.

    Args:
        space: the parameter space.
        free: the free mask after the identifiability analysis.
        choice: auto, none, all or joints (groups only for ``auto``).

    Returns:
        ``harmonics_<joint>`` -> parameter indices, for the joints with a free entry.
    """
    part = space.harmonic_slice
    if part is None or choice != "auto":
        return {}
    groups = {}
    for j in range(6):
        indices = np.arange(part.start + 2 * j, part.start + 2 * j + 2)
        indices = indices[free[indices]]
        if indices.size:
            groups[f"{HARMONIC_GROUP_PREFIX}{j + 1}"] = indices
    return groups


__all__ = [
    "HARMONIC_GROUP_PREFIX",
    "harmonic_groups",
    "harmonic_reasons",
    "harmonics_in_space",
]
