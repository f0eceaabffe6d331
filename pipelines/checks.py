"""Every setting of a config checked at once, when it loads (before any stage runs).

Each stage keeps its own ``validate`` next to the code that reads the settings; this
module only runs them all, so a bad ``evaluate.*`` value fails in the first second,
not after the HRV sweep.
"""

from __future__ import annotations

import functools

from .config import OPEN_MAPPINGS
from .settings import Settings

# Sizes that must fit one machine (memory, disk, time): a value above its bound is refused with
# the reason, before any work, instead of a worker killed for memory an hour later. (The
# replay memory is checked against the machine's memory by train-agent itself.) A user whose
# machine can take more lifts them for one command: `drowsy --no-size-limits ...`
# (``lift_size_bounds``); the domains (finite, positive, ...) still hold.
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
    "evaluate.rollout_slots": (10_000_000, "scenarios per simulator call"),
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
        if isinstance(d, dict) and isinstance(v, dict) and d and path not in OPEN_MAPPINGS:
            _no_stray_nulls(v, d, f"{path}.")
        elif v is None and d is not None and path not in NULLABLE and not path.startswith("detect.models."):
            raise ConfigError(f"config key '{path}' must not be null (its default is {d!r})")


_BOUNDS = {"lifted": False}


def lift_size_bounds(lifted: bool = True) -> None:
    """``--no-size-limits``: this process checks no ``SIZE_BOUNDS`` (a config's keys and the count
    options alike)."""
    _BOUNDS["lifted"] = lifted


def size_bounds_lifted() -> bool:
    return _BOUNDS["lifted"]


def _within_bounds(cfg: dict) -> None:
    from .config import require

    if _BOUNDS["lifted"]:
        return
    for path, (bound, what) in SIZE_BOUNDS.items():
        node = cfg
        for part in path.split("."):
            node = dict.__getitem__(node, part)
        if isinstance(node, (int, float)) and not isinstance(node, bool):
            require(node <= bound, path, f"at most {bound:g} ({what}; --no-size-limits lifts this bound)", node)


@functools.lru_cache(maxsize=4)
def _defaults(path: str) -> dict:
    """The default profile's YAML, read once per process (only read here, never changed)."""
    from pathlib import Path

    from .config import _read_yaml

    return _read_yaml(Path(path))


def validate_config(cfg: Settings) -> Settings:
    """Run every section's checks; returns ``cfg`` (raises ``ConfigError`` naming the key)."""
    from .agents.settings import validate as agents
    from .cnm import validate as cnm
    from .config import DEFAULT_CONFIG, require
    from .detect.settings import validate as detect
    from .evaluate import validate as evaluate
    from .features import validate as sweep
    from .monitor import validate as monitor
    from .ranking import validate as ranking
    from .settings import plain
    from .synth import validate as synth
    from .windows import validate as windows

    raw = plain(cfg)  # the YAML's shape (read without marking any key as a stage's read)
    defaults = _defaults(str(DEFAULT_CONFIG))
    _no_stray_nulls(raw, defaults)
    _finite_numbers(raw)
    require(
        isinstance(cfg.seed, int) and 0 <= cfg.seed < 2**32,
        "seed",
        "an integer from 0 to 2**32 - 1",
        cfg.seed,
    )
    _within_bounds(raw)
    _within_domains(raw, defaults)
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


# The domain of every numeric setting of the defaults, declared once (first matching pattern
# wins; ``tests/test_domains.py`` requires every numeric key of default.yaml to match one, the
# three profiles to lie inside, and a value outside each to be refused naming its key). The
# sections' validators add the checks across keys (a range's order, one key against another).
#   count: integer >= 0 · positive_int: integer >= 1 · positive: > 0 · nonneg: >= 0
#   unit: [0, 1] · open_unit: (0, 1) · finite: any finite number
#   positive_pair / nonneg_pair / finite_pair / unit_pair: two numbers of that kind
#   positive_list / nonneg_list / unit_list / count_list / positive_int_list: a list of them
#   positive_pairs: a list of positive pairs
DOMAINS: tuple[tuple[str, str], ...] = (
    ("seed", "count"),
    ("*.n_jobs", "count"),
    ("detect.phase1_batch_size", "count"),
    ("agent.seed_batch", "count"),
    ("agent.select_final", "count"),
    ("agent.select_every", "count"),
    ("agent.guided_episodes", "count"),
    ("agent.demonstrations.episodes", "count"),
    ("agent.demonstrations.pretrain_updates", "count"),
    ("agent.learning_starts", "count"),
    ("agent.select_after", "count"),
    ("agent.epsilon_decay_episodes", "count"),
    ("agent.seeds", "count_list"),
    ("agent.algo_seeds.*", "count_list"),
    ("download.retries", "count"),
    ("sim.radar.clutter_*", "count"),
    ("cnm.decimals", "count"),
    ("hrv.bands.*", "nonneg_pair"),
    ("cnm.capsule_s", "positive_pair"),
    ("cnm.capsules", "positive_pair"),
    ("synth.lf_hz", "positive_pair"),
    ("synth.resp_hz", "positive_pair"),
    ("synth.r_amp_mv", "positive_pair"),
    ("synth.events_per_hour", "nonneg_pair"),
    ("synth.drowsy.episode_s", "positive_pair"),
    ("synth.drowsy.ramp_s", "nonneg_pair"),
    ("synth.drowsy.press_latency_s", "finite_pair"),
    ("synth.drowsy.hr_change_bpm", "finite_pair"),
    ("synth.drowsy.log_hf_gain", "finite_pair"),
    ("synth.drowsy.log_lf_gain", "finite_pair"),
    ("synth.drowsy.resp_slowing", "finite_pair"),
    ("synth.nuisance.period_s", "positive_pair"),
    ("synth.noise.artefact_s", "positive_pair"),
    ("synth.time_on_task.*", "finite"),
    ("synth.hr_mean_bpm", "positive"),
    ("synth.hrv_between_subject_sd", "nonneg"),
    ("synth.ectopic_per_beat", "unit"),
    ("synth.noise.*", "nonneg"),
    ("synth.nuisance.*", "nonneg"),
    ("synth.*_ms", "nonneg"),
    ("synth.hr_sd_bpm", "nonneg"),
    ("synth.events_*_s", "nonneg"),
    ("synth.drowsy.recovery_s", "nonneg"),
    ("synth.subjects", "positive_int"),
    ("synth.trials", "positive_int"),
    ("synth.minutes", "positive"),
    ("*.sampling_rate", "positive"),
    ("download.chunk_bytes", "positive_int"),
    ("download.timeout_s", "positive"),
    ("monitor.min_beats", "positive_int"),
    ("monitor.rate_tolerance", "open_unit"),
    ("monitor.lsl_gap_s", "nonneg"),
    ("monitor.lsl_linger_s", "nonneg"),
    ("monitor.flat_mv", "nonneg"),
    ("monitor.*", "positive"),
    ("extract.nsrw_per_dew", "positive_int"),
    ("extract.reject.min_beats", "positive_int"),
    ("extract.reject.max_bad_rr_fraction", "unit"),
    ("extract.reject.flat_mv", "nonneg"),
    ("extract.dew_min_gap_s", "nonneg"),
    ("extract.nsrw_guard_s", "nonneg"),
    ("extract.baseline_s", "nonneg"),
    ("extract.*", "positive"),
    ("hrv.baseline_step_s", "positive"),
    ("hrv.interpolation_rate", "positive"),
    ("sweep.window_batch", "positive_int"),
    ("sweep.connect_timeout_s", "positive"),
    ("features.folds", "positive_int"),
    ("features.rf_trees", "positive_int"),
    ("features.permutation_repeats", "positive_int"),
    ("features.rfe_step", "positive_int"),
    ("detect.folds", "positive_int"),
    ("detect.max_epochs", "positive_int"),
    ("detect.patience", "positive_int"),
    ("detect.test_size", "open_unit"),
    ("detect.val_fraction", "open_unit"),
    ("detect.threshold", "unit"),
    ("detect.baseline.history_s", "positive"),
    ("detect.loso.inner_folds", "positive_int"),
    ("detect.loso.bootstrap", "positive_int"),
    ("detect.personal.variance", "open_unit"),
    ("detect.personal.alpha", "open_unit"),
    ("detect.personal.limit_factor", "positive"),
    ("detect.personal.false_alarms_per_hour", "positive"),
    ("detect.connect_timeout_s", "positive"),
    ("detect.models.*.dropout", "unit"),
    ("detect.models.*.l2", "nonneg"),
    ("detect.models.*.ae_weight", "nonneg"),
    ("detect.models.*.lr", "positive"),
    ("detect.models.*.batch_size", "count"),
    ("detect.models.*", "positive_int"),
    ("detect.search.space.dropout", "unit_list"),
    ("detect.search.space.lr", "positive_list"),
    ("detect.search.space.*", "positive_int_list"),
    ("detect.search.top_k", "count"),
    ("detect.search.*", "positive_int"),
    ("sim.scenario.weights", "nonneg_list"),
    ("sim.scenario.lead_throttle", "unit_pair"),
    ("sim.scenario.low_friction_stop.mu", "positive_list"),
    ("sim.scenario.low_friction_stop.speed_mps", "positive_pairs"),
    ("sim.scenario.cut_in.gap_fraction", "unit_pair"),
    ("sim.scenario.*.reveal_fraction", "positive_pair"),
    ("sim.scenario.*.speed_limit_margin_mps", "nonneg"),
    ("sim.scenario.lead_max_accel", "positive"),
    ("sim.scenario.speed_limit_mps", "positive"),
    ("sim.scenario.braked_start_share", "unit"),
    ("sim.scenario.*", "positive_pair"),
    ("sim.decision_every", "positive_int"),
    ("sim.observation.history", "count"),
    ("sim.observation.reaction_cue_s", "nonneg"),
    ("sim.drowsiness.delay_s", "nonneg"),
    ("sim.drowsiness.*", "unit"),
    ("sim.reward.*", "nonneg"),
    ("sim.keep_up_fraction", "unit"),
    ("sim.radar.pitch_deg", "finite"),
    ("sim.radar.lead_hit_fraction", "unit"),
    ("sim.radar.*_noise_*", "nonneg"),
    ("sim.radar.height_m", "nonneg"),
    ("sim.radar.dbscan_min_samples", "positive_int"),
    ("sim.radar.points_per_second", "positive_int"),
    ("sim.vehicle.mass_kg", "positive"),
    ("sim.vehicle.*", "nonneg"),
    ("sim.*", "positive"),
    ("agent.gamma", "unit"),
    ("agent.advantage_learning", "unit"),
    ("agent.epsilon_*", "unit"),
    ("agent.guided_prob", "unit"),
    ("agent.theta_dropout", "unit"),
    ("agent.theta_false_alarm", "unit"),
    ("agent.demonstrations.batch_fraction", "unit"),
    ("agent.demonstrations.margin", "nonneg"),
    ("agent.demonstrations.weight", "nonneg"),
    ("agent.demonstrations.min_gap_m", "nonneg"),
    ("agent.lr", "positive"),
    ("agent.grad_clip", "positive"),
    ("agent.shared_layers", "positive_int_list"),
    ("agent.stream_layers", "positive_int_list"),
    ("agent.*", "positive_int"),
    ("baselines.rule_speed_factor", "open_unit"),
    ("baselines.*", "positive"),
    ("alarm.consecutive", "positive_int"),
    ("alarm.shuffles", "positive_int"),
    ("alarm.bootstrap", "positive_int"),
    ("alarm.*", "nonneg"),
    ("evaluate.detector_overlap", "unit"),
    ("evaluate.hard_fraction_min", "unit"),
    ("evaluate.phase_speed_tolerance_mps", "nonneg"),
    ("evaluate.delays_s", "nonneg_list"),
    ("evaluate.frictions.*", "positive"),
    ("evaluate.euroncap.ccrm_target_kmh", "nonneg"),
    ("evaluate.euroncap.ccrb_speed_kmh", "positive"),
    ("evaluate.euroncap.*_speeds_kmh", "positive_list"),
    ("evaluate.euroncap.ccrb_gaps_m", "positive_list"),
    ("evaluate.euroncap.ccrb_decels_mps2", "positive_list"),
    ("evaluate.euroncap.start_ttc_s", "positive"),
    ("evaluate.euroncap.ccrb_brake_after_s", "nonneg"),
    ("evaluate.aggregates.confidence", "open_unit"),
    ("evaluate.aggregates.profile_tau_*", "unit"),
    ("evaluate.*", "positive_int"),
)

_SCALAR = {
    "count": ("an integer >= 0", lambda v: _is_int(v) and v >= 0),
    "positive_int": ("an integer >= 1", lambda v: _is_int(v) and v >= 1),
    "positive": ("a number > 0", lambda v: _is_num(v) and v > 0),
    "nonneg": ("a number >= 0", lambda v: _is_num(v) and v >= 0),
    "unit": ("a number in [0, 1]", lambda v: _is_num(v) and 0 <= v <= 1),
    "open_unit": ("a number in (0, 1)", lambda v: _is_num(v) and 0 < v < 1),
    "finite": ("a number", lambda v: _is_num(v)),
}


def _is_num(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _is_int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def domain_of(path: str) -> str | None:
    """The declared domain of a setting (``None``: none declared). A range under
    ``agent.training_scenario`` has the domain of the ``sim.scenario`` range it replaces."""
    from fnmatch import fnmatchcase

    if path.startswith("agent.training_scenario."):
        path = "sim.scenario." + path[len("agent.training_scenario.") :]

    return next((d for pattern, d in DOMAINS if fnmatchcase(path, pattern)), None)


def describe_domain(domain: str) -> str:
    base, _, shape = domain.rpartition("_") if domain.endswith(("_pair", "_list", "_pairs")) else (domain, "", "")
    what = _SCALAR[base][0]
    return {"": what, "pair": f"two numbers, each {what}", "list": f"a list, each {what}"}.get(
        shape, f"a list of pairs, each {what}"
    )


def in_domain(value, domain: str) -> bool:
    if domain.endswith("_pairs"):
        ok = _SCALAR[domain[: -len("_pairs")]][1]
        return (
            isinstance(value, list)
            and bool(value)
            and all(isinstance(p, list) and len(p) == 2 and all(ok(x) for x in p) for p in value)
        )
    for suffix, length in (("_pair", 2), ("_list", None)):
        if domain.endswith(suffix):
            ok = _SCALAR[domain[: -len(suffix)]][1]
            return isinstance(value, list) and (len(value) == length if length else True) and all(ok(x) for x in value)
    return _SCALAR[domain][1](value)


def _numeric_default(d) -> bool:
    """A number, or a non-empty list of numbers or of number lists: a setting with a domain."""
    if isinstance(d, list):
        return bool(d) and all(_is_num(x) or isinstance(x, list) for x in d)
    return _is_num(d)


def _within_domains(raw: dict, defaults: dict, prefix: str = "") -> None:
    """Every numeric setting of the defaults inside its declared domain (one line naming the key)."""
    from .config import require

    for k, d in defaults.items():
        path = f"{prefix}{k}"
        if not isinstance(raw, dict) or k not in raw:
            continue
        v = raw[k]
        if path in OPEN_MAPPINGS:  # keys of the user's: their section's validator checks each value
            continue
        if isinstance(d, dict):
            _within_domains(v, d, f"{path}.")
            continue
        if v is None or not _numeric_default(d):
            continue
        domain = domain_of(path)
        if domain is not None:
            require(in_domain(v, domain), path, describe_domain(domain), v)
