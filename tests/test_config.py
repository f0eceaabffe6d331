import pytest

from conftest import ROOT
from pipelines.config import DEFAULT_CONFIG, load_config, merge
from pipelines.errors import ConfigError


def write(tmp_path, text):
    p = tmp_path / "profile.yaml"
    p.write_text(text)
    return p


def test_profiles_load_and_override_only_what_they_list():
    default = load_config(None)
    quick = load_config(ROOT / "configs" / "quick.yaml")
    paper = load_config(ROOT / "configs" / "paper.yaml")
    assert quick["synth"]["subjects"] < default["synth"]["subjects"]
    assert quick["extract"] == default["extract"]
    assert paper["synth"]["minutes"] == 120.0


def test_unknown_key_is_named(tmp_path):
    p = write(tmp_path, "extract:\n  window_sec: 60\n")
    with pytest.raises(ConfigError, match=r"unknown config key 'extract.window_sec'"):
        load_config(p)


def test_wrong_type_is_named(tmp_path):
    p = write(tmp_path, "synth:\n  subjects: ten\n")
    with pytest.raises(ConfigError, match=r"'synth.subjects' expects a number, got string"):
        load_config(p)
    p = write(tmp_path, "synth:\n  subjects: 2.5\n")  # an integer setting refuses a fraction
    with pytest.raises(ConfigError, match="synth.subjects"):
        load_config(p)
    p = write(tmp_path, "extract: [1, 2]\n")
    with pytest.raises(ConfigError, match="'extract' expects a mapping"):
        load_config(p)


def test_float_setting_accepts_integer_and_null_default_accepts_any(tmp_path):
    p = write(tmp_path, "extract:\n  window_s: 60\ndata:\n  ecg_channel: EKG\n")
    cfg = load_config(p)
    assert cfg["extract"]["window_s"] == 60.0 and isinstance(cfg["extract"]["window_s"], float)
    assert cfg["data"]["ecg_channel"] == "EKG"


def test_invalid_yaml_and_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(write(tmp_path, "extract: [unclosed\n"))
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.yaml")


def test_merge_does_not_mutate_defaults():
    base = load_config(DEFAULT_CONFIG)
    merged = merge(base, {"seed": 5}, "test")
    assert merged["seed"] == 5 and base["seed"] == 0
