"""Gymnasium interfaces: a single-scenario ``gymnasium.Env`` and a batched ``VectorEnv``.

Both run the same ``BatchedSimulator`` (the single env is a batch of one), so they
agree step for step when their random streams agree (``radar: ideal``, or the same
scenario and noise seeds). Scenarios come from a counter of scenario seeds, so a
run is reproducible and a scenario can be replayed from its seed alone.
"""

from __future__ import annotations

from collections.abc import Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from ..config import load_config, merge
from ..seeds import scenario_id
from ..settings import Settings
from .core import N_BASE_OBS, OBS_NAMES, OBS_SCALE, THETA, BatchedSimulator, make_episode, observation_of
from .scenarios import draw_scenario

ThetaProvider = Callable[[int], "tuple[np.ndarray, np.ndarray]"]

OBS_LOW = np.array([0.0, 0.0, 0.0, -60.0, 0.0]) / OBS_SCALE
OBS_HIGH = np.array([80.0, 5.0, 200.0, 60.0, 1.0]) / OBS_SCALE


def default_config() -> Settings:
    """The ``sim`` defaults of configs/default.yaml (with every other section)."""
    return load_config(None)


def _config(config: Settings | dict | None) -> Settings:
    if isinstance(config, Settings):
        return config
    base = default_config()
    if not config:
        return base
    return merge(base, config if "sim" in config or "seed" in config else {"sim": config}, "env config")


def observation_space(cfg: Settings | None = None) -> spaces.Box:
    """The observation's box under ``cfg`` (default: the paper's five columns); the appended
    columns (``sim.observation.history``) are applied actuator levels in [0, 1] and commands in
    [-1, 1]."""
    extra = len(observation_of(cfg) if cfg else OBS_NAMES) - N_BASE_OBS
    base_high = OBS_HIGH.copy()
    if cfg is not None:  # the out-of-range reading is d_rel = range: a radar beyond 200 m widens the box
        base_high[2] = max(base_high[2], cfg.sim.radar.range_m / OBS_SCALE[2])
    low = np.concatenate([OBS_LOW, np.full(extra, -1.0)])
    high = np.concatenate([base_high, np.ones(extra)])
    return spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)


class LongitudinalBrakingEnv(gym.Env):
    """``drowsy/LongitudinalBraking-v0``: follow a lead vehicle with six throttle/brake actions.

    ``config``: overrides of the ``sim`` section (or a whole drowsy config).
    ``theta_provider(scenario_seed) -> (detected, true)`` replaces the scripted drowsiness.
    ``options={"scenario_seed": k}`` in ``reset`` replays scenario ``k``.
    """

    metadata: dict[str, list[str]] = {"render_modes": []}

    def __init__(
        self,
        config: Settings | dict | None = None,
        theta_provider: ThetaProvider | None = None,
        scenario_kinds: list[str] | None = None,
    ):
        self.cfg = _config(config)
        self.sim = BatchedSimulator(self.cfg, 1)
        self.theta_provider = theta_provider
        self.kinds = scenario_kinds
        self.observation_space = observation_space(self.cfg)
        self.action_space = spaces.Discrete(6)
        self._next_seed = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._next_seed = int(seed)
            self.sim.rng = np.random.default_rng([int(seed), 31337])
        sc_seed = int((options or {}).get("scenario_seed", self._next_seed))
        self._next_seed = sc_seed + 1
        scenario = draw_scenario(sc_seed, self.cfg, self.kinds)
        theta = self.theta_provider(sc_seed) if self.theta_provider else None
        self.sim.reset_slot(0, make_episode(scenario, self.cfg, theta))
        return self.sim.observe()[0], {"scenario": scenario.to_dict()}

    def step(self, action):
        obs, reward, terminated, truncated, info = self.sim.step(np.array([int(action)]))
        flat = {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in info.items() if k != "reward_terms"}
        flat["reward_terms"] = {k: float(v[0]) for k, v in info["reward_terms"].items()}
        return obs[0], float(reward[0]), bool(terminated[0]), bool(truncated[0]), flat


class VectorLongitudinalEnv(VectorEnv):
    """B scenarios at once, vectorised in numpy, with same-step autoreset.

    When an episode ends, its slot is reset in the same ``step`` call: the returned
    observation is the new episode's first one and ``info["final_obs"]`` /
    ``info["final_info"]`` carry the finished episode's last observation and
    statistics (``episode_return``, ``episode_length``, ``collision``,
    ``ego_distance``, ``lead_distance``, ``scenario_seed``).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        config: Settings | dict | None = None,
        theta_provider: ThetaProvider | None = None,
        scenario_kinds: list[str] | None = None,
        seed: int = 0,
        blind: bool = False,
        stream: str = "train",
        theta_dropout: float = 0.0,
        theta_false_alarm: float = 0.0,
    ):
        self.cfg = _config(config)
        self.stream = stream  # which scenario stream of pipelines/seeds.py the slots draw from
        self.num_envs = num_envs
        self.blind = blind  # the θ ablation: the agent observes θ = 0 whatever the driver's state
        # training only (agent.theta_dropout): the share of episodes whose θ the agent never sees,
        # as when the detector misses a drowsy driver; drawn from the scenario id
        self.theta_dropout = float(theta_dropout)
        # training only (agent.theta_false_alarm): the share of episodes in which the agent observes
        # θ = 1 throughout, as when the detector raises a false alarm on an alert driver; the same
        # per-scenario draw as the dropout's, so the two shares never overlap
        self.theta_false_alarm = float(theta_false_alarm)
        self.hidden = np.zeros(num_envs, dtype=bool)
        self.alarmed = np.zeros(num_envs, dtype=bool)
        self.sim = BatchedSimulator(self.cfg, num_envs, seed)
        self.theta_provider = theta_provider
        self.kinds = scenario_kinds
        self.single_observation_space = observation_space(self.cfg)
        self.single_action_space = spaces.Discrete(6)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self.stream_seed = seed  # training scenarios: the "train" stream of this seed (pipelines/seeds.py)
        self._next_seed = 0  # how many scenarios have been started
        self.slot_seed = np.zeros(num_envs, dtype=np.int64)
        self.returns = np.zeros(num_envs)
        self.lengths = np.zeros(num_envs, dtype=np.int64)

    def _reset_slot(self, i: int) -> None:  # the caller senses the reset slots together
        sc_seed = scenario_id(self.stream, self.stream_seed, self._next_seed)
        self._next_seed += 1
        self.slot_seed[i] = sc_seed
        self.draw_theta_masks(np.array([i]))
        theta = self.theta_provider(sc_seed) if self.theta_provider else None
        self.sim.reset_slot(i, make_episode(draw_scenario(sc_seed, self.cfg, self.kinds), self.cfg, theta), sense=False)
        self.returns[i], self.lengths[i] = 0.0, 0

    def draw_theta_masks(self, slots: np.ndarray) -> None:
        """``hidden`` / ``alarmed`` of ``slots`` from their scenario ids: a function of the
        scenario, so a resumed run re-derives them from ``slot_seed`` (no state of their own)."""
        if not (self.theta_dropout or self.theta_false_alarm):
            return
        for i in slots:
            u = np.random.default_rng([int(self.slot_seed[i]), 8191]).uniform()
            self.hidden[i] = u < self.theta_dropout
            self.alarmed[i] = self.theta_dropout <= u < self.theta_dropout + self.theta_false_alarm

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.stream_seed, self._next_seed = int(seed), 0
            self.sim.rng = np.random.default_rng([int(seed), 31337])
        for i in range(self.num_envs):
            self._reset_slot(i)
        self.sim.sense(np.arange(self.num_envs))
        return self._mask(self.sim.observe()), {"scenario_seed": self.slot_seed.copy()}

    def _mask(self, obs: np.ndarray) -> np.ndarray:
        if self.blind:
            obs[:, THETA] = 0.0
            return obs
        if self.hidden.any():
            obs[self.hidden, THETA] = 0.0
        if self.alarmed.any():
            obs[self.alarmed, THETA] = 1.0 / self.sim.obs_scale[THETA]
        return obs

    def step(self, actions):
        obs, reward, terminated, truncated, info = self.sim.step(np.asarray(actions))
        obs = self._mask(obs)
        self.returns += reward
        self.lengths += 1
        done = terminated | truncated
        if done.any():
            final = {
                "episode_return": self.returns[done].copy(),
                "episode_length": self.lengths[done].copy(),
                "collision": terminated[done].copy(),
                "ego_distance": info["ego_distance"][done],
                "lead_distance": info["lead_distance"][done],
                "scenario_seed": self.slot_seed[done].copy(),
                "index": np.flatnonzero(done),
            }
            info["final_obs"] = obs[done].copy()
            info["final_info"] = final
            for i in np.flatnonzero(done):
                self._reset_slot(int(i))
            self.sim.sense(np.flatnonzero(done))
            obs = self._mask(self.sim.observe())
        info["done"] = done
        return obs, reward, terminated, truncated, info
