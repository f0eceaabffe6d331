"""The final detector (``drowsy train-detector``) and detection over a whole recording
(``drowsy detect``).

The detector artefact holds ``model.pt`` (a ``state_dict``, loaded with
``torch.load(weights_only=True)``) and ``detector.json``: model name and
hyperparameters, feature list, CNM configuration, scaler statistics, decision
threshold and hold-out metrics. Nothing is unpickled.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..baseline import settings as baseline_settings
from ..cache import Artifact, ArtifactStore
from ..config import require
from ..data import Recording, check_ecg_channel
from ..errors import DataError, DrowsyError
from ..hrv import options_from_config as hrv_options
from ..plotting import pyplot
from ..progress import Progress, ensure
from ..reads import stage_function
from ..settings import Settings, plain
from ..stages import cache_params
from .calibration import brier, calibrate, fit_calibration, reliability
from .cv import _settings, window_data
from .models import build_model
from .protocol import _inner_split, make_plan, metrics


@stage_function("detector")
def train_detector(
    cfg: Settings,
    store: ArtifactStore,
    hrv_art: Artifact,
    selection: dict,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Train the selected model on every non-test window; evaluate on the hold-out set."""
    import torch

    from .training import predict_proba

    progress = ensure(progress)
    d = cfg.detect
    params = cache_params(cfg, "detector", selection=selection)

    def build(tmp: Path) -> dict:
        X, y, groups, rows, feats = window_data(hrv_art, cfg)
        plan = make_plan(
            y,
            groups,
            selection["protocol"],
            folds=d.folds,
            test_size=d.test_size,
            val_fraction=d.val_fraction,
            seed=cfg.seed,
        )
        rest = np.setdiff1d(np.arange(len(y)), plan.holdout)
        fit = fit_detector(
            X,
            y,
            groups,
            rest,
            selection["model"],
            selection["hparams"],
            cfg,
            selection["protocol"],
            rows=rows,
            features=feats,
        )
        feats = fit["features"]
        if fit["columns"] is not None:
            X = X[:, :, fit["columns"]]
        net, scaler, threshold, cal = fit["net"], fit["scaler"], fit["threshold"], fit["calibration"]
        raw = predict_proba(net, scaler.transform(X[plan.holdout]), fit["device"])
        prob = calibrate(cal, raw)
        y_hold = y[plan.holdout]
        scores = metrics(y_hold, prob, threshold)
        scores["brier_uncalibrated"] = brier(y_hold, raw)
        rel = pd.DataFrame(
            [
                dict(r, probabilities=k)
                for k, p in (("calibrated", prob), ("uncalibrated", raw))
                for r in reliability(y_hold, p)
            ]
        )
        rel.to_csv(tmp / "reliability.csv", index=False)
        plot_reliability(y_hold, {"uncalibrated": raw, f"calibrated ({cal['method']})": prob}, tmp / "reliability.png")
        torch.save({k: v.cpu() for k, v in net.state_dict().items()}, tmp / "model.pt")
        info = json.loads(hrv_art.file("features.json").read_text())
        meta = detector_meta(hrv_art, cfg, selection["model"], selection["hparams"], fit, selection["protocol"], feats)
        meta.update(holdout_metrics=scores, n_holdout=int(len(y_hold)))
        (tmp / "detector.json").write_text(json.dumps(plain(meta), indent=2, sort_keys=True) + "\n")
        pd.DataFrame(
            {
                "window_id": rows.window_id.iloc[plan.holdout].to_numpy(),
                "label": y_hold,
                "probability": np.round(prob, 6),
            }
        ).to_csv(tmp / "holdout_predictions.csv", index=False)
        cm = plot_holdout(y_hold, prob, threshold, tmp, f"{selection['model'].upper()} + {info['cnm']}")
        return {
            "model": selection["model"],
            "cnm": info["cnm"],
            "threshold": round(float(threshold), 4),
            "calibration": cal["method"],
            "holdout": {k: round(v, 4) for k, v in scores.items()},
            "confusion_matrix": cm,
            "n_holdout": int(len(y_hold)),
            "protocol": selection["protocol"],
        }

    return store.publish("detector", params, {"hrv": hrv_art.key}, build, force=force, progress=progress)


def detector_meta(
    hrv_art: Artifact, cfg: Settings, model: str, hparams: dict, fit: dict, protocol: str, features: list[str]
) -> dict:
    """``detector.json``: everything ``Detector`` needs to rebuild the detector and apply it to a
    new recording (features, capsules, HRV options, scaler, calibration, threshold)."""
    info = json.loads(hrv_art.file("features.json").read_text())
    return {
        "model": model,
        "hparams": hparams,
        "features": list(features),
        "cnm": {k: info[k] for k in ("C", "N", "M", "capsule_starts")} | {"name": info["cnm"]},
        "sampling_rate": cfg.data.sampling_rate,
        "window_s": cfg.extract.window_s,
        # the personal baseline a new recording is judged against (pipelines.baseline)
        "baseline": baseline_settings(cfg),
        "hrv_options": hrv_options(cfg),
        "threshold": fit["threshold"],
        "calibration": fit["calibration"],
        "scaler": fit["scaler"].to_dict(),
        "protocol": protocol,
        "n_train": int(len(fit["train"])),
        "n_val": int(len(fit["val"])),
        "epochs": fit["history"]["epochs"],
        "learning_curve": {k: fit["history"][k] for k in ("train_loss", "val_loss")},
    }


def fit_detector(
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    pool: np.ndarray,
    model: str,
    hparams: dict,
    cfg: Settings,
    protocol: str,
    seed: int | None = None,
    rows: pd.DataFrame | None = None,
    features: list[str] | None = None,
) -> dict:
    """One deployable detector from the windows ``pool`` only: a (grouped, under the subject
    protocol) validation split of the pool stops training early, and the same validation
    windows fit the calibration and then tune the threshold on calibrated probabilities.
    Nothing outside ``pool`` is read. Returns the network, scaler, calibration, threshold, and
    which indices trained and validated. With ``features.top_k`` the features are ranked on the
    training windows (``rows``/``features`` name them) and ``columns`` says which were kept."""
    from .cv import fold_columns
    from .training import fit_scaled, predict_proba

    d = cfg.detect
    seed = cfg.seed if seed is None else seed
    train, val = _inner_split(np.asarray(pool), y, groups, protocol, d.val_fraction, seed + 99)
    columns = None
    if cfg.features.top_k is not None:
        if rows is None or features is None:
            raise ValueError("features.top_k needs the windows' rows and feature names")
        columns = fold_columns(X, rows, features, train, cfg)
        X = X[:, :, columns]
    settings = _settings(cfg)
    net, scaler, hist = fit_scaled(
        X,
        y,
        model,
        hparams,
        train,
        val,
        max_epochs=d.max_epochs,
        patience=d.patience,
        seed=seed,
        device=settings["device"],
    )
    raw_val = predict_proba(net, scaler.transform(X[val]), settings["device"])
    cal = fit_calibration(y[val], raw_val, d.calibration)
    threshold = d.threshold
    if d.tune_threshold:
        threshold = tune_threshold(y[val], calibrate(cal, raw_val), d.threshold)
    return {
        "net": net,
        "scaler": scaler,
        "calibration": cal,
        "threshold": float(threshold),
        "train": train,
        "val": val,
        "history": hist,
        "device": settings["device"],
        "columns": columns,
        "features": [features[i] for i in columns] if columns is not None and features else features,
    }


def tune_threshold(y: np.ndarray, prob: np.ndarray, default: float) -> float:
    """The decision threshold with the best F1 on the validation split (never the test set);
    ties go to the one nearest ``default``. Returns ``default`` when the split has one class."""
    from sklearn.metrics import f1_score

    if len(np.unique(y)) < 2:
        return float(default)
    candidates = np.unique(np.round(prob, 4))
    scores = [(f1_score(y, (prob >= c).astype(int), zero_division=0), -abs(c - default), c) for c in candidates]
    return float(max(scores)[2])


def plot_holdout(y: np.ndarray, prob: np.ndarray, threshold: float, out: Path, title: str) -> list[list[int]]:
    plt = pyplot()
    from sklearn.metrics import auc, confusion_matrix, precision_recall_curve, roc_curve

    pred = (prob >= threshold).astype(int)
    cm = confusion_matrix(y, pred, labels=[0, 1])
    fig, ax = plt.subplots(figsize=(4.2, 3.8))
    ax.imshow(cm, cmap="Blues")
    for i in range(2):
        for j in range(2):
            ax.text(
                j,
                i,
                str(cm[i, j]),
                ha="center",
                va="center",
                fontsize=14,
                color="white" if cm[i, j] > cm.max() / 2 else "black",
            )
    ax.set_xticks([0, 1], ["NSRW", "DEW"])
    ax.set_yticks([0, 1], ["NSRW", "DEW"])
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title(f"hold-out confusion matrix\n{title}", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "confusion_matrix.png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.8))
    if len(np.unique(y)) == 2:
        fpr, tpr, _ = roc_curve(y, prob)
        axes[0].plot(fpr, tpr, label=f"AUC {auc(fpr, tpr):.3f}")
        prec, rec, _ = precision_recall_curve(y, prob)
        axes[1].plot(rec, prec, label=f"AP area {auc(rec, prec):.3f}")
    axes[0].plot([0, 1], [0, 1], "k--", lw=0.8)
    axes[0].set(xlabel="false positive rate", ylabel="true positive rate", title="ROC (hold-out)")
    axes[1].set(xlabel="recall", ylabel="precision", title="precision-recall (hold-out)")
    for a in axes:
        a.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "roc_pr.png", dpi=120, metadata={"Software": None})
    plt.close(fig)
    return cm.tolist()


def plot_reliability(y: np.ndarray, probs: dict[str, np.ndarray], path: Path) -> None:
    """Reliability diagram (observed fraction of drowsy windows per predicted-probability bin)."""
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(4.6, 4.2))
    ax.plot([0, 1], [0, 1], "k--", lw=0.8, label="perfectly calibrated")
    for name, p in probs.items():
        rows = reliability(y, p)
        ax.plot(
            [r["mean_predicted"] for r in rows],
            [r["observed"] for r in rows],
            "o-",
            label=f"{name}: Brier {brier(y, p):.3f}",
        )
    ax.set(xlabel="predicted P(drowsy)", ylabel="observed fraction drowsy", xlim=(0, 1), ylim=(0, 1))
    ax.set_title("reliability (hold-out windows)", fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


class Detector:
    """A loaded detector: features, scaler, network, threshold."""

    def __init__(self, art: Artifact, meta_file: str = "detector.json", model_file: str = "model.pt"):
        """The final detector of a ``detector`` artefact, or (``meta_file``/``model_file``) one of
        the outer-fold detectors a ``loso`` artefact keeps."""
        import torch

        self.meta = json.loads(art.file(meta_file).read_text())
        for key in ("model", "hparams", "features", "cnm", "scaler", "threshold", "sampling_rate"):
            if key not in self.meta:
                raise DrowsyError(f"{art.path}: detector.json lacks '{key}' (not a drowsy detector artefact)")
        from .training import SequenceScaler

        self.scaler = SequenceScaler.from_dict(self.meta["scaler"])
        if len(self.scaler.mean) != len(self.meta["features"]):
            raise DrowsyError(
                f"{art.path}: detector feature set mismatch: scaler has {len(self.scaler.mean)} "
                f"features, the feature list {len(self.meta['features'])}"
            )
        self.net = build_model(self.meta["model"], len(self.meta["features"]), self.meta["hparams"])
        state = torch.load(art.file(model_file), map_location="cpu", weights_only=True)
        try:
            self.net.load_state_dict(state)
        except RuntimeError as exc:
            raise DrowsyError(
                f"{art.path}: model.pt does not fit the {self.meta['model']} network described in "
                f"detector.json ({str(exc).splitlines()[0]})"
            ) from None
        self.net.eval()

    def check_features(self, features: list[str], source: str) -> None:
        if list(features) != list(self.meta["features"]):
            raise DrowsyError(
                f"{source}: features {', '.join(features)} do not match the detector's "
                f"({', '.join(self.meta['features'])}): detector artefact from another feature set"
            )

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Calibrated P(drowsy) per window (the probability the threshold was tuned on)."""
        from .training import predict_proba

        return calibrate(self.meta.get("calibration"), predict_proba(self.net, self.scaler.transform(X)))


def detect_recording(
    path: str | Path, detector: Detector, cfg: Settings, *, overlap: float, progress: Progress | None = None
) -> tuple[pd.DataFrame, Recording]:
    """Slide 2-minute windows over a whole recording; returns the drowsiness timeline θ(t) and the
    recording it was computed on."""
    from ..data import read_recording
    from ..monitor import DrowsinessMonitor

    require(0 <= overlap < 1, "--overlap", "in [0, 1)", overlap)
    meta = detector.meta
    fs = float(meta["sampling_rate"])
    rec = read_recording(
        path, sampling_rate=fs, ecg_channel=cfg.data.ecg_channel, event_annotation=cfg.data.event_annotation
    )
    L = int(round(meta["window_s"] * fs))
    if rec.ecg.size < L:
        raise DataError(
            f"{path}: recording is {rec.duration_s:.0f} s long, shorter than one {meta['window_s']:.0f} s window"
        )
    check_baseline_fits(meta, rec.duration_s, str(path))
    check_ecg_channel(rec)
    stride = max(1, int(round(L * (1 - overlap))))
    # the monitor's engine on the whole recording: the live `drowsy monitor` gives these numbers
    mon = DrowsinessMonitor(detector, cfg, stride=stride)
    updates = mon.push(rec.ecg) + mon.close()
    prob = np.array([u.probability for u in updates])
    return pd.DataFrame(
        {
            "time_s": [u.time_s for u in updates],
            "window_start_s": [u.window_start_s for u in updates],
            "probability": np.round(prob, 6),
            # θ unknown (bad signal, too few beats) is not a drowsy decision
            "decision": np.nan_to_num(prob >= meta["threshold"], nan=0).astype(int),
            "hr_bpm": np.round([u.hr_bpm for u in updates], 2),
            "quality": [u.quality for u in updates],
        }
    ), rec


def check_baseline_fits(meta: dict, duration_s: float, source: str) -> None:
    """A recording too short for the detector's baseline period plus one window: one clear line
    (never a silent fallback to another driver's level)."""
    base = meta.get("baseline") or {"method": "none"}
    if base["method"] == "none":
        return
    need = float(base["baseline_s"]) + float(meta["window_s"])
    if duration_s < need:
        raise DataError(
            f"{source}: recording is {duration_s:.0f} s long; the detector judges each driver against their own "
            f"first {base['baseline_s']:g} s (detect.baseline {base['method']}), so it needs at least {need:g} s"
        )


def plot_timeline(timeline: pd.DataFrame, events_s: np.ndarray, threshold: float, path: Path, title: str) -> None:
    plt = pyplot()

    fig, ax = plt.subplots(figsize=(11, 3.2))
    ax.plot(timeline.time_s / 60, timeline.probability, lw=1, label="P(drowsy)")
    ax.fill_between(timeline.time_s / 60, 0, timeline.decision, step="mid", alpha=0.15, label="detected drowsy")
    ax.axhline(threshold, color="k", lw=0.7, ls="--", label=f"threshold {threshold:.2f}")
    for i, e in enumerate(events_s):
        ax.axvline(e / 60, color="tab:red", lw=0.8, alpha=0.8, label="button press" if i == 0 else None)
    ax.set(xlabel="time (min)", ylabel="P(drowsy)", ylim=(0, 1.02), title=title)
    ax.legend(loc="upper left", ncols=3, fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
