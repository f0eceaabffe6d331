"""DQN, Double-DQN, Dueling-DQN and Double-Dueling DQN in one readable file (CleanRL style).

Two switches select the variant: ``double`` (the target of van Hasselt et al. 2016:
``y = r + γ Q_target(s', argmax_a Q_online(s', a))`` instead of ``max_a Q_target``)
and ``dueling`` (Wang et al. 2016: ``Q = V + A - mean(A)``). Fixed target network
with periodic hard copies (Mnih et al. 2015), FIFO replay memory, MSE loss (Huber
optional), guided exploration for the first episodes (action 5, full throttle,
with probability 0.8, otherwise ε-greedy), then ε-greedy with a linear decay.
Experience comes from the batched simulator (``VectorLongitudinalEnv``), so many
scenarios are stepped per network forward pass.

Every hyperparameter lives in ``DQNConfig`` (filled from the ``agent`` section).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from ..config import load_config
from .settings import ALGOS

# the defaults are the `agent` section of configs/default.yaml: one source of defaults
_D = load_config(None)["agent"]


@dataclass
class DQNConfig:
    double: bool = True
    dueling: bool = True
    blind: bool = False
    episodes: int = _D["episodes"]
    num_envs: int = _D["num_envs"]
    gamma: float = _D["gamma"]
    lr: float = _D["lr"]
    batch_size: int = _D["batch_size"]
    buffer_size: int = _D["buffer_size"]
    learning_starts: int = _D["learning_starts"]
    train_every: int = _D["train_every"]
    gradient_steps: int = _D["gradient_steps"]
    target_sync: int = _D["target_sync"]
    loss: str = _D["loss"]
    epsilon_start: float = _D["epsilon_start"]
    epsilon_end: float = _D["epsilon_end"]
    epsilon_decay_episodes: int = _D["epsilon_decay_episodes"]
    guided_episodes: int = _D["guided_episodes"]
    guided_prob: float = _D["guided_prob"]
    shared_layers: list = field(default_factory=lambda: list(_D["shared_layers"]))
    stream_layers: list = field(default_factory=lambda: list(_D["stream_layers"]))
    grad_clip: float = _D["grad_clip"]
    seed: int = 0

    @classmethod
    def from_config(cls, cfg: dict, algo: str, seed: int) -> DQNConfig:
        a = cfg["agent"]
        double, dueling, blind = ALGOS[algo]
        keys = {k for k in cls.__dataclass_fields__} - {"double", "dueling", "blind", "seed"}
        return cls(double=double, dueling=dueling, blind=blind, seed=seed, **{k: a[k] for k in keys})


def mlp(sizes: list[int]) -> nn.Sequential:
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class QNetwork(nn.Module):
    """Shared 128-256-128 trunk; a 128-64 advantage stream (and, dueling, a 128-64 value stream)."""

    def __init__(self, n_obs: int, n_actions: int, shared: list[int], stream: list[int], dueling: bool):
        super().__init__()
        self.dueling = dueling
        self.trunk = mlp([n_obs] + list(shared))
        self.advantage = nn.Sequential(mlp([shared[-1]] + list(stream)), nn.Linear(stream[-1], n_actions))
        if dueling:
            self.value = nn.Sequential(mlp([shared[-1]] + list(stream)), nn.Linear(stream[-1], 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.trunk(obs)
        adv = self.advantage(z)
        if not self.dueling:
            return adv
        return self.value(z) + adv - adv.mean(dim=1, keepdim=True)  # paper Eq. dueling aggregation


def td_target(reward, done, next_obs, online: nn.Module, target: nn.Module, gamma: float, double: bool):
    """``r + γ (1 - done) Q_target(s', a')`` with ``a'`` from the online net (double) or the target net."""
    with torch.no_grad():
        q_next = target(next_obs)
        if double:
            a_star = online(next_obs).argmax(dim=1, keepdim=True)
            best = q_next.gather(1, a_star).squeeze(1)
        else:
            best = q_next.max(dim=1).values
        return reward + gamma * (1.0 - done) * best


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


class Agent:
    """The learner: networks, optimiser, replay memory, exploration schedule."""

    def __init__(self, c: DQNConfig, n_obs: int = 5, n_actions: int = 6, device: str = "cpu"):
        self.c, self.device, self.n_actions = c, device, n_actions
        with torch.random.fork_rng(devices=[]):  # the initial weights, without seeding the process
            torch.manual_seed(c.seed)
            self.online = QNetwork(n_obs, n_actions, c.shared_layers, c.stream_layers, c.dueling).to(device)
            self.target = QNetwork(n_obs, n_actions, c.shared_layers, c.stream_layers, c.dueling).to(device)
        self.target.load_state_dict(self.online.state_dict())
        self.params = list(self.online.parameters())
        # fused: one kernel for all parameters instead of ~10 ops per tensor (3x faster on CPU here)
        self.opt = torch.optim.Adam(self.params, lr=c.lr, fused=True)
        self.buffer = ReplayBuffer(c.buffer_size, n_obs)
        self.rng = np.random.default_rng([c.seed, 5150])
        self.updates = 0

    def epsilon(self, episodes_done: int) -> float:
        c = self.c
        k = max(0, episodes_done - c.guided_episodes)
        frac = min(1.0, k / max(1, c.epsilon_decay_episodes))
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def act(self, obs: np.ndarray, episodes_done: int, greedy: bool = False) -> np.ndarray:
        n = obs.shape[0]
        with torch.no_grad():
            q = self.online(torch.as_tensor(obs, device=self.device))
        actions = q.argmax(dim=1).cpu().numpy()
        if greedy:
            return actions
        eps = self.epsilon(episodes_done)
        u, guide, rand = self.rng.uniform(size=n), self.rng.uniform(size=n), self.rng.integers(0, self.n_actions, n)
        actions = np.where(u < eps, rand, actions)
        if episodes_done < self.c.guided_episodes:  # guided exploration (paper): mostly full throttle
            actions = np.where(guide < self.c.guided_prob, 5, actions)
        return actions

    def update(self) -> float:
        c = self.c
        obs, act, rew, nxt, done = (
            torch.from_numpy(x).to(self.device) for x in self.buffer.sample(c.batch_size, self.rng)
        )
        y = td_target(rew, done, nxt, self.online, self.target, c.gamma, c.double)
        q = self.online(obs).gather(1, act.unsqueeze(1)).squeeze(1)
        loss = nn.functional.mse_loss(q, y) if c.loss == "mse" else nn.functional.smooth_l1_loss(q, y)
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        nn.utils.clip_grad_norm_(self.params, c.grad_clip, foreach=True)
        self.opt.step()
        self.updates += 1
        if self.updates % c.target_sync == 0:
            self.target.load_state_dict(self.online.state_dict())
        return float(loss.detach())


def train(
    agent: Agent,
    env,
    *,
    episodes: int,
    state: dict | None = None,
    on_episode=None,
    checkpoint=None,
    checkpoint_every: int = 0,
    select=None,
    select_every: int = 0,
    select_after: int = 0,
) -> dict:
    """Run until ``episodes`` episodes have finished; returns the training state (logs included).

    ``state`` (from a checkpoint) continues an interrupted run exactly; ``checkpoint(state)``
    is called at every ``checkpoint_every``-th finished episode; ``select(state)`` (policy
    selection on validation scenarios) at episode ``select_after`` and every ``select_every``
    after it, before the checkpoint of the same step.
    """
    c = agent.c
    if state is None:
        obs, _ = env.reset(seed=c.seed)
        state = {
            "obs": obs,
            "episodes": 0,
            "steps": 0,
            "log": [],
            "below": np.zeros(env.num_envs),
            "last_loss": float("nan"),
            "t0": time.perf_counter(),
            "next_checkpoint": checkpoint_every,
            "next_select": select_after,
        }
    obs = state["obs"]
    keep_up = env.cfg["sim"]["keep_up_fraction"]
    while state["episodes"] < episodes:
        actions = agent.act(obs, state["episodes"])
        next_obs, reward, term, trunc, info = env.step(actions)
        done = term | trunc
        real_next = next_obs.copy()
        if done.any():
            real_next[done] = info["final_obs"]
        agent.buffer.add(obs, actions, reward, real_next, term.astype(np.float32))
        state["below"] += (info["gap"] < info["d_min"]) * env.sim.step_s
        state["steps"] += env.num_envs
        if len(agent.buffer) >= c.learning_starts and (state["steps"] // env.num_envs) % c.train_every == 0:
            for _ in range(c.gradient_steps):
                state["last_loss"] = agent.update()
        if done.any():
            fin = info["final_info"]
            for j, i in enumerate(fin["index"]):
                if state["episodes"] >= episodes:
                    break
                state["episodes"] += 1
                row = {
                    "episode": state["episodes"],
                    "return": float(fin["episode_return"][j]),
                    "length": int(fin["episode_length"][j]),
                    "collision": bool(fin["collision"][j]),
                    "time_below_dmin_s": round(float(state["below"][i]), 3),
                    "kept_up": bool(fin["ego_distance"][j] >= keep_up * fin["lead_distance"][j]),
                    "epsilon": round(agent.epsilon(state["episodes"] - 1), 4),
                    "loss": state["last_loss"],
                    "steps": state["steps"],
                    "steps_per_s": round(state["steps"] / max(time.perf_counter() - state["t0"], 1e-9), 1),
                    "scenario_seed": int(fin["scenario_seed"][j]),
                }
                state["log"].append(row)
                state["below"][i] = 0.0
                if on_episode:
                    on_episode(row)
        obs = next_obs
        state["obs"] = obs
        if select and select_every and state["episodes"] >= state["next_select"]:
            state["next_select"] += select_every
            select(state)
        if checkpoint and checkpoint_every and state["episodes"] >= state["next_checkpoint"]:
            state["next_checkpoint"] += checkpoint_every
            checkpoint(state)
    return state


def config_dict(c: DQNConfig) -> dict:
    return asdict(c)
