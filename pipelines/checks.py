"""Every setting of a config checked at once, when it loads (before any stage runs).

Each stage keeps its own ``validate`` next to the code that reads the settings; this
module only runs them all, so a bad ``evaluate.*`` value fails in the first second,
not after the HRV sweep.
"""

from __future__ import annotations


def validate_config(cfg: dict) -> dict:
    """Run every section's checks; returns ``cfg`` (raises ``ConfigError`` naming the key)."""
    from .agents.settings import validate as agents
    from .cnm import validate as cnm
    from .config import require
    from .detect.settings import validate as detect
    from .evaluate import validate as evaluate
    from .features import validate as sweep
    from .monitor import validate as monitor
    from .ranking import validate as ranking
    from .synth import validate as synth
    from .windows import validate as windows

    require(isinstance(cfg["seed"], int) and cfg["seed"] >= 0, "seed", "a non-negative integer", cfg["seed"])
    # checks across sections (the sections' own validators run inside their stages too)
    from .cnm import by_name

    by_name(cfg["detect"]["loso"]["configs"], cfg)  # unknown names fail here, naming the nearest valid ones
    missing = [f for f in cfg["detect"]["personal"]["features"] if f not in cfg["hrv"]["features"]]
    require(not missing, "detect.personal.features", "features that hrv.features computes", missing)
    if cfg["detect"]["personal"]["enabled"]:
        B = cfg["extract"]["baseline_s"]
        require(B > 0, "extract.baseline_s", "> 0 while detect.personal.enabled (its model is the baseline's)", B)
    require(
        cfg["detect"]["personal"]["cnm"] in cfg["detect"]["loso"]["configs"],
        "detect.personal.cnm",
        f"one of detect.loso.configs ({', '.join(cfg['detect']['loso']['configs'])})",
        cfg["detect"]["personal"]["cnm"],
    )
    n = len(cfg["detect"]["features"] or cfg["hrv"]["features"])
    k = cfg["features"]["top_k"]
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
    evaluate(cfg, cfg["evaluate"]["suite"], cfg["evaluate"]["scenarios"])  # sim and scenarios included
    return cfg
