"""Every setting of a config checked at once, when it loads (before any stage runs).

Each stage keeps its own ``validate`` next to the code that reads the settings; this
module only runs them all, so a bad ``evaluate.*`` value fails in the first second,
not after the HRV sweep.
"""

from __future__ import annotations

from .settings import Settings

# Sizes that must fit one machine (memory, disk, time): a value above its bound is refused with
# the reason, before any work, instead of a worker killed for memory an hour later. (The
# replay memory is checked against the machine's memory by train-agent itself.)
SIZE_BOUNDS: dict[str, tuple[float, str]] = {
    "synth.subjects": (1000, "subjects in a synthetic cohort"),
    "synth.trials": (100, "trials per subject"),
    "synth.minutes": (24 * 60, "minutes per trial (a day)"),
    "synth.sampling_rate": (10000, "Hz"),
    "data.sampling_rate": (10000, "Hz (an ECG needs no more)"),
    "sim.episode_s": (3600, "seconds per simulated episode"),
    "evaluate.scenarios": (1_000_000, "scenarios per suite"),
    "evaluate.robustness_scenarios": (1_000_000, "scenarios per robustness point"),
    "evaluate.batch": (1_000_000, "scenarios per simulator batch"),
    "agent.episodes": (1_000_000_000, "training episodes"),
    "agent.num_envs": (4096, "parallel environments"),
    # absurd values at load; whether the runs trained at once fit this machine, train-agent checks
    "agent.buffer_size": (1_000_000_000_000, "transitions per replay memory"),
    "agent.select_scenarios": (1_000_000, "validation scenarios"),
    "download.timeout_s": (3600, "seconds per request"),
    "download.retries": (100, "retries"),
}


def _finite_numbers(node, prefix: str = "") -> None:
    """Every number in the config is finite (YAML's .inf and .nan are never a setting)."""
    import math

    from .errors import ConfigError

    if isinstance(node, dict):
        for k, v in dict.items(node):
            _finite_numbers(v, f"{prefix}{k}.")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _finite_numbers(v, f"{prefix[:-1]}[{i}].")
    elif isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(f"config key '{prefix[:-1]}' must be a finite number, got {node}")


# settings whose default is a value but where null has a documented meaning (default.yaml)
NULLABLE = {
    "cnm.configs",
    "detect.baseline.history_s",
    "detect.phase1_batch_size",
    "agent.demonstrations.min_gap_m",
}


def _no_stray_nulls(cfg: Settings, defaults: dict, prefix: str = "") -> None:
    """null only where the defaults allow it (a null default, or a documented meaning): a null
    elsewhere (``detect.folds: null``) is one clear error, not a TypeError in a stage."""
    from .errors import ConfigError

    for k, d in defaults.items():
        path = f"{prefix}{k}"
        v = dict.get(cfg, k) if isinstance(cfg, dict) else None
        if isinstance(d, dict) and isinstance(v, dict) and d:
            _no_stray_nulls(v, d, f"{path}.")
        elif v is None and d is not None and path not in NULLABLE and not path.startswith("detect.models."):
            raise ConfigError(f"config key '{path}' must not be null (its default is {d!r})")


def _within_bounds(cfg: dict) -> None:
    from .config import require

    for path, (bound, what) in SIZE_BOUNDS.items():
        node = cfg
        for part in path.split("."):
            node = dict.__getitem__(node, part)
        if isinstance(node, (int, float)) and not isinstance(node, bool):
            require(node <= bound, path, f"at most {bound:g} ({what})", node)


def validate_config(cfg: Settings) -> Settings:
    """Run every section's checks; returns ``cfg`` (raises ``ConfigError`` naming the key)."""
    from .agents.settings import validate as agents
    from .cnm import validate as cnm
    from .config import DEFAULT_CONFIG, _read_yaml, require
    from .detect.settings import validate as detect
    from .evaluate import validate as evaluate
    from .features import validate as sweep
    from .monitor import validate as monitor
    from .ranking import validate as ranking
    from .settings import plain
    from .synth import validate as synth
    from .windows import validate as windows

    raw = plain(cfg)  # the YAML's shape (read without marking any key as a stage's read)
    _no_stray_nulls(raw, _read_yaml(DEFAULT_CONFIG))
    _finite_numbers(raw)
    require(
        isinstance(cfg.seed, int) and 0 <= cfg.seed < 2**32,
        "seed",
        "an integer from 0 to 2**32 - 1",
        cfg.seed,
    )
    _within_bounds(raw)
    # checks across sections (the sections' own validators run inside their stages too)
    from .cnm import by_name

    by_name(cfg.detect.loso.configs, cfg)  # unknown names fail here, naming the nearest valid ones
    missing = [f for f in cfg.detect.personal.features if f not in cfg.hrv.features]
    require(not missing, "detect.personal.features", "features that hrv.features computes", missing)
    if cfg.detect.personal.enabled:
        B = cfg.extract.baseline_s
        require(B > 0, "extract.baseline_s", "> 0 while detect.personal.enabled (its model is the baseline's)", B)
    require(
        cfg.detect.personal.cnm in cfg.detect.loso.configs,
        "detect.personal.cnm",
        f"one of detect.loso.configs ({', '.join(cfg.detect.loso.configs)})",
        cfg.detect.personal.cnm,
    )
    n = len(cfg.detect.features or cfg.hrv.features)
    k = cfg.features.top_k
    require(k is None or (isinstance(k, int) and 1 <= k <= n), "features.top_k", f"null or 1 to {n} (the features)", k)
    from .alarm import validate as alarm
    from .baseline import validate as baseline

    alarm(cfg)

    baseline(cfg)  # detect.baseline against extract.baseline_s and hrv.baseline_step_s
    synth(cfg)
    windows(cfg)
    cnm(cfg)
    sweep(cfg)
    ranking(cfg)
    detect(cfg)
    monitor(cfg)
    agents(cfg, [])
    evaluate(cfg, cfg.evaluate.suite, cfg.evaluate.scenarios)  # sim and scenarios included
    return cfg
