"""Progress on stderr: a bar with the step and time left on a terminal, nothing in a pipe or with
--quiet."""

from __future__ import annotations

import io
import re
import sys
import time

import numpy as np
from test_can_rehearsal import fast_model

from powerball_pin.cli import main
from powerball_pin.cli.arm_command import _positions_line
from powerball_pin.cli.progress import LoggedProgress, Progress, bar_line, format_duration
from powerball_pin.measurement.recording import read_joint_log
from powerball_pin.model.model_file import save_model


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bar_is_drawn_only_on_a_terminal_and_cleared_at_the_end():
    terminal, pipe = Terminal(), io.StringIO()
    for stream, quiet in ((terminal, False), (pipe, False), (Terminal(), True)):
        with Progress("job", quiet, stream).timed(10.0, lambda t: f"step at {t:.1f}"):
            time.sleep(0.5)
    frames = terminal.getvalue().split("\r")
    assert sum("job: [" in f and "% " in f and "step at" in f and "left" in f for f in frames) >= 1
    assert terminal.getvalue().endswith("\r") and frames[-2].strip() == ""  # the bar line is wiped
    assert pipe.getvalue() == ""
    assert bar_line(0.5, "x", 5, 10).startswith("[" + "#" * 12 + "." * 12 + "]  50 %")
    assert [format_duration(s) for s in (4.2, 65, 600)] == ["4 s", "1:05", "10:00"]


def test_logged_progress_keeps_every_line_and_shows_one_in_place(tmp_path):
    terminal, pipe, quiet = Terminal(), io.StringIO(), Terminal()
    for stream, is_quiet in ((terminal, False), (pipe, False), (quiet, True)):
        say = LoggedProgress("calibrate", is_quiet, stream)
        for k in range(50):
            say(f"final fit: iteration {k}, RMS error {1.0 / (k + 1):.4f} mm")
        say.add(["summary line"])
        say.close()
        assert len(say.lines) == 51 and say.lines[0].endswith("iteration 0, RMS error 1.0000 mm")
    shown = terminal.getvalue()
    assert "\n" not in shown and shown.count("\r") == 52  # 50 redraws, the wipe's two
    assert shown.split("\r")[50].startswith("calibrate: final fit: iteration 49")
    assert shown.split("\r")[-2].strip() == "" and shown.endswith("\r")
    assert pipe.getvalue() == "" and quiet.getvalue() == ""
    written = say.write(tmp_path / "calibrate.log").read_text().splitlines()
    assert len(written) == 51 and re.match(r"\[ +\d+\.\d s\] final fit: iteration 0", written[0])


def test_stage_lines_go_to_stderr_unless_quiet():
    stream = io.StringIO()
    Progress("demo", stream=stream).stage("1/4 simulating")
    Progress("demo", quiet=True, stream=stream).stage("hidden")
    assert stream.getvalue() == "demo: 1/4 simulating\n"


def test_run_sequence_shows_the_step_and_time_left_and_reports_radians(
    tmp_path, monkeypatch, capsys
):
    model_file = tmp_path / "fast.yaml"
    save_model(fast_model(), model_file, "nominal Powerball, 180 deg/s velocity limits (test)")
    record = tmp_path / "joints.csv"
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    code = main(
        [
            "arm",
            "run-sequence",
            "--interface",
            "virtual",
            "--channel",
            f"progress-{time.monotonic_ns()}",
            "--model",
            str(model_file),
            "--record",
            str(record),
            "--feedback-limit",
            "0.5",
            "--amplitude-scale",
            "0.1",
            "--dwell",
            "0.1",
            "--velocity-scale",
            "1",
        ]
    )
    out = capsys.readouterr().out
    assert code == 0, out + terminal.getvalue()
    steps = re.findall(r"step (\d+)/(\d+): (move joint \d|rest)", terminal.getvalue())
    assert steps and len({s[0] for s in steps}) > 3  # the bar advanced through the sequence
    assert "left" in terminal.getvalue()
    line = next(line for line in out.splitlines() if line.startswith("final positions"))
    assert line.startswith("final positions (rad): ")
    final = np.array([float(v) for v in line.split(":")[1].split()])
    np.testing.assert_allclose(
        final, read_joint_log(record).q[-1], atol=2e-3
    )  # radians, not degrees


def test_degrees_only_on_request():
    q = np.array([0.1, -0.2, 0.3, 0.0, 1.0, -1.0])
    assert (
        _positions_line(q)
        == "final positions (rad): 0.10000 -0.20000 0.30000 0.00000 1.00000 -1.00000"
    )
    assert _positions_line(q, degrees=True).split(": ")[1].split()[4] == f"{np.degrees(1.0):.3f}"


def test_ctrl_c_prints_interrupted_not_an_empty_message(monkeypatch, capsys):
    from powerball_pin.cli import demo_command

    def interrupted(args):
        raise KeyboardInterrupt  # what Ctrl-C raises: no message

    monkeypatch.setattr(demo_command, "run_demo", interrupted)
    assert main(["demo", "-o", "unused"]) == 130
    assert capsys.readouterr().err == "powerball: interrupted\n"
