"""TensorBoard runs carry exactly the values of the CSV logs and the detector's learning curve."""

import json
import sys

import numpy as np
import pandas as pd
import pytest

from pipelines.cache import ArtifactStore
from pipelines.errors import DrowsyError

pytest.importorskip("tensorboard", reason="the optional tensorboard extra is not installed")
from pipelines.tensorboard import check_available, read_scalars, write_agent_run, write_detector_run  # noqa: E402


def test_agent_run_scalars_are_the_log_values(tmp_path):
    from pipelines.agents.stage import train_one
    from test_agents import small_cfg

    art = train_one(small_cfg(episodes=6, checkpoint_every=0), ArtifactStore(tmp_path / "art"), "dd-dqn", 0)
    run = write_agent_run(tmp_path / "tb", "agent-dd-dqn", art.path)
    scalars = read_scalars(run)
    log = pd.read_csv(art.path / "log.csv")
    for col in ("return", "epsilon", "length", "collision"):
        steps, values = zip(*scalars[f"train/{col}"])
        assert list(steps) == log.episode.tolist()
        assert np.allclose(values, log[col].astype(float), rtol=1e-6)
    finite = log["loss"].dropna()
    assert [s for s, _ in scalars["train/loss"]] == log.episode[finite.index].tolist()
    again = read_scalars(write_agent_run(tmp_path / "tb", "agent-dd-dqn", art.path))
    assert len(again["train/return"]) == len(log)  # a rerun replaces the run, it does not append


def test_detector_run_is_its_learning_curve(trained, tmp_path):
    _, _, _, det = trained
    meta = json.loads(det.file("detector.json").read_text())
    curve = meta["learning_curve"]
    assert len(curve["val_loss"]) == len(curve["train_loss"]) == meta["epochs"] >= 2
    scalars = read_scalars(write_detector_run(tmp_path / "tb", "detector", det.path))
    assert np.allclose([v for _, v in scalars["detector/val_loss"]], curve["val_loss"], rtol=1e-6)
    assert [s for s, _ in scalars["detector/train_loss"]] == list(range(1, meta["epochs"] + 1))
    holdout = json.loads(det.file("summary.json").read_text())["holdout"]
    assert scalars["holdout/roc_auc"][0][1] == pytest.approx(holdout["roc_auc"], rel=1e-6)


def test_missing_extra_is_named(monkeypatch):
    monkeypatch.setitem(sys.modules, "torch.utils.tensorboard", None)
    with pytest.raises(DrowsyError, match=r"--tensorboard needs the optional 'tensorboard' extra"):
        check_available()
