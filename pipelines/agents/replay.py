"""Replay memory and the expert's demonstrations (DQfD's transitions)."""

from __future__ import annotations

import numpy as np
import torch


class ReplayBuffer:
    """FIFO ring buffer: when full, each new transition overwrites the oldest.

    Transitions arrive a vector step at a time, one row per environment slot, so a slot's next
    transition lies ``width`` rows (the slots per step) after its last: ``sample(n_step=n)``
    reads n-step returns from there without a buffer of its own (and a checkpoint of this buffer
    resumes them exactly). ``done`` is termination (no bootstrap); ``end`` any episode end,
    truncation included, where an n-step return stops and bootstraps from the final observation.
    """

    def __init__(self, capacity: int, n_obs: int):
        self.capacity, self.pos, self.full = capacity, 0, False
        self.width: int | None = None  # rows per add; 0: adds of different sizes (no n-step)
        self.obs = np.zeros((capacity, n_obs), np.float32)
        self.next_obs = np.zeros((capacity, n_obs), np.float32)
        self.action = np.zeros(capacity, np.int64)
        self.reward = np.zeros(capacity, np.float32)
        self.done = np.zeros(capacity, np.float32)
        self.end = np.zeros(capacity, np.bool_)

    def __len__(self) -> int:
        return self.capacity if self.full else self.pos

    def add(self, obs, action, reward, next_obs, done, end=None) -> None:
        """One vector step: ``done`` termination, ``end`` termination or truncation (default ``done``)."""
        n = len(action)
        idx = (self.pos + np.arange(n)) % self.capacity
        self.obs[idx], self.action[idx], self.reward[idx] = obs, action, reward
        self.next_obs[idx], self.done[idx] = next_obs, done
        self.end[idx] = np.asarray(done, bool) if end is None else end
        self.width = n if self.width in (None, n) else 0
        self.full = self.full or self.pos + n >= self.capacity
        self.pos = int((self.pos + n) % self.capacity)

    def sample(self, n: int, rng: np.random.Generator, n_step: int = 1, gamma: float = 1.0):
        """``n`` transitions drawn uniformly: ``(obs, action, reward, next_obs, done)``; with
        ``n_step > 1`` also ``discount``: the reward is ``Σ_k γ^k r_k`` over up to ``n_step`` of
        the slot's steps (fewer where its episode ended or the buffer's newest row comes first),
        ``next_obs`` / ``done`` are the last included step's and ``discount`` is ``γ^m`` for m
        steps, so the target is ``reward + discount (1 - done) max Q(next_obs)``."""
        idx = rng.integers(0, len(self), n)
        if n_step == 1:
            return self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.done[idx]
        if not self.width:
            raise ValueError("ReplayBuffer.sample: n-step returns need adds of one vector width")
        k = np.arange(n_step)
        order = (idx - self.pos) % self.capacity if self.full else idx  # 0: the oldest row
        rows = (idx[:, None] + self.width * k) % self.capacity
        valid = order[:, None] + self.width * k < len(self)
        ended_before = np.cumsum(self.end[rows], axis=1) - self.end[rows]  # episode ends before step k
        used = valid & (ended_before == 0)  # a prefix: step 0 always, then while the episode runs
        m = used.sum(axis=1)
        last = rows[np.arange(n), m - 1]
        powers = (gamma**k).astype(np.float32)
        reward = (np.where(used, self.reward[rows], 0.0) * powers).sum(axis=1, dtype=np.float32)
        discount = (gamma**m).astype(np.float32)
        return self.obs[idx], self.action[idx], reward, self.next_obs[last], self.done[last], discount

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
            "end": torch.from_numpy(self.end[:k].copy()),
            "width": -1 if self.width is None else self.width,
        }

    def load_state_dict(self, d: dict) -> None:
        k = d["obs"].shape[0]
        for name in ("obs", "next_obs", "action", "reward", "done", "end"):
            getattr(self, name)[:k] = d[name].numpy()
        self.pos, self.full = int(d["pos"]), bool(d["full"])
        self.width = None if int(d["width"]) < 0 else int(d["width"])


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
        buf.add(o, action, reward, n, term.astype(np.float32), done)
        finished += int(done.sum())
        obs = nxt
    return buf
