"""Typed settings: one frozen class per section of configs/default.yaml, generated from it."""

from __future__ import annotations

import dataclasses
import pickle

import pytest

from pipelines.config import load_config, merge
from pipelines.errors import ConfigError
from pipelines.reads import TrackedConfig, stage_function
from pipelines.settings import Section, Settings, plain
from pipelines.settings.generate import TARGET, render


def test_the_generated_classes_are_the_yaml_s_shape():
    """``sections/`` is what ``python -m pipelines.settings.generate`` writes from the YAML now:
    a key added to default.yaml without regenerating fails here."""
    from pipelines.config import DEFAULT_CONFIG, _read_yaml

    files = render(_read_yaml(DEFAULT_CONFIG))
    assert {p.name for p in TARGET.glob("*.py")} == set(files)
    for name, text in files.items():
        assert (TARGET / name).read_text() == text, name


def test_a_config_is_typed_frozen_and_reads_the_same_by_attribute_and_by_key():
    cfg = load_config("configs/quick.yaml")
    assert isinstance(cfg, Settings) and isinstance(cfg.detect.loso, Section)
    assert cfg.detect.loso.configs == cfg["detect"]["loso"]["configs"] == ["C6400_N6_M72", "C10240_N2_M50"]
    assert cfg.agent.algo_seeds["dd-dqn"] == [0, 1]  # a mapping keyed by names stays a mapping
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.detect.folds = 7  # type: ignore[misc]
    with pytest.raises(KeyError):
        cfg["detect"]["no_such_key"]
    # the YAML's shape round-trips, and pickles for worker processes
    assert Settings.from_dict(plain(cfg)) == cfg
    assert pickle.loads(pickle.dumps(cfg)) == cfg


def test_a_changed_setting_is_a_new_object_checked_like_the_yaml():
    cfg = load_config(None)
    other = merge(cfg, {"detect": {"folds": 3}}, "test")
    assert isinstance(other, Settings) and other.detect.folds == 3 and cfg.detect.folds != 3
    assert other.detect.loso == cfg.detect.loso  # untouched sections are equal
    with pytest.raises(ConfigError, match="detect.foldz"):
        merge(cfg, {"detect": {"foldz": 3}}, "test")
    with pytest.raises(ConfigError, match="detect.folds' expects a number"):
        merge(cfg, {"detect": {"folds": "three"}}, "test")


def test_attribute_reads_inside_a_stage_are_recorded_for_its_key():
    log: set = set()
    cfg = TrackedConfig(load_config(None), log)

    @stage_function("evaluate")
    def body(c):
        return c.evaluate.batch, c.sim.dt

    body(cfg)
    assert {("evaluate", "evaluate.batch"), ("evaluate", "sim.dt")} <= log
    assert isinstance(pickle.loads(pickle.dumps(cfg)), Settings)  # a worker gets a plain Settings
