"""The source distribution carries what its tests need: built from the repository's own files
(a fresh copy, as a clone has them) with setuptools' PEP 517 backend, no isolation, no network."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tarfile

import pytest
from conftest import REPO_ROOT

NEEDED_BY_THE_TESTS = ("tests/", "docs/", "urdf/", "scripts/", "README.md", "LICENSE",
                       "pyproject.toml")


def _tracked_files() -> list[str]:
    """The repository's files as a clone has them (git's list; the working tree without caches
    when there is no git checkout, as in an unpacked sdist)."""
    if shutil.which("git") and (REPO_ROOT / ".git").exists():
        listed = subprocess.run(["git", "ls-files", "-z"], cwd=REPO_ROOT, capture_output=True,
                                check=True).stdout.decode().split("\0")
        return [name for name in listed if name and (REPO_ROOT / name).is_file()]
    skip = ("__pycache__", ".pytest_cache", ".hypothesis", ".ruff_cache", ".egg-info")
    return [path.relative_to(REPO_ROOT).as_posix() for path in REPO_ROOT.rglob("*")
            if path.is_file() and not any(part.endswith(skip) for part in path.parts)
            and path.suffix not in (".pyc", ".nbi", ".nbc")]


@pytest.fixture(scope="module")
def sdist_files(tmp_path_factory):
    source = tmp_path_factory.mktemp("clone")
    for name in _tracked_files():
        (source / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO_ROOT / name, source / name)
    out = tmp_path_factory.mktemp("dist")
    build = ("import sys; from setuptools import build_meta; "
             "print(build_meta.build_sdist(sys.argv[1]))")
    result = subprocess.run([sys.executable, "-c", build, str(out)], cwd=source,
                            capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    archive = out / result.stdout.strip().splitlines()[-1]
    with tarfile.open(archive) as tar:
        names = [member.name for member in tar.getmembers() if member.isfile()]
    top = {name.split("/", 1)[0] for name in names}
    assert len(top) == 1, top  # powerball-pin-VERSION/
    return {name.split("/", 1)[1] for name in names}


def test_the_sdist_holds_every_file_the_tests_read(sdist_files):
    tracked = _tracked_files()
    needed = [name for name in tracked if name.startswith(NEEDED_BY_THE_TESTS)]
    assert any(name == "tests/conftest.py" for name in needed)
    assert any(name.startswith("tests/data/") for name in needed)
    missing = sorted(set(needed) - sdist_files)
    assert missing == [], f"add these to MANIFEST.in: {missing}"
    shipped = {"LICENSE", "tests/conftest.py", "powerball_pin/data/ur5_standard_dh.yaml"}
    assert shipped <= sdist_files
    assert not [name for name in sdist_files if "__pycache__" in name or name.endswith(".pyc")]


def test_the_license_is_bsd_3_clause_as_the_metadata_says(sdist_files):
    license_text = (REPO_ROOT / "LICENSE").read_text()
    assert license_text.startswith("BSD 3-Clause License")
    assert "3. Neither the name of the copyright holder" in license_text
    pyproject = (REPO_ROOT / "pyproject.toml").read_text()
    assert 'license = { text = "BSD-3-Clause" }' in pyproject
