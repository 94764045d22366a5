"""Packaging: every third-party package the code imports is declared; heavy exporters are extras."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from importlib import metadata

import pytest
from conftest import REPO_ROOT

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

PACKAGE = REPO_ROOT / "powerball_pin"


def _requirement_names(requirements):
    return {re.split(r"[<>=!~\[; ]", requirement, maxsplit=1)[0].lower().replace("_", "-")
            for requirement in requirements}


def _imported_top_level_modules():
    modules = set()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                modules.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                modules.add(node.module.split(".")[0])
    return modules - set(sys.stdlib_module_names) - {"powerball_pin"}


def _owners_by_files(module):
    """Distributions whose RECORD holds ``<...>/<module>/__init__.py``."""
    return [dist.metadata["Name"] for dist in metadata.distributions()
            if any(f.name == "__init__.py" and f.parent.name == module for f in (dist.files or []))]


def test_every_imported_package_is_declared():
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["project"]
    core = _requirement_names(project["dependencies"])
    extras = {
        name: _requirement_names(deps) for name, deps in project["optional-dependencies"].items()
    }
    declared = core | set().union(*(deps for name, deps in extras.items() if name != "test"))
    distributions = metadata.packages_distributions()
    undeclared = {}
    for module in _imported_top_level_modules():
        owners = distributions.get(module) or _owners_by_files(
            module
        )  # cmeel wheels (pin) install elsewhere
        names = {name.lower().replace("_", "-") for name in owners}
        if not names & declared:
            undeclared[module] = sorted(names)
    assert undeclared == {}
    assert "mujoco" not in core and "mujoco" in extras["mjcf"]  # 80 MB for one exporter: an extra
    assert {
        "pin",
        "yourdfpy",
        "numpy",
        "scipy",
        "meshcat",
        "python-can",
    } <= core  # the design card's stack


def test_typed_marker_and_data_files_are_package_data():
    config = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"
    ]
    assert (PACKAGE / "py.typed").exists() and "py.typed" in config["powerball_pin"]
    assert (PACKAGE / "data" / "display.rviz").exists() and "*.rviz" in config["powerball_pin.data"]
    assert (PACKAGE / "service" / "page.html").exists()
    assert "page.html" in config["powerball_pin.service"]  # powerball serve's browser page


def test_the_version_is_written_once():
    project = tomllib.loads((REPO_ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {
        "attr": "powerball_pin.__version__"
    }


def test_importing_the_package_and_the_cli_parser_stays_light():
    code = (
        "import sys, powerball_pin, powerball_pin.cli as c; c.build_parser(); "
        "print(sorted(m for m in ('pinocchio', 'mujoco', 'canopen', 'scipy', 'meshcat') if m in "
        "sys.modules))"
    )
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO_ROOT
    )
    assert result.stdout.strip() == "[]"
