"""Plots drawn by worker processes beside the other outputs (issue 26): the same files as drawn
in process, errors of a worker raised in the caller, no duplicated output."""

from __future__ import annotations

import subprocess
import sys

import pytest
from synthetic_calibration import joint_by_joint_calibration

from powerball_pin.calibration.plot_jobs import PlotWorkers, start_plots
from powerball_pin.calibration.plot_names import FIT_PLOTS, SERIES_PLOTS, plot_names
from powerball_pin.calibration.plots import write_plots
from powerball_pin.errors import CalibrationError
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset


@pytest.fixture(scope="module")
def result():
    return joint_by_joint_calibration(5, 40)


def test_workers_write_the_same_files_as_this_process(result, tmp_path, capsys):
    serial, parallel = tmp_path / "serial", tmp_path / "parallel"
    serial.mkdir()
    parallel.mkdir()
    print("before", end="")  # unflushed: a forked worker must not print it again
    here = write_plots(result, serial)
    workers = PlotWorkers(2)  # forked now, importing Matplotlib while this process goes on
    assert workers.count == 2
    job = start_plots(result, parallel, workers)
    assert job.worker is not None  # the worker draws, not this process
    there = job.wait()
    assert list(there) == list(here) == plot_names(result)
    assert set(plot_names(result)) == set(SERIES_PLOTS + FIT_PLOTS)  # this run has a CPA
    for name in here:  # Agg draws the same pixels in a worker: identical PNG bytes
        assert there[name].read_bytes() == here[name].read_bytes(), name
    assert capsys.readouterr().out == "before"


def test_a_worker_error_is_raised_in_the_caller(result, tmp_path):
    missing = tmp_path / "no such directory"
    with pytest.raises(OSError, match="no such directory"):
        start_plots(result, missing, workers=2).wait()
    with pytest.raises(OSError, match="no such directory"):  # the same error drawn in process
        start_plots(result, missing, workers=1).wait()
    with pytest.raises(CalibrationError, match="no plot named scatter"):
        write_plots(result, tmp_path, ["scatter"])
    with PlotWorkers(2) as unused:  # closed without a request (a refused calibration)
        process = unused._process
    assert not process.is_alive()  # ended, not left behind


def test_a_refused_calibrate_prints_one_line_not_the_workers_traceback(tmp_path):
    """The worker forked at the start is ended quietly when the command fails."""
    data = tmp_path / "static"
    simulate_dataset(SimulationSettings(seed=1, sequence="static-poses", pose_count=20)).write(data)
    completed = subprocess.run(  # fails after the fork: the model file is read with the data
        [sys.executable, "-m", "powerball_pin", "calibrate", str(data), "-o",
         str(tmp_path / "out"), "--model", str(tmp_path / "missing.yaml")],
        capture_output=True, text=True, check=False)
    assert completed.returncode == 2
    assert completed.stderr.splitlines() == [completed.stderr.strip()]
    assert "missing.yaml" in completed.stderr and "Traceback" not in completed.stderr
    assert not (tmp_path / "out").exists()


def test_calibrate_loads_neither_pinocchio_nor_matplotlib_itself(tmp_path):
    """The calibration needs no Pinocchio (the measurement model is NumPy; Pinocchio is its
    cross-check) and, with the plots drawn by the worker, the command's process no Matplotlib."""
    from test_startup import _loaded_modules

    data = tmp_path / "static"
    simulate_dataset(SimulationSettings(seed=1, sequence="static-poses", pose_count=20)).write(data)
    common = ("calibrate", str(data), "--delay", "0", "--quiet")
    bare = _loaded_modules(arguments=(*common, "-o", str(tmp_path / "a"), "--no-plots"))
    assert [m for m in ("pinocchio", "matplotlib", "scipy.ndimage") if m in bare] == []
    plotted = _loaded_modules(arguments=(*common, "-o", str(tmp_path / "b")))
    assert "matplotlib" not in plotted and "powerball_pin.calibration.plot_jobs" in plotted
    assert (tmp_path / "b" / "per_axis.png").read_bytes()[:4] == b"\x89PNG"
