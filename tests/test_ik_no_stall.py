"""No latency stall in a running process (issue 26 item 1): the automatic kernel choice never loads
Numba mid-process, so small batches and single poses of nominal arms never import it, and the
NumPy polish that replaces the compiled one there reaches the pose (checked by FK).

The fresh-interpreter checks read ``sys.modules`` after the calls, as tests/test_startup.py does;
times are measured by scripts/ik_latency.py, not asserted.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik.refine import ChainKinematics, newton_polish, pose_errors

ROOT = Path(__file__).resolve().parent.parent

PROBE = """
import json, sys
import numpy as np
from powerball_pin import forward_kinematics_dh, load_model
from powerball_pin.ik import IKSolver, solve_ik_batch
model = load_model(sys.argv[1])
q = model.random_configurations(1216, np.random.default_rng(3))
q[:16, 4] = 1e-9  # wrist at its singularity: the rough branches the polish serves
targets = forward_kinematics_dh(model, q)
reached = []
for start in range(0, 1200, 16):  # 75 small batches, then 16 single poses
    result = solve_ik_batch(model, targets[start:start + 16])
    reached.append(bool(result.valid.any(axis=1).all()))
solver = IKSolver(model)
for target in targets[1200:]:
    reached.append(bool(solver.solve(target).all_solutions))
print(json.dumps({"numba": "numba" in sys.modules, "reached": all(reached)}))
"""


@pytest.mark.parametrize("name", ["powerball_lwa4p", "ur5"])
def test_small_batches_and_single_poses_never_import_numba(name: str) -> None:
    done = subprocess.run([sys.executable, "-c", PROBE, name], cwd=ROOT, capture_output=True,
                          text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.splitlines()[-1])
    assert found["reached"]  # every pose (FK of a configuration) has a solution
    assert not found["numba"]


def test_numpy_polish_reaches_the_pose() -> None:
    """newton_polish from angles 1e-4 rad off converges to the target (FK, independent truth)."""
    model = load_model("ur5")
    kinematics = ChainKinematics(model)
    rng = np.random.default_rng(4)
    q_true = model.random_configurations(6, rng)
    targets = forward_kinematics_dh(model, q_true)
    start = q_true + rng.normal(0.0, 1e-4, q_true.shape)
    q, error = newton_polish(kinematics, targets, start, 1e-13, 6)
    measured = np.abs(pose_errors(forward_kinematics_dh(model, q), targets)).max(axis=1)
    assert np.all(measured < 1e-12)
    np.testing.assert_allclose(error, measured, atol=1e-15)
    assert np.all(error < np.abs(pose_errors(forward_kinematics_dh(model, start),
                                             targets)).max(axis=1))


def test_compile_setting_at_start_forces_the_compiled_kernel() -> None:
    """POWERBALL_PIN_COMPILE=1 is use_compiled_kernel() (the user asked: Numba on first call)."""
    from powerball_pin.compiled import numba_available

    if not numba_available():
        pytest.skip("Numba is not installed")
    code = ("import sys; from powerball_pin.ik import kernel_choice as k; "
            "print(k.single_pose_kernel()[1], k.compiled_batch(16))")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                          timeout=300, check=False,
                          env={**os.environ, "POWERBALL_PIN_COMPILE": "1"})
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True"]


CLI_PROBE = """
import contextlib, io, json, sys
from powerball_pin.cli import main
out = io.StringIO()
with contextlib.redirect_stdout(out):
    status = main()  # as the console script calls it: the process is this one command
print(json.dumps({"numba": "numba" in sys.modules, "status": status, "out": out.getvalue()}))
"""


def test_one_shot_calibrated_ik_runs_interpreted_with_the_compiled_answer(tmp_path: Path) -> None:
    """`powerball ik --model CALIBRATED` (the refined path) never loads Numba, and prints the same
    solutions (codes, angles to 1e-12 rad) as with POWERBALL_PIN_COMPILE=1 (the same kernels
    compiled)."""
    from powerball_pin.compiled import numba_available
    from powerball_pin.model.model_file import save_model

    model = load_model("powerball_lwa4p")
    rng = np.random.default_rng(1)
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, np.radians(0.3), (6, 2))
    path = tmp_path / "calibrated.yaml"
    save_model(model.with_dh_table(table), path)
    arguments = ["ik", "--model", str(path), "--xyz", "0.3", "0.1", "0.4", "--quat-wxyz", "0",
                 "1", "0", "0", "--json", "--all"]
    runs = {}
    for compile_setting in ("", "1"):
        done = subprocess.run([sys.executable, "-c", CLI_PROBE, *arguments], cwd=ROOT,
                              capture_output=True, text=True, timeout=300, check=False,
                              env={**os.environ, "POWERBALL_PIN_COMPILE": compile_setting})
        assert done.returncode == 0, done.stderr
        runs[compile_setting] = json.loads(done.stdout.splitlines()[-1])
    assert runs[""]["status"] == 0 and not runs[""]["numba"]
    assert json.loads(runs[""]["out"])["method"] == "refined"
    if numba_available():
        assert runs["1"]["numba"]
        interpreted, compiled = (json.loads(runs[key]["out"])["solutions"] for key in ("", "1"))
        assert [s["topology"] for s in interpreted] == [s["topology"] for s in compiled]
        np.testing.assert_allclose([s["q"] for s in interpreted], [s["q"] for s in compiled],
                                   rtol=0, atol=1e-12)


def test_powerball_ik_called_from_python_leaves_the_kernel_choice_alone():
    """`main(["ik", ...])` from a longer-lived process (a test, a notebook) must not switch the
    process to interpreted kernels: that switch would outlive the call and silently skip every
    compiled-kernel test run after it."""
    import contextlib
    import io

    from powerball_pin.cli import main
    from powerball_pin.compiled import numba_available

    before = numba_available()
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["ik", "--xyz", "0.3", "0.1", "0.4", "--quat-wxyz", "0", "1", "0", "0"]) == 0
    assert numba_available() == before
