"""Lead-vehicle scenarios: a seed and a small spec, replayable exactly.

Two suites (``sim.scenario.suites``):

* ``paper`` — the paper's "random spacing and throttle" scenarios. The ego starts from
  rest behind a random gap (it has to start, follow and brake, the paper's three phases):
  ``start_from_rest`` (lead pulls away with a random throttle, then cruises), ``cruise``
  (lead already at speed), ``gentle_decel`` / ``hard_decel`` (after pulling away the lead
  slows down at a random time), ``emergency_stop`` (it brakes to a standstill) and
  ``stop_and_go`` (it stops, waits, pulls away again).
* ``stress`` — families where a 0.5 s reaction delay decides a collision. The ego
  already follows at the lead's speed, at a drawn time headway:
  ``highway_stop`` (at highway speed the lead cuts out of the lane and reveals a stopped
  vehicle a little beyond it), ``cut_in`` (a slower vehicle enters the lane at a fraction
  of the gap and becomes the lead) and ``low_friction_stop`` (the same revealed stopped
  vehicle on a wet or snowy road, where the ego's braking is friction-limited to μg).

In all three the lead is *replaced* at the event time by another vehicle, at
``new_lead_fraction`` x the current gap and ``new_lead_slower_mps`` slower than the
lead it replaces (stopped, for the two stops); the radar picks it up through its
DBSCAN pipeline like any lead.

A third suite, ``euroncap``, is not drawn but enumerated: the Euro NCAP AEB Car-to-Car Rear
test points (``ccrs``: stationary target; ``ccrm``: target at a lower constant speed; ``ccrb``:
target braking to a standstill at a fixed gap and deceleration), full overlap only, the grid in
``evaluate.euroncap`` (``euroncap_points``). The ego starts at the test speed; ``ccrs`` and
``ccrm`` start at ``start_ttc_s`` to impact, ``ccrb`` at the gap, both vehicles at the test
speed, the target braking ``ccrb_brake_after_s`` in. Scenario index ``i`` of the stream is test
point ``i mod points`` (repetitions differ in their drowsiness timeline).

Each scenario carries its own road friction ``mu`` and the ``speed_limit_mps`` that a
rule-based driver (IDM) takes as its desired speed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from ..config import require, validates
from ..settings import Settings
from ..settings.sections import SimScenarioSettings

PAPER_KINDS = ["start_from_rest", "cruise", "gentle_decel", "hard_decel", "emergency_stop", "stop_and_go"]
STRESS_KINDS = ["highway_stop", "cut_in", "low_friction_stop"]
# Euro NCAP AEB Car-to-Car Rear: a test suite (never trained on), its grid in evaluate.euroncap
EURONCAP_KINDS = ["ccrs", "ccrm", "ccrb"]
KIND_CODES = {k: i for i, k in enumerate(PAPER_KINDS + STRESS_KINDS + EURONCAP_KINDS)}


@dataclass(frozen=True)
class Scenario:
    seed: int
    kind: str
    initial_gap_m: float
    lead_speed_mps: float
    lead_throttle: float
    decel_mps2: float
    event_time_s: float
    ego_speed_mps: float = 0.0
    mu: float = 0.9
    speed_limit_mps: float = 20.0
    new_lead_fraction: float = 0.0  # stress suite: at the event a new lead appears at this fraction of the gap
    new_lead_slower_mps: float = 0.0  # ... this much slower than the lead it replaces
    braked_start: bool = False  # paper suite: the ego starts held at rest by the brake (braked_start_share)

    def to_dict(self) -> dict:
        return asdict(self)


def _check_range(value, key: str, low: float = 0.0, strict: bool = False) -> None:
    ok = (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, (int, float)) for v in value)
        and value[0] <= value[1]
        and (value[0] > low if strict else value[0] >= low)
    )
    require(ok, key, f"a range [low, high] with {'>' if strict else '>='} {low:g} <= low <= high", value)


@validates
def validate(cfg: Settings) -> None:
    """Every family's ranges: non-empty and physically possible (no negative gap, speed or decel)."""
    s = cfg.sim.scenario
    drawn = PAPER_KINDS + STRESS_KINDS  # the Euro NCAP points are a test suite, never drawn or trained on
    known = set(drawn)
    require(
        len(s.kinds) > 0 and set(s.kinds) <= known and len(set(s.kinds)) == len(s.kinds),
        "sim.scenario.kinds",
        f"distinct names among {', '.join(drawn)}",
        s.kinds,
    )
    require(
        len(s.weights) == len(s.kinds) and all(w >= 0 for w in s.weights) and sum(s.weights) > 0,
        "sim.scenario.weights",
        "one non-negative weight per kind, not all zero",
        s.weights,
    )
    for suite, kinds in s.suites.items():
        require(
            isinstance(kinds, list) and len(kinds) > 0 and set(kinds) <= known,
            f"sim.scenario.suites.{suite}",
            f"a non-empty list of names among {', '.join(drawn)}",
            kinds,
        )
    for key in (
        "initial_gap_m",
        "lead_speed_mps",
        "lead_throttle",
        "gentle_decel",
        "hard_decel",
        "emergency_decel",
        "event_time_s",
    ):
        _check_range(s[key], f"sim.scenario.{key}")
    require(s.speed_limit_mps > 0, "sim.scenario.speed_limit_mps", "positive", s.speed_limit_mps)
    share = s.braked_start_share
    require(
        isinstance(share, (int, float)) and not isinstance(share, bool) and 0.0 <= share <= 1.0,
        "sim.scenario.braked_start_share",
        "a share in [0, 1] (0: off)",
        share,
    )
    for fam in ("highway_stop", "cut_in", "low_friction_stop"):
        f = s[fam]
        _check_range(f["headway_s"], f"sim.scenario.{fam}.headway_s", strict=True)
        _check_range(f["event_time_s"], f"sim.scenario.{fam}.event_time_s")
        require(
            f["speed_limit_margin_mps"] >= 0,
            f"sim.scenario.{fam}.speed_limit_margin_mps",
            "non-negative",
            f["speed_limit_margin_mps"],
        )
    for fam in ("highway_stop", "low_friction_stop"):
        _check_range(s[fam]["reveal_fraction"], f"sim.scenario.{fam}.reveal_fraction", strict=True)
    for fam in ("highway_stop", "cut_in"):
        _check_range(s[fam]["speed_mps"], f"sim.scenario.{fam}.speed_mps", strict=True)
    c = s.cut_in
    _check_range(c.gap_fraction, "sim.scenario.cut_in.gap_fraction", strict=True)
    require(
        c.gap_fraction[1] < 1,
        "sim.scenario.cut_in.gap_fraction",
        "below 1 (the vehicle enters inside the gap)",
        c.gap_fraction,
    )
    _check_range(c.slower_mps, "sim.scenario.cut_in.slower_mps")
    require(
        c.slower_mps[1] < c.speed_mps[0],
        "sim.scenario.cut_in.slower_mps",
        f"below the lowest cut_in.speed_mps ({c.speed_mps[0]}) so the new lead still moves",
        c.slower_mps,
    )
    lf = s.low_friction_stop
    require(
        len(lf.mu) > 0 and all(0 < m <= 1.5 for m in lf.mu),
        "sim.scenario.low_friction_stop.mu",
        "a non-empty list of friction coefficients in (0, 1.5]",
        lf.mu,
    )
    require(
        len(lf.speed_mps) == len(lf.mu),
        "sim.scenario.low_friction_stop.speed_mps",
        "one [low, high] range per entry of low_friction_stop.mu",
        lf.speed_mps,
    )
    for j, r in enumerate(lf.speed_mps):
        _check_range(r, f"sim.scenario.low_friction_stop.speed_mps[{j}]", strict=True)


def suite_kinds(cfg: Settings, suite: str) -> list[str]:
    """The kinds of a suite (``all``: every kind of the training mix)."""
    if suite == "euroncap":
        return list(EURONCAP_KINDS)
    s = cfg.sim.scenario
    return list(s.kinds) if suite == "all" else list(s.suites[suite])


def euroncap_points(cfg: Settings) -> list[dict]:
    """The Euro NCAP car-to-car rear test matrix of ``evaluate.euroncap``, one dict per test point:
    kind, the ego's (VUT) and the target's (GVT) speed in km/h, the gap (m, CCRb) and the target's
    deceleration (m/s², CCRb)."""
    e = cfg.evaluate.euroncap
    pts = [
        {"kind": "ccrs", "vut_kmh": float(v), "target_kmh": 0.0, "gap_m": 0.0, "decel_mps2": 0.0}
        for v in e.ccrs_speeds_kmh
    ]
    pts += [
        {"kind": "ccrm", "vut_kmh": float(v), "target_kmh": float(e.ccrm_target_kmh), "gap_m": 0.0, "decel_mps2": 0.0}
        for v in e.ccrm_speeds_kmh
    ]
    pts += [
        {
            "kind": "ccrb",
            "vut_kmh": float(e.ccrb_speed_kmh),
            "target_kmh": float(e.ccrb_speed_kmh),
            "gap_m": float(g),
            "decel_mps2": float(d),
        }
        for g in e.ccrb_gaps_m
        for d in e.ccrb_decels_mps2
    ]
    return pts


def euroncap_point(seed: int, cfg: Settings) -> dict:
    """The test point scenario id ``seed`` plays (its stream index modulo the matrix)."""
    from ..seeds import INDEX_LIMIT

    pts = euroncap_points(cfg)
    return pts[(seed // 8) % INDEX_LIMIT % len(pts)]


def euroncap_scenario(seed: int, cfg: Settings) -> Scenario:
    e = cfg.evaluate.euroncap
    p = euroncap_point(seed, cfg)
    v, vt = p["vut_kmh"] / 3.6, p["target_kmh"] / 3.6
    braking = p["kind"] == "ccrb"
    return Scenario(
        seed=int(seed),
        kind=p["kind"],
        initial_gap_m=round(p["gap_m"] if braking else e.start_ttc_s * (v - vt), 3),
        lead_speed_mps=round(vt, 4),
        lead_throttle=0.0,
        decel_mps2=p["decel_mps2"],
        event_time_s=float(e.ccrb_brake_after_s) if braking else 0.0,
        ego_speed_mps=round(v, 4),
        mu=float(cfg.sim.road.mu),
        speed_limit_mps=round(v, 4),  # a driver holding the test speed
    )


def draw_scenario(seed: int, cfg: Settings, kinds: list[str] | None = None) -> Scenario:
    s = cfg.sim.scenario
    if kinds and set(kinds) <= set(EURONCAP_KINDS):
        return euroncap_scenario(seed, cfg)
    rng = np.random.default_rng([seed, 777])
    names = kinds or s.kinds
    # a kind outside the training mix (a suite's, or a held-out one) weighs 1
    weights = np.array([s.weights[s.kinds.index(k)] if k in s.kinds else 1.0 for k in names], dtype=float)
    kind = str(rng.choice(names, p=weights / weights.sum()))
    if kind in STRESS_KINDS:
        return _draw_stress(seed, kind, s, cfg.sim.road.mu)
    decel_range = {
        "gentle_decel": s.gentle_decel,
        "hard_decel": s.hard_decel,
        "emergency_stop": s.emergency_decel,
        "stop_and_go": s.hard_decel,
    }.get(kind, [0.0, 0.0])
    share = s.braked_start_share
    return Scenario(
        seed=int(seed),
        kind=kind,
        initial_gap_m=round(float(rng.uniform(*s.initial_gap_m)), 3),
        lead_speed_mps=round(float(rng.uniform(*s.lead_speed_mps)), 3),
        lead_throttle=round(float(rng.uniform(*s.lead_throttle)), 3),
        decel_mps2=round(float(rng.uniform(*decel_range)), 3),
        event_time_s=round(float(rng.uniform(*s.event_time_s)), 3),
        mu=float(cfg.sim.road.mu),
        speed_limit_mps=float(s.speed_limit_mps),
        # a stream of its own: with the share at 0 no draw is made and every scenario is as before
        braked_start=bool(share > 0 and np.random.default_rng([seed, 779]).uniform() < share),
    )


def _draw_stress(seed: int, kind: str, s: SimScenarioSettings, road_mu: float) -> Scenario:
    f = s[kind]
    rng = np.random.default_rng([seed, 778, KIND_CODES[kind]])
    mu = road_mu
    if kind == "low_friction_stop":
        j = int(rng.integers(len(f["mu"])))
        mu, speed_range = float(f["mu"][j]), f["speed_mps"][j]
    else:
        speed_range = f["speed_mps"]
    v = round(float(rng.uniform(*speed_range)), 3)
    headway = float(rng.uniform(*f["headway_s"]))
    event = round(float(rng.uniform(*f["event_time_s"])), 3)
    if kind == "cut_in":
        frac = round(float(rng.uniform(*f["gap_fraction"])), 3)
        slower = round(float(rng.uniform(*f["slower_mps"])), 3)
    else:  # a stopped vehicle revealed a little beyond the lead
        frac, slower = round(float(rng.uniform(*f["reveal_fraction"])), 3), v
    return Scenario(
        seed=int(seed),
        kind=kind,
        initial_gap_m=round(headway * v, 3),
        lead_speed_mps=v,
        lead_throttle=0.0,
        decel_mps2=0.0,
        event_time_s=event,
        ego_speed_mps=v,
        mu=mu,
        speed_limit_mps=round(v + f["speed_limit_margin_mps"], 3),
        new_lead_fraction=frac,
        new_lead_slower_mps=slower,
    )


def lead_switch_step(sc: Scenario, cfg: Settings) -> int:
    """The simulation step at which a new vehicle becomes the lead (-1: none)."""
    return int(np.ceil(sc.event_time_s / cfg.sim.dt - 1e-9)) if sc.kind in STRESS_KINDS else -1


def lead_speed_profile(sc: Scenario, cfg: Settings, n_steps: int) -> np.ndarray:
    """Lead speed (m/s) at every simulation step (length ``n_steps + 1``).

    Braking leads are friction-limited (μg of the scenario's road). In the stress suite the
    speed switches at the event to the new lead's."""
    s, dt = cfg.sim.scenario, cfg.sim.dt
    mu_g = sc.mu * cfg.sim.road.gravity
    return _profile(
        KIND_CODES[sc.kind],
        n_steps,
        dt,
        sc.lead_speed_mps,
        sc.lead_throttle * s.lead_max_accel,
        min(sc.decel_mps2, mu_g),
        sc.event_time_s,
        sc.new_lead_slower_mps,
    )


@njit(cache=True)
def _profile(
    kind: int, n_steps: int, dt: float, target: float, accel: float, decel: float, event_time: float, slower: float
) -> np.ndarray:
    v = np.empty(n_steps + 1)
    at_speed = kind == 1 or kind >= 6  # cruise, the stress families and Euro NCAP start at the lead's speed
    v[0] = target if at_speed else 0.0
    stopped_at = -1.0
    for k in range(n_steps):
        t = k * dt
        cur = v[k]
        if 6 <= kind <= 8:  # stress suite: from the event on, the lead is the new (slower or stopped) vehicle
            nxt = max(target - slower, 0.0) if (k + 1) * dt >= event_time - 1e-9 else target
        elif (kind == 2 or kind == 3) and t >= event_time:
            floor = 0.35 * target if kind == 3 else 0.6 * target
            nxt = max(cur - decel * dt, min(floor, cur))
        elif (kind == 4 or kind == 5 or kind == 11) and t >= event_time:  # 11: CCRb, the target brakes
            if kind == 5 and stopped_at >= 0 and t >= stopped_at + 3.0:
                nxt = min(cur + accel * dt, target)
            else:
                nxt = max(cur - decel * dt, 0.0)
                if nxt == 0.0 and stopped_at < 0:
                    stopped_at = t
        elif cur < target:
            nxt = min(cur + accel * dt, target)
        else:
            nxt = cur
        v[k + 1] = nxt
    return v
