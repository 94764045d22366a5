"""The Python examples of the README and docs/ run as written (the README's from a temporary
directory)."""

from __future__ import annotations

import re

import numpy as np
from conftest import REPO_ROOT


def test_readme_python_example_runs_from_any_directory(capsys, tmp_path, monkeypatch):
    readme = (REPO_ROOT / "README.md").read_text()
    section = readme.split("## Python in a few lines", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    monkeypatch.chdir(tmp_path)  # not the repository root: bundled models are found from anywhere
    namespace: dict = {}
    exec(compile(code, "README.md", "exec"), namespace)
    assert namespace["T_batch"].shape == (100_000, 4, 4)
    assert namespace["J"].shape == (6, 6)
    assert '<robot name="ur5">' in capsys.readouterr().out


def _python_blocks(document: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", document, re.S)


def test_readme_simulate_then_calibrate_examples_run(tmp_path, monkeypatch):
    """The measurement-data example writes run/, the calibration example calibrates it, as written.
    """
    data_example = _python_blocks((REPO_ROOT / "docs" / "measurement.md").read_text())[0]
    calibration_example = _python_blocks((REPO_ROOT / "docs" / "calibration.md").read_text())[0]
    monkeypatch.chdir(tmp_path)
    printed: list[str] = []
    namespace: dict = {"print": lambda *args, **kwargs: printed.append(" ".join(map(str, args)))}
    exec(compile(data_example, "README.md (measurement data)", "exec"), namespace)
    assert abs(namespace["estimate"].delay_s - 2.0) < 1 / 120
    # the figures in the example's comments are what it prints (seeded: deterministic)
    quoted = re.search(r"print\(estimate\.summary\(\)\).*# delay ([\d.]+) s .* RMS ([\d.]+) mm",
                       data_example)
    assert quoted, "docs/measurement.md: the summary comment changed"
    shown = re.search(r"delay ([\d.]+) s .*refined by rigid fit to the model, RMS ([\d.]+) mm",
                      printed[0])
    assert shown, printed[0]
    assert quoted.groups() == shown.groups(), (quoted.groups(), printed[0])
    kept = re.search(r"# kept (\d+) of (\d+) tracker frames", data_example)
    assert kept and f"kept {kept.group(1)} of {kept.group(2)} tracker frames" in printed[1], (
        printed[1])
    exec(compile(calibration_example, "README.md (calibration)", "exec"), namespace)
    assert namespace["result"].holdout_after.rms < 3e-4
    assert (tmp_path / "out" / "model_calibrated.yaml").exists()


def test_model_physics_example_runs():
    """docs/model.md's physics example runs as written, and its commanded angles hit the loaded
    pose."""
    (example,) = _python_blocks((REPO_ROOT / "docs" / "model.md").read_text())
    namespace: dict = {"print": lambda *args, **kwargs: None}
    exec(compile(example, "docs/model.md (physics)", "exec"), namespace)
    kin, q_cmd, q = namespace["kin"], namespace["q_cmd"], namespace["q"]
    assert abs(namespace["tau"][1]) > 1.0  # the shoulder carries the arm
    assert np.abs(kin.deflected_configuration(q_cmd) - q).max() < 1e-13
    assert namespace["solutions"] and all(s.position_error < 1e-10 for s in namespace["solutions"])
