"""mypy stays clean on the public API: the top-level package, errors, model/ and export/ (the rest:
docs/export.md)."""

from __future__ import annotations

import subprocess
import sys

import pytest
from conftest import REPO_ROOT

CHECKED = [
    "powerball_pin/__init__.py",
    "powerball_pin/errors.py",
    "powerball_pin/model",
    "powerball_pin/export",
]


def test_mypy_is_clean_on_the_public_api():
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
