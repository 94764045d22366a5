"""What ``powerball calibrate`` prints (issue 30): at most a dozen lines, whatever was estimated,
carrying the chosen model and why, held-out errors of chosen and geometric models, the
repeatability and where the outputs are; the full summary goes to the log file."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from synthetic_calibration import joint_by_joint_calibration

from powerball_pin.calibration.pipeline import CalibrationResult
from powerball_pin.calibration.summary import (
    TERMINAL_SUMMARY_LINES,
    summary_lines,
    terminal_summary_lines,
)
from powerball_pin.cli import main
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset


@pytest.fixture(scope="module")
def result():
    return joint_by_joint_calibration(3, 60)


def _numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"[-+]?\d+\.\d+", line)]


def test_dh_changes_are_the_free_values_in_mm_and_mrad(result):
    lines = terminal_summary_lines(result)
    lengths = next(line for line in lines if line.startswith("DH length changes (mm): "))
    angles = next(line for line in lines if line.startswith("DH angle changes (mrad): "))
    change = (result.state.dh_table - result.nominal.dh_table()).reshape(-1)
    printed = dict(cell.rsplit(" ", 1) for cell in
                   (lengths.split(": ", 1)[1] + ", " + angles.split(": ", 1)[1]).split(", "))
    free = [result.space.names[i] for i in np.flatnonzero(result.space.free[:24])]
    assert sorted(printed) == sorted(free)  # every free DH value once, no fixed one
    for name, text in printed.items():
        i = list(result.space.names).index(name)
        assert float(text) == pytest.approx(change[i] * 1e3, abs=6e-4)  # mm or mrad, 3 decimals
    assert ("d_" in lengths or "a_" in lengths) and "theta" not in lengths and "alpha" in angles


def test_held_out_line_compares_chosen_geometric_and_nominal(result):
    line = next(x for x in terminal_summary_lines(result) if x.startswith("held-out ("))
    assert f"({result.holdout_samples} samples, {result.holdout_after.count} points" in line
    geometric, geometric_max, chosen, chosen_max, nominal = _numbers(line)
    assert geometric == pytest.approx(result.holdout_geometric.rms * 1e3, abs=5e-4)
    assert geometric_max == pytest.approx(result.holdout_geometric.maximum * 1e3, abs=5e-4)
    assert chosen == pytest.approx(result.holdout_after.rms * 1e3, abs=5e-4)
    assert chosen_max == pytest.approx(result.holdout_after.maximum * 1e3, abs=5e-4)
    assert nominal == pytest.approx(result.holdout_before.rms * 1e3, abs=5e-4)


def test_every_term_and_warning_still_fits_in_a_dozen_lines(result):
    """The worst case: compliance on six joints, five betas, six harmonic pairs, five warnings."""
    class Crowded(CalibrationResult):
        compliance = property(lambda self: np.full(6, 1e-4))
        compliance_std = property(lambda self: np.full(6, 2e-6))
        beta = property(lambda self: np.full(6, 1e-3))
        beta_std = property(lambda self: np.r_[np.full(5, 1e-5), np.nan])
        harmonics = property(lambda self: np.full((6, 2), 5e-4))
        harmonics_std = property(lambda self: np.full((6, 2), 1e-5))

    fields = {f.name: getattr(result, f.name) for f in dataclasses.fields(result) if f.init}
    fields["warnings"] = [f"warning number {k}" for k in range(5)]
    crowded = Crowded(**fields)
    short, full = terminal_summary_lines(crowded), summary_lines(crowded)
    assert len(short) <= TERMINAL_SUMMARY_LINES < len(full)
    values = next(line for line in short if "compliance 0.0001 +- 2e-06 rad/Nm" in line)
    assert values.count("compliance") == 6 and values.count("beta_") == 5
    assert values.count("harmonic error") == 6
    assert short[-1] == ("warning: warning number 0 (and 4 more warnings in calibrate.log and "
                         "report.json)")
    assert all(f"warning: warning number {k}" in full for k in range(5))


def test_calibrate_prints_a_dozen_lines_and_logs_the_full_summary(tmp_path, capsys):
    data, out = tmp_path / "static", tmp_path / "out"
    simulate_dataset(SimulationSettings(seed=2, sequence="static-poses", pose_count=40)).write(data)
    assert main(["calibrate", str(data), "-o", str(out), "--no-plots"]) == 0
    captured = capsys.readouterr()
    printed = captured.out.splitlines()
    assert captured.err == ""  # not a terminal: no progress line
    assert len(printed) <= 12
    assert printed[-1].startswith("wrote model_calibrated.yaml") and f"to {out}" in printed[-1]
    assert "calibrate.log" in printed[-1]
    report = json.loads((out / "report.json").read_text())
    text = "\n".join(printed)
    held = report["held_out"]
    assert (f"geometric model RMS {held['geometric']['rms_m'] * 1e3:.3f} mm" in text
            and f"chosen model RMS {held['after']['rms_m'] * 1e3:.3f} mm" in text)
    terms = next(line for line in printed if line.startswith("terms estimated beyond"))
    assert "signed-rank test" in terms and "p = " in terms  # the choice, and why
    assert any(line.startswith("repeatability: ") for line in printed) or (
        report["repeatability"]["sigma_xyz_m"] is None)
    log = (out / "calibrate.log").read_text()
    assert "summary:\nsamples:" in log and "  joint 1 change: theta" in log  # with the +- values
