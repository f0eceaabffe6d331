"""The batched longitudinal simulator: B scenarios stepped at once in numpy.

Simulation step ``dt`` and decision step (``decision_every`` simulation steps) are
kept apart, as in HighwayEnv: the agent chooses once per decision step; the
chosen action is held over its simulation steps. While drowsy (θ = 1, per
``impairment_from``) the *executed* action is the one chosen ``delay_s`` earlier
(a FIFO of decisions).

Ego: point mass with aerodynamic drag and rolling resistance, throttle ->
tractive force capped by a power limit, brake pressure -> braking force, both
capped by tyre-road friction ``mu m g``, first-order actuator lags, no reversing.
Collision when the bumper-to-bumper gap reaches 0 (termination); truncation at
``episode_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import require, validates
from ..settings import Settings
from .kernel import (  # noqa: F401  (the action table and reward terms: the simulator's API)
    ACTION_NAMES,
    ACTIONS,
    COAST,
    FULL_BRAKE,
    FULL_THROTTLE,
    N_ACTIONS,
    N_TERMS,
    REWARD_TERMS,
    RW,
    TERM,
    VEH,
    _advance,
)
from .radar import sense
from .scenarios import Scenario, lead_speed_profile, lead_switch_step
from .scenarios import validate as validate_scenarios

OBS_SCALE = np.array([30.0, 5.0, 100.0, 30.0, 1.0])
OBS_NAMES = ["ego_speed", "prev_action", "d_rel", "v_rel", "theta"]
THETA = OBS_NAMES.index("theta")  # the drowsiness column of an observation
N_BASE_OBS = len(OBS_NAMES)  # the paper's observation; `sim.observation.history` appends to it
APPLIED_NAMES = ["throttle_applied", "brake_applied"]


REACTION = "reaction_lag"  # the observation's last column under sim.observation.reaction_cue_s


def observation_names(history: int, reaction: bool = False) -> list[str]:
    """The observation's columns: the paper's five, then (``history`` > 0) the actuators' applied
    throttle and brake and the command (throttle - brake pressure) of each of the last ``history``
    chosen actions, newest first. Under the drowsy delay those choices are the actions still to
    be executed: the state of a delayed MDP includes them (Katsikopoulos & Engelbrecht 2003).
    ``reaction`` appends ``reaction_lag`` (``sim.observation.reaction_cue_s``)."""
    names = list(OBS_NAMES)
    if history > 0:
        names += APPLIED_NAMES + [f"command_{j}_ago" for j in range(1, history + 1)]
    return names + [REACTION] * bool(reaction)


def observation_of(cfg: Settings) -> list[str]:
    """The columns ``cfg``'s simulator observes."""
    return observation_names(history_of(cfg), cfg.sim.observation.reaction_cue_s > 0)


def observation_scale(names: list[str]) -> np.ndarray:
    """What each column is divided by (the appended columns already lie in [-1, 1])."""
    return np.concatenate([OBS_SCALE, np.ones(len(names) - N_BASE_OBS)])


def history_of(cfg: Settings) -> int:
    return int(cfg.sim.observation.history)


PHASES = np.array(["acceleration", "braking", "following"])


@validates
def validate(cfg: Settings) -> None:
    s = cfg.sim
    v, road = s.vehicle, s.road
    require(s.dt > 0, "sim.dt", "positive", s.dt)
    require(s.decision_every >= 1, "sim.decision_every", "at least 1", s.decision_every)
    require(s.episode_s > 0, "sim.episode_s", "positive", s.episode_s)
    for key in ("mass_kg", "max_tractive_force_n", "max_power_w", "max_brake_force_n", "length_m"):
        require(v[key] > 0, f"sim.vehicle.{key}", "positive", v[key])
    for key in (
        "drag_coefficient",
        "frontal_area_m2",
        "air_density",
        "rolling_resistance",
        "throttle_lag_s",
        "brake_lag_s",
    ):
        require(v[key] >= 0, f"sim.vehicle.{key}", "non-negative", v[key])
    require(road.mu > 0, "sim.road.mu", "positive", road.mu)
    step = s.dt * s.decision_every
    delay = s.drowsiness.delay_s
    require(
        delay >= 0 and abs(delay / step - round(delay / step)) < 1e-9,
        "sim.drowsiness.delay_s",
        f"a non-negative multiple of the decision step ({step:g} s)",
        delay,
    )
    require(
        s.drowsiness.impairment_from in ("detected", "true"),
        "sim.drowsiness.impairment_from",
        "detected or true",
        s.drowsiness.impairment_from,
    )
    validate_scenarios(cfg)
    require(s.radar.mode in ("noisy", "ideal"), "sim.radar.mode", "noisy or ideal", s.radar.mode)
    for key in ("catch_up", "drowsy_headway_s"):
        require(s.reward[key] >= 0, f"sim.reward.{key}", "non-negative", s.reward[key])
    for key in (
        "collision",
        "pressure_change",
        "unsafe_distance",
        "idle_penalty",
        "lagging",
        "required_decel",
        "jerk",
        "throttle_change",
    ):
        require(s.reward[key] >= 0, f"sim.reward.{key}", "non-negative (it is a penalty weight)", s.reward[key])
    ad = s.reward.approach_decel_mps2
    require(
        ad >= 0 and math.isfinite(ad),
        "sim.reward.approach_decel_mps2",
        "a non-negative deceleration in m/s^2 (0: off)",
        ad,
    )
    js = s.reward.jerk_scale_mps3
    _seconds(s.reward.jerk_gate_hold_s, "sim.reward.jerk_gate_hold_s", "")
    require(js > 0 and math.isfinite(js), "sim.reward.jerk_scale_mps3", "a positive number of m/s^3", js)
    frm = s.reward.required_decel_from
    require(0 <= frm <= 1, "sim.reward.required_decel_from", "a fraction of the road's mu g in [0, 1]", frm)
    for key in ("smooth_only_when_safe", "catch_up_moving_only", "jerk_only_when_safe", "drowsy_band_always"):
        require(isinstance(s.reward[key], bool), f"sim.reward.{key}", "true or false", s.reward[key])
    h = s.observation.history
    require(
        isinstance(h, int) and not isinstance(h, bool) and 0 <= h <= 100,
        "sim.observation.history",
        "an integer in [0, 100] (chosen actions appended to the observation; 0: the paper's)",
        h,
    )
    _seconds(s.observation.reaction_cue_s, "sim.observation.reaction_cue_s", " (0: no reaction_lag column)")


def _seconds(value, key: str, note: str) -> None:
    """A duration setting: a finite, non-negative number (not a boolean)."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and 0 <= value < math.inf
    require(ok, key, "a non-negative number of seconds" + note, value)


@dataclass
class Episode:
    """What one slot of the batch is playing."""

    scenario: Scenario
    lead_v: np.ndarray  # per simulation step
    theta_detected: np.ndarray  # per decision step
    theta_true: np.ndarray


def reward_d_max(rw, v, impaired=False):
    """The reward's static d_max at ego speed ``v``: the drowsy band while the actions are delayed
    (``impaired``, a flag or one per decision) or always (``drowsy_band_always``), without IDM's
    dynamic gap, which only unsafe_distance / safe_distance see (the kernel's ``hi_r``)."""
    headway = rw.headway_s + rw.drowsy_headway_s * (np.asarray(impaired) | bool(rw.drowsy_band_always))
    return np.maximum(rw.d_min_floor_m, headway * v) + rw.buffer_m


class BatchedSimulator:
    def __init__(self, cfg: Settings, batch: int, seed: int = 0):
        validate(cfg)
        self.cfg = cfg
        s = cfg.sim
        self.B = batch
        self.dt = s.dt
        self.k = s.decision_every
        self.step_s = self.dt * self.k
        self.n_decisions = int(round(s.episode_s / self.step_s))
        self.n_sim = self.n_decisions * self.k
        self.delay = int(round(s.drowsiness.delay_s / self.step_s))
        self.rng = np.random.default_rng([seed, 31337])
        v = s.vehicle
        self.a_thr = 1 - np.exp(-self.dt / v.throttle_lag_s) if v.throttle_lag_s > 0 else 1.0
        self.a_brk = 1 - np.exp(-self.dt / v.brake_lag_s) if v.brake_lag_s > 0 else 1.0
        road, rw = s.road, s.reward
        vehicle = {
            "mass_kg": v.mass_kg,
            "max_tractive_force_n": v.max_tractive_force_n,
            "max_power_w": v.max_power_w,
            "max_brake_force_n": v.max_brake_force_n,
            "drag_n_per_mps2": 0.5 * v.air_density * v.drag_coefficient * v.frontal_area_m2,
            "rolling_resistance": v.rolling_resistance,
            "mu_g": road.mu * road.gravity,
            "gravity": road.gravity,
        }
        self._vehicle = np.array([vehicle[f.name] for f in VEH], dtype=float)
        self._reward = np.array([float(rw[f.name]) for f in RW], dtype=float)
        self.h = history_of(cfg)
        self.obs_names = observation_of(cfg)
        # reaction_lag: the decision steps the cue lasts after the pedals last lagged the choice
        rc = s.observation.reaction_cue_s
        self.reaction_steps = max(1, int(round(rc / self.step_s))) if rc > 0 else 0
        self.lag_age = np.full(batch, np.inf)  # decision steps since the executed action last differed
        self.obs_scale = observation_scale(self.obs_names)
        z = np.zeros(batch)
        self.t = np.zeros(batch, dtype=np.int64)
        self.ego_x, self.ego_v, self.lead_x, self.thr, self.brk = z.copy(), z.copy(), z.copy(), z.copy(), z.copy()
        self.prev_brake_cmd, self.lead_start, self.prev_excess = z.copy(), z.copy(), z.copy()
        self.prev_acc = np.full(batch, np.nan)  # the last decision step's acceleration (the jerk term)
        self.prev_throttle_cmd = z.copy()  # the last executed throttle command (the throttle_change term)
        self.since_danger = np.full(batch, np.inf)  # decision steps since the danger term last saw danger (jerk gate)
        # per scenario: tyre-road friction (mu g), IDM's desired speed, the cut-in step and fraction
        self.mu_g = np.full(batch, self._vehicle[VEH.mu_g])
        self.speed_limit = np.full(batch, s.scenario.speed_limit_mps)
        self.cut_step = np.full(batch, -1, dtype=np.int64)
        self.cut_frac = z.copy()
        self.prev_action = np.full(batch, COAST, dtype=np.int64)
        # column j: the action chosen j decisions ago (column `delay` is executed while impaired);
        # wide enough for the observation's history too
        self.history = np.full((batch, max(self.delay + 1, self.h)), COAST, dtype=np.int64)
        self.lead_v = np.zeros((batch, self.n_sim + 1))
        self.theta_det = np.zeros((batch, self.n_decisions), dtype=np.int8)
        self.theta_true = np.zeros((batch, self.n_decisions), dtype=np.int8)
        self.episodes: list[Episode | None] = [None] * batch
        self.d_rel, self.v_rel = np.full(batch, s.radar.range_m), z.copy()

    # ------------------------------------------------------------------ reset
    def reset_slot(self, i: int, episode: Episode, sense: bool = True) -> None:
        """Start ``episode`` in slot ``i`` (``sense=False``: the caller senses a group of slots at once)."""
        self.episodes[i] = episode
        sc = episode.scenario
        self.t[i] = 0
        self.ego_x[i], self.ego_v[i], self.thr[i], self.brk[i] = 0.0, sc.ego_speed_mps, 0.0, 0.0
        self.lead_x[i] = sc.initial_gap_m + self.cfg.sim.vehicle.length_m
        self.lead_start[i] = self.lead_x[i]
        self.prev_brake_cmd[i] = 0.0
        self.prev_acc[i] = np.nan
        self.prev_throttle_cmd[i] = 0.0
        self.since_danger[i] = np.inf
        self.lag_age[i] = np.inf
        theta = episode.theta_true if self.cfg.sim.drowsiness.impairment_from == "true" else episode.theta_detected
        self.prev_excess[i] = self._excess(sc.initial_gap_m, sc.ego_speed_mps, bool(theta[0]))
        self.mu_g[i] = sc.mu * self.cfg.sim.road.gravity
        self.speed_limit[i] = sc.speed_limit_mps
        self.cut_step[i], self.cut_frac[i] = lead_switch_step(sc, self.cfg), sc.new_lead_fraction
        self.prev_action[i] = COAST
        self.history[i] = COAST
        if sc.braked_start:  # held at rest by the brake, as a stop leaves the car: applied, commanded and queued
            self.brk[i], self.prev_brake_cmd[i] = 1.0, 1.0
            self.prev_action[i] = self.history[i] = FULL_BRAKE
        self.lead_v[i] = episode.lead_v
        self.theta_det[i] = episode.theta_detected
        self.theta_true[i] = episode.theta_true
        if sense:
            self.sense(np.array([i]))

    def _excess(self, gap, v, impaired: bool = False):
        """How far the gap lies beyond the reward's d_max + catch_up_margin_m (0 inside or below)."""
        rw = self.cfg.sim.reward
        return np.maximum(gap - (reward_d_max(rw, v, impaired) + rw.catch_up_margin_m), 0.0)

    def gap(self) -> np.ndarray:
        return self.lead_x - self.ego_x - self.cfg.sim.vehicle.length_m

    def _lead_speed(self, idx=None) -> np.ndarray:
        idx = np.arange(self.B) if idx is None else idx
        return self.lead_v[idx, np.minimum(self.t[idx] * self.k, self.n_sim)]

    def sense(self, idx: np.ndarray) -> None:
        d, v, _ = sense(self.gap()[idx], self.ego_v[idx], self._lead_speed(idx), self.rng, self.cfg.sim.radar, self.dt)
        self.d_rel[idx], self.v_rel[idx] = d, v

    def theta(self) -> tuple[np.ndarray, np.ndarray]:
        k = np.minimum(self.t, self.n_decisions - 1)
        rows = np.arange(self.B)
        return self.theta_det[rows, k], self.theta_true[rows, k]

    def observe(self) -> np.ndarray:
        det, _ = self.theta()
        obs = np.stack([self.ego_v, self.prev_action.astype(float), self.d_rel, self.v_rel, det.astype(float)], axis=1)
        if self.h:
            past = self.history[:, : self.h]
            obs = np.concatenate(
                [obs, self.thr[:, None], self.brk[:, None], ACTIONS[past, 0] - ACTIONS[past, 1]], axis=1
            )
        if self.reaction_steps:
            obs = np.concatenate([obs, (self.lag_age < self.reaction_steps).astype(float)[:, None]], axis=1)
        return (obs / self.obs_scale).astype(np.float32)

    # ------------------------------------------------------------------ step
    def step(self, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        s = self.cfg.sim
        chosen = np.asarray(chosen, dtype=np.int64)
        det, true = self.theta()
        impaired = (true if s.drowsiness.impairment_from == "true" else det).astype(np.bool_)
        executed, collided, truncated, gap, lead_v, d_min, d_max, terms = _advance(
            chosen,
            impaired,
            self.history,
            self.delay,
            self.t,
            self.k,
            self.n_sim,
            self.n_decisions,
            self.dt,
            self.a_thr,
            self.a_brk,
            self._vehicle,
            self._reward,
            self.lead_v,
            self.thr,
            self.brk,
            self.ego_x,
            self.ego_v,
            self.lead_x,
            self.prev_brake_cmd,
            self.prev_excess,
            self.prev_acc,
            self.prev_throttle_cmd,
            self.since_danger,
            self.cfg.sim.vehicle.length_m,
            self.mu_g,
            self.cut_step,
            self.cut_frac,
            self.lead_start,
        )
        terms = dict(zip(REWARD_TERMS, terms))
        reward = np.asarray(sum(terms.values()), dtype=np.float64)
        thr_cmd, brk_cmd = ACTIONS[executed, 0], ACTIONS[executed, 1]
        phase = PHASES[np.where(thr_cmd > 0, 0, np.where(brk_cmd > 0, 1, 2))]
        self.prev_action = chosen
        # the reaction cue: the pedals the driver applied are not what the agent chose this step
        # (under the drowsy delay, for the 0.5 s after each change of choice)
        self.lag_age = np.where(executed != chosen, 0.0, self.lag_age + 1.0)
        self.sense(np.arange(self.B))
        info = {
            "reward_terms": terms,
            "phase": phase,
            "theta_true": true,
            "theta_detected": det,
            "executed_action": executed,
            "chosen_action": chosen,
            "gap": gap,
            "ego_speed": self.ego_v.copy(),
            "lead_speed": lead_v,
            "throttle": thr_cmd,
            "brake": brk_cmd,
            "d_min": d_min,
            "d_max": d_max,
            "ego_distance": self.ego_x.copy(),
            "lead_distance": self.lead_x - self.lead_start,
            "d_rel": self.d_rel.copy(),
            "v_rel": self.v_rel.copy(),
        }
        return self.observe(), reward, collided, truncated, info


def decisions_per_episode(cfg: Settings) -> int:
    """Agent decisions in one (untruncated) episode: ``episode_s / (dt * decision_every)``."""
    s = cfg.sim
    return int(round(s.episode_s / (s.dt * s.decision_every)))


def make_episode(
    scenario: Scenario,
    cfg: Settings,
    theta: tuple[np.ndarray, np.ndarray] | None = None,
    rng: np.random.Generator | None = None,
) -> Episode:
    """Lead profile + drowsiness of one episode (scripted from the config unless ``theta`` is given)."""
    from .drowsiness import scripted

    s = cfg.sim
    step_s = s.dt * s.decision_every
    n_dec = decisions_per_episode(cfg)
    lead_v = lead_speed_profile(scenario, cfg, n_dec * s.decision_every)
    if theta is None:
        rng = rng or np.random.default_rng([scenario.seed, 999])
        theta = scripted(s.drowsiness.scripted, n_dec, rng, s.drowsiness, step_s)
    return Episode(scenario, lead_v, np.asarray(theta[0], np.int8), np.asarray(theta[1], np.int8))


class GroupedGenerator:
    """Several random streams behind one generator's interface, one per group of consecutive
    slots: a draw of shape ``(B, ...)`` is each group's draw for its own rows, concatenated, so
    every slot gets the radar noise it gets when its group is simulated alone (``start_groups``).
    Only whole-batch draws are defined (a group's rows cannot be drawn without the others')."""

    def __init__(self, generators: list[np.random.Generator], sizes: list[int]):
        self.generators, self.sizes = generators, sizes

    def _draw(self, method: str, shape: tuple) -> np.ndarray:
        if shape[0] != sum(self.sizes):
            raise ValueError(f"a grouped draw covers all {sum(self.sizes)} slots, not {shape[0]}")
        out = np.empty(shape)
        i = 0
        for g, n in zip(self.generators, self.sizes):  # each stream fills its rows in place, in C order
            getattr(g, method)(out=out[i : i + n])
            i += n
        return out

    def random(self, shape: tuple) -> np.ndarray:
        return self._draw("random", shape)

    def standard_normal(self, shape: tuple) -> np.ndarray:
        return self._draw("standard_normal", shape)


def _theta(cfg: Settings, seed: int, condition: str, provider, n_decisions: int):
    """θ (detected, true) of scenario ``seed``: ``provider(seed, condition)`` or scripted on / off."""
    from .drowsiness import scripted

    if provider is not None:
        return provider(seed, condition)
    s = cfg.sim
    on = "on" if condition == "drowsy" else "off"
    return scripted(on, n_decisions, np.random.default_rng(seed), s.drowsiness, s.dt * s.decision_every)


def start_batch(
    cfg: Settings,
    seeds: list[int],
    condition: str,
    provider=None,
    kinds: list[str] | None = None,
    sim_seed: int | None = None,
) -> BatchedSimulator:
    """A simulator playing scenarios ``seeds``, drowsy or alert: θ from ``provider(seed, condition)``
    (detector timelines) or, without one, scripted on / off; the radar's stream from ``sim_seed``
    (default: the first scenario's id)."""
    return start_groups(cfg, [(seeds, condition, kinds)], provider, sim_seed)[0]


def start_groups(
    cfg: Settings,
    groups: list[tuple[list[int], str, list[str] | None]],
    provider=None,
    sim_seed: int | None = None,
) -> tuple[BatchedSimulator, list[slice]]:
    """One simulator playing several ``start_batch`` calls at once: each group ``(seeds,
    condition, kinds)`` on consecutive slots with the radar stream ``start_batch`` gives it, so
    each slot plays exactly what it plays in its own batch (the dynamics and the radar work slot
    by slot). Returns the simulator and each group's slots."""
    from .scenarios import draw_scenario

    if sim_seed is not None and len(groups) != 1:
        raise ValueError("sim_seed names the radar stream of a single group")
    sizes = [len(seeds) for seeds, _, _ in groups]
    first = groups[0][0][0] if sim_seed is None else sim_seed
    sim = BatchedSimulator(cfg, sum(sizes), seed=first)
    if len(groups) > 1:  # one group keeps the plain generator (training resets single slots)
        streams = [np.random.default_rng([seeds[0], 31337]) for seeds, _, _ in groups]
        sim.rng = GroupedGenerator(streams, sizes)  # type: ignore[assignment]
    slots, i = [], 0
    for seeds, condition, kinds in groups:
        slots.append(slice(i, i + len(seeds)))
        for sd in seeds:
            theta = _theta(cfg, sd, condition, provider, sim.n_decisions)
            sim.reset_slot(i, make_episode(draw_scenario(sd, cfg, kinds), cfg, theta), sense=False)
            i += 1
    sim.sense(np.arange(sim.B))
    return sim, slots
