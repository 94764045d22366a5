"""Issue 15, input part: hostile model files, dataset.json and CSV logs give one short line and exit
2.

Work is bounded by input size, not by the clock: the YAML loader's expanded-node
count is at most ``max(MIN_NODE_BUDGET, NODES_PER_BYTE * bytes)`` and every error
line is short, whatever the input (the failures guarded against: a 1.6 KB file of
nested anchors that took 79 s and 5.7 GB and printed a 1.4 GB error line).
The fuzz tests feed mutated model files and CSV logs and accept only a result or
the documented error type; any other exception (a traceback at the CLI) fails.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from powerball_pin.cli import main
from powerball_pin.measurement.dataset import DatasetError, load_dataset
from powerball_pin.measurement.recording import RecordingError, read_joint_log, read_tracker_log
from powerball_pin.measurement.simulator import SimulationSettings, simulate_dataset
from powerball_pin.model import input_limits
from powerball_pin.model.model_file import (
    ModelFileError,
    default_model,
    model_from_yaml,
    model_to_yaml,
)

MAX_MESSAGE = 400
BASE = model_to_yaml(default_model())


def alias_bomb(levels: int = 9, fan_out: int = 10) -> str:
    """Nested anchors inside base.xyz: ~0.5 KB that expand to fan_out ** levels values."""
    xyz = "&l0 [" + ", ".join(["1"] * fan_out) + "]"
    for i in range(1, levels):
        xyz = f"&l{i} [{xyz}, " + ", ".join([f"*l{i - 1}"] * (fan_out - 1)) + "]"
    return BASE + "base:\n  xyz: " + xyz + "\n"


def error_of(text: str) -> str:
    with pytest.raises(ModelFileError) as error:
        model_from_yaml(text, "hostile.yaml")
    message = str(error.value)
    assert (
        message.startswith("hostile.yaml: ") and len(message) < MAX_MESSAGE and "\n" not in message
    ), message
    return message


class CountingLoader:
    """Counts the nodes the bounded YAML loader composes (the parser's work) while active."""

    def __init__(self, monkeypatch):
        self.nodes = 0
        original = input_limits._LimitedLoader.compose_node

        def counting(loader, parent, index):
            self.nodes += 1
            return original(loader, parent, index)
        monkeypatch.setattr(input_limits._LimitedLoader, "compose_node", counting)


@pytest.mark.parametrize(
    "text, expected",
    [
        (alias_bomb(), "expands to more than"),
        (BASE.replace("name:", "x: " + "[" * 5000 + "]" * 5000 + "\nname:", 1), "nest"),
        (
            BASE.replace("name:", "x: " + "[" * 100 + "]" * 100 + "\nname:", 1),
            "nested more than 64 levels",
        ),
        (BASE + "name: twice\n", "duplicate key 'name'"),
        (BASE.replace("d: 0.205", "d: " + "9" * 400, 1), "far too large"),
        (BASE.replace("d: 0.205", "d: '" + "9" * 400 + " mm'", 1), "joints[0].d"),
        (
            BASE.replace("d: 0.205", "d: [" + ", ".join(["1"] * 5000) + "]", 1),
            "joints[0].d: expected a number",
        ),
        (BASE.replace("name: joint_1", "name: flange", 1), "'flange' is reserved"),
        (BASE + "frames:\n  link_1: {xyz: [0, 0, 0.1]}\n", "'link_1' is reserved"),
        (BASE + "frames:\n  tool0: {xyz: [0, 0, 0.1]}\n", "'tool0' is reserved"),
        (
            BASE.replace(
                "name: schunk_powerball_lwa4p", 'name: "arm\\nhas_acceleration_limits: true"', 1
            ),
            "one line of at most",
        ),
    ],
)
def test_hostile_model_files_give_one_short_line(text, expected, monkeypatch):
    counter = CountingLoader(monkeypatch)
    assert expected in error_of(text)
    assert (
        counter.nodes <= 2 * len(text) + 100
    )  # linear in the input, however it is nested or aliased


def test_the_alias_bomb_is_refused_within_a_budget_linear_in_its_size(monkeypatch):
    counter = CountingLoader(monkeypatch)
    text = alias_bomb(levels=12, fan_out=10)  # 10**12 values if expanded
    error_of(text)
    assert counter.nodes < 2 * len(text)


def test_non_utf8_and_bom_model_files(tmp_path, capsys):
    latin = tmp_path / "latin1.yaml"
    latin.write_bytes(BASE.replace("schunk", "sch\xfcnk").encode("latin-1"))
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--model", str(latin)]) == 2
    err = capsys.readouterr().err
    assert str(latin) in err and "not UTF-8" in err and err.count("\n") == 1, err
    bom = tmp_path / "bom.yaml"
    bom.write_bytes(b"\xef\xbb\xbf" + BASE.encode())
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--model", str(bom)]) == 0


def test_many_frames_parse_in_linear_work(monkeypatch):
    frames = "".join(
        f"  f{i}: {{parent: {'dh_flange' if i % 32 == 0 else f'f{i - 1}'}, xyz: [0, 0, 0.001]}}\n"
        for i in range(2000)  # chains of 32, the deepest accepted
    )
    model = model_from_yaml(BASE + "frames:\n" + frames, "frames.yaml")
    assert len(model.frames) == 2000 and model.frames[-1].parent == "f1998"


# --- dataset.json -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("hostile-dataset") / "static"
    simulate_dataset(SimulationSettings(seed=3, sequence="static-poses", pose_count=8)).write(path)
    return path


@pytest.mark.parametrize("key, value, expected", [
    ("static_poses", "false", "true or false (a JSON boolean, not a string)"),
    ("marker_names", 5, "'marker_names' must be a list of strings"),
    ("model_file", 5, "'model_file' must be a file name"),
    ("joint_rate_hz", True, "'joint_rate_hz' must be a number"),
])
def test_dataset_json_types_are_strict(dataset_dir, tmp_path, key, value, expected, capsys):
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in dataset_dir.iterdir():
        (copy / file.name).write_bytes(file.read_bytes())
    metadata = json.loads((copy / "dataset.json").read_text())
    metadata[key] = value
    (copy / "dataset.json").write_text(json.dumps(metadata))
    with pytest.raises(DatasetError, match=r"dataset\.json: key"):
        load_dataset(copy)
    assert main(["calibrate", str(copy), "-o", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1 and not (tmp_path / "out").exists(), err


def test_dataset_json_nan_deep_nesting_and_bom(dataset_dir, tmp_path):
    copy = tmp_path / "copy"
    copy.mkdir()
    for file in dataset_dir.iterdir():
        (copy / file.name).write_bytes(file.read_bytes())
    text = (copy / "dataset.json").read_text()
    (copy / "dataset.json").write_text(text.replace('"version": 1', '"version": NaN'))
    with pytest.raises(DatasetError, match="NaN is not a JSON number"):
        load_dataset(copy)
    (copy / "dataset.json").write_text('{"x": ' + "[" * 100_000 + "]" * 100_000 + "}")
    with pytest.raises(DatasetError, match="nested more than"):
        load_dataset(copy)
    (copy / "dataset.json").write_bytes(b"\xef\xbb\xbf" + text.encode())
    assert load_dataset(copy).static_poses is True


def test_csv_header_with_a_byte_order_mark_is_read(dataset_dir, tmp_path):
    joints = tmp_path / "joints.csv"
    joints.write_bytes(b"\xef\xbb\xbf" + (dataset_dir / "joints.csv").read_bytes())
    assert len(read_joint_log(joints)) == len(read_joint_log(dataset_dir / "joints.csv"))


# --- fuzz -------------------------------------------------------------------------------------
YAML_PIECES = st.sampled_from(
    [
        "&a ",
        "*a",
        "[",
        "]",
        "{",
        "}",
        ":",
        "- ",
        "\n",
        "  ",
        "'",
        '"',
        "#",
        "!!python/object ",
        "<<: *a",
        "1e400",
        "9" * 40,
        "-pi/2",
        "170 deg",
        "\ufeff",
        "\x00",
        "name",
        "frames",
        "joints",
        "parent: flange",
        ",",
        "? ",
        "|",
        ">",
        "%YAML 1.1\n",
        "---\n",
        "...",
    ]
)


@st.composite
def mutated_model(draw) -> str:
    text = BASE
    for _ in range(draw(st.integers(1, 6))):
        position = draw(st.integers(0, len(text)))
        cut = draw(st.integers(0, 20))
        piece = "".join(draw(st.lists(YAML_PIECES, min_size=1, max_size=4)))
        text = text[:position] + piece + text[position + cut:]
    return text


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_model())
def test_fuzzed_model_files_give_a_model_or_one_short_error(text):
    nodes = 0
    original = input_limits._LimitedLoader.compose_node

    def counting(loader, parent, index):
        nonlocal nodes
        nodes += 1
        return original(loader, parent, index)
    input_limits._LimitedLoader.compose_node = counting
    try:
        model_from_yaml(text, "fuzz.yaml")
    except ModelFileError as error:
        assert len(str(error)) < MAX_MESSAGE
    finally:
        input_limits._LimitedLoader.compose_node = original
    assert nodes <= 2 * len(text.encode()) + 100


CSV_PIECES = st.sampled_from(
    [
        ",",
        "\n",
        "\r\n",
        "#",
        '"',
        "timestamp_ns",
        "q1",
        "nan",
        "inf",
        "-",
        "1e400",
        "9" * 30,
        "\ufeff",
        "\x00",
        " ",
        "m1_x",
        ",,,",
        "0.5",
        "123456789012345678901234",
    ]
)


@st.composite
def mutated_csv(draw, original: str) -> str:
    text = original
    for _ in range(draw(st.integers(1, 5))):
        position = draw(st.integers(0, len(text)))
        cut = draw(st.integers(0, 10))
        piece = "".join(draw(st.lists(CSV_PIECES, min_size=1, max_size=4)))
        text = text[:position] + piece + text[position + cut:]
    return text


JOINTS_CSV = "# joint log\ntimestamp_ns,q1,q2,q3,q4,q5,q6\n" + "".join(
    f"{1000 + 10 * i},0.1,0.2,0.3,0.4,0.5,{i * 0.01}\n" for i in range(8))
TRACKER_CSV = "timestamp_ns,m1_x,m1_y,m1_z,m2_x,m2_y,m2_z\n" + "".join(
    f"{1000 + 10 * i},0.1,0.2,1.5,0.2,0.1,1.4\n" for i in range(8))


@settings(
    max_examples=120, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.data())
def test_fuzzed_csv_logs_give_a_log_or_one_short_error(tmp_path, data):
    for original, reader in ((JOINTS_CSV, read_joint_log), (TRACKER_CSV, read_tracker_log)):
        text = data.draw(mutated_csv(original))
        path = tmp_path / "log.csv"
        path.write_bytes(text.encode("utf-8", "surrogatepass"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                reader(path)
            except RecordingError as error:
                assert len(str(error)) < MAX_MESSAGE + len(str(path)), str(error)


def test_yaml_still_reads_what_it_should():
    # anchors and merge keys used sensibly are fine, and the loader gives plain Python values
    text = BASE.replace("limits: {lower: -2.96706", "limits: &lim {lower: -2.96706", 1)
    assert yaml.safe_load(text) == input_limits.load_yaml(text)


# --- CLI arguments and output ------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, expected",
    [
        (["simulate", "-o", "never-written", "--joint-rate", "1e9"], "would need about"),
        (["simulate", "-o", "never-written", "--markers", "100000"], "would need about"),
    ],
)
def test_huge_simulations_are_refused_before_allocating(
    argv, expected, tmp_path, capsys, monkeypatch
):
    from powerball_pin.measurement import simulator

    def no_simulation(*args, **kwargs):
        raise AssertionError("simulate_dataset ran")
    monkeypatch.setattr(simulator, "simulate_dataset", no_simulation)
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert expected in err and err.count("\n") == 1 and not (tmp_path / "never-written").exists(), (
        err
    )


POSE = [
    "--matrix",
    "1",
    "0",
    "0",
    "0.3",
    "0",
    "1",
    "0",
    "0",
    "0",
    "0",
    "1",
    "0.5",
    "0",
    "0",
    "0",
    "1",
]


@pytest.mark.parametrize("block", [[0.0] * 9, [5, 0, 0, 0, 5, 0, 0, 0, 5]])
def test_orthonormalize_refuses_a_block_that_is_not_a_rounded_rotation(block, capsys):
    matrix = [str(v) for v in ([*block[0:3], 0.3, *block[3:6], 0.0, *block[6:9], 0.5, 0, 0, 0, 1])]
    assert main(["ik", "--matrix", *matrix, "--orthonormalize"]) == 2
    assert "not a rounded rotation" in capsys.readouterr().err
    rounded = [
        "0.9999",
        "0",
        "0",
        "0.3",
        "0",
        "1.0001",
        "0",
        "0",
        "0",
        "0",
        "1",
        "0.5",
        "0",
        "0",
        "0",
        "1",
    ]
    assert main(["ik", "--matrix", *rounded, "--orthonormalize", "--json"]) in (0, 1)


def test_ik_json_is_strict_json(capsys):
    code = main(["ik", *POSE, "--json"])
    out = capsys.readouterr().out
    assert code in (0, 1)
    json.loads(out, parse_constant=lambda name: pytest.fail(f"{name} in the JSON output"))


def test_a_closed_pipe_ends_quietly():
    import subprocess
    import sys

    command = (
        f"import sys; sys.argv = ['powerball', 'ik', *{POSE!r}, '--json']; "
        "from powerball_pin.cli import main; sys.exit(main())"
    )
    reader = subprocess.Popen(
        [sys.executable, "-c", command],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=Path(__file__).parent.parent,
    )
    reader.stdout.close()  # like `| head -c0`: nobody reads
    _, err = reader.communicate(timeout=120)
    assert reader.returncode == 141 and b"Traceback" not in err and b"error" not in err, err
