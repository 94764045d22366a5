"""``powerball convert``: write the project's CSV logs from any supported recording, for inspection.

    powerball convert --tracker take.csv [--tracker-format motive] [--markers A,B,C] -o OUT
    powerball convert --joints run.bag [--joint-topic /joint_states] --tracker run.tsv -o OUT

Writes ``OUT/tracker.csv`` (metres, integer ns, the time base converted as
``powerball calibrate`` does it) and, with ``--joints``, ``OUT/joints.csv`` and
``OUT/dataset.json``, so ``powerball calibrate OUT`` reads the same data. Refuses a
non-empty OUT without ``--force``; each file is written to a temporary name and
renamed into place when complete.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from . import CliError
from .arguments import finite_float
from .recording_arguments import add_recording_arguments, read_recordings


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "convert", help="convert a tracker export (Motive, Vicon, Qualisys, C3D, point list, bag) to the project's CSV",
        description="Read a joint log and a tracker recording in any supported format and write the project's "
                    "joints.csv / tracker.csv (and dataset.json) for inspection or for powerball calibrate.")
    add_recording_arguments(parser)
    parser.add_argument("-o", "--output", metavar="DIR", required=True, help="output directory")
    parser.add_argument("--force", action="store_true", help="write into a non-empty output directory")
    parser.add_argument("--max-delay", type=finite_float, default=10.0, metavar="SECONDS",
                        help="a tracker whose absolute time is further than this from the joint log is shifted to "
                             "start with it (default 10, as powerball calibrate)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.set_defaults(func=run_convert)


def _inputs(args: argparse.Namespace) -> set[Path]:
    return {Path(p).resolve() for p in (args.joints, args.tracker) if p}


def run_convert(args: argparse.Namespace) -> int:
    from ..measurement.dataset import JOINTS_FILE, METADATA_FILE, TRACKER_FILE, Dataset, write_dataset
    from ..measurement.writers import write_tracker_log

    def say(message: str) -> None:
        if not args.quiet:
            print(f"convert: {message}", file=sys.stderr, flush=True)

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise CliError(f"{out}: exists and is not a directory")
    if out.is_dir() and any(out.iterdir()) and not args.force:
        raise CliError(f"{out}: directory is not empty (pass --force to write into it)")
    targets = {(out / name).resolve() for name in (JOINTS_FILE, TRACKER_FILE, METADATA_FILE)}
    clash = targets & _inputs(args)
    if clash:
        raise CliError(f"{sorted(clash)[0]}: an input would be overwritten; choose another --output")
    recordings = read_recordings(args, say, joints_required=False, max_delay_s=args.max_delay)
    staging = out.parent / f".{out.name}.convert-{os.getpid()}"
    staging.mkdir(parents=True, exist_ok=False)
    try:
        comment = f"converted by powerball convert from {args.tracker} ({recordings.source['tracker_format']})"
        if recordings.joints is not None:
            metadata = {"source": comment, "static_poses": recordings.static,
                        "tracker_format": recordings.source["tracker_format"],
                        "tracker_notes": recordings.source["tracker_notes"]}
            write_dataset(staging, Dataset(recordings.joints, recordings.tracker, metadata), comment=comment)
        else:
            write_tracker_log(staging / TRACKER_FILE, recordings.tracker, comment=comment)
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for file in sorted(staging.iterdir()):
            os.replace(file, out / file.name)
            written.append(file.name)
    finally:
        for file in staging.iterdir():
            file.unlink()
        staging.rmdir()
    print(f"wrote {', '.join(written)} to {out}")
    return 0
