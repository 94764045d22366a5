"""The README's first Python example runs as written (from the repository root)."""

from __future__ import annotations

import os
import re

from conftest import REPO_ROOT


def test_readme_python_example_runs(capsys):
    readme = (REPO_ROOT / "README.md").read_text()
    section = readme.split("## Python in a few lines", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    cwd = os.getcwd()
    os.chdir(REPO_ROOT)
    try:
        namespace: dict = {}
        exec(compile(code, "README.md", "exec"), namespace)
    finally:
        os.chdir(cwd)
    assert namespace["T_batch"].shape == (100_000, 4, 4)
    assert namespace["J"].shape == (6, 6)
    assert '<robot name="ur5">' in capsys.readouterr().out
