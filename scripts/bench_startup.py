"""Benchmark: start-up time of ``powerball`` commands against a bare ``python -c "import numpy"``.

Each command runs in a fresh interpreter (``python -m powerball_pin ...``, the
same code as the ``powerball`` script) ``--repeats`` times, interleaved with the
baseline so that load on the machine hits both alike; the minimum wall time of
each is compared (issue 14 item 6 asks ``--help`` to stay within 2.5x the
baseline). The modules column counts ``sys.modules`` when the command exits;
the heavy column names which of Pinocchio, SciPy, Meshcat, Matplotlib, MuJoCo,
python-can, YAML and urllib.request got loaded.

    python scripts/bench_startup.py [--repeats 15]

For where the time goes: ``python -X importtime -m powerball_pin --help``.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HEAVY = ("pinocchio", "scipy", "meshcat", "matplotlib", "mujoco", "can", "yaml", "urllib.request")
ROOT = Path(__file__).resolve().parent.parent
BASELINE = ("baseline: import numpy", ["-c", "import numpy"])
EMPTY = ("python -c pass", ["-c", "pass"])
COMMANDS = (
    ("powerball --help", ["--help"]),
    ("powerball simulate --help", ["simulate", "--help"]),
    ("powerball fk 0 0 0 0 0 0", ["fk", "0", "0", "0", "0", "0", "0"]),
    (
        "powerball ik --xyz ... --quat-wxyz ...",
        ["ik", "--xyz", "0.3", "0.1", "0.4", "--quat-wxyz", "0", "1", "0", "0"],
    ),
    ("powerball urdf", ["urdf"]),
    ("powerball export dh", ["export", "dh", "-o", "{tmp}/dh.csv"]),
    (
        "powerball ik --model CALIBRATED ...",
        ["ik", "--model", "{tmp}/calibrated.yaml", "--xyz", "0.3", "0.1", "0.4", "--quat-wxyz",
         "0", "1", "0", "0"],
    ),
)


def _write_calibrated(path: Path) -> None:
    """A calibrated-like Powerball (2 mm / 0.3 deg DH perturbation: the refined IK path)."""
    import numpy as np

    from powerball_pin import load_model
    from powerball_pin.model.model_file import save_model

    model = load_model("powerball_lwa4p")
    rng = np.random.default_rng(1)
    table = model.dh_table()
    table[:, 1:3] += rng.normal(0.0, 0.002, (6, 2))
    table[:, [0, 3]] += rng.normal(0.0, np.radians(0.3), (6, 2))
    save_model(model.with_dh_table(table), path)
# prints the loaded modules on exit, then runs the command as `python -m powerball_pin` would
PROBE = (
    "import atexit, sys\n"
    "atexit.register(lambda: sys.__stderr__.write('\\nMODULES ' + ' '.join(sys.modules) + '\\n'))\n"
    "sys.argv = ['powerball'] + sys.argv[1:]\n"
    "from powerball_pin.cli import main\n"
    "sys.exit(main())\n"
)


def _run(arguments: list[str]) -> float:
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, *arguments],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        check=False,
    )
    elapsed = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: ik found no solution, still a full run
        raise SystemExit(f"{arguments} failed ({done.returncode}): {done.stderr.decode()[-300:]}")
    return elapsed


def _modules(arguments: list[str]) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE, *arguments],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    )
    for line in done.stderr.splitlines():
        if line.startswith("MODULES "):
            return line.split()[1:]
    raise RuntimeError(f"probe of {arguments} printed no module list: {done.stderr[-500:]}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeats", type=int, default=15, help="runs of each command (default: %(default)s)"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        _write_calibrated(Path(tmp) / "calibrated.yaml")
        rows = [
            EMPTY,
            BASELINE,
            *(
                (label, ["-m", "powerball_pin", *(a.format(tmp=tmp) for a in arguments)])
                for label, arguments in COMMANDS
            ),
        ]
        best = {label: float("inf") for label, _ in rows}
        for _ in range(args.repeats):
            for label, arguments in rows:
                best[label] = min(best[label], _run(arguments))
        modules = {
            label: _modules([a.format(tmp=tmp) for a in arguments]) for label, arguments in COMMANDS
        }
    baseline = best[BASELINE[0]]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"# {platform.machine()}, {os.cpu_count()} cores, load average {load:.2f}, Python "
        f"{platform.python_version()}; minimum of {args.repeats} runs, wall time of a fresh "
        "interpreter"
    )
    print(f"{'command':38} {'ms':>7} {'x numpy':>8} {'modules':>8}  heavy modules loaded")
    for label, _ in rows:
        names = modules.get(label)
        count = f"{len(names):8d}" if names is not None else f"{'':8}"
        heavy = (
            ", ".join(h for h in HEAVY if names is not None and h in names)
            if names is not None
            else ""
        )
        print(
            f"{label:38} {best[label] * 1e3:7.1f} {best[label] / baseline:8.2f} {count}  "
            f"{heavy or '-'}"
        )


if __name__ == "__main__":
    main()
