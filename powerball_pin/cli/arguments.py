"""Argument helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import math

from ..model import RobotModel
from ..model_file import load_model


def add_model_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--model", metavar="FILE", default=None,
        help="model file (YAML); default: the embedded nominal Powerball LWA 4P",
    )


def model_from_args(args: argparse.Namespace) -> RobotModel:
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
