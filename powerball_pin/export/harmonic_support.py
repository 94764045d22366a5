"""Exports and the joint-angle harmonic errors: which formats hold them, and the approximation for
those that cannot.

A model's harmonic errors (``harmonic_sin``, ``harmonic_cos`` per joint: joint j's angle is off by
``s_j sin q_j + c_j cos q_j``, :mod:`powerball_pin.model.joint_harmonics`) are a function of the
joint angle inside the chain. The DH tables of this package (``dh_csv.py``, ``dh_json.py``) and
the model file hold them. URDF, MJCF (and so the ROS package) and OPW have fixed joint axes and
offsets only: nothing there can add a configuration-dependent angle. Those exports refuse such a
model (:class:`HarmonicsNotRepresentableError`), and :func:`without_harmonics` is the explicit
approximation (``powerball export --approximate``): the model with the harmonics set to 0 and a
statement of what that costs, the largest joint-angle error per joint and the flange error it
makes over random configurations (m, rad).
"""

from __future__ import annotations

import numpy as np

from ..errors import ExportError
from ..model.dh_kinematics import forward_kinematics_dh
from ..model.joint_harmonics import harmonic_error, harmonics_description
from ..model.robot_model import RobotModel

ERROR_CONFIGURATIONS = 500
"""Random configurations (seed 0, inside the limits) on which the flange error of dropping the
harmonics is measured."""


class HarmonicsNotRepresentableError(ExportError):
    """The model has joint-angle harmonic errors the export format cannot hold.

    Args:
        model: the model.
        format_name: the format, e.g. ``URDF``.
    """

    def __init__(self, model: RobotModel, format_name: str) -> None:
        super().__init__(
            f"model {model.name!r} has joint-angle harmonic errors "
            f"({harmonics_description(model.harmonics())}) that {format_name} cannot hold: "
            "export it without them with --approximate (Python: "
            "powerball_pin.export.harmonic_support.without_harmonics), which states the error, or "
            "use the model file or a DH table (dh), which hold them"
        )


def check_representable(model: RobotModel, format_name: str) -> None:
    """Refuse a model with harmonic errors for a format that cannot hold them.

    Args:
        model: the model to export.
        format_name: the format, for the message.

    Raises:
        HarmonicsNotRepresentableError: the model has a nonzero harmonic error.
    """
    if model.has_harmonics:
        raise HarmonicsNotRepresentableError(model, format_name)


def harmonic_flange_error(model: RobotModel) -> tuple[float, float]:
    """What dropping the harmonics costs at the flange: the largest position and rotation error
    between the chain at ``q + h(q)`` and at ``q`` over :data:`ERROR_CONFIGURATIONS` random
    configurations.

    Args:
        model: the model (its harmonics, rad).

    Returns:
        (position error m, rotation error rad).
    """
    q = model.random_configurations(ERROR_CONFIGURATIONS, np.random.default_rng(0))
    exact = forward_kinematics_dh(model, q + harmonic_error(model.harmonics(), q))
    rigid = forward_kinematics_dh(model, q)
    position = np.linalg.norm(exact[:, :3, 3] - rigid[:, :3, 3], axis=1)
    relative = np.einsum("nji,njk->nik", rigid[:, :3, :3], exact[:, :3, :3])
    cosine = np.clip((np.trace(relative, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return float(position.max()), float(np.arccos(cosine).max())


def without_harmonics(model: RobotModel) -> tuple[RobotModel, str | None]:
    """The approximation for formats without harmonic errors: the model with them set to 0.

    Args:
        model: the model.

    Returns:
        (the model without harmonics, the warning that states the error, or None when the model
        had none).
    """
    if not model.has_harmonics:
        return model, None
    position, rotation = harmonic_flange_error(model)
    warning = (
        f"joint-angle harmonic errors dropped ({harmonics_description(model.harmonics())}): the "
        f"exported flange is off by up to {position * 1e3:.3g} mm and {np.degrees(rotation):.3g} "
        f"deg (largest over {ERROR_CONFIGURATIONS} random configurations)"
    )
    return model.with_harmonics(np.zeros((model.dof, 2))), warning


__all__ = [
    "ERROR_CONFIGURATIONS",
    "HarmonicsNotRepresentableError",
    "check_representable",
    "harmonic_flange_error",
    "without_harmonics",
]
