"""The detect section's names and checks, importable without torch."""

from __future__ import annotations

from ..config import require, validates
from ..settings import Settings
from .protocol import PROTOCOLS

MODELS = ["rnn", "lstm", "gru", "cnn_lstm", "ae_lstm"]
OUTER = ["loso", "holdout"]  # the subject protocol's headline evaluation


def validate_hparams(name: str, hp: dict, key: str) -> None:
    require(name in MODELS, key, f"one of {', '.join(MODELS)}", name)
    require(int(hp["units"]) >= 1, f"{key}.units", "at least 1", hp["units"])
    require(int(hp["layers"]) >= 1, f"{key}.layers", "at least 1", hp["layers"])
    require(0 <= float(hp["dropout"]) < 1, f"{key}.dropout", "in [0, 1)", hp["dropout"])
    require(float(hp["l2"]) >= 0, f"{key}.l2", "non-negative", hp["l2"])
    require(float(hp["lr"]) > 0, f"{key}.lr", "positive", hp["lr"])
    require(int(hp["batch_size"]) >= 0, f"{key}.batch_size", "0 (full batch) or positive", hp["batch_size"])
    if name == "cnn_lstm":
        require(int(hp["filters"]) >= 1, f"{key}.filters", "at least 1", hp["filters"])
        require(int(hp["kernel"]) >= 1, f"{key}.kernel", "at least 1", hp["kernel"])
    if name == "ae_lstm":
        require(float(hp["ae_weight"]) >= 0, f"{key}.ae_weight", "non-negative", hp["ae_weight"])


@validates
def validate(cfg: Settings) -> None:
    d = cfg.detect
    require(d.protocol in PROTOCOLS, "detect.protocol", f"one of {', '.join(PROTOCOLS)}", d.protocol)
    require(d.folds >= 2, "detect.folds", "at least 2", d.folds)
    require(0 < d.test_size < 1, "detect.test_size", "in (0, 1)", d.test_size)
    require(0 < d.val_fraction < 1, "detect.val_fraction", "in (0, 1)", d.val_fraction)
    require(d.nan_policy in ("impute", "drop"), "detect.nan_policy", "impute or drop", d.nan_policy)
    from ..baseline import METHODS
    from .personal import validate as personal

    personal(cfg)
    m = d.baseline.method
    require(m in METHODS, "detect.baseline.method", f"one of {', '.join(METHODS)}", m)
    require(d.max_epochs >= 1, "detect.max_epochs", "at least 1", d.max_epochs)
    require(d.patience >= 1, "detect.patience", "at least 1", d.patience)
    for m in d.benchmark_models:
        require(m in MODELS, "detect.benchmark_models", f"models from {', '.join(MODELS)}", m)
    for name, hp in d.models.items():
        validate_hparams(name, hp, f"detect.models.{name}")
    require(d.backend in ("loky", "dask"), "detect.backend", "loky or dask", d.backend)
    require(d.connect_timeout_s > 0, "detect.connect_timeout_s", "positive", d.connect_timeout_s)
    s = d.search
    require(
        s.strategy in ("grid", "random", "halving"),
        "detect.search.strategy",
        "grid, random or halving",
        s.strategy,
    )
    require(s.max_epochs >= 1, "detect.search.max_epochs", "at least 1", s.max_epochs)
    h = s.halving
    require(
        1 <= h.min_epochs <= s.max_epochs,
        "detect.search.halving.min_epochs",
        f"1 to detect.search.max_epochs ({s.max_epochs})",
        h.min_epochs,
    )
    require(h.factor >= 2, "detect.search.halving.factor", "at least 2", h.factor)
    for key, values in s.space.items():
        require(isinstance(values, list) and len(values) > 0, f"detect.search.space.{key}", "a non-empty list", values)
    for m in s.models:
        require(m in MODELS, "detect.search.models", f"models from {', '.join(MODELS)}", m)
    require(isinstance(s.top_k, int) and s.top_k >= 0, "detect.search.top_k", "0 or more", s.top_k)
    require(
        isinstance(s.configs, list) and all(isinstance(n, str) for n in s.configs),
        "detect.search.configs",
        "a list of CNM configuration names",
        s.configs,
    )
    if s.configs:
        from ..cnm import by_name, selected

        by_name(s.configs, cfg)  # an unknown name: the nearest valid ones
        swept = {c.name for c in selected(cfg)}
        for name in s.configs:
            require(name in swept, "detect.search.configs", "configurations the sweep runs (cnm.configs)", name)
    require(
        d.calibration in ("platt", "isotonic", "none"),
        "detect.calibration",
        "platt, isotonic or none",
        d.calibration,
    )
    require(d.outer in OUTER, "detect.outer", f"one of {', '.join(OUTER)}", d.outer)
    lo = d.loso
    require(
        isinstance(lo.configs, list) and len(lo.configs) >= 1,
        "detect.loso.configs",
        "a non-empty list of CNM configuration names",
        lo.configs,
    )
    require(
        isinstance(lo.models, list) and len(lo.models) >= 1 and set(lo.models) <= set(MODELS),
        "detect.loso.models",
        f"a non-empty list of models from {', '.join(MODELS)}",
        lo.models,
    )
    require(lo.inner_folds >= 2, "detect.loso.inner_folds", "at least 2", lo.inner_folds)
    require(lo.bootstrap >= 100, "detect.loso.bootstrap", "at least 100 resamples", lo.bootstrap)
