"""Seeds trained together (``dqn.Learner`` over S seeds, ``agents.stage.train_batch``): every
seed's result is exactly what it is trained alone, kernel by kernel and run by run, and the
stage publishes the same artefacts however the runs are batched."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch

from helpers import assert_clean_failure, drowsy
from pipelines.agents.dqn import DQNConfig, Learner, QNetwork, train
from pipelines.agents.networks import StackedLinear, StackedQNetwork
from pipelines.agents.stage import train_batch, train_one
from pipelines.cache import ArtifactStore
from pipelines.config import load_config
from pipelines.agent_runs import seed_batches
from pipelines.sim.env import VectorLongitudinalEnv

SMALL = {"num_envs": 4, "learning_starts": 200, "batch_size": 32, "buffer_size": 20000, "target_sync": 50,
         "guided_episodes": 4, "epsilon_decay_episodes": 8, "shared_layers": [32, 64, 32], "stream_layers": [32, 16]}


FIRST_LAYER = (5, 32)  # observations (5 columns) into the first shared layer


@pytest.mark.parametrize("shape", [(5, 32), (32, 16), (16, 6), (16, 1), (64, 1), (128, 256), (256, 128), (64, 6)])
@pytest.mark.parametrize("S", [2, 5])
@pytest.mark.parametrize("n", [1, 16, 33, 128])
def test_a_stacked_layer_computes_each_seed_as_a_stack_of_one(shape, S, n):
    """Forward and every gradient training computes, bit for bit (the value head's single output
    included, where BLAS rounds a lone matrix-vector product differently from a batch). The
    trunk's first layer takes the observations, which carry no gradient: its input gradient is
    never computed in training (on some CPUs, e.g. an AMD EPYC's, a batched (33, 32) x (32, 5)
    product rounds differently from a lone one), so it is checked absent, not equal."""
    torch.manual_seed(S * 1000 + n)
    layers = [torch.nn.Linear(*shape) for _ in range(S)]
    many, one = StackedLinear(layers), StackedLinear(layers[1:2])
    hidden = shape != FIRST_LAYER
    x = torch.randn(S, n, shape[0], requires_grad=hidden)
    x1 = x[1:2].detach().clone().requires_grad_(hidden)
    g = torch.randn(S, n, shape[1])
    y, y1 = many(x), one(x1)
    (y * g).sum().backward()
    (y1 * g[1:2]).sum().backward()
    assert torch.equal(y[1], y1[0])
    assert torch.equal(many.weight.grad[1], one.weight.grad[0])
    assert torch.equal(many.bias.grad[1], one.bias.grad[0])
    if hidden:
        assert torch.equal(x.grad[1], x1.grad[0])
    else:
        assert x.grad is None and x1.grad is None


@pytest.mark.parametrize("dueling", [True, False])
def test_the_stacked_network_is_its_seeds_networks(dueling):
    torch.manual_seed(0)
    nets = [QNetwork(5, 6, [32, 64, 32], [32, 16], dueling) for _ in range(3)]
    stacked = StackedQNetwork(nets)
    obs = torch.randn(3, 40, 5)
    q = stacked(obs)
    for s, net in enumerate(nets):
        assert torch.allclose(q[s], net(obs[s]), atol=1e-6)  # other kernels (linear vs bmm): to rounding
        own = stacked.network(s)
        for k, v in net.state_dict().items():
            assert torch.equal(own.state_dict()[k], v), k  # the exported weights are the seed's own


@pytest.mark.parametrize("dueling", [True, False])
@pytest.mark.parametrize("n", [1, 7, 500])
def test_the_policys_plain_q_function_is_forward_bit_for_bit(dueling, n):
    """The greedy policy's hot path (``QNetwork.q_function``) computes what ``forward`` does,
    and follows the parameters when they change in place (a loaded or trained network)."""
    torch.manual_seed(n)
    net = QNetwork(7, 6, [32, 64, 32], [32, 16], dueling)
    q = net.q_function()
    obs = torch.randn(n, 7)
    with torch.no_grad():
        assert torch.equal(q(obs), net(obs))
        for p in net.parameters():
            p.mul_(-1.5)
        assert torch.equal(q(obs), net(obs))


def envs_for(cfg, configs):
    return [VectorLongitudinalEnv(c.num_envs, cfg, seed=c.seed, blind=c.blind) for c in configs]


def test_a_seed_trained_in_a_batch_of_five_is_the_seed_trained_alone():
    """Five runs sharing a network shape (DD-DQN x 3, Dueling (no Double target), the blind
    ablation) train as one computation for 23 episodes (> 1600 updates each); each one's log
    (returns, losses, collisions, every episode) and final weights equal the run trained alone,
    bit for bit, and so do its greedy actions on a fixed state set."""
    cfg = load_config(None, {"agent": SMALL})
    runs = [("dd-dqn", 0), ("dd-dqn", 1), ("dueling", 2), ("dd-dqn-blind", 3), ("dd-dqn", 4)]
    configs = [DQNConfig.from_config(cfg, algo, seed) for algo, seed in runs]
    batch = Learner(configs)
    together = train(batch, envs_for(cfg, configs), episodes=23)
    n_obs = configs[0].n_obs
    states = torch.from_numpy(np.random.default_rng(0).uniform(0, 1, (1000, n_obs)).astype(np.float32))
    strip = lambda log: [{k: v for k, v in r.items() if k != "steps_per_s"} for r in log]
    for s in (0, 2, 3):  # first, the non-Double one, the blind one (each ~8 s alone)
        alone = Learner([configs[s]])
        (own,) = train(alone, envs_for(cfg, configs[s : s + 1]), episodes=23)
        assert alone.updates > 1600
        assert strip(together[s].log) == strip(own.log), runs[s]
        for k, v in own.final_weights.items():
            assert torch.equal(together[s].final_weights[k], v), (runs[s], k)
        a = QNetwork(n_obs, 6, [32, 64, 32], [32, 16], True)
        a.load_state_dict(together[s].final_weights)
        b = QNetwork(n_obs, 6, [32, 64, 32], [32, 16], True)
        b.load_state_dict(own.final_weights)
        with torch.no_grad():
            assert (a(states).argmax(1) == b(states).argmax(1)).float().mean() == 1.0


def test_an_update_moves_the_networks_through_the_optimisers_buffer_and_is_plain_adam():
    """The parameters and gradients are views of the (seeds x parameters) master buffers, so
    Adam's step on the buffer is the networks' step. Checked against torch's own Adam and
    clipping on one seed's network, from the same batch: equal to float rounding."""
    cfg = load_config(None, {"agent": dict(SMALL, grad_clip=0.05)})  # clipping active
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    learner = Learner([c, DQNConfig.from_config(cfg, "dd-dqn", 1)])
    rng = np.random.default_rng(0)
    for buf in learner.buffers:
        k = 500
        buf.add(rng.normal(size=(k, c.n_obs)).astype(np.float32), rng.integers(0, 6, k),
                rng.normal(size=k).astype(np.float32), rng.normal(size=(k, c.n_obs)).astype(np.float32),
                np.zeros(k, np.float32))
    net, target = learner.online.network(0).train(), learner.target.network(0)
    opt = torch.optim.Adam(net.parameters(), lr=c.lr)
    before = learner.online.seed_state(0)
    sampler = copy.deepcopy(learner.rngs[0])  # draws the batch seed 0's update will draw
    learner.update()
    obs, act, rew, nxt, done = (torch.from_numpy(x) for x in learner.buffers[0].sample(c.batch_size, sampler))
    with torch.no_grad():
        a_star = net(nxt).argmax(1, keepdim=True)
        y = rew + c.gamma * (1 - done) * target(nxt).gather(1, a_star).squeeze(1)
    assert c.loss == "huber"
    loss = torch.nn.functional.smooth_l1_loss(net(obs).gather(1, act.unsqueeze(1)).squeeze(1), y)
    loss.backward()
    assert torch.nn.utils.clip_grad_norm_(net.parameters(), c.grad_clip) > c.grad_clip
    grads = {name: prm.grad[0] for name, prm in learner.online.named_parameters()}  # clipped, seed 0's
    for name, prm in net.named_parameters():
        assert torch.allclose(grads[name], prm.grad, atol=1e-6, rtol=1e-4), name
        prm.grad = grads[name].clone()  # Adam's first step moves by ~lr * sign(g): fed the same g
    opt.step()
    after = learner.online.seed_state(0)
    for k, v in net.state_dict().items():
        assert not torch.equal(after[k], before[k]), k  # the step reached the network
        assert torch.allclose(after[k], v, atol=1e-7, rtol=1e-6), k
    for prm in learner.online.parameters():  # views of the master buffers, not copies of them
        assert prm.untyped_storage().data_ptr() == learner.master.untyped_storage().data_ptr()
        assert prm.grad.untyped_storage().data_ptr() == learner.master.grad.untyped_storage().data_ptr()


def test_seeds_that_cannot_share_a_network_are_refused_in_one_learner():
    cfg = load_config(None, {"agent": SMALL})
    with pytest.raises(ValueError, match="share every setting but seed"):
        Learner([DQNConfig.from_config(cfg, "dd-dqn", 0), DQNConfig.from_config(cfg, "dqn", 1)])


def test_runs_are_batched_by_network_shape_and_spread_over_the_workers():
    cfg = load_config(None, {"agent": SMALL})
    runs = [(cfg, a, s) for a in ("dqn", "double", "dueling", "dd-dqn", "dd-dqn-blind") for s in range(3)]
    batches = seed_batches(runs, workers=2)
    assert sorted(len(b) for b in batches) == [1, 6, 8]  # 9 dueling-shaped at most 8 (ceil(15 / 2)), 6 plain
    for b in batches:
        assert len({DQNConfig.from_config(c, a, s).dueling for c, a, s in b}) == 1
    assert sorted(r[1:] for b in batches for r in b) == sorted(r[1:] for r in runs)
    assert [len(b) for b in seed_batches(runs, workers=1, cap=4)] == [4, 4, 4, 2, 1]
    other = load_config(None, {"agent": dict(SMALL, lr=0.01)})
    assert len(seed_batches([(cfg, "dd-dqn", 0), (other, "dd-dqn", 1)], workers=1)) == 2


def test_the_batch_stage_publishes_the_artefacts_each_run_makes_alone(tmp_path):
    # a few demonstrations (the default's 500 expert episodes and 2000 pre-training updates, three
    # times over, were most of this test's five minutes): the path is the same, only shorter
    # two workers: DD-DQN and Dueling share a network shape, so each is a batch of its own, one per worker
    cfg = load_config(None, {"agent": dict(SMALL, episodes=8, select_after=4, select_every=2, select_scenarios=2,
                                           checkpoint_every=4, n_jobs=2,
                                           demonstrations={"episodes": 6, "pretrain_updates": 40})})
    together = train_batch([(cfg, "dd-dqn", 0), (cfg, "dueling", 1)], ArtifactStore(tmp_path / "a"))
    alone = [train_one(cfg, ArtifactStore(tmp_path / "b"), "dd-dqn", 0),
             train_one(cfg, ArtifactStore(tmp_path / "b"), "dueling", 1)]
    for t, a in zip(together, alone):
        assert t.key == a.key  # the batch is not part of a run's identity ...
        for name in ("policy.pt", "policy.json", "log.csv", "selection.csv"):
            assert t.file(name).read_bytes() == a.file(name).read_bytes(), name  # ... nor of its result
    again = train_batch([(cfg, "dd-dqn", 0), (cfg, "dueling", 1)], ArtifactStore(tmp_path / "a"))
    assert all(art.cached for art in again)


def test_seeds_whose_replay_memory_cannot_fit_fail_before_any_work(tmp_path):
    cfg = tmp_path / "big.yaml"
    cfg.write_text("agent:\n  buffer_size: 100000000000\n  episodes: 100000000\n")
    res = drowsy("--artifacts", tmp_path / "art", "--config", cfg, "train-agent", "--algo", "dd-dqn",
                 "--seeds", "0,1,2", "--drowsiness", "scripted")
    assert_clean_failure(res, "--seeds", "GiB of replay memory", "available")
    assert not (tmp_path / "art" / "agent").exists()
