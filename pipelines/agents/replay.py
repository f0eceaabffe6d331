"""Replay memory and the expert's demonstrations (DQfD's transitions)."""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    """FIFO ring buffer: when full, each new transition overwrites the oldest."""

    def __init__(self, capacity: int, n_obs: int):
        self.capacity, self.pos, self.full = capacity, 0, False
        self.obs = np.zeros((capacity, n_obs), np.float32)
        self.next_obs = np.zeros((capacity, n_obs), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, obs, action, reward, next_obs, done) -> None:
        n = len(action)
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.action[idx], self.reward[idx] = obs, action, reward
        self.next_obs[idx], self.done[idx] = next_obs, done
        self.full = self.full or self.pos + n >= self.capacity
        self.pos = int((self.pos + n) % self.capacity)

    def sample(self, n: int, rng: np.random.Generator):
        idx = rng.integers(0, len(self), n)
        return self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.done[idx]

    def state_dict(self) -> dict:
        k = len(self)
        return {
            "pos": self.pos,
            "full": self.full,
            "obs": torch.from_numpy(self.obs[:k].copy()),
            "next_obs": torch.from_numpy(self.next_obs[:k].copy()),
            "action": torch.from_numpy(self.action[:k].copy()),
            "reward": torch.from_numpy(self.reward[:k].copy()),
            "done": torch.from_numpy(self.done[:k].copy()),
        }

    def load_state_dict(self, d: dict) -> None:
        k = d["obs"].shape[0]
        for name in ("obs", "next_obs", "action", "reward", "done"):
            getattr(self, name)[:k] = d[name].numpy()
        self.pos, self.full = int(d["pos"]), bool(d["full"])


def collect_demonstrations(env, expert, episodes: int, blind: bool = False) -> ReplayBuffer:
    """``episodes`` finished episodes of ``expert`` (a rule-based policy that reads the scenario
    through ``bind``) on ``env``, as transitions; ``blind``: θ is stored as 0, as that seed sees it
    (the expert itself always sees θ)."""
    from ..sim.controllers import bind
    from ..sim.core import THETA

    obs, _ = env.reset(seed=env.stream_seed)
    buf = ReplayBuffer(max(1, (episodes + env.num_envs) * env.sim.n_decisions), obs.shape[1])
    finished = 0
    while finished < episodes:
        action = bind(expert, env.sim)(obs)  # rebound every step: slots restart with new scenarios
        nxt, reward, term, trunc, info = env.step(action)
        done = term | trunc
        real_next = nxt.copy()
        if done.any():
            real_next[done] = info["final_obs"]
        o, n = obs.copy(), real_next
        if blind:
            o[:, THETA], n[:, THETA] = 0.0, 0.0
        buf.add(o, action, reward, n, term.astype(np.float32))
        finished += int(done.sum())
        obs = nxt
    return buf
