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
    "powerball_pin.cli.plan_command",
    "powerball_pin.cli.convert_command",
    "powerball_pin.cli.view_command",
    "powerball_pin.cli.serve_command",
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


MAX_ERROR_CHARS = 2000


def error_line(error: BaseException) -> str:
    """The error's text as one line: a control character (a newline in a marker name read from a
    file) is shown escaped (``\\n``), never as a line break; cut to :data:`MAX_ERROR_CHARS`.

    Args:
        error: the exception.

    Returns:
        The line.
    """
    text = "".join(
        char if char.isprintable() else repr(char)[1:-1] for char in str(error)[:MAX_ERROR_CHARS]
    )
    return text if len(str(error)) <= MAX_ERROR_CHARS else text + " ..."


OUTPUT_ARGUMENTS = frozenset({"output", "record", "html"})
"""Arguments that name what a command writes; every other argument naming an existing file or
directory is one of its inputs."""


def register_argument_inputs(args: argparse.Namespace) -> None:
    """Record each file or directory named on the command line (but not as an output) as an input
    of the running command (:func:`powerball_pin.input_files.register_input`), so no output of the
    command can replace it, even one it never opens (``export eds --model m.yaml -o m.yaml``).

    Args:
        args: the parsed arguments.
    """
    from ..input_files import register_input

    for name, value in vars(args).items():
        if name in OUTPUT_ARGUMENTS or callable(value):
            continue
        for item in value if isinstance(value, list) else [value]:
            if isinstance(item, str) and item and os.path.lexists(item):
                register_input(item)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    # the process is this one command (the console script, python -m): a command may then set
    # process-wide choices, such as interpreted kernels for one IK pose; called with an argument
    # list (from Python, a test), it must leave the process as it found it
    args.whole_process = argv is None
    from ..input_files import command_inputs
    from ..signals import interrupt_on_termination

    try:
        # SIGTERM / SIGHUP run every clean-up, like Ctrl-C; no output over a file the command read
        with interrupt_on_termination(), command_inputs():
            register_argument_inputs(args)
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
        print(f"powerball {args.command}: error: {error_line(error)}", file=sys.stderr)
        return 2
    return int(result or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
