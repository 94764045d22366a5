"""Start-up: each entry point loads only what it uses (issue 14 item 6).

Each check runs in a fresh interpreter and reads ``sys.modules`` after the
import or command, so it sees exactly what a user's ``powerball ...`` loads.
(The time itself is measured by ``scripts/bench_startup.py``, not asserted here.)
"""

from __future__ import annotations

import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("pinocchio", "scipy", "meshcat", "matplotlib", "mujoco")
# light modules the parser needs besides powerball_pin.cli.*: the error classes, the simulator's
# defaults
PARSER_MAY_LOAD = {
    "powerball_pin.errors",
    "powerball_pin.measurement",
    "powerball_pin.measurement.simulation_settings",
}

# runs a statement (or the CLI with the given arguments), then prints the loaded modules as JSON
PROBE = """
import contextlib, io, json, sys
statement, arguments = sys.argv[1], sys.argv[2:]
if statement:
    exec(statement)
else:
    from powerball_pin.cli import main
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(arguments)
        except SystemExit as stop:
            status = stop.code
    assert status == 0, status
print(json.dumps(sorted(sys.modules)))
"""


def _loaded_modules(statement: str = "", arguments: tuple[str, ...] = ()) -> set[str]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE, statement, *arguments],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return set(json.loads(done.stdout.splitlines()[-1]))


def _heavy(modules: set[str], names: tuple[str, ...] = HEAVY) -> list[str]:
    return [name for name in names if name in modules]


@pytest.mark.parametrize("arguments", [("--help",), ("simulate", "--help"), ("calibrate", "--help"),
                                       ("export", "--help"), ("arm", "--help"),
                                       ("serve", "--help")])
def test_help_loads_no_heavy_library_and_no_sub_command(arguments: tuple[str, ...]) -> None:
    modules = _loaded_modules(arguments=arguments)
    assert _heavy(modules, (*HEAVY, "yaml", "urllib.request", "can", "canopen")) == []
    implementations = [
        m
        for m in modules
        if m.startswith("powerball_pin.")
        and not m.startswith("powerball_pin.cli")
        and m not in PARSER_MAY_LOAD
    ]
    assert implementations == []


def test_import_package_loads_no_heavy_library() -> None:
    modules = _loaded_modules("import powerball_pin")
    assert _heavy(modules, (*HEAVY, "yaml")) == []
    assert "powerball_pin.model.kinematics" not in modules


def test_can_arm_does_not_load_pinocchio() -> None:
    modules = _loaded_modules("import powerball_pin.can.arm")
    assert _heavy(modules) == []


def test_commands_load_only_what_they_use(tmp_path: Path) -> None:
    assert _heavy(_loaded_modules(arguments=("urdf",)), (*HEAVY, "urllib.request")) == []
    exported = _loaded_modules(arguments=("export", "dh", "-o", str(tmp_path / "dh.csv")))
    assert _heavy(exported, (*HEAVY, "urllib.request")) == []
    assert "powerball_pin.export.ros_package" not in exported
    assert (
        _heavy(_loaded_modules("from powerball_pin.measurement.simulator import simulate_dataset"))
        == []
    )
    ik = _loaded_modules(
        arguments=("ik", "--xyz", "0.3", "0.1", "0.4", "--quat-wxyz", "0", "1", "0", "0")
    )
    assert _heavy(ik) == []  # the closed form and the NumPy refiner need no Pinocchio
    service = _loaded_modules("import powerball_pin.service.server, powerball_pin.service.app")
    assert _heavy(service, ("meshcat", "matplotlib", "mujoco", "scipy")) == []  # the page's
    # Meshcat scene loads on the first GET /, never for the API
    fk = _loaded_modules(arguments=("fk", "0", "0", "0", "0", "0", "0"))
    assert "pinocchio" in fk  # the probe sees what a command loads
    assert _heavy(fk, ("scipy", "meshcat", "matplotlib", "mujoco")) == []


@pytest.mark.parametrize("package", ["powerball_pin", "powerball_pin.export"])
def test_lazy_package_names_all_resolve(package: str) -> None:
    module = importlib.import_module(package)
    assert sorted(module.__all__) == sorted(module._LAZY_NAMES)
    for name in module.__all__:
        value = getattr(module, name)
        assert getattr(importlib.import_module(module._LAZY_NAMES[name], package), name) is value
        assert name in dir(module)
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        module.not_a_name  # noqa: B018
