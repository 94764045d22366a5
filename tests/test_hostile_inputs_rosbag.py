"""Issue 25: ROS bags go through the same input checks as every other reader.

``rosbags`` opens a bag's files by name, so before it does, every file of the bag must be a regular
file and all of them together within the byte budget (``input_files.check_input_tree``): a FIFO
would make the reader wait for a writer for ever, ``/dev/zero`` would never end, and an oversized
bag is refused before a byte of it is parsed. Each refusal is one line naming the file.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import numpy as np
import pytest

from powerball_pin.cli import main
from powerball_pin.input_files import InputFileError, check_input_tree
from powerball_pin.measurement.logs import RecordingError
from powerball_pin.measurement.readers import rosbag

pytest.importorskip("rosbags")


def _bag(tmp_path: Path, version: int) -> Path:
    from test_recording import _joint_log, _tracker_log, _write_bag

    rng = np.random.default_rng(7)
    bag = tmp_path / ("run.bag" if version == 1 else "run_ros2")
    _write_bag(bag, version, _joint_log(rng, count=10),
               _tracker_log(rng, count=10, quaternions=True), ["/tracker/m1"])
    return bag


def _read_in_a_thread(path: Path) -> BaseException | None:
    """Read the bag's joint log from a thread; a reader that hangs (on a FIFO) fails the test
    instead of hanging the suite (the join only bounds a broken build)."""
    outcome: list[BaseException | None] = []

    def read() -> None:
        try:
            rosbag.read_rosbag_joint_log(path)
            outcome.append(None)
        except BaseException as error:  # handed to the test
            outcome.append(error)

    thread = threading.Thread(target=read, daemon=True)
    thread.start()
    thread.join(timeout=60.0)
    assert outcome, f"reading {path} hangs"
    return outcome[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_named_like_a_bag_is_refused_with_one_line(tmp_path):
    fifo = tmp_path / "live.bag"
    os.mkfifo(fifo)
    error = _read_in_a_thread(fifo)
    assert isinstance(error, RecordingError), error
    assert str(error) == f"{fifo}: is a FIFO (named pipe); only regular files are read"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
def test_a_device_is_refused_before_rosbags_reads_it(tmp_path):
    link = tmp_path / "zero.bag"
    link.symlink_to("/dev/zero")
    error = _read_in_a_thread(link)
    assert isinstance(error, RecordingError) and "is a character device" in str(error), error
    assert "\n" not in str(error)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_inside_a_ros2_bag_directory_is_refused_naming_it(tmp_path):
    bag = _bag(tmp_path, 2)
    assert rosbag.read_rosbag_joint_log(bag).q.shape == (10, 6)  # the bag itself reads
    os.mkfifo(bag / "extra.db3")
    error = _read_in_a_thread(bag)
    assert isinstance(error, RecordingError), error
    assert str(error) == f"{bag / 'extra.db3'}: is a FIFO (named pipe); only regular files are read"


@pytest.mark.parametrize("version", [1, 2])
def test_a_bag_over_the_byte_budget_is_refused_before_it_is_parsed(version, tmp_path,
                                                                   monkeypatch):
    bag = _bag(tmp_path, version)
    size = check_input_tree(bag, 2**40)
    files = [bag] if bag.is_file() else [p for p in bag.rglob("*") if p.is_file()]
    assert size == sum(p.stat().st_size for p in files) > 0  # the budget counts every file
    monkeypatch.setattr(rosbag, "BAG_BYTES", size)  # exactly at the budget: read
    assert len(rosbag.read_rosbag_joint_log(bag)) == 10
    monkeypatch.setattr(rosbag, "BAG_BYTES", size - 1)
    parsed = []
    import rosbags.highlevel

    monkeypatch.setattr(rosbags.highlevel, "AnyReader",
                        lambda *args, **kwargs: parsed.append(args) or pytest.fail("parsed"))
    with pytest.raises(RecordingError) as refused:
        rosbag.read_rosbag_joint_log(bag)
    assert str(refused.value) == (f"{bag}: is {size:,} bytes, larger than the {size - 1:,} bytes "
                                  "accepted for this kind of file; nothing was read")
    assert not parsed


def test_the_cli_refuses_a_fifo_in_a_bag_directory_with_one_line_and_status_2(tmp_path, capsys):
    if not hasattr(os, "mkfifo"):
        pytest.skip("needs FIFOs")
    bag = _bag(tmp_path, 2)
    os.mkfifo(bag / "stray")
    code = main(["convert", "--joints", str(bag), "--tracker", str(bag), "-o",
                 str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "stray: is a FIFO" in err, err
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_the_tree_check_refuses_links_to_directories_and_names_missing_entries(tmp_path):
    bag = tmp_path / "bag"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("x")
    (bag / "loop").symlink_to(bag)  # would walk for ever
    with pytest.raises(InputFileError, match="loop: is a link to a directory"):
        check_input_tree(bag, 2**40)
    (bag / "loop").unlink()
    (bag / "gone.db3").symlink_to(tmp_path / "nowhere")
    with pytest.raises(InputFileError, match=r"gone.db3: cannot be read \(No such file"):
        check_input_tree(bag, 2**40)
