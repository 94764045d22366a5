"""The bundled model files are found from any working directory, by name or through
``powerball_pin.data``; a name that is neither a file nor bundled is one clear error."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO_ROOT

from powerball_pin import load_model
from powerball_pin.cli import main
from powerball_pin.data import bundled_models, model_path
from powerball_pin.model.dh_kinematics import forward_kinematics_dh
from powerball_pin.model.model_file import ModelFileError


def test_every_bundled_model_file_is_listed_and_loads_by_name_from_elsewhere(tmp_path,
                                                                             monkeypatch):
    shipped = sorted(p.name for p in (REPO_ROOT / "powerball_pin" / "data").glob("*.yaml"))
    models = bundled_models()
    assert sorted(path.name for path in models.values()) == shipped
    monkeypatch.chdir(tmp_path)
    q = np.random.default_rng(0).uniform(-2.0, 2.0, (20, 6))
    for name, path in models.items():
        assert path.is_absolute() and path.is_file() and model_path(name) == path
        by_name, by_file = load_model(name), load_model(REPO_ROOT / "powerball_pin" / "data"
                                                         / path.name)
        np.testing.assert_array_equal(by_name.dh_table(), by_file.dh_table())
        np.testing.assert_array_equal(forward_kinematics_dh(by_name, q),
                                      forward_kinematics_dh(by_file, q))
    assert load_model("ur5").name == "ur5"
    assert load_model("powerball_lwa4p").dh_table().tolist() == load_model().dh_table().tolist()


def test_a_file_of_the_same_name_wins_and_an_unknown_name_is_one_line(tmp_path, monkeypatch,
                                                                     capsys):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "ur5").write_text(model_path("ur10").read_text())
    assert load_model("ur5").name == load_model("ur10").name  # the file in the directory
    with pytest.raises(ModelFileError, match="bundled models: abb_irb120, kuka_kr6, "):
        load_model("ur7")
    with pytest.raises(LookupError, match="'ur7' is not a bundled model; bundled: abb_irb120"):
        model_path("ur7")
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--model", "ur7"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "ur7" in err and "ur5" in err, err
    assert main(["fk", "0", "0", "0", "0", "0", "0", "--model", "kuka_kr6", "--json"]) == 0
