"""The DQN loop against hand-built cases: what it stores, what it bootstraps on, when the
target network syncs, the exploration schedule, and the keep-up fraction it logs."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from pipelines.agents.dqn import DQNConfig, Learner, td_target, train
from pipelines.config import load_config


class TwoStepEnv:
    """Two slots, episodes of two steps. Slot 0 *terminates* (a collision) at its second step,
    slot 1 is *truncated* (time limit) there. Observations encode (slot, step); the reset
    observation differs from the final one, so the buffer shows which one was stored."""

    num_envs = 2

    def __init__(self, keep_up: float):
        self.cfg = load_config(None, {"sim": {"keep_up_fraction": keep_up}})
        self.sim = SimpleNamespace(step_s=0.05)
        self.t = 0

    def obs(self, step: int) -> np.ndarray:
        return np.array([[0, step, 0, 0, 0], [1, step, 0, 0, 0]], dtype=np.float32)

    def reset(self, seed=None):
        self.t = 0
        return self.obs(0), {}

    def step(self, actions):
        self.t += 1
        reward = np.array([1.0, 2.0])
        info = {"gap": np.array([10.0, 10.0]), "d_min": np.array([5.0, 5.0])}
        if self.t % 2 == 0:  # both episodes end; autoreset returns the next episode's first obs
            term, trunc = np.array([True, False]), np.array([False, True])
            info["final_obs"] = self.obs(9)  # the true last observation of each slot
            info["final_info"] = {
                "index": np.array([0, 1]),
                "episode_return": np.array([2.0, 4.0]),
                "episode_length": np.array([2, 2]),
                "collision": np.array([True, False]),
                "ego_distance": np.array([60.0, 60.0]),
                "lead_distance": np.array([100.0, 100.0]),
                "scenario_seed": np.array([7, 8]),
            }
            return self.obs(0), reward, term, trunc, info
        return self.obs(self.t), reward, np.zeros(2, bool), np.zeros(2, bool), info


def small_config(**over) -> DQNConfig:
    c = DQNConfig.from_config(load_config(None), "dqn", 0)
    # the hand-built env observes the paper's five columns, and no expert drives it
    base = {"learning_starts": 10**6, "buffer_size": 64, "batch_size": 4, "shared_layers": [8], "stream_layers": [8],
            "n_obs": 5, "demo_episodes": 0}
    return dataclasses.replace(c, **{**base, **over})


def test_termination_stores_done_truncation_bootstraps_and_both_store_the_final_observation():
    learner = Learner([small_config()])
    (state,) = train(learner, [TwoStepEnv(keep_up=0.5)], episodes=2)
    b = learner.buffers[0]
    assert len(b) == 4 and state.episodes == 2
    last = {int(b.obs[i, 0]): i for i in range(4) if b.obs[i, 1] == 1}  # the transitions out of step 1
    term_i, trunc_i = last[0], last[1]
    assert b.done[term_i] == 1.0 and b.done[trunc_i] == 0.0  # truncation is not a terminal state
    for i in (term_i, trunc_i):  # the stored s' is the episode's last obs, not the autoreset one
        assert b.next_obs[i, 1] == 9
    first = [i for i in range(4) if b.obs[i, 1] == 0]
    assert all(b.done[i] == 0 and b.next_obs[i, 1] == 1 for i in first)


def test_td_target_bootstraps_exactly_when_not_terminal():
    torch.manual_seed(0)
    net = torch.nn.Linear(5, 3)
    s2 = torch.randn(4, 5)
    r = torch.tensor([1.0, -2.0, 0.5, 3.0])
    done = torch.tensor([0.0, 1.0, 0.0, 1.0])
    y = td_target(r, done, s2, net, net, 0.9, double=False)
    with torch.no_grad():
        best = net(s2).max(dim=1).values
    assert torch.allclose(y, r + 0.9 * (1 - done) * best)
    assert y[1] == r[1] and y[3] == r[3]  # terminal: the reward alone
    # double: the online net picks a', the target net values it
    online, target = torch.nn.Linear(5, 3), net
    yd = td_target(r, done, s2, online, target, 0.9, double=True)
    with torch.no_grad():
        a = online(s2).argmax(dim=1)
        val = target(s2)[torch.arange(4), a]
    assert torch.allclose(yd, r + 0.9 * (1 - done) * val)


@pytest.mark.parametrize("sync", [1, 3, 5])
def test_target_network_syncs_every_target_sync_updates(sync):
    agent = Learner([small_config(target_sync=sync, learning_starts=0)])
    rng = np.random.default_rng(0)
    agent.buffers[0].add(rng.standard_normal((16, 5)).astype(np.float32), rng.integers(0, 6, 16),
                     rng.standard_normal(16).astype(np.float32), rng.standard_normal((16, 5)).astype(np.float32),
                     np.zeros(16, np.float32))
    for k in range(1, 2 * sync + 2):
        agent.update()
        same = all(torch.equal(a, b) for a, b in zip(agent.online.state_dict().values(),
                                                     agent.target.state_dict().values()))
        assert same == (k % sync == 0), (k, sync)


def test_epsilon_holds_through_guided_episodes_then_decays_linearly():
    c = small_config(guided_episodes=10, epsilon_decay_episodes=20, epsilon_start=1.0, epsilon_end=0.05)
    agent = Learner([c])
    assert agent.epsilon(0) == agent.epsilon(10) == 1.0
    assert agent.epsilon(20) == pytest.approx(1.0 + 0.5 * (0.05 - 1.0))
    assert agent.epsilon(30) == agent.epsilon(500) == pytest.approx(0.05)


@pytest.mark.parametrize("keep_up, kept", [(0.5, True), (0.7, False)])
def test_the_logged_keep_up_reads_sim_keep_up_fraction(keep_up, kept):
    """ego 60 m vs lead 100 m: kept up at 0.5, not at 0.7 (the fraction comes from the config)."""
    (state,) = train(Learner([small_config()]), [TwoStepEnv(keep_up=keep_up)], episodes=2)
    assert [row["kept_up"] for row in state.log] == [kept, kept]
    assert [row["collision"] for row in state.log] == [True, False]
