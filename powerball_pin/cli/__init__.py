"""The ``powerball`` command: a thin layer over the Python API.

Each sub-command lives in its own module with a ``register(subparsers)``
function; errors a user can cause print one line and exit with status 2
(set ``POWERBALL_DEBUG=1`` for the traceback).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from ..errors import PowerballError

COMMAND_MODULES: tuple[str, ...] = (  # in the order `powerball --help` lists them
    "powerball_pin.cli.demo_command",
    "powerball_pin.cli.model_commands",
    "powerball_pin.cli.ik_command",
    "powerball_pin.cli.simulate_command",
    "powerball_pin.cli.calibrate_command",
    "powerball_pin.cli.convert_command",
    "powerball_pin.cli.view_command",
    "powerball_pin.cli.export_command",
    "powerball_pin.cli.import_command",
    "powerball_pin.cli.arm_command",
)


class CliError(PowerballError):
    """A user error: printed as one line, exit status 2."""


def _version() -> str:
    from .. import __version__

    return __version__


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="powerball",
        description="Kinematics, IK, calibration, views, export and CAN control of the Schunk "
                    "Powerball LWA 4P "
        "(and any 6R DH arm). Units: metres, radians, seconds.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from ..signals import interrupt_on_termination

    try:
        with interrupt_on_termination():  # SIGTERM / SIGHUP run every clean-up, like Ctrl-C
            result = args.func(args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handler below
    except BrokenPipeError:  # `powerball ik --json | head`: the reader has all it wants
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # no second error when Python flushes stdout at exit
        return 128 + 13  # as if killed by SIGPIPE, like other command-line tools
    except (
        KeyboardInterrupt
    ) as interrupt:  # Ctrl-C, or SIGTERM / SIGHUP inside signals.interrupt_on_termination
        print(f"powerball: {str(interrupt) or 'interrupted'}", file=sys.stderr)
        return int(getattr(interrupt, "exit_status", 130))
    except (
        PowerballError,
        OSError,
    ) as error:  # user errors; anything else is a bug and shows its traceback
        if os.environ.get("POWERBALL_DEBUG"):
            raise
        print(f"powerball {args.command}: error: {error}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
