"""The ``evaluate`` section checked before any work; the suites; policies by name."""

from __future__ import annotations

from pathlib import Path

from ..config import validates
from ..errors import DrowsyError
from ..settings import Settings
from ..sim.controllers import BASELINES, make_baseline

STAGE = "evaluate"
SUITES = ["paper", "stress", "euroncap"]
PAPER = {
    "success_paper": 0.999,
    "mean_following_distance_m": (22.89, 22.90),
    "mean_brake": (0.28, 0.25),
    "return_mean": 1220,
    "return_median": 1217,
    "time_below_dmin_total_s": 0.9,
}


@validates
def validate(cfg: Settings, suite: str, n_scenarios: int) -> None:
    """The evaluation's settings and arguments, before any work."""
    from ..config import require
    from ..sim.core import validate as validate_sim

    validate_sim(cfg)
    e = cfg.evaluate
    suites_for(suite)
    require(n_scenarios >= 1, "--scenarios / evaluate.scenarios", "at least 1", n_scenarios)
    require(e.batch >= 1, "evaluate.batch", "at least 1", e.batch)
    require(e.n_jobs >= 0, "evaluate.n_jobs", "0 (all cores) or a positive count", e.n_jobs)
    require(e.rollout_slots >= 1, "evaluate.rollout_slots", "at least 1", e.rollout_slots)
    require(
        e.drowsiness in ("detector", "scripted"),
        "evaluate.drowsiness / --drowsiness",
        "detector or scripted",
        e.drowsiness,
    )
    require(
        e.phase_speed_tolerance_mps >= 0,
        "evaluate.phase_speed_tolerance_mps",
        "non-negative",
        e.phase_speed_tolerance_mps,
    )
    require(
        set(e.robustness_suites) <= {"paper", "stress"},
        "evaluate.robustness_suites",
        "names among ['paper', 'stress']",
        e.robustness_suites,
    )
    require(e.robustness_scenarios >= 1, "evaluate.robustness_scenarios", "at least 1", e.robustness_scenarios)
    hard = hard_fraction(cfg)
    if hard < e.hard_fraction_min:
        raise DrowsyError(
            f"the paper suite's mix has {hard:.1%} hard decelerations + emergency stops, below "
            f"evaluate.hard_fraction_min ({e.hard_fraction_min:.0%}); raise their "
            "sim.scenario.weights"
        )
    step = cfg.sim.dt * cfg.sim.decision_every
    for d in e.delays_s:
        require(
            d >= 0 and abs(d / step - round(d / step)) < 1e-9,
            "evaluate.delays_s",
            f"non-negative multiples of the decision step ({step:g} s)",
            e.delays_s,
        )
    kinds = cfg.sim.scenario.kinds
    require(
        isinstance(e.heldout_families, list)
        and set(e.heldout_families) <= set(kinds)
        and len(set(kinds) - set(e.heldout_families)) >= 1,
        "evaluate.heldout_families",
        f"a list of families from sim.scenario.kinds ({', '.join(kinds)}), leaving at least one to train on",
        e.heldout_families,
    )
    from ..agents.settings import ALGOS

    require(e.heldout_algo in ALGOS, "evaluate.heldout_algo", f"one of {', '.join(ALGOS)}", e.heldout_algo)
    require(
        all(0 < m <= 1.5 for m in e.frictions.values()),
        "evaluate.frictions",
        "friction coefficients in (0, 1.5]",
        e.frictions,
    )
    validate_euroncap(cfg)
    from .aggregates import validate as validate_aggregates

    validate_aggregates(cfg)


def validate_euroncap(cfg: Settings) -> None:
    """The Euro NCAP grid: the ego faster than a CCRm target, every start inside the radar's range."""
    from ..config import require
    from ..sim.scenarios import euroncap_points

    n = cfg.evaluate.euroncap
    require(
        len(n.ccrs_speeds_kmh) + len(n.ccrm_speeds_kmh) + len(n.ccrb_gaps_m) * len(n.ccrb_decels_mps2) >= 1,
        "evaluate.euroncap",
        "at least one test point",
        "none",
    )
    slow = [v for v in n.ccrm_speeds_kmh if v <= n.ccrm_target_kmh]
    require(not slow, "evaluate.euroncap.ccrm_speeds_kmh", f"above ccrm_target_kmh ({n.ccrm_target_kmh:g})", slow)
    reach = cfg.sim.radar.range_m
    for p in euroncap_points(cfg):
        gap = p["gap_m"] or n.start_ttc_s * (p["vut_kmh"] - p["target_kmh"]) / 3.6
        key = "ccrb_gaps_m" if p["kind"] == "ccrb" else "start_ttc_s"
        require(
            gap <= reach,
            f"evaluate.euroncap.{key}",
            f"a start inside the radar's range (sim.radar.range_m {reach:g} m): {p['kind']} at "
            f"{p['vut_kmh']:g} km/h starts {gap:.0f} m away",
            getattr(n, key),
        )


def hard_fraction(cfg: Settings) -> float:
    """Expected share of hard decelerations + emergency stops in the paper suite (from the weights)."""
    s = cfg.sim.scenario
    w = {k: (s.weights[s.kinds.index(k)] if k in s.kinds else 1.0) for k in s.suites.paper}
    return (w.get("hard_decel", 0.0) + w.get("emergency_stop", 0.0)) / max(sum(w.values()), 1e-12)


def suites_for(suite: str) -> list[str]:
    if suite not in SUITES + ["all"]:
        raise DrowsyError(f"--suite {suite!r}: expected paper, stress, euroncap or all")
    return SUITES if suite == "all" else [suite]


def resolve_policies(cfg: Settings, names: list[str], agent_runs: dict) -> dict:
    """{name: {training seed (-1 for rule-based): policy}}."""
    from ..agents.policy import greedy_from

    out = {}
    for name in names:
        if name in BASELINES:
            out[name] = {-1: make_baseline(name, cfg)}
        elif name in agent_runs:
            out[name] = {seed: greedy_from(art, cfg) for seed, art in agent_runs[name].items()}
        elif Path(name).is_dir():
            out[name] = {-1: greedy_from(Path(name), cfg)}
        else:
            raise DrowsyError(
                f"unknown policy '{name}' (expected one of {', '.join(known_policies(cfg))} "
                "or a policy artefact directory)"
            )
    return out


def known_policies(cfg: Settings) -> list[str]:
    from ..agents.settings import ALGOS

    return list(ALGOS) + BASELINES


def check_policies(cfg: Settings, policies: list[str]) -> None:
    """Policy names are checked before any upstream work."""
    known = known_policies(cfg)
    for name in policies:
        if name not in known and not Path(name).is_dir():
            raise DrowsyError(
                f"--policies: unknown policy '{name}' (expected one of {', '.join(known)} "
                "or a policy artefact directory)"
            )
