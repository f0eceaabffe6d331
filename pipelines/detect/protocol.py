"""Evaluation protocols: which windows train, validate (early stopping) and test each fold.

``paper``: a stratified hold-out test split, then stratified k-fold CV on the rest;
each fold's training part gives a stratified inner validation split. Windows of
one subject land on both sides, as in the paper.

``subject``: the same structure with subject-grouped splits (hold-out subjects,
``StratifiedGroupKFold`` folds, a grouped inner validation split): no subject is
ever in both training and test, which is what a detector meets on a new driver.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PROTOCOLS = ["paper", "subject"]


@dataclass
class Fold:
    train: np.ndarray
    val: np.ndarray
    test: np.ndarray


@dataclass
class Plan:
    protocol: str
    holdout: np.ndarray  # hold-out test windows
    folds: list[Fold] = field(default_factory=list)


def _inner_split(idx: np.ndarray, y: np.ndarray, groups: np.ndarray, protocol: str, frac: float, seed: int):
    from sklearn.model_selection import GroupShuffleSplit, StratifiedShuffleSplit

    if protocol == "subject" and len(np.unique(groups[idx])) >= 2:
        split = GroupShuffleSplit(n_splits=1, test_size=frac, random_state=seed)
        tr, va = next(split.split(idx, y[idx], groups[idx]))
    else:
        split = StratifiedShuffleSplit(n_splits=1, test_size=frac, random_state=seed)
        tr, va = next(split.split(idx, y[idx]))
    return idx[tr], idx[va]


def make_plan(
    y: np.ndarray, groups: np.ndarray, protocol: str, *, folds: int, test_size: float, val_fraction: float, seed: int
) -> Plan:
    from sklearn.model_selection import GroupShuffleSplit, StratifiedGroupKFold, StratifiedKFold, StratifiedShuffleSplit

    if protocol not in PROTOCOLS:
        raise ValueError(protocol)
    idx = np.arange(len(y))
    if protocol == "subject":
        holdout_split = GroupShuffleSplit(n_splits=1, test_size=test_size, random_state=seed)
        rest, held = next(holdout_split.split(idx, y, groups))
    else:
        holdout_split = StratifiedShuffleSplit(n_splits=1, test_size=test_size, random_state=seed)
        rest, held = next(holdout_split.split(idx, y))
    plan = Plan(protocol, np.sort(held))
    if protocol == "subject":
        k = min(folds, len(np.unique(groups[rest])))
        splitter = StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=seed).split(rest, y[rest], groups[rest])
    else:
        splitter = StratifiedKFold(n_splits=folds, shuffle=True, random_state=seed).split(rest, y[rest])
    for f, (tr, te) in enumerate(splitter):
        train, val = _inner_split(rest[tr], y, groups, protocol, val_fraction, seed + 1 + f)
        plan.folds.append(Fold(np.sort(train), np.sort(val), np.sort(rest[te])))
    return plan


def metrics(y: np.ndarray, prob: np.ndarray, threshold: float = 0.5) -> dict[str, float]:
    from sklearn.metrics import accuracy_score, brier_score_loss, f1_score, precision_score, recall_score, roc_auc_score

    pred = (prob >= threshold).astype(int)
    out = {
        "accuracy": accuracy_score(y, pred),
        "f1": f1_score(y, pred, zero_division=0),
        "precision": precision_score(y, pred, zero_division=0),
        "recall": recall_score(y, pred, zero_division=0),
        "brier": brier_score_loss(y, prob),
    }
    out["roc_auc"] = roc_auc_score(y, prob) if len(np.unique(y)) == 2 else float("nan")
    return {k: float(v) for k, v in out.items()}
