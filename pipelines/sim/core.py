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

from dataclasses import dataclass

import numpy as np

from ..config import require
from .radar import sense
from .scenarios import Scenario, lead_speed_profile

# the six actions of the paper: (throttle, brake pressure)
ACTIONS = np.array([[0.0, 1.0], [0.0, 0.7], [0.0, 0.4], [0.0, 0.2], [0.0, 0.0], [1.0, 0.0]])
ACTION_NAMES = ["brake 1.0", "brake 0.7", "brake 0.4", "brake 0.2", "coast", "full throttle"]
COAST = 4
REWARD_TERMS = ["collision", "pressure_change", "unsafe_distance", "safe_distance", "smooth_braking",
                "start", "lagging", "completion"]
OBS_SCALE = np.array([30.0, 5.0, 100.0, 30.0, 1.0])


def validate(cfg: dict) -> None:
    s = cfg["sim"]
    v, road = s["vehicle"], s["road"]
    require(s["dt"] > 0, "sim.dt", "positive", s["dt"])
    require(s["decision_every"] >= 1, "sim.decision_every", "at least 1", s["decision_every"])
    require(s["episode_s"] > 0, "sim.episode_s", "positive", s["episode_s"])
    for key in ("mass_kg", "max_tractive_force_n", "max_power_w", "max_brake_force_n", "length_m"):
        require(v[key] > 0, f"sim.vehicle.{key}", "positive", v[key])
    for key in ("drag_coefficient", "frontal_area_m2", "air_density", "rolling_resistance", "throttle_lag_s",
                "brake_lag_s"):
        require(v[key] >= 0, f"sim.vehicle.{key}", "non-negative", v[key])
    require(road["mu"] > 0, "sim.road.mu", "positive", road["mu"])
    step = s["dt"] * s["decision_every"]
    delay = s["drowsiness"]["delay_s"]
    require(delay >= 0 and abs(delay / step - round(delay / step)) < 1e-9, "sim.drowsiness.delay_s",
            f"a non-negative multiple of the decision step ({step:g} s)", delay)
    require(s["drowsiness"]["impairment_from"] in ("detected", "true"), "sim.drowsiness.impairment_from",
            "detected or true", s["drowsiness"]["impairment_from"])
    require(s["radar"]["mode"] in ("noisy", "ideal"), "sim.radar.mode", "noisy or ideal", s["radar"]["mode"])
    for key in ("collision", "pressure_change", "unsafe_distance", "idle_penalty", "lagging"):
        require(s["reward"][key] >= 0, f"sim.reward.{key}", "non-negative (it is a penalty weight)",
                s["reward"][key])


@dataclass
class Episode:
    """What one slot of the batch is playing."""

    scenario: Scenario
    lead_v: np.ndarray  # per simulation step
    theta_detected: np.ndarray  # per decision step
    theta_true: np.ndarray


class BatchedSimulator:
    def __init__(self, cfg: dict, batch: int, seed: int = 0):
        validate(cfg)
        self.cfg = cfg
        s = cfg["sim"]
        self.B = batch
        self.dt = s["dt"]
        self.k = s["decision_every"]
        self.step_s = self.dt * self.k
        self.n_decisions = int(round(s["episode_s"] / self.step_s))
        self.n_sim = self.n_decisions * self.k
        self.delay = int(round(s["drowsiness"]["delay_s"] / self.step_s))
        self.rng = np.random.default_rng([seed, 31337])
        v = s["vehicle"]
        self.a_thr = 1 - np.exp(-self.dt / v["throttle_lag_s"]) if v["throttle_lag_s"] > 0 else 1.0
        self.a_brk = 1 - np.exp(-self.dt / v["brake_lag_s"]) if v["brake_lag_s"] > 0 else 1.0
        z = np.zeros(batch)
        self.t = np.zeros(batch, dtype=np.int64)
        self.ego_x, self.ego_v, self.lead_x, self.thr, self.brk = z.copy(), z.copy(), z.copy(), z.copy(), z.copy()
        self.prev_brake_cmd, self.lead_start = z.copy(), z.copy()
        self.prev_action = np.full(batch, COAST, dtype=np.int64)
        self.history = np.full((batch, self.delay + 1), COAST, dtype=np.int64)
        self.lead_v = np.zeros((batch, self.n_sim + 1))
        self.theta_det = np.zeros((batch, self.n_decisions), dtype=np.int8)
        self.theta_true = np.zeros((batch, self.n_decisions), dtype=np.int8)
        self.episodes: list[Episode | None] = [None] * batch
        self.d_rel, self.v_rel = np.full(batch, s["radar"]["range_m"]), z.copy()

    # ------------------------------------------------------------------ reset
    def reset_slot(self, i: int, episode: Episode, sense: bool = True) -> None:
        """Start ``episode`` in slot ``i`` (``sense=False``: the caller senses a group of slots at once)."""
        self.episodes[i] = episode
        self.t[i] = 0
        self.ego_x[i], self.ego_v[i], self.thr[i], self.brk[i] = 0.0, 0.0, 0.0, 0.0
        self.lead_x[i] = episode.scenario.initial_gap_m + self.cfg["sim"]["vehicle"]["length_m"]
        self.lead_start[i] = self.lead_x[i]
        self.prev_brake_cmd[i] = 0.0
        self.prev_action[i] = COAST
        self.history[i] = COAST
        self.lead_v[i] = episode.lead_v
        self.theta_det[i] = episode.theta_detected
        self.theta_true[i] = episode.theta_true
        if sense:
            self.sense(np.array([i]))

    def gap(self) -> np.ndarray:
        return self.lead_x - self.ego_x - self.cfg["sim"]["vehicle"]["length_m"]

    def _lead_speed(self, idx=None) -> np.ndarray:
        idx = np.arange(self.B) if idx is None else idx
        return self.lead_v[idx, np.minimum(self.t[idx] * self.k, self.n_sim)]

    def sense(self, idx: np.ndarray) -> None:
        d, v, _ = sense(self.gap()[idx], self.ego_v[idx], self._lead_speed(idx), self.rng, self.cfg["sim"]["radar"],
                        self.dt)
        self.d_rel[idx], self.v_rel[idx] = d, v

    def theta(self) -> tuple[np.ndarray, np.ndarray]:
        k = np.minimum(self.t, self.n_decisions - 1)
        rows = np.arange(self.B)
        return self.theta_det[rows, k], self.theta_true[rows, k]

    def observe(self) -> np.ndarray:
        det, _ = self.theta()
        obs = np.stack([self.ego_v, self.prev_action.astype(float), self.d_rel, self.v_rel, det.astype(float)], axis=1)
        return (obs / OBS_SCALE).astype(np.float32)

    # ------------------------------------------------------------------ step
    def step(self, chosen: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        s = self.cfg["sim"]
        veh, road, rw = s["vehicle"], s["road"], s["reward"]
        chosen = np.asarray(chosen, dtype=np.int64)
        det, true = self.theta()
        impaired = (true if s["drowsiness"]["impairment_from"] == "true" else det).astype(bool)
        self.history = np.roll(self.history, 1, axis=1)
        self.history[:, 0] = chosen
        executed = np.where(impaired, self.history[:, self.delay], chosen)
        thr_cmd, brk_cmd = ACTIONS[executed, 0], ACTIONS[executed, 1]
        m, g, mu = veh["mass_kg"], road["gravity"], road["mu"]
        collided = np.zeros(self.B, dtype=bool)
        for _ in range(self.k):
            self.thr += (thr_cmd - self.thr) * self.a_thr
            self.brk += (brk_cmd - self.brk) * self.a_brk
            v = self.ego_v
            f_trac = np.minimum(self.thr * np.minimum(veh["max_tractive_force_n"], veh["max_power_w"] / np.maximum(v, 0.1)),
                                mu * m * g)
            f_brake = np.minimum(self.brk * veh["max_brake_force_n"], mu * m * g)
            f_res = 0.5 * veh["air_density"] * veh["drag_coefficient"] * veh["frontal_area_m2"] * v * v \
                + veh["rolling_resistance"] * m * g * (v > 0)
            a = (f_trac - f_brake - f_res) / m
            a = np.where((v <= 0) & (a < 0), 0.0, a)  # no reversing
            v_new = np.maximum(v + a * self.dt, 0.0)
            self.ego_x = self.ego_x + 0.5 * (v + v_new) * self.dt
            self.ego_v = v_new
            step_idx = np.minimum(self.t * self.k + _ + 1, self.n_sim)
            rows = np.arange(self.B)
            lv0 = self.lead_v[rows, step_idx - 1]
            lv1 = self.lead_v[rows, step_idx]
            self.lead_x = self.lead_x + 0.5 * (lv0 + lv1) * self.dt
            collided |= self.gap() <= 0
        self.t += 1
        gap = self.gap()
        v = self.ego_v
        lead_v = self._lead_speed()
        d_min = np.maximum(rw["d_min_floor_m"], rw["headway_s"] * v)
        d_max = d_min + rw["buffer_m"]
        dp = np.abs(brk_cmd - self.prev_brake_cmd)
        closing = lead_v - v < 0
        # start shaping only while the lead is moving away: never a push towards a stopped lead
        open_gap = (v < 0.5) & (gap > d_max) & (lead_v > 0.5)
        terms = {
            "collision": -rw["collision"] * collided,
            "pressure_change": -rw["pressure_change"] * dp,
            "unsafe_distance": -rw["unsafe_distance"] * (gap < d_min),
            "safe_distance": rw["safe_distance"] * ((gap >= d_min) & (gap <= d_max)),
            "smooth_braking": rw["smooth_braking"] * ((brk_cmd > 0) & (dp <= rw["smooth_threshold"]) & closing),
            "start": np.where(open_gap, np.where(thr_cmd > 0, rw["start_bonus"], -rw["idle_penalty"]), 0.0),
            # beyond the paper (0 disables it): falling behind a moving lead is not "safe", it is not following
            "lagging": -rw["lagging"] * ((gap > d_max + rw["lagging_margin_m"]) & (lead_v > 0.5)),
        }
        truncated = (self.t >= self.n_decisions) & ~collided
        terms["completion"] = rw["completion_bonus"] * truncated
        reward = sum(terms.values())
        phase = np.where(thr_cmd > 0, "acceleration", np.where(brk_cmd > 0, "braking", "following"))
        self.prev_brake_cmd = brk_cmd
        self.prev_action = chosen
        self.sense(np.arange(self.B))
        info = {"reward_terms": terms, "phase": phase, "theta_true": true, "theta_detected": det,
                "executed_action": executed, "chosen_action": chosen, "gap": gap, "ego_speed": v.copy(),
                "lead_speed": lead_v, "throttle": thr_cmd, "brake": brk_cmd, "d_min": d_min, "d_max": d_max,
                "ego_distance": self.ego_x.copy(), "lead_distance": self.lead_x - self.lead_start,
                "d_rel": self.d_rel.copy(), "v_rel": self.v_rel.copy()}
        return self.observe(), reward.astype(np.float64), collided, truncated, info


def make_episode(scenario: Scenario, cfg: dict, theta: tuple[np.ndarray, np.ndarray] | None = None,
                 rng: np.random.Generator | None = None) -> Episode:
    """Lead profile + drowsiness of one episode (scripted from the config unless ``theta`` is given)."""
    from .drowsiness import scripted

    s = cfg["sim"]
    step_s = s["dt"] * s["decision_every"]
    n_dec = int(round(s["episode_s"] / step_s))
    lead_v = lead_speed_profile(scenario, cfg, n_dec * s["decision_every"])
    if theta is None:
        rng = rng or np.random.default_rng([scenario.seed, 999])
        theta = scripted(s["drowsiness"]["scripted"], n_dec, rng, s["drowsiness"], step_s)
    return Episode(scenario, lead_v, np.asarray(theta[0], np.int8), np.asarray(theta[1], np.int8))


def start_batch(cfg: dict, seeds: list[int], condition: str, provider=None, kinds: list[str] | None = None,
                sim_seed: int | None = None) -> BatchedSimulator:
    """A simulator playing scenarios ``seeds``, drowsy or alert: θ from ``provider(seed, condition)``
    (detector timelines) or, without one, scripted on / off."""
    from .drowsiness import scripted
    from .scenarios import draw_scenario

    s = cfg["sim"]
    step_s = s["dt"] * s["decision_every"]
    sim = BatchedSimulator(cfg, len(seeds), seed=seeds[0] if sim_seed is None else sim_seed)
    for i, sd in enumerate(seeds):
        if provider is not None:
            theta = provider(sd, condition)
        else:
            theta = scripted("on" if condition == "drowsy" else "off", sim.n_decisions, np.random.default_rng(sd),
                             s["drowsiness"], step_s)
        sim.reset_slot(i, make_episode(draw_scenario(sd, cfg, kinds), cfg, theta), sense=False)
    sim.sense(np.arange(len(seeds)))
    return sim
