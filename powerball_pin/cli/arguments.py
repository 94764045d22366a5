"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

import numpy as np

from . import CliError

if TYPE_CHECKING:  # the model modules load when a command runs, not when the parser is built
    from ..model.robot_model import RobotModel

QUATERNION_NORM_TOLERANCE = 1e-6


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", metavar="FILE", default=None,
        help="model file (YAML); default: the embedded nominal Powerball LWA 4P",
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


def add_pose_arguments(parser: argparse.ArgumentParser, what: str = "target pose") -> None:
    """``--matrix`` (16 numbers, row-major) or ``--xyz`` with ``--quat W X Y Z``; ``--orthonormalize``."""
    pose = parser.add_mutually_exclusive_group(required=True)
    pose.add_argument("--matrix", nargs=16, type=finite_float, metavar="T",
                      help=f"{what} as a 4x4 homogeneous transform, 16 numbers row-major (translation in metres)")
    pose.add_argument("--xyz", nargs=3, type=finite_float, metavar=("X", "Y", "Z"), help="position in metres")
    parser.add_argument("--quat", nargs=4, type=finite_float, metavar=("W", "X", "Y", "Z"),
                        help="orientation as a unit quaternion (w, x, y, z), with --xyz")
    parser.add_argument("--orthonormalize", action="store_true",
                        help="replace the rotation of --matrix by the nearest rotation (for hand-typed, rounded matrices)")


def pose_from_args(args: argparse.Namespace) -> np.ndarray:
    """The 4x4 pose of :func:`add_pose_arguments`; ValueError naming the problem."""
    if args.matrix is not None:
        if args.quat is not None:
            raise CliError("--quat goes with --xyz, not with --matrix")
        matrix = np.array(args.matrix, dtype=float).reshape(4, 4)
        if args.orthonormalize:
            u, _, vt = np.linalg.svd(matrix[:3, :3])
            if np.linalg.det(u @ vt) < 0.0:
                raise CliError("--matrix: the 3x3 block is a reflection, not a rotation")
            matrix[:3, :3] = u @ vt
        return matrix
    if args.quat is None:
        raise CliError("--xyz needs --quat W X Y Z")
    if args.orthonormalize:
        raise CliError("--orthonormalize goes with --matrix")
    norm = math.sqrt(sum(x * x for x in args.quat))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise CliError(f"--quat must be a unit quaternion (w, x, y, z), its norm is {norm:.6g}")
    from ..model.transforms import transform_from_xyz_quaternion

    return transform_from_xyz_quaternion(np.array(args.xyz), np.array(args.quat) / norm)
