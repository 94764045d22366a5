"""Kinematic calibration of a 6R DH arm from tracked marker positions (thesis chapter 6).

Pipeline (:func:`powerball_pin.calibration.pipeline.calibrate`): Circle Point
Analysis or a rigid Kabsch fit aligns the tracker (camera) frame to the robot
base; an identifiability analysis fixes the parameters the data cannot
determine; Levenberg-Marquardt / trust-region least squares with the analytic
Jacobian estimates DH values, the camera-to-world transform and the marker
offsets on the flange; covariance and a held-out split give the uncertainty.
"""

from .observations import MarkerObservations
from .parameters import CalibrationState, ParameterSpace

__all__ = ["CalibrationState", "MarkerObservations", "ParameterSpace"]
