"""The one exception base class for errors a user can cause.

Every exception the package raises for bad input (a malformed model file, a
recording with a missing column, an unreachable IK target, an export the
target format cannot hold, a drive that refuses a command) subclasses
:class:`PowerballError`.  The ``powerball`` command catches exactly this class
(and :class:`OSError` for missing or unwritable files), prints one line and
exits with status 2; anything else is a bug and shows its traceback.

The layer classes below also subclass the built-in they replaced
(:class:`ValueError` or :class:`RuntimeError`), so existing ``except
ValueError`` code keeps working.  This module imports nothing and sits at the
bottom of the layer stack, so every subpackage may import it.
"""

from __future__ import annotations


class PowerballError(Exception):
    """Base class of every user error raised by powerball-pin (the CLI prints it as one line, exit
    status 2)."""


class ModelError(PowerballError, ValueError):
    """A robot model (DH table, fixed frame, model file) that is malformed or inconsistent."""


class MotionError(PowerballError, ValueError):
    """A trajectory, motion profile or measurement sequence that cannot be built as asked."""


class IKError(PowerballError, ValueError):
    """An inverse-kinematics request that is malformed or has no solution."""


class ExportError(PowerballError, ValueError):
    """A model that the chosen export format cannot represent, or bad export options."""


class MeasurementError(PowerballError, ValueError):
    """A recording, data set or synchronisation input that is malformed."""


class CalibrationError(PowerballError, ValueError):
    """Calibration input (observations, parameter selection, solver options) that cannot be used."""


class VisualizationError(PowerballError, ValueError):
    """A view request that cannot be served (missing files, bad options)."""


class PlanningError(PowerballError, ValueError):
    """A measurement-campaign plan that cannot be made as asked (terms, box, tracker, poses)."""


class CanError(PowerballError, RuntimeError):
    """A CAN bus or drive condition that stops a command (refused state change, timeout, safety
    stop)."""


class CanSettingError(PowerballError, ValueError):
    """A CAN setting or drive command value out of range (node id, SYNC period, angle, timeout)."""


class UnknownNameError(PowerballError, KeyError):
    """A frame, joint or parameter name the model does not have (the message lists the known names).
    """

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


__all__ = [
    "CalibrationError",
    "CanError",
    "CanSettingError",
    "ExportError",
    "IKError",
    "MeasurementError",
    "ModelError",
    "MotionError",
    "PlanningError",
    "PowerballError",
    "UnknownNameError",
    "VisualizationError",
]
