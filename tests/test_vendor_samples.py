"""The sample vendor files under tests/data/vendor/ (docs/measurement.md's ``powerball convert``
examples) convert to the log they were written from (tests/vendor_samples.py), and convert's
message says what tracker.csv holds."""

from __future__ import annotations

import json

import numpy as np
import pytest
from vendor_samples import DIRECTORY, FILES, START_NS, sample_log

from powerball_pin.cli import main
from powerball_pin.measurement.readers.formats import read_tracker_file
from powerball_pin.measurement.readers.project_csv import read_joint_log

PREFIX = {"motive": "tool:", "vicon": "Robot:", "qualisys": "", "points": ""}


@pytest.mark.parametrize("fmt", sorted(FILES))
def test_each_sample_converts_to_the_log_it_was_written_from(fmt, tmp_path, capsys):
    truth = sample_log()
    out = tmp_path / fmt
    assert main(["convert", "--tracker", str(DIRECTORY / FILES[fmt]), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    assert "(detected from its header)" in printed.err
    back = read_tracker_file(out / "tracker.csv")[0].log
    assert back.marker_names == [PREFIX[fmt] + name for name in truth.marker_names]
    np.testing.assert_array_equal(np.isnan(back.positions), np.isnan(truth.positions))
    np.testing.assert_allclose(back.positions, truth.positions, atol=5e-7, equal_nan=True)
    seconds = (back.timestamps_ns - back.timestamps_ns[0]) * 1e-9
    expected = np.arange(len(truth)) * (1.0 if fmt == "points" else 0.01)  # pose index x 1 s
    np.testing.assert_allclose(seconds, expected, atol=1e-9)
    assert f"tracker.csv: {len(truth)} frames of {', '.join(back.marker_names)} (m), over " \
           f"{expected[-1]:.3f} s" in printed.out


def test_point_list_with_its_joint_log_takes_the_joint_timestamps_and_says_so(tmp_path, capsys):
    out = tmp_path / "paired"
    assert main(["convert", "--joints", str(DIRECTORY / "joints.csv"), "--tracker",
                 str(DIRECTORY / FILES["points"]), "-o", str(out)]) == 0
    printed = capsys.readouterr()
    back = read_tracker_file(out / "tracker.csv")[0].log
    joints = read_joint_log(out / "joints.csv")
    np.testing.assert_array_equal(back.timestamps_ns, joints.timestamps_ns)
    assert back.timestamps_ns[0] == START_NS
    assert "pose index x 1 s" not in printed.err + printed.out  # that is not what it wrote
    assert "time: the joint log's timestamps (pose k at joint row k)" in printed.out
    metadata = json.loads((out / "dataset.json").read_text())
    assert metadata["static_poses"] is True
    assert not any("pose index" in note for note in metadata["tracker_notes"])
