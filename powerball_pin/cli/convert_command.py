"""``powerball convert``: write the project's CSV logs from any supported recording, for inspection.

    powerball convert --tracker take.csv [--tracker-format motive] [--markers A,B,C] -o OUT
    powerball convert --joints run.bag [--joint-topic /joint_states] --tracker run.tsv -o OUT

Writes ``OUT/tracker.csv`` (metres, integer ns, the time base converted as
``powerball calibrate`` does it) and, with ``--joints``, ``OUT/joints.csv`` and
``OUT/dataset.json``, so ``powerball calibrate OUT`` reads the same data. The one
output-directory policy (:mod:`powerball_pin.atomic_output`): a non-empty OUT is
refused without ``--force``, which replaces it whole; OUT appears complete or not at all.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..measurement.logs import TrackerLog

from .arguments import add_force_argument, finite_float
from .recording_arguments import add_recording_arguments, read_recordings


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "convert",
        help="convert a tracker export (Motive, Vicon, Qualisys, C3D, point list, bag) to the "
             "project's CSV",
        description="Read a joint log and a tracker recording in any supported format and write "
                    "the project's "
        "joints.csv / tracker.csv (and dataset.json) for inspection or for powerball calibrate.",
    )
    add_recording_arguments(parser)
    parser.add_argument("-o", "--output", metavar="DIR", required=True, help="output directory")
    add_force_argument(parser)
    parser.add_argument(
        "--max-delay",
        type=finite_float,
        default=10.0,
        metavar="SECONDS",
        help="a tracker whose absolute time is further than this from the joint log is shifted to "
        "start with it (default 10, as powerball calibrate)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(func=run_convert)


def run_convert(args: argparse.Namespace) -> int:
    from ..atomic_output import check_output_directory, output_directory
    from ..measurement.dataset import TRACKER_FILE, Dataset, write_dataset
    from ..measurement.writers import write_tracker_log

    def say(message: str) -> None:
        if not args.quiet:
            print(f"convert: {message}", file=sys.stderr, flush=True)

    out = Path(args.output)
    inputs = [args.joints, args.tracker]
    check_output_directory(
        out, args.force, inputs
    )  # the one output-directory policy, before reading
    recordings = read_recordings(args, say, joints_required=False, max_delay_s=args.max_delay)
    with output_directory(out, args.force, inputs) as staging:
        tracker_format = recordings.source["tracker_format"]
        comment = f"converted by powerball convert from {args.tracker} ({tracker_format})"
        if recordings.joints is not None:
            metadata = {
                "source": comment,
                "static_poses": recordings.static,
                "tracker_format": recordings.source["tracker_format"],
                "tracker_notes": recordings.source["tracker_notes"],
            }
            write_dataset(
                staging, Dataset(recordings.joints, recordings.tracker, metadata), comment=comment
            )
        else:
            write_tracker_log(staging / TRACKER_FILE, recordings.tracker, comment=comment)
        written = sorted(file.name for file in staging.iterdir())
    print(f"wrote {', '.join(written)} to {out}")
    print(tracker_description(recordings.tracker, recordings.static, recordings.joints is not None,
                              recordings.source["tracker_format"]))
    return 0


def tracker_description(tracker: TrackerLog, static: bool, with_joints: bool,
                        tracker_format: str = "") -> str:
    """What ``tracker.csv`` holds, read from the log written: frames, markers and time base.

    Args:
        tracker: the tracker log as written.
        static: the poses were paired with the joint log row by row.
        with_joints: a joint log was converted with it (its clock).
        tracker_format: the export's format (``points``: pose index x 1 s alone).

    Returns:
        ``tracker.csv: 60 frames of marker_1, marker_2 (m); time: ...``.
    """
    seconds = (tracker.timestamps_ns - tracker.timestamps_ns[0]) * 1e-9
    if static:
        clock = "the joint log's timestamps (pose k at joint row k)"
    elif with_joints:
        clock = "on the joint log's clock (the tracker's time base converted)"
    elif tracker_format == "points":
        clock = "pose index x 1 s (no joint log to pair the poses with)"
    else:
        clock = "the export's own time base"
    span = f"{seconds[-1]:.3f} s" if len(seconds) else "0 s"
    return (f"tracker.csv: {len(tracker)} frames of {', '.join(tracker.marker_names)} (m), "
            f"over {span}; time: {clock}")
