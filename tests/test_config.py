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


def test_a_repeated_section_is_rejected_with_both_lines(tmp_path):
    from pipelines.errors import ConfigError

    p = tmp_path / "dup.yaml"
    p.write_text("detect:\n  max_epochs: 8\nseed: 1\ndetect:\n  patience: 3\n")
    with pytest.raises(ConfigError, match=r"dup.yaml: duplicate key 'detect' \(line 4; first at line 1\)"):
        load_config(p)
    p.write_text("agent:\n  gamma: 0.9\n  gamma: 0.99\n")
    with pytest.raises(ConfigError, match=r"duplicate key 'gamma' \(line 3; first at line 2\)"):
        load_config(p)


def test_shipped_profiles_by_name_and_starter_profile(tmp_path):
    from pipelines.config import profiles, starter_profile
    from pipelines.errors import ConfigError

    assert {"default", "quick", "paper"} <= set(profiles())
    assert load_config("quick") == load_config(ROOT / "configs" / "quick.yaml")
    with pytest.raises(ConfigError, match="--config quik: no shipped profile"):
        load_config("quik")
    starter = tmp_path / "mine.yaml"
    starter.write_text(starter_profile())
    assert load_config(starter) == load_config(None)  # changes nothing until uncommented
    text = starter.read_text().replace("# seed: 0", "seed: 5", 1)
    starter.write_text(text)
    assert load_config(starter)["seed"] == 5


def test_open_mappings_take_the_users_keys_and_are_replaced_whole(tmp_path):
    """agent.algo_seeds and agent.training_scenario are keyed by the user (an algorithm, a family):
    any known name is accepted and a profile's mapping replaces the default's, where a section
    merges key by key and refuses an unknown key."""
    from pipelines.checks import validate_config

    cfg = load_config(None, {"agent": {"algo_seeds": {"dqn": [0, 1]}}})
    assert cfg.agent.algo_seeds == {"dqn": [0, 1]}  # dd-dqn's five seeds are not merged back in
    validate_config(cfg)
    profile = tmp_path / "p.yaml"
    profile.write_text("agent:\n  training_scenario: {cut_in: {gap_fraction: [0.2, 0.4]}}\n")
    cfg = load_config(profile)
    again = merge(cfg, {"agent": {"training_scenario": {"low_friction_stop": {"mu": [0.5]}}}}, "test")
    assert again.agent.training_scenario == {"low_friction_stop": {"mu": [0.5]}}
    assert merge(cfg, {"agent": {"training_scenario": {}}}, "test").agent.training_scenario == {}
    with pytest.raises(ConfigError, match="agent.algo_seeds"):
        validate_config(load_config(None, {"agent": {"algo_seeds": {"ppo": [0]}}}))
    with pytest.raises(ConfigError, match="agent.demonstrations.expertise"):
        load_config(None, {"agent": {"demonstrations": {"expertise": 1}}})
