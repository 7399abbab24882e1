"""Configurations from a file, a TOML string and a dict: the same checks and messages as the
program, errors as granudrum.Error."""

import tomllib

import pytest

import granudrum as gd
from conftest import run_program


def test_file_string_and_dict_give_the_same_configuration(wet_config_path):
    text = wet_config_path.read_text()
    from_file = gd.load_config(wet_config_path, set=["run.rotations=0.5"])
    from_text = gd.config_from_toml(text, set="run.rotations=0.5")
    from_dict = gd.config_from_dict(tomllib.loads(text), set=["run.rotations=0.5"])
    assert from_file == from_text == from_dict
    assert from_file.path == wet_config_path and from_text.path is None
    assert from_file.to_dict()["run"]["rotations"] == 0.5
    # to_toml is the resolved configuration that reads back to itself.
    assert gd.config_from_toml(from_file.to_toml()) == from_file
    assert from_file.with_overrides("run.rotations=2").to_dict()["run"]["rotations"] == 2.0
    assert gd.default_config() == gd.config_from_dict({})
    assert "contact.wall.friction" in gd.config_keys()
    # None: the key's default.
    assert gd.config_from_dict({"run": {"rotations": None}}) == gd.default_config()


@pytest.mark.parametrize("overrides, expected", [
    (["particles.count=-3"], "particles.count"),
    (["run.no_such_key=1"], "no_such_key"),
    (["liquid.liquid_content=-1"], "liquid_content"),
    (["drum.froude=\"fast\""], "froude"),
])
def test_bad_values_raise_the_programs_message(tmp_path, wet_config_path, overrides, expected):
    with pytest.raises(gd.Error) as e:
        gd.load_config(wet_config_path, set=overrides)
    assert expected in str(e.value)
    args = ["fill", wet_config_path, "-o", tmp_path / "bed.txt"]
    for o in overrides:
        args += ["--set", o]
    cli = run_program(*args, check=False)
    assert cli.returncode == 1
    assert cli.stderr.strip() == f"granudrum: error: {e.value}"


def test_a_bad_file_raises_the_programs_message(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[particles]\ncount = 10\nalpha = 0.5\n[nonsense]\nx = 1\n")
    with pytest.raises(gd.Error) as e:
        gd.load_config(bad)
    cli = run_program("fill", bad, "-o", tmp_path / "bed.txt", check=False)
    assert cli.stderr.strip() == f"granudrum: error: {e.value}"
    with pytest.raises(gd.Error, match="nonsense"):
        gd.config_from_toml(bad.read_text())
    with pytest.raises(gd.Error, match="<dict>"):
        gd.config_from_dict({"particles": {"count": 10, "alpha": 0.5}})
    with pytest.raises(gd.Error):
        gd.load_config(tmp_path / "missing.toml")


def test_a_dict_value_toml_cannot_hold_is_refused():
    with pytest.raises(gd.Error, match="'run.rotations': a value of type object"):
        gd.config_from_dict({"run": {"rotations": object()}})
    with pytest.raises(gd.Error, match="not a string"):
        gd.config_from_dict({1: {}})
    import numpy as np
    assert gd.config_from_dict({"run": {"rotations": np.float64(3.0)}}).to_dict()["run"][
        "rotations"] == 3.0


def test_errors_are_one_hierarchy():
    assert issubclass(gd.SimulationError, gd.Error)
    assert issubclass(gd.OutputError, gd.Error)
    assert issubclass(gd.Stopped, gd.Error)
    assert issubclass(gd.Error, Exception)
