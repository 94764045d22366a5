"""mypy stays clean on the whole package (configuration: pyproject.toml [tool.mypy])."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import REPO_ROOT

CHECKED = ["powerball_pin"]


def test_mypy_is_clean_on_the_whole_package():
    pytest.importorskip("mypy")
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "mypy",
            "--follow-imports=silent",
            "--no-incremental",
            "--cache-dir",
            "/dev/null",
            *CHECKED,
        ],
        capture_output=True,
        text=True,
        cwd=REPO_ROOT,
    )
    assert result.returncode == 0, result.stdout + result.stderr
