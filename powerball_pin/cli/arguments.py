"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from . import CliError

if TYPE_CHECKING:  # the model modules load when a command runs, not when the parser is built
    from ..model.robot_model import RobotModel

QUATERNION_NORM_TOLERANCE = 1e-6
MAX_POSITION_M = 1000.0
"""Largest target position accepted (m per coordinate): far beyond any arm, small enough that the
IK's squares stay finite (``--xyz 1e300 ...`` gave 8 all-zero "solutions")."""
PREVIOUS_MARGIN_RAD = 2 * math.pi
"""``--previous`` angles may lie at most one turn outside the joint limits."""


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", metavar="FILE", default=None,
        help="model file (YAML); default: the embedded nominal Powerball LWA 4P",
    )


def add_force_argument(parser: argparse.ArgumentParser) -> None:
    """``--force``: the one output-directory policy (:mod:`powerball_pin.atomic_output`)."""
    parser.add_argument(
        "--force",
        action="store_true",
        help="replace a non-empty output directory whole (default: refuse it); never one that "
        "holds an input",
    )


def model_from_args(args: argparse.Namespace) -> RobotModel:
    from ..model.model_file import load_model

    return load_model(args.model)


def finite_float(text: str) -> float:
    """argparse type: a finite float (rejects nan and inf with a clear message)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


DH_FLANGE = "dh_flange"
"""DH frame 6, the default ``--frame`` (the model's ``DH_FLANGE_FRAME``; a literal here so the
parser loads no model module)."""


def check_frame(frame: str) -> str:
    """``--frame``'s name, except ``flange``, refused with the new names.

    Before REP 199, ``--frame flange`` meant DH frame 6; ``flange`` is now REP 199's (x out of the
    flange), so a command line written for the old meaning would print other numbers without a
    word. It is refused in one line instead (exit 2), naming ``dh_flange``.
    """
    if frame == "flange":
        raise CliError(
            "--frame flange: 'flange' now means REP 199's flange (x out of the flange, tool0 = "
            f"flange * rpy(pi/2, 0, pi/2)); for DH frame 6, what --frame flange meant before, "
            f"pass --frame {DH_FLANGE}; for tool0 (z out of the flange) --frame tool0"
        )
    return frame


def add_pose_arguments(parser: argparse.ArgumentParser, what: str = "target pose") -> None:
    """``--matrix`` (16 numbers, row-major) or ``--xyz`` with ``--quat-wxyz W X Y Z`` (alias
    ``--quat``) or ``--quat-xyzw X Y Z W`` (the ROS / scipy order); ``--orthonormalize``."""
    pose = parser.add_mutually_exclusive_group(required=True)
    pose.add_argument(
        "--matrix",
        nargs=16,
        type=finite_float,
        metavar="T",
        help=f"{what} as a 4x4 homogeneous transform, 16 numbers row-major (translation in metres)",
    )
    pose.add_argument(
        "--xyz", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), help="position in metres"
    )
    quaternion = parser.add_mutually_exclusive_group()
    quaternion.add_argument(
        "--quat-wxyz",
        "--quat",
        dest="quat_wxyz",
        nargs=4,
        type=finite_float,
        metavar=("W", "X", "Y", "Z"),
        help="orientation as a unit quaternion in the order w x y z (scalar first), with --xyz",
    )
    quaternion.add_argument(
        "--quat-xyzw",
        dest="quat_xyzw",
        nargs=4,
        type=finite_float,
        metavar=("X", "Y", "Z", "W"),
        help="orientation as a unit quaternion in the order x y z w (scalar last: ROS "
        "geometry_msgs, scipy as_quat(), pin.Quaternion.coeffs()), with --xyz",
    )
    parser.add_argument(
        "--orthonormalize",
        action="store_true",
        help="replace the rotation of --matrix by the nearest rotation (for hand-typed, rounded "
             "matrices)",
    )


ORTHONORMALIZE_TOLERANCE = 0.01
"""``--orthonormalize`` repairs rounding, not a wrong matrix: singular values must be within this of
1."""


def pose_from_args(args: argparse.Namespace) -> np.ndarray:
    """The 4x4 pose of :func:`add_pose_arguments`; ValueError naming the problem."""
    given = [
        (values, order)
        for values, order in ((args.quat_wxyz, "wxyz"), (args.quat_xyzw, "xyzw"))
        if values is not None
    ]
    if args.matrix is not None:
        if given:
            raise CliError("--quat-wxyz / --quat-xyzw go with --xyz, not with --matrix")
        matrix = np.array(args.matrix, dtype=float).reshape(4, 4)
        if args.orthonormalize:
            u, singular, vt = np.linalg.svd(matrix[:3, :3])
            if np.linalg.det(u @ vt) < 0.0:
                raise CliError("--matrix: the 3x3 block is a reflection, not a rotation")
            if np.max(np.abs(singular - 1.0)) > ORTHONORMALIZE_TOLERANCE:
                raise CliError(
                    f"--orthonormalize: the 3x3 block is not a rounded rotation (singular values "
                    f"{', '.join(f'{s:.4g}' for s in singular)}; a rotation has 1, 1, 1, "
                    f"accepted within {ORTHONORMALIZE_TOLERANCE:g})"
                )
            matrix[:3, :3] = u @ vt
        return _within_reach(matrix, "--matrix")
    if not given:
        raise CliError("--xyz needs --quat-wxyz W X Y Z or --quat-xyzw X Y Z W")
    if args.orthonormalize:
        raise CliError("--orthonormalize goes with --matrix")
    values, order = given[0]
    norm = math.sqrt(sum(x * x for x in values))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise CliError(
            f"--quat-{order} must be a unit quaternion ({' '.join(order)}), its norm is {norm:.6g}"
        )
    from ..model.transforms import quaternion_to_wxyz, transform_from_xyz_quaternion

    return _within_reach(
        transform_from_xyz_quaternion(
            np.array(args.xyz), quaternion_to_wxyz(np.array(values) / norm, order)
        ),
        "--xyz",
    )


def _within_reach(matrix: np.ndarray, option: str) -> np.ndarray:
    """``matrix`` if its translation is within :data:`MAX_POSITION_M` per coordinate."""
    largest = float(np.max(np.abs(matrix[:3, 3])))
    if not largest <= MAX_POSITION_M:
        raise CliError(
            f"{option}: a coordinate of {largest:.6g} m is beyond the {MAX_POSITION_M:g} m "
            "accepted (metres, not millimetres?)"
        )
    return matrix


def check_previous(previous: Sequence[float] | None, model: RobotModel) -> None:
    """Refuse ``--previous`` angles more than a turn outside their joint's limits.

    Args:
        previous: q1..q6 in radians, or None.
        model: the robot (its joint limits).

    Raises:
        CliError: naming the joint, its angle and the accepted range, radians.
    """
    if previous is None:
        return
    lower, upper = model.joint_limits()
    for index, value in enumerate(previous):
        low, high = lower[index] - PREVIOUS_MARGIN_RAD, upper[index] + PREVIOUS_MARGIN_RAD
        if not low <= value <= high:
            raise CliError(
                f"--previous: joint {index + 1} is {value:.6g} rad, outside {low:.4f} .. "
                f"{high:.4f} rad (its limits and one turn more; angles in radians)"
            )


def strict_json(value):
    """``value`` with every non-finite float replaced by ``None``, so ``json.dumps`` writes standard
    JSON (``null``; Python's default would write ``Infinity`` / ``NaN``, which JSON parsers reject),
    and ``-0.0`` written as ``0.0`` (:func:`powerball_pin.number_format.plain_float`).
    """
    from ..number_format import plain_float  # here: the parser must not load it

    if isinstance(value, float):
        return plain_float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: strict_json(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(item) for item in value]
    if isinstance(value, np.ndarray):
        return strict_json(value.tolist())
    if isinstance(value, np.floating):
        return strict_json(float(value))
    return value
