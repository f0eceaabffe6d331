"""Baseline controllers, honest references for the learned agent, and the one registry of
rule-based policies that ``simulate`` and ``evaluate`` share.

``IDMController``: the Intelligent Driver Model (Treiber, Hennecke & Helbing 2000) on the
radar estimate, its acceleration mapped onto the six actions (throttle above
``+0.3 m/s^2``, coast near zero, otherwise the brake pressure whose friction-limited
deceleration is closest). Its desired speed is the scenario's speed limit and its
friction the scenario's road (both from the simulator, ``bind``); parameters from the
``baselines`` section. ``aware=True`` (``idm-aware``) lengthens the time headway by the
reaction delay plus a margin, and the minimum gap, while θ = 1. ``rule``: IDM-aware
whose desired speed also drops while θ = 1 (the rule-based "slow down when drowsy").
"""

from __future__ import annotations

import numpy as np

from ..errors import DrowsyError
from ..settings import Settings
from .core import COAST, FULL_THROTTLE, N_ACTIONS, OBS_SCALE

BRAKE_LEVELS = np.array([1.0, 0.7, 0.4, 0.2])
BASELINES = ["idm", "idm-aware", "rule", "idm-cautious", "idm-reactive"]


class IDMController:
    def __init__(
        self,
        cfg: Settings,
        *,
        aware: bool = False,
        slow_factor: float = 1.0,
        always: bool = False,
        reactive: bool = False,
    ):
        b = cfg.baselines
        self.T, self.s0, self.a, self.b = b.headway_s, b.min_gap_m, b.max_accel, b.comfortable_decel
        self.extra_T = cfg.sim.drowsiness.delay_s + b.aware_margin_s if aware else 0.0
        self.extra_s0 = b.aware_min_gap_m if aware else 0.0
        # always: budget for the drowsy delay whatever θ says (a detector's miss cannot reach it);
        # reactive: also while the observation's reaction_lag (its last column) is on
        self.aware, self.slow_factor, self.always, self.reactive = aware, slow_factor, always, reactive
        self.v0 = np.array([cfg.sim.scenario.speed_limit_mps])
        self.mu_g = np.array([cfg.sim.road.mu * cfg.sim.road.gravity])
        self.range = cfg.sim.radar.range_m

    def bind(self, sim) -> IDMController:
        """Take the desired speed and road friction of the scenarios ``sim`` is playing."""
        self.v0, self.mu_g = sim.speed_limit.copy(), sim.mu_g.copy()
        return self

    def accel(self, obs: np.ndarray) -> np.ndarray:
        full = np.atleast_2d(obs)
        o = full[:, : len(OBS_SCALE)] * OBS_SCALE  # the paper's five columns
        v, gap, dv, theta = o[:, 0], o[:, 2], -o[:, 3], o[:, 4]
        drowsy = (theta > 0.5) | self.always
        if self.reactive:
            drowsy = drowsy | (full[:, -1] > 0.5)
        T = self.T + self.extra_T * drowsy
        s0 = self.s0 + self.extra_s0 * drowsy
        v0 = np.broadcast_to(self.v0, v.shape) * np.where(drowsy, self.slow_factor, 1.0)
        s_star = s0 + np.maximum(0.0, v * T + v * dv / (2 * np.sqrt(self.a * self.b)))
        free = 1 - (v / v0) ** 4
        interact = np.where(gap < self.range - 1e-6, (s_star / np.maximum(gap, 0.1)) ** 2, 0.0)
        return self.a * (free - interact)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        acc = self.accel(obs)
        mu_g = np.broadcast_to(self.mu_g, acc.shape)
        brake_idx = np.abs(BRAKE_LEVELS[None, :] * mu_g[:, None] + acc[:, None]).argmin(axis=1)
        return np.where(acc > 0.3, FULL_THROTTLE, np.where(acc > -0.5, COAST, brake_idx)).astype(np.int64)


class ConstantPolicy:
    def __init__(self, action: int = FULL_THROTTLE):
        self.action = action

    def __call__(self, obs):
        return np.full(np.atleast_2d(obs).shape[0], self.action, dtype=np.int64)


class RandomPolicy:
    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        return self.rng.integers(0, N_ACTIONS, np.atleast_2d(obs).shape[0])


def make_baseline(name: str, cfg: Settings):
    """The rule-based policy ``name`` (``idm``, ``idm-aware``, ``rule``, ``idm-cautious``,
    ``constant``, ``random``). ``idm-cautious`` is ``idm-aware`` seeing θ = 1 throughout: it
    never relies on the detector, and shows what budgeting for the delay always costs an alert
    driver. ``idm-reactive`` is ``idm-aware`` that also treats the driver as drowsy while the
    observation's ``reaction_lag`` is on (``sim.observation.reaction_cue_s``)."""
    if name == "idm":
        return IDMController(cfg)
    if name == "idm-aware":
        return IDMController(cfg, aware=True)
    if name == "idm-cautious":
        return IDMController(cfg, aware=True, always=True)
    if name == "idm-reactive":
        from .core import REACTION, observation_of

        if observation_of(cfg)[-1] != REACTION:
            raise DrowsyError(
                "idm-reactive reads the observation's reaction_lag column: set sim.observation.reaction_cue_s > 0"
            )
        return IDMController(cfg, aware=True, reactive=True)
    if name == "rule":
        return IDMController(cfg, aware=True, slow_factor=cfg.baselines.rule_speed_factor)
    if name == "constant":
        return ConstantPolicy(FULL_THROTTLE)
    if name == "random":
        return RandomPolicy(cfg.seed)
    raise DrowsyError(f"unknown baseline policy {name!r}")


def bind(policy, sim):
    """Give a policy that reads the scenario (desired speed, friction) the simulator's values."""
    if hasattr(policy, "bind"):
        policy.bind(sim)
    return policy
