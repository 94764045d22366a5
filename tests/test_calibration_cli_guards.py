"""``powerball calibrate`` refuses what it cannot trust: delays outside the search, implausible
results."""

import json

import pytest
import yaml

from powerball_pin.cli import main
from powerball_pin.measurement.dataset import read_truth
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.measurement.synchronisation import estimate_delay
from powerball_pin.model.model_file import default_model, model_to_yaml


@pytest.fixture(scope="module")
def late_dataset(tmp_path_factory):
    """A joint-by-joint run whose joint stream lags by 7 s (beyond the old +-5 s search)."""
    path = tmp_path_factory.mktemp("late") / "data"
    simulation = simulate_dataset(SimulationSettings(seed=3, delay_s=7.0))
    simulation.write(path)
    return simulation, path


def test_delay_beyond_the_search_range_is_flagged(late_dataset):
    simulation, _ = late_dataset
    found = estimate_delay(simulation.joints, simulation.tracker, max_delay_s=10.0)
    assert found.reliable and abs(found.delay_s - 7.0) < 1 / 120
    short = estimate_delay(simulation.joints, simulation.tracker, max_delay_s=5.0)
    assert not short.reliable
    assert any("do not fit the model" in warning for warning in short.warnings)


def test_calibrate_refuses_an_unreliable_delay(late_dataset, tmp_path, capsys):
    _, path = late_dataset
    assert (
        main(["calibrate", str(path), "-o", str(tmp_path / "out"), "--max-delay", "5", "--quiet"])
        == 2
    )
    assert "is not reliable" in capsys.readouterr().err
    assert not (tmp_path / "out" / "model_calibrated.yaml").exists()


def test_calibrate_refuses_implausible_changes_unless_accepted(tmp_path, capsys):
    """A nominal model 10 cm off in a2 (wrong model file): the fit moves a2 by 10 cm, which is
    refused."""
    data = tmp_path / "data"
    simulate_dataset(SimulationSettings(seed=5, sequence="static-poses", pose_count=80)).write(data)
    wrong = default_model()
    table = wrong.dh_table()
    table[1, 2] += 0.10
    model_file = tmp_path / "wrong.yaml"
    model_file.write_text(model_to_yaml(wrong.with_dh_table(table)))
    argv = [
        "calibrate",
        str(data),
        "-o",
        str(tmp_path / "out"),
        "--model",
        str(model_file),
        "--no-plots",
        "--quiet",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "calibration refused" in err and "a_2 moved" in err
    assert (
        not (tmp_path / "out").exists() or not (tmp_path / "out" / "model_calibrated.yaml").exists()
    )
    assert main([*argv, "--accept-large-changes"]) == 0
    truth = read_truth(data)
    calibrated = yaml.safe_load((tmp_path / "out" / "model_calibrated.yaml").read_text())
    assert abs(calibrated["joints"][1]["a"] - truth.dh_table[1, 2]) < 1e-3


def test_no_holdout_gives_strict_json(tmp_path, capsys):
    data = tmp_path / "data"
    simulate_dataset(SimulationSettings(seed=6, sequence="static-poses", pose_count=60)).write(data)
    assert (
        main(
            [
                "calibrate",
                str(data),
                "-o",
                str(tmp_path / "out"),
                "--holdout",
                "0",
                "--no-plots",
                "--quiet",
            ]
        )
        == 0
    )
    assert "no held-out samples" in capsys.readouterr().out
    report = json.loads((tmp_path / "out" / "report.json").read_text(),
                        parse_constant=lambda name: pytest.fail(f"report.json contains {name}"))
    assert report["held_out"]["after"]["rms_m"] is None


def test_static_logs_given_as_files_need_no_delay_option(tmp_path, capsys):
    data = tmp_path / "data"
    simulate_dataset(SimulationSettings(seed=7, sequence="static-poses", pose_count=60)).write(data)
    assert (
        main(
            [
                "calibrate",
                "--joints",
                str(data / "joints.csv"),
                "--tracker",
                str(data / "tracker.csv"),
                "-o",
                str(tmp_path / "out"),
                "--no-plots",
            ]
        )
        == 0
    )
    # stderr is not a terminal here: the step lines are in the log, not on stderr
    assert capsys.readouterr().err == ""
    assert "static poses" in (tmp_path / "out" / "calibrate.log").read_text()
    assert json.loads((tmp_path / "out" / "report.json").read_text())["delay_s"] == 0.0
