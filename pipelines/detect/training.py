"""Fitting one sequence classifier: standardisation fitted on training windows only,
Adam, mini-batches (or full-batch epochs), early stopping on a validation split with
the best weights restored. Seeded: the same seed gives the same weights."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import torch
from torch import nn

from .models import build_model, l2_penalty


@dataclass
class SequenceScaler:
    """Per-feature standardisation (and median imputation) fitted on training windows.

    The statistics pool every capsule of the training windows (sklearn's
    StandardScaler over the flattened N x F rows); NaNs are imputed with the
    training median before scaling when ``impute`` is set.
    """

    mean: np.ndarray
    scale: np.ndarray
    median: np.ndarray

    @classmethod
    def fit(cls, X: np.ndarray) -> SequenceScaler:
        rows = X.reshape(-1, X.shape[-1]).astype(np.float64)
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                median = np.nanmedian(rows, axis=0)
        median = np.where(np.isfinite(median), median, 0.0)
        filled = np.where(np.isnan(rows), median, rows)
        mean = filled.mean(axis=0)
        scale = filled.std(axis=0)
        scale = np.where(scale > 0, scale, 1.0)
        return cls(mean, scale, median)

    def transform(self, X: np.ndarray) -> np.ndarray:
        filled = np.where(np.isnan(X), self.median, X)
        return ((filled - self.mean) / self.scale).astype(np.float32)

    def to_dict(self) -> dict:
        return {"mean": self.mean.tolist(), "scale": self.scale.tolist(), "median": self.median.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> SequenceScaler:
        return cls(np.asarray(d["mean"]), np.asarray(d["scale"]), np.asarray(d["median"]))


@contextmanager
def seeded(seed: int, device: str = "cpu") -> Iterator[torch.Generator]:
    """Weight initialisation and dropout draw from torch's global generator, seeded here inside
    ``fork_rng``: the caller's random state is the same after the block as before it (no
    process-wide seeding). Yields the generator of the mini-batch order."""
    devices = [torch.device(device).index or 0] if str(device).startswith("cuda") else []
    with torch.random.fork_rng(devices=devices):
        torch.manual_seed(seed)
        yield torch.Generator().manual_seed(seed)


def fit_model(
    name: str,
    hp: dict,
    X_train: np.ndarray,
    y_train: np.ndarray,
    X_val: np.ndarray,
    y_val: np.ndarray,
    *,
    max_epochs: int,
    patience: int,
    seed: int,
    device: str = "cpu",
):
    """Train one model on standardised arrays; returns (model, history)."""
    with seeded(seed, device) as gen:
        return _fit(name, hp, X_train, y_train, X_val, y_val, max_epochs, patience, gen, device)


def _fit(name, hp, X_train, y_train, X_val, y_val, max_epochs, patience, gen, device):
    model = build_model(name, X_train.shape[-1], hp).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=float(hp["lr"]))
    bce = nn.BCEWithLogitsLoss()
    Xt = torch.from_numpy(X_train).to(device)
    yt = torch.from_numpy(y_train.astype(np.float32)).to(device)
    Xv = torch.from_numpy(X_val).to(device)
    yv = torch.from_numpy(y_val.astype(np.float32)).to(device)
    batch = int(hp["batch_size"]) or len(Xt)
    ae_weight = float(hp.get("ae_weight", 0.0))
    l2 = float(hp["l2"])
    best, best_state, wait, history, train_curve = np.inf, None, 0, [], []
    for _epoch in range(max_epochs):
        model.train()
        order = torch.randperm(len(Xt), generator=gen)
        seen, total = 0, 0.0
        for start in range(0, len(Xt), batch):
            idx = order[start : start + batch].to(device)
            logit, recon = model(Xt[idx])
            loss = bce(logit, yt[idx]) + l2 * l2_penalty(model)
            if recon is not None and ae_weight:
                loss = loss + ae_weight * ((recon - Xt[idx]) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
            seen += len(idx)
        train_curve.append(total / max(1, seen))
        model.eval()
        with torch.no_grad():
            val_logit, _ = model(Xv)
            val_loss = float(bce(val_logit, yv))
        history.append(val_loss)
        if val_loss < best - 1e-6:
            best, wait = val_loss, 0
            best_state = {k: v.detach().clone() for k, v in model.state_dict().items()}
        else:
            wait += 1
            if wait >= patience:
                break
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    return model, {
        "epochs": len(history),
        "best_val_loss": best,
        "train_loss": [round(v, 6) for v in train_curve],  # per epoch (the training objective)
        "val_loss": [round(v, 6) for v in history],  # per epoch (BCE on the early-stopping split)
    }


def fit_scaled(X, y, model: str, hp: dict, train, val, *, max_epochs: int, patience: int, seed: int, device: str):
    """The scaler fitted on the ``train`` windows only, then ``fit_model`` on the standardised
    ``train`` windows with early stopping on ``val``: (network, scaler, history)."""
    scaler = SequenceScaler.fit(X[train])
    net, hist = fit_model(
        model,
        hp,
        scaler.transform(X[train]),
        y[train],
        scaler.transform(X[val]),
        y[val],
        max_epochs=max_epochs,
        patience=patience,
        seed=seed,
        device=device,
    )
    return net, scaler, hist


def predict_proba(model: nn.Module, X: np.ndarray, device: str = "cpu") -> np.ndarray:
    model.eval()
    with torch.no_grad():
        logit, _ = model(torch.from_numpy(X).to(device))
    return torch.sigmoid(logit).cpu().numpy().astype(np.float64)
