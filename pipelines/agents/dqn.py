"""DQN, Double-DQN, Dueling-DQN and Double-Dueling DQN in one readable file (CleanRL style).

Two switches select the variant: ``double`` (the target of van Hasselt et al. 2016:
``y = r + γ Q_target(s', argmax_a Q_online(s', a))`` instead of ``max_a Q_target``)
and ``dueling`` (Wang et al. 2016: ``Q = V + A - mean(A)``). Fixed target network
with periodic hard copies (Mnih et al. 2015), FIFO replay memory, MSE loss (Huber
optional), guided exploration for the first episodes (action 5, full throttle,
with probability 0.8, otherwise ε-greedy), then ε-greedy with a linear decay.
Experience comes from the batched simulator (``VectorLongitudinalEnv``), so many
scenarios are stepped per network forward pass.

Demonstrations (DQfD, Hester et al. 2018; off unless ``agent.demonstrations.episodes``):
an expert (``idm-aware``) drives episodes of a stream of its own; the learner pre-trains on
them for ``pretrain_updates`` updates, then every batch holds ``batch_fraction`` expert
transitions. On those the loss adds the large-margin term
``max_a [Q(s, a) + margin (a != a_E)] - Q(s, a_E)``, which keeps the expert's action ahead of
every other by ``margin`` where the expert went; the TD term decides everywhere else. No rule
acts when the trained agent drives.

n-step returns (Sutton 1988; Rainbow's n = 3, Hessel et al. 2018; off unless ``agent.n_step`` >
1): the target sums up to n rewards of the transition's own slot, discounted, and bootstraps
``γ^n max Q_target`` from the n-th next state, so a crash reaches the state n steps before it
in one update instead of n. The returns are uncorrected for exploration (as in Rainbow).

Advantage learning (Bellemare et al. 2016, "Increasing the action gap"; off unless
``agent.advantage_learning`` = α > 0): the target becomes ``y - α (max_b Q_target(s, b) -
Q_target(s, a))``, so an action that is not the best in ``s`` is pushed further below it, and a
value function whose actions lie within noise of each other (README, "Making the agent learn"
17.) gets a gap that a greedy policy can read.

Every hyperparameter lives in ``DQNConfig`` (filled from the ``agent`` section).
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from ..config import load_config
from ..settings import Settings
from ..threads import denormals_flushed
from .networks import QNetwork, StackedQNetwork
from .replay import ReplayBuffer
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
    n_step: int = _D["n_step"]
    advantage_learning: float = _D["advantage_learning"]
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
    theta_dropout: float = _D["theta_dropout"]
    theta_false_alarm: float = _D["theta_false_alarm"]
    # demonstrations (DQfD): the `agent.demonstrations` section, flattened
    demo_expert: str = _D["demonstrations"]["expert"]
    demo_episodes: int = _D["demonstrations"]["episodes"]
    demo_pretrain_updates: int = _D["demonstrations"]["pretrain_updates"]
    demo_batch_fraction: float = _D["demonstrations"]["batch_fraction"]
    demo_margin: float = _D["demonstrations"]["margin"]
    demo_weight: float = _D["demonstrations"]["weight"]
    demo_min_gap_m: float | None = _D["demonstrations"]["min_gap_m"]
    n_obs: int = 5  # observation columns (`sim.observation.history`; 5: the paper's)
    seed: int = 0

    @classmethod
    def from_config(cls, cfg: Settings, algo: str, seed: int) -> DQNConfig:
        from ..sim.core import observation_of

        a = cfg.agent
        double, dueling, blind = ALGOS[algo]
        demo = {f"demo_{k}": v for k, v in a.demonstrations.items()}
        keys = {k for k in cls.__dataclass_fields__} - {"double", "dueling", "blind", "seed", "n_obs"} - set(demo)
        return cls(
            double=double,
            dueling=dueling,
            blind=blind,
            seed=seed,
            n_obs=len(observation_of(cfg)),
            **demo,
            **{k: a[k] for k in keys},
        )


def td_target(reward, done, next_obs, online: nn.Module, target: nn.Module, gamma, double):
    """``r + γ (1 - done) Q_target(s', a')`` with ``a'`` from the online net (double) or the target net.

    Works on one seed's batch (``(B, A)`` Q-values) and on stacked seeds (``(S, B, A)``);
    ``double`` may then be a ``(S,)`` boolean tensor, one switch per seed. ``gamma`` is a number,
    or with n-step returns a tensor shaped like ``reward``: each transition's ``γ^m``.
    """
    with torch.no_grad():
        q_next = target(next_obs)
        best = q_next.max(dim=-1).values
        if isinstance(double, torch.Tensor) or double:
            a_star = online(next_obs).argmax(dim=-1, keepdim=True)
            best_double = q_next.gather(-1, a_star).squeeze(-1)
            if isinstance(double, torch.Tensor):  # per seed: the Double target where set
                best = torch.where(double.view(-1, *[1] * (best.dim() - 1)), best_double, best)
            else:
                best = best_double
        return reward + gamma * (1.0 - done) * best


def advantage_gap(obs, act, target: nn.Module, alpha: float):
    """Advantage learning's correction ``α (max_b Q_target(s, b) - Q_target(s, a))``, subtracted
    from the TD target (0 for the greedy action); ``(B,)`` or stacked ``(S, B)``."""
    with torch.no_grad():
        q = target(obs)
        return alpha * (q.max(dim=-1).values - q.gather(-1, act.unsqueeze(-1)).squeeze(-1))


# the settings that must agree for seeds to train as one computation (everything but these)
PER_SEED = ("seed", "blind", "double")


def batch_signature(c: DQNConfig) -> str:
    """Runs with equal signatures can train together in one ``Learner``: the same network
    shapes and hyperparameters; seed, the θ ablation and the Double switch may differ."""
    return json.dumps({k: v for k, v in asdict(c).items() if k not in PER_SEED}, sort_keys=True)


def replay_bytes(c: DQNConfig, max_steps: int | None = None) -> int:
    """The replay memory one run fills at most (its arrays are allocated lazily, as filled),
    demonstrations included; ``max_steps``: decisions in one episode."""
    per = 4 * (2 * c.n_obs) + 8 + 4 + 4 + 1  # obs, next_obs (float32), action (int64), reward, done, end
    # every finished episode's transitions, and the episodes still running in the other slots
    cap = c.buffer_size if max_steps is None else min(c.buffer_size, (c.episodes + c.num_envs) * max_steps)
    if c.demo_episodes and max_steps is not None:
        cap += (c.demo_episodes + c.num_envs) * max_steps
    return per * cap


PROFILE_PARTS = ("demonstrations", "pretrain", "act", "simulate", "update", "select", "checkpoint")


class Learner:
    """The learners of S seeds of one network shape, trained as one computation.

    Each seed keeps its own initial weights (``torch.manual_seed(seed)``), replay memory,
    exploration and sampling generator, target network and Adam moments; the networks are
    stacked (``StackedQNetwork``), so one forward pass acts for every seed and one backward
    pass and one fused Adam step update them all. The loss is the sum of the seeds' losses,
    whose gradients do not mix, and gradients are clipped per seed: every seed computes what
    it computes alone (``Learner([c])``), bit for bit (tests/test_seed_batch.py).
    """

    def __init__(self, configs: list[DQNConfig], n_obs: int | None = None, n_actions: int = 6, device: str = "cpu"):
        if not configs:
            raise ValueError("Learner needs at least one DQNConfig")
        n_obs = configs[0].n_obs if n_obs is None else n_obs
        sig = batch_signature(configs[0])
        if any(batch_signature(c) != sig for c in configs[1:]):
            raise ValueError("Learner: seeds of one batch must share every setting but seed, blind and double")
        self.configs, self.c = list(configs), configs[0]
        self.device, self.n_actions, self.S = device, n_actions, len(configs)
        nets = []
        for c in configs:
            with torch.random.fork_rng(devices=[]):  # the initial weights, without seeding the process
                torch.manual_seed(c.seed)
                nets.append(QNetwork(n_obs, n_actions, c.shared_layers, c.stream_layers, c.dueling))
        self.online = StackedQNetwork(nets).to(device)
        self.target = StackedQNetwork(nets).to(device).requires_grad_(False)
        # Adam steps one (S, P) buffer holding every seed's parameters in a row of its own, padded
        # to whole blocks of 64 floats. The fused kernel (one kernel for all parameters, 3x faster
        # on CPU than per-tensor Adam) vectorises blocks and finishes a ragged end element by
        # element, which rounds differently; with whole blocks per seed, each element takes the
        # same path whether its seed trains alone or with others.
        self.layout, P = [], 0
        for prm in self.online.parameters():
            n = prm[0].numel()
            self.layout.append((prm, P, n))
            P += -(-n // 16) * 16  # each tensor starts on a 64-byte boundary
        P = -(-P // 64) * 64
        self.master = nn.Parameter(torch.zeros(self.S, P, device=device))
        self.master.grad = torch.zeros_like(self.master)
        # every parameter and its gradient become views of their rows of the master buffers:
        # Adam's step moves the networks with it and backward adds each gradient straight into
        # the master gradient (autograd accumulates in place into an existing .grad), with no
        # copy either way (copies were a fifth of an update)
        with torch.no_grad():
            for prm, off, n in self.layout:
                self.master[:, off : off + n].copy_(prm.reshape(self.S, n))
                prm.data = self.master.data[:, off : off + n].view(prm.shape)
                prm.grad = self.master.grad[:, off : off + n].view(prm.shape)
        self.opt = torch.optim.Adam([self.master], lr=self.c.lr, fused=True)
        self.double = torch.tensor([c.double for c in configs], device=device)
        self.buffers = [ReplayBuffer(c.buffer_size, n_obs) for c in configs]
        self.demos: list[ReplayBuffer] = []  # the expert's transitions per seed (set_demonstrations)
        self.rngs = [np.random.default_rng([c.seed, 5150]) for c in configs]
        self.updates = 0
        # where this process's training wall time goes, by part (the artefacts' manifest "profile")
        self.seconds = dict.fromkeys(PROFILE_PARTS, 0.0)

    def set_demonstrations(self, demos: list[ReplayBuffer]) -> None:
        """Give every seed its expert transitions (``collect_demonstrations``)."""
        if len(demos) != self.S or any(len(d) < 1 for d in demos):
            raise ValueError("Learner.set_demonstrations: one non-empty buffer per seed")
        self.demos = list(demos)

    def pretrain(self) -> None:
        """DQfD's pre-training: ``demo_pretrain_updates`` updates on the expert's transitions alone."""
        for _ in range(self.c.demo_pretrain_updates if self.demos else 0):
            self.update(demo_only=True)

    def epsilon(self, episodes_done: int) -> float:
        c = self.c
        k = max(0, episodes_done - c.guided_episodes)
        frac = min(1.0, k / max(1, c.epsilon_decay_episodes))
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def act(self, obs: np.ndarray, episodes_done: list[int], greedy: bool = False) -> np.ndarray:
        """Actions ``(S, n)`` for observations ``(S, n, n_obs)``; ``episodes_done`` per seed."""
        with torch.no_grad():
            q = self.online(torch.as_tensor(obs, device=self.device))
        actions = q.argmax(dim=-1).cpu().numpy()
        if greedy:
            return actions
        n = obs.shape[1]
        for s, (rng, done) in enumerate(zip(self.rngs, episodes_done)):
            eps = self.epsilon(done)
            u, guide, rand = rng.uniform(size=n), rng.uniform(size=n), rng.integers(0, self.n_actions, n)
            actions[s] = np.where(u < eps, rand, actions[s])
            if done < self.c.guided_episodes:  # guided exploration (paper): mostly full throttle
                actions[s] = np.where(guide < self.c.guided_prob, 5, actions[s])
        return actions

    def _sample(self, s: int, demo_only: bool):
        """Seed ``s``'s batch: its own transitions, then (with demonstrations) the expert's last."""
        c, rng = self.c, self.rngs[s]

        def draw(buffer: ReplayBuffer, n: int):
            return buffer.sample(n, rng, n_step=c.n_step, gamma=c.gamma)

        if not self.demos:
            return draw(self.buffers[s], c.batch_size)
        n_demo = c.batch_size if demo_only else int(round(c.batch_size * c.demo_batch_fraction))
        parts = [draw(self.demos[s], n_demo)]
        if n_demo < c.batch_size:
            parts.insert(0, draw(self.buffers[s], c.batch_size - n_demo))
        return tuple(np.concatenate(x) for x in zip(*parts))

    def update(self, demo_only: bool = False) -> np.ndarray:
        """One gradient step for every seed; returns the seeds' losses ``(S,)``."""
        c = self.c
        batch = [self._sample(s, demo_only) for s in range(self.S)]
        obs, act, rew, nxt, done, *discount = (torch.from_numpy(np.stack(x)).to(self.device) for x in zip(*batch))
        # n-step returns: each transition's own γ^m (m steps, fewer where its episode ended)
        gamma = discount[0] if discount else c.gamma
        y = td_target(rew, done, nxt, self.online, self.target, gamma, self.double)
        if c.advantage_learning:
            y = y - advantage_gap(obs, act, self.target, c.advantage_learning)
        q_all = self.online(obs)
        q = q_all.gather(-1, act.unsqueeze(-1)).squeeze(-1)
        fn = nn.functional.mse_loss if c.loss == "mse" else nn.functional.smooth_l1_loss
        losses = fn(q, y, reduction="none").mean(dim=-1)
        if self.demos:
            # DQfD's large-margin term on the expert's transitions (the batch's last n_demo)
            n_demo = c.batch_size if demo_only else int(round(c.batch_size * c.demo_batch_fraction))
            qe, ae = q_all[:, -n_demo:], act[:, -n_demo:]
            margins = torch.full_like(qe, c.demo_margin).scatter_(-1, ae.unsqueeze(-1), 0.0)
            gap = (qe + margins).max(dim=-1).values - qe.gather(-1, ae.unsqueeze(-1)).squeeze(-1)
            losses = losses + c.demo_weight * gap.mean(dim=-1)
        g = self.master.grad
        assert g is not None
        g.zero_()
        # the gradients are strided views of the master gradient, which autograd adds into in
        # place; its layout check would warn that such a layout "may impair performance"
        with torch.autograd.enforce_grad_layout_policy(False):
            losses.sum().backward()  # seed s's parameters get exactly the gradient of seed s's loss
        with torch.no_grad():
            # gradient-norm clipping (``nn.utils.clip_grad_norm_``), each seed on its own
            norm = torch.linalg.vector_norm(g, dim=1, keepdim=True)
            g.mul_(torch.clamp(c.grad_clip / (norm + 1e-6), max=1.0))
        self.opt.step()
        self.updates += 1
        if self.updates % c.target_sync == 0:
            self.target.load_state_dict(self.online.state_dict())
        return losses.detach().cpu().numpy()

    def state_dict(self) -> dict:
        """Networks, optimiser and update count (the replay memories and generators are the
        caller's to save, per seed)."""
        return {
            "online": self.online.state_dict(),
            "target": self.target.state_dict(),
            "opt": self.opt.state_dict(),
            "updates": self.updates,
        }

    def load_state_dict(self, d: dict) -> None:
        self.online.load_state_dict(d["online"])
        self.target.load_state_dict(d["target"])
        self.opt.load_state_dict(d["opt"])
        self.updates = int(d["updates"])


@dataclass
class SeedState:
    """Where one seed's training stands: the loop's own state, saved in checkpoints beside the
    networks, the replay memory and the generators."""

    obs: np.ndarray  # the observation of each environment slot
    below: np.ndarray  # seconds below d_min so far in each slot's running episode
    episodes: int = 0
    steps: int = 0  # environment steps (all slots)
    log: list[dict] = field(default_factory=list)  # one row per finished episode
    last_loss: float = float("nan")
    next_checkpoint: int = 0
    next_select: int = 0
    final_weights: dict | None = None  # the seed's weights when it finished its episodes


def train(
    learner: Learner,
    envs: list,
    *,
    episodes: int,
    states: list[SeedState] | None = None,
    on_episode=None,
    checkpoint=None,
    checkpoint_every: int = 0,
    select=None,
    select_every: int = 0,
    select_after: int = 0,
) -> list[SeedState]:
    """Run every seed until it has finished ``episodes`` episodes; returns the seeds' training
    states (logs included), ``envs[s]`` being seed s's environment.

    ``states`` (from a checkpoint) continues an interrupted run exactly. Per seed s:
    ``on_episode(s, row)`` after each finished episode, ``select(s, state)`` (policy selection
    on validation scenarios) at episode ``select_after`` and every ``select_every`` after it;
    ``checkpoint(states)`` whenever a seed passes a multiple of ``checkpoint_every``, after
    that step's selections. A seed that is done keeps its final weights in
    ``state.final_weights`` (the batch may go on updating it while others finish).
    """
    S = learner.S
    if len(envs) != S:
        raise ValueError(f"train: {S} seeds but {len(envs)} environments")
    if states is None:
        states = []
        for cs, env in zip(learner.configs, envs):
            obs, _ = env.reset(seed=cs.seed)
            states.append(
                SeedState(obs, np.zeros(env.num_envs), next_checkpoint=checkpoint_every, next_select=select_after)
            )
        with denormals_flushed():
            t = time.perf_counter()
            learner.pretrain()  # DQfD's pre-training on the expert's transitions (none without them)
            learner.seconds["pretrain"] += time.perf_counter() - t
    with denormals_flushed():
        return _train(learner, envs, episodes, states, on_episode, checkpoint, checkpoint_every, select, select_every)


def _train(learner, envs, episodes, states, on_episode, checkpoint, checkpoint_every, select, select_every):
    c, S, clock, spent = learner.c, learner.S, time.perf_counter, learner.seconds
    t0 = time.perf_counter()
    steps0 = [st.steps for st in states]
    live = [s for s in range(S) if states[s].episodes < episodes]
    for s in range(S):
        if s not in live and states[s].final_weights is None:
            states[s].final_weights = learner.online.seed_state(s)
    while live:
        t = clock()
        actions = learner.act(np.stack([st.obs for st in states]), [st.episodes for st in states])
        t, spent["act"] = clock(), spent["act"] + clock() - t
        steps, stepped = [], {}
        for s in live:
            st, env, buf = states[s], envs[s], learner.buffers[s]
            next_obs, reward, term, trunc, info = env.step(actions[s])
            done = term | trunc
            real_next = next_obs.copy()
            if done.any():
                real_next[done] = info["final_obs"]
            buf.add(st.obs, actions[s], reward, real_next, term.astype(np.float32), done)
            st.below += (info["gap"] < info["d_min"]) * env.sim.step_s
            st.steps += env.num_envs
            st.obs, stepped[s] = next_obs, (info, done)
            steps.append((len(buf), st.steps // env.num_envs))
        spent["simulate"] += clock() - t
        # seeds step in lockstep: the same buffer fill and step count, so they update together
        fill, vstep = steps[0]
        if fill >= c.learning_starts and vstep % c.train_every == 0:
            t = clock()
            for _ in range(c.gradient_steps):
                losses = learner.update()
            spent["update"] += clock() - t
            for s in live:
                states[s].last_loss = float(losses[s])
        save = False
        for s in list(live):
            st, env = states[s], envs[s]
            info, done = stepped[s]
            if done.any():
                _finish_episodes(learner, env, s, st, info, episodes, on_episode, t0, steps0[s])
            if select and select_every and st.episodes >= st.next_select:
                st.next_select += select_every
                t = clock()
                select(s, st)
                spent["select"] += clock() - t
            if checkpoint_every and st.episodes >= st.next_checkpoint:
                st.next_checkpoint += checkpoint_every
                save = True
            if st.episodes >= episodes:
                st.final_weights = learner.online.seed_state(s)
                live.remove(s)
        if checkpoint and save:
            t = clock()
            checkpoint(states)
            spent["checkpoint"] += clock() - t
    return states


def _finish_episodes(learner, env, s, st: SeedState, info, episodes, on_episode, t0, steps0) -> None:
    keep_up = env.cfg.sim.keep_up_fraction
    fin = info["final_info"]
    for j, i in enumerate(fin["index"]):
        if st.episodes >= episodes:
            break
        st.episodes += 1
        row = {
            "episode": st.episodes,
            "return": float(fin["episode_return"][j]),
            "length": int(fin["episode_length"][j]),
            "collision": bool(fin["collision"][j]),
            "time_below_dmin_s": round(float(st.below[i]), 3),
            "kept_up": bool(fin["ego_distance"][j] >= keep_up * fin["lead_distance"][j]),
            "epsilon": round(learner.epsilon(st.episodes - 1), 4),
            "loss": st.last_loss,
            "steps": st.steps,
            "steps_per_s": round((st.steps - steps0) / max(time.perf_counter() - t0, 1e-9), 1),
            "scenario_seed": int(fin["scenario_seed"][j]),
        }
        st.log.append(row)
        st.below[i] = 0.0
        if on_episode:
            on_episode(s, row)


def config_dict(c: DQNConfig) -> dict:
    return asdict(c)
