"""``powerball view`` sub-commands (static HTML output) and the live loopback server."""

from __future__ import annotations

import re
import urllib.request

import numpy as np
import pytest
from test_visualization_calibration import simulated

from powerball_pin.cli import main
from powerball_pin.ik import TOPOLOGIES
from powerball_pin.visualization.calibration_files import save_calibration_view_data


def test_view_ik_writes_a_static_page_and_lists_the_eight_codes(tmp_path, capsys):
    page = tmp_path / "ik.html"
    code = main(["view", "ik", "--xyz", "0.4", "0.1", "0.6", "--quat", "0", "1", "0", "0",
                 "--previous", "0.2", "0.3", "1.2", "0", "1.0", "0", "--html", str(page)])
    out = capsys.readouterr().out
    assert code == 0 and page.stat().st_size > 500_000  # Meshcat's viewer script is embedded
    assert [line.split(":")[0] for line in out.splitlines()[:8]] == list(TOPOLOGIES)
    assert sum(": nearest:" in line for line in out.splitlines()) == 1
    assert "MeshCat.Viewer" in page.read_text()


def test_view_ik_matrix_form_equals_the_quaternion_form(tmp_path, capsys):
    identity_down = [
        "1",
        "0",
        "0",
        "0.4",
        "0",
        "-1",
        "0",
        "0.1",
        "0",
        "0",
        "-1",
        "0.6",
        "0",
        "0",
        "0",
        "1",
    ]
    assert main(["view", "ik", "--matrix", *identity_down, "--html", str(tmp_path / "a.html")]) == 0
    matrix_out = capsys.readouterr().out
    assert main(["view", "ik", "--xyz", "0.4", "0.1", "0.6", "--quat", "0", "1", "0", "0",
                 "--html", str(tmp_path / "b.html")]) == 0
    assert capsys.readouterr().out.splitlines()[:8] == matrix_out.splitlines()[:8]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        (["--xyz", "0.4", "0", "0.6", "--quat", "1", "1", "0", "0"], "unit quaternion"),
        (["--matrix", *["0"] * 16], "last row"),
        (
            ["--xyz", "0.4", "0", "0.6", "--quat", "1", "0", "0", "0", "--frame", "nowhere"],
            "unknown frame",
        ),
    ],
)
def test_view_ik_bad_input_is_one_line_and_exit_2(tmp_path, capsys, arguments, message):
    assert main(["view", "ik", *arguments, "--html", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.html").exists()


def test_view_calibration_writes_a_static_page(tmp_path, capsys):
    data, _ = simulated()
    save_calibration_view_data(tmp_path / "out", data)
    page = tmp_path / "calibration.html"
    assert (
        main(
            [
                "view",
                "calibration",
                str(tmp_path / "out"),
                "--error-min",
                "5",
                "--magnify",
                "10",
                "--html",
                str(page),
            ]
        )
        == 0
    )
    out, err = capsys.readouterr()
    assert (
        "error vectors x10:" in out
        and "1 to calibrated (>= 5 mm" in out
        and "CPA axes [1, 2, 3, 4, 5, 6]" in out
    )
    assert page.exists()
    assert (
        "view calibration: drawing" in err and f"view calibration: writing {page}" in err
    )  # progress
    assert main(["view", "calibration", str(tmp_path / "out"), "--quiet", "--html", str(page)]) == 0
    assert capsys.readouterr().err == ""
    assert main(["view", "calibration", str(tmp_path / "missing"), "--html", str(page)]) == 2
    err = capsys.readouterr().err
    assert "not a directory" in err and len(err.strip().splitlines()) == 1
    assert (
        main(["view", "calibration", str(tmp_path / "out"), "--magnify", "0", "--html", str(page)])
        == 2
    )
    assert "--magnify must be positive" in capsys.readouterr().err
    # the old option names still work
    assert (
        main(
            [
                "view",
                "calibration",
                str(tmp_path / "out"),
                "--residual-min",
                "5",
                "--residual-scale",
                "10",
                "--no-animation",
                "--html",
                str(page),
            ]
        )
        == 0
    )
    assert "1 to calibrated (>= 5 mm" in capsys.readouterr().out


RMS_LINE = re.compile(r"RMS error: ([0-9.]+) mm nominal -> ([0-9.]+) mm calibrated")


def test_view_prints_the_two_rms_numbers_powerball_calibrate_prints(tmp_path, capsys):
    """One definition: nominal DH with camera and markers fitted, and calibrated, on the same
    samples."""
    assert (
        main(
            [
                "simulate",
                "-o",
                str(tmp_path / "run"),
                "--tracker-rate",
                "30",
                "--joint-rate",
                "60",
                "--seed",
                "2",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "calibrate",
                str(tmp_path / "run"),
                "-o",
                str(tmp_path / "out"),
                "--no-plots",
                "--quiet",
            ]
        )
        == 0
    )
    calibrate_numbers = RMS_LINE.search(capsys.readouterr().out).groups()
    assert main(["view", "calibration", str(tmp_path / "out"), "--no-animation",
                 "--html", str(tmp_path / "view.html")]) == 0
    view_numbers = RMS_LINE.search(capsys.readouterr().out).groups()
    assert view_numbers == calibrate_numbers
    assert float(calibrate_numbers[0]) > 3 * float(
        calibrate_numbers[1]
    )  # the calibration did something


def test_live_server_listens_on_loopback_and_serves_the_viewer():
    from powerball_pin.model.model_file import default_model
    from powerball_pin.visualization.arm import ArmVisual
    from powerball_pin.visualization.server import start_viewer

    viewer = start_viewer()
    process = viewer.window.server_proc
    try:
        url = viewer.url()
        assert url.startswith("http://127.0.0.1:")
        ArmVisual(viewer, default_model(), "arm").display(np.zeros(6))  # commands reach the server
        with urllib.request.urlopen(url, timeout=10) as response:
            assert response.status == 200 and b"meshcat" in response.read().lower()
    finally:
        process.kill()
        process.wait()
