"""One exception base class: user errors are one line and exit 2, bugs show their traceback."""

from __future__ import annotations

import subprocess
import sys
from importlib import metadata

import pytest

import powerball_pin
from powerball_pin import errors
from powerball_pin.cli import main
from powerball_pin.export.dh_table import DHTableError
from powerball_pin.export.opw import OPWNotRepresentableError
from powerball_pin.measurement.dataset import DatasetError
from powerball_pin.measurement.recording import RecordingError
from powerball_pin.model.model_file import ModelFileError


@pytest.mark.parametrize(
    "cls",
    [
        ModelFileError,
        RecordingError,
        DatasetError,
        DHTableError,
        OPWNotRepresentableError,
        errors.IKError,
        errors.CalibrationError,
        errors.CanError,
        errors.ExportError,
        errors.UnknownNameError,
    ],
)
def test_every_user_error_is_a_powerball_error(cls):
    assert issubclass(cls, errors.PowerballError)


def test_the_existing_builtin_bases_are_kept():
    assert issubclass(ModelFileError, ValueError) and issubclass(errors.CanError, RuntimeError)
    assert issubclass(errors.UnknownNameError, KeyError)
    assert (
        str(errors.UnknownNameError("unknown frame 'x'")) == "unknown frame 'x'"
    )  # not KeyError's quoted repr


def test_unknown_frame_is_a_one_line_user_error(capsys):
    status = main(["fk", "--frame", "no_such_frame", "0", "0", "0", "0", "0", "0"])
    assert status == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("powerball fk: error: unknown frame 'no_such_frame'") and "\n" not in err


def test_a_bug_is_not_reported_as_a_user_error(monkeypatch):
    import powerball_pin.cli.model_commands as commands

    def broken(*_args, **_kwargs):
        raise ValueError("a plain ValueError is a bug, not a user error")

    monkeypatch.setattr(commands, "model_from_args", broken)
    with pytest.raises(ValueError, match="plain ValueError"):
        main(["fk", "0", "0", "0", "0", "0", "0"])


def test_version_is_one_string():
    result = subprocess.run(
        [sys.executable, "-m", "powerball_pin", "--version"],
        capture_output=True,
        text=True,
        check=True,
    )
    assert result.stdout.strip() == f"powerball {powerball_pin.__version__}"
    assert metadata.version("powerball-pin") == powerball_pin.__version__
