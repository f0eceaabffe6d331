"""Training curves in TensorBoard, written from the artefacts' logs.

The CSV logs and ``detector.json`` stay the source of truth; this module turns them into
TensorBoard event files (``torch.utils.tensorboard``; the optional ``tensorboard`` extra), one
run per artefact, so cached runs appear as well as fresh ones and a rerun writes the same
curves. Scalar names:

* agent runs (step = episode): ``train/return``, ``train/return_mean10``, ``train/length``,
  ``train/collision``, ``train/kept_up``, ``train/time_below_dmin_s``, ``train/epsilon``,
  ``train/loss``; the validation selection trace: ``val/success``, ``val/return``.
* detector runs (step = epoch): ``detector/train_loss``, ``detector/val_loss``; the hold-out
  metrics at step 0: ``holdout/<metric>``.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import DrowsyError

AGENT_COLUMNS = ("return", "return_mean10", "length", "collision", "kept_up", "time_below_dmin_s", "epsilon", "loss")


def check_available() -> None:
    """Fail before any work when the extra is missing."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError:
        raise DrowsyError(
            "--tensorboard needs the optional 'tensorboard' extra (pip install 'drowsy[tensorboard]')"
        ) from None


def _writer(logdir: Path, run: str):
    from torch.utils.tensorboard import SummaryWriter

    target = Path(logdir) / run
    if target.exists():  # a rerun replaces the run's curves instead of appending duplicates
        shutil.rmtree(target)
    return SummaryWriter(log_dir=str(target))


def write_agent_run(logdir: str | Path, run: str, art_path: str | Path) -> Path:
    """One agent artefact's ``log.csv`` (and ``selection.csv``) as TensorBoard scalars."""
    art_path = Path(art_path)
    log = pd.read_csv(art_path / "log.csv")
    w = _writer(Path(logdir), run)
    try:
        for col in AGENT_COLUMNS:
            if col not in log:
                continue
            for ep, v in zip(log["episode"], log[col].astype(float)):
                if np.isfinite(v):
                    w.add_scalar(f"train/{col}", float(v), int(ep))
        sel = art_path / "selection.csv"
        if sel.is_file():
            trace = pd.read_csv(sel)
            for ep, s, r in zip(trace["episode"], trace["val_success"], trace["val_return"]):
                w.add_scalar("val/success", float(s), int(ep))
                w.add_scalar("val/return", float(r), int(ep))
    finally:
        w.close()
    return Path(logdir) / run


def write_detector_run(logdir: str | Path, run: str, art_path: str | Path) -> Path:
    """A detector artefact's learning curve (per epoch) and hold-out metrics."""
    art_path = Path(art_path)
    meta = json.loads((art_path / "detector.json").read_text())
    curve = meta.get("learning_curve") or {}
    w = _writer(Path(logdir), run)
    try:
        for name in ("train_loss", "val_loss"):
            for epoch, v in enumerate(curve.get(name, []), start=1):
                w.add_scalar(f"detector/{name}", float(v), epoch)
        summary = art_path / "summary.json"
        if summary.is_file():
            holdout = json.loads(summary.read_text()).get("holdout", {})
            for k, v in holdout.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v):
                    w.add_scalar(f"holdout/{k}", float(v), 0)
    finally:
        w.close()
    return Path(logdir) / run


def read_scalars(run_dir: str | Path) -> dict[str, list[tuple[int, float]]]:
    """What TensorBoard will show for a run: ``{tag: [(step, value), ...]}``."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(run_dir))
    acc.Reload()
    return {tag: [(e.step, e.value) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]}
