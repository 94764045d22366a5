"""``powerball arm run-sequence`` and ``powerball arm status``: the arm over CANopen.

python-can and canopen are imported inside the command functions, so
``powerball --help`` works without a CAN bus. ``--interface virtual`` starts
the simulated arm (:mod:`powerball_pin.can.simulated_arm`) in this process on
the virtual channel, for a rehearsal without hardware.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys

import numpy as np

from . import CliError
from .arguments import add_model_argument, finite_float, model_from_args
from .progress import Progress

DEFAULT_NODE_IDS = "3,4,5,6,7,8"
MAX_DWELL_S = 600.0
MAX_AMPLITUDE_SCALE = 2.0
MIN_VELOCITY_SCALE = 0.01
"""Slowest ``--velocity-scale`` (1 % of the limits: the sequence takes at most about 100x its time;
1e-300 printed a 300-digit duration)."""


def _in_range(name: str, value: float, low: float, high: float, low_open: bool = False) -> None:
    """One line naming the flag when ``value`` is outside ``[low, high]`` (``(low, high]`` if
    ``low_open``)."""
    if value < low or value > high or (low_open and value == low):
        bracket = "(" if low_open else "["
        raise CliError(f"{name} must be in {bracket}{low:g}, {high:g}], got {value:g}")


def _node_ids(text: str) -> tuple[int, ...]:
    try:
        ids = tuple(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated node ids like 3,4,5,6,7,8, got {text!r}"
        ) from None
    return ids


def _add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--interface",
        default="socketcan",
        help="python-can interface: socketcan, virtual (the simulated arm), pcan, kvaser, ... "
        "(default: socketcan)",
    )
    parser.add_argument("--channel", default="can0", help="CAN channel (default: can0)")
    parser.add_argument(
        "--bitrate", type=int, default=500_000, help="bit/s, 10000..1000000 (default: 500000)"
    )
    parser.add_argument(
        "--node-ids",
        type=_node_ids,
        default=_node_ids(DEFAULT_NODE_IDS),
        help=f"CANopen node ids of joints 1..6 (default: {DEFAULT_NODE_IDS})",
    )
    parser.add_argument(
        "--sync-period",
        type=finite_float,
        default=0.01,
        metavar="S",
        help="SYNC / set-point period in seconds (default: 0.01)",
    )
    parser.add_argument(
        "--feedback-limit",
        type=finite_float,
        default=0.1,
        metavar="S",
        help="quick stop when any node's feedback is older than this, SYNC period..2 s "
        "(default: 0.1 s)",
    )
    parser.add_argument(
        "--sdo-timeout",
        type=finite_float,
        default=0.3,
        metavar="S",
        help="how long to wait for a drive's SDO answer (configuration, enabling, status), "
        "0.01..10 s (default: 0.3 s; more for a slow CAN adapter or a busy host)",
    )
    add_model_argument(parser)


def register(subparsers: argparse._SubParsersAction) -> None:
    arm = subparsers.add_parser(
        "arm", help="drive the arm over CANopen (CiA 402): run the calibration sequence, status"
    )
    commands = arm.add_subparsers(dest="arm_command", metavar="ARM_COMMAND")
    commands.required = True
    run = commands.add_parser(
        "run-sequence", help="run the calibration sequence open loop and record the joints"
    )
    _add_bus_arguments(run)
    run.add_argument(
        "--record",
        metavar="FILE",
        help="joint log to write (CSV: timestamp_ns, q1..q6 rad, dq1..dq6); "
        "written as FILE.partial and renamed when the run ends",
    )
    run.add_argument(
        "--sequence",
        metavar="FILE",
        help="run the static poses of this sequence file (sequence.json of powerball plan) "
        "instead of the joint-by-joint calibration sequence",
    )
    run.add_argument(
        "--velocity-scale",
        type=finite_float,
        default=None,
        help="peak speed of each move as a fraction of the velocity limit, "
        f"[{MIN_VELOCITY_SCALE:g}, 1] (default: 0.5, with --sequence the file's)",
    )
    run.add_argument(
        "--amplitude-scale",
        type=finite_float,
        default=1.0,
        help=f"scale of the default per-joint amplitudes, (0, {MAX_AMPLITUDE_SCALE:g}] (default: "
             "1)",
    )
    run.add_argument(
        "--dwell",
        type=finite_float,
        default=1.0,
        metavar="S",
        help=f"rest between moves, 0..{MAX_DWELL_S:g} s (default: 1 s)",
    )
    run.add_argument(
        "--recover-limits",
        action="store_true",
        help="if a joint is outside the model's limits, enable anyway and move it back inside at "
        "25%% of its velocity limit (default: refuse to enable, naming the joint)",
    )
    run.add_argument(
        "--degrees", action="store_true", help="print the final positions in degrees (default: rad)"
    )
    run.add_argument(
        "--quiet",
        action="store_true",
        help="no progress bar (it is drawn only when stderr is a terminal)",
    )
    run.set_defaults(func=run_sequence)
    status = commands.add_parser("status", help="list nodes, NMT and CiA 402 states and positions")
    _add_bus_arguments(status)
    status.add_argument(
        "--degrees", action="store_true", help="print the positions in degrees (default: rad)"
    )
    status.set_defaults(func=run_status)


def _config(args: argparse.Namespace):
    """The bus settings, checked (ranges, node ids) before anything touches the bus."""
    from ..can.arm import ArmConfig

    try:
        return ArmConfig(
            interface=args.interface,
            channel=args.channel,
            bitrate=args.bitrate,
            node_ids=args.node_ids,
            sync_period_s=args.sync_period,
            feedback_limit_s=args.feedback_limit,
            sdo_timeout_s=args.sdo_timeout,
        )
    except ValueError as error:  # ArmConfig validates its settings with ValueError
        raise CliError(f"bus settings: {error}") from error


@contextlib.contextmanager
def _bus_errors(args: argparse.Namespace):
    """python-can's errors (unknown interface, no such channel, bus-off) as one line naming the bus
    (exit 2), raised after the arm's clean-up."""
    import can

    try:
        yield
    except can.CanError as error:
        raise CliError(f"CAN bus {args.interface} {args.channel} failed: {error}") from error


def _simulation(args: argparse.Namespace):
    """The simulated arm for ``--interface virtual``, else a no-op context."""
    if args.interface != "virtual":
        return contextlib.nullcontext()
    from ..can.simulated_arm import SimulatedArm

    return SimulatedArm(channel=args.channel, node_ids=args.node_ids)


def _quiet_library_logging() -> None:
    if not logging.getLogger().handlers:
        logging.basicConfig(
            level=logging.WARNING, format="powerball arm: %(levelname)s: %(message)s"
        )
    logging.getLogger("canopen").setLevel(logging.CRITICAL)


def _positions_line(q: np.ndarray, degrees: bool = False) -> str:
    """Final joint positions in rad (like every other command), or deg with ``--degrees``."""
    if degrees:
        return "final positions (deg): " + " ".join(f"{value:.3f}" for value in np.degrees(q))
    return "final positions (rad): " + " ".join(f"{value:.5f}" for value in q)


def _step(trajectory):
    """``step k/N: move joint j`` (or ``rest``) at trajectory time t, for the progress bar."""
    segments = trajectory.segments

    def describe(t: float) -> str:
        k = next(
            (i for i, s in enumerate(segments) if t < s.start_time + s.duration), len(segments) - 1
        )
        segment = segments[k]
        if segment.kind != "move":
            what = "rest"
        else:
            what = "move all joints" if segment.joint is None else f"move joint {segment.joint + 1}"
        return f"step {k + 1}/{len(segments)}: {what}"

    return describe


def run_sequence(args: argparse.Namespace) -> int:
    from ..can.arm import Arm
    from ..can.recorder import check_writable
    from ..motion.sequences import DEFAULT_AMPLITUDES, calibration_sequence
    from ..signals import interrupt_on_termination

    _quiet_library_logging()
    if args.velocity_scale is not None:
        _in_range("--velocity-scale", args.velocity_scale, MIN_VELOCITY_SCALE, 1.0)
    _in_range("--amplitude-scale", args.amplitude_scale, 0.0, MAX_AMPLITUDE_SCALE, low_open=True)
    _in_range("--dwell", args.dwell, 0.0, MAX_DWELL_S)
    config = _config(args)
    if args.record is not None:
        check_writable(args.record)  # before any drive is enabled
    model = model_from_args(args)
    acceleration = float(np.min(model.velocity_limits())) / config.acceleration_time_s
    if args.sequence is not None:
        from ..motion.pose_sequence_file import load_static_pose_sequence, static_pose_trajectory

        trajectory = static_pose_trajectory(
            model, load_static_pose_sequence(args.sequence), args.velocity_scale)
    else:
        trajectory = calibration_sequence(
            model,
            amplitudes=DEFAULT_AMPLITUDES * args.amplitude_scale,
            dwell=args.dwell,
            velocity_scale=0.5 if args.velocity_scale is None else args.velocity_scale,
            acceleration_limit=acceleration,
        )
    print(
        f"{'static-pose' if args.sequence else 'calibration'} sequence for {model.name}: "
        f"{len(trajectory.segments)} segments, "
        f"{trajectory.duration:.1f} s, on {args.interface} {args.channel}"
    )
    with (
        interrupt_on_termination(),
        _bus_errors(args),
        _simulation(args),
        Arm(model, config) as arm,
    ):
        arm.enable(recover=args.recover_limits)
        with Progress("arm run-sequence", args.quiet).timed(trajectory.duration, _step(trajectory)):
            summary = arm.run_trajectory(trajectory, record=args.record)
        final = arm.positions()
    if summary is not None:
        print(f"recorded {summary}")
    print(_positions_line(final, args.degrees))
    return 0


def run_status(args: argparse.Namespace) -> int:
    from ..can.arm import Arm
    from ..signals import interrupt_on_termination

    _quiet_library_logging()
    config = _config(args)
    model = model_from_args(args)
    with (
        interrupt_on_termination(),
        _bus_errors(args),
        _simulation(args),
        Arm(model, config) as arm,
    ):
        for node in arm.status():
            print(node.line(args.degrees))
    sys.stdout.flush()
    return 0
