"""Baseline controllers, honest references for the learned agent.

``IDMController``: the Intelligent Driver Model (Treiber, Hennecke & Helbing 2000)
on the radar estimate, its acceleration mapped onto the six actions (throttle
above ``+0.3 m/s^2``, coast near zero, otherwise the brake pressure whose
friction-limited deceleration is closest). ``aware=True`` lengthens the time
headway by the reaction delay while θ = 1. ``SlowDownWhenDrowsy``: IDM whose
desired speed drops while θ = 1 (the rule-based "slow down when drowsy" policy).
"""

from __future__ import annotations

import numpy as np

from .core import OBS_SCALE

BRAKE_LEVELS = np.array([1.0, 0.7, 0.4, 0.2])


class IDMController:
    def __init__(self, cfg: dict, *, v0: float = 20.0, headway_s: float = 2.0, s0: float = 5.0,
                 a_max: float = 2.0, b_comf: float = 2.5, aware: bool = False, slow_factor: float = 1.0):
        self.v0, self.T, self.s0, self.a, self.b = v0, headway_s, s0, a_max, b_comf
        self.aware, self.slow_factor = aware, slow_factor
        self.mu_g = cfg["sim"]["road"]["mu"] * cfg["sim"]["road"]["gravity"]
        self.delay = cfg["sim"]["drowsiness"]["delay_s"]
        self.range = cfg["sim"]["radar"]["range_m"]

    def accel(self, obs: np.ndarray) -> np.ndarray:
        o = np.atleast_2d(obs) * OBS_SCALE
        v, gap, dv, theta = o[:, 0], o[:, 2], -o[:, 3], o[:, 4]
        T = self.T + (self.delay * theta if self.aware else 0.0)
        v0 = self.v0 * np.where(theta > 0.5, self.slow_factor, 1.0)
        s_star = self.s0 + np.maximum(0.0, v * T + v * dv / (2 * np.sqrt(self.a * self.b)))
        free = 1 - (v / v0) ** 4
        interact = np.where(gap < self.range - 1e-6, (s_star / np.maximum(gap, 0.1)) ** 2, 0.0)
        return self.a * (free - interact)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        acc = self.accel(obs)
        brake_idx = np.abs(BRAKE_LEVELS[None, :] * self.mu_g + acc[:, None]).argmin(axis=1)
        return np.where(acc > 0.3, 5, np.where(acc > -0.5, 4, brake_idx)).astype(np.int64)


def SlowDownWhenDrowsy(cfg: dict, factor: float = 0.6) -> IDMController:
    return IDMController(cfg, aware=True, slow_factor=factor)


class ConstantPolicy:
    def __init__(self, action: int = 5):
        self.action = action

    def __call__(self, obs):
        return np.full(np.atleast_2d(obs).shape[0], self.action, dtype=np.int64)


class RandomPolicy:
    def __init__(self, seed: int = 0):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        return self.rng.integers(0, 6, np.atleast_2d(obs).shape[0])
