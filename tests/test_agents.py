import dataclasses
import json

import numpy as np
import pytest
import torch

from pipelines.agents.dqn import ALGOS, DQNConfig, Learner, QNetwork, ReplayBuffer, td_target, train
from pipelines.agents.policy import GreedyPolicy, load_policy
from pipelines.agents.settings import training_config
from pipelines.agents.stage import Selection, restore, snapshot, train_one, validate
from pipelines.cache import ArtifactStore
from pipelines.config import load_config
from pipelines.errors import ConfigError, DrowsyError
from pipelines.sim.env import VectorLongitudinalEnv


class Table(torch.nn.Module):
    """A 'network' that returns fixed Q-values per row."""

    def __init__(self, q):
        super().__init__()
        self.q = torch.tensor(q, dtype=torch.float32)

    def forward(self, obs):
        return self.q


def test_double_and_plain_targets_on_a_hand_built_batch():
    online = Table([[1.0, 5.0, 2.0], [0.0, 0.0, 9.0]])
    target = Table([[4.0, 3.0, 8.0], [1.0, 2.0, 7.0]])
    r, done = torch.tensor([1.0, 2.0]), torch.tensor([0.0, 1.0])
    nxt = torch.zeros(2, 5)
    # DQN: r + γ max_a Q_target(s', a) = 1 + 0.9 * 8 ; terminal: 2
    assert td_target(r, done, nxt, online, target, 0.9, double=False).tolist() == pytest.approx([8.2, 2.0])
    # Double: argmax of the online net picks action 1 -> Q_target = 3 -> 1 + 0.9 * 3
    assert td_target(r, done, nxt, online, target, 0.9, double=True).tolist() == pytest.approx([3.7, 2.0])


def test_dueling_aggregation_subtracts_the_mean_advantage():
    net = QNetwork(5, 6, [16, 32, 16], [16, 8], dueling=True)
    obs = torch.randn(7, 5)
    z = net.trunk(obs)
    v, a = net.value(z), net.advantage(z)
    q = net(obs)
    assert torch.allclose(q, v + a - a.mean(dim=1, keepdim=True), atol=1e-6)
    assert torch.allclose(q.mean(dim=1, keepdim=True), v, atol=1e-5)  # mean Q equals V
    plain = QNetwork(5, 6, [128, 256, 128], [128, 64], dueling=False)
    assert [m.out_features for m in plain.trunk if isinstance(m, torch.nn.Linear)] == [128, 256, 128]
    assert not hasattr(plain, "value")


def test_guided_exploration_picks_full_throttle_about_80_percent():
    c = DQNConfig(guided_episodes=50, guided_prob=0.8, epsilon_start=1.0, buffer_size=10, batch_size=2)
    agent = Learner([c])
    obs = np.random.default_rng(0).normal(size=(1, 20000, 5)).astype(np.float32)
    guided = (agent.act(obs, episodes_done=[10]) == 5).mean()
    assert guided == pytest.approx(0.8 + 0.2 / 6, abs=0.015)  # 0.8 guided + uniform random otherwise
    after = (agent.act(obs, episodes_done=[400]) == 5).mean()
    assert after < 0.7  # standard epsilon-greedy afterwards


def test_replay_memory_is_fifo():
    buf = ReplayBuffer(5, 2)
    for k in range(7):
        buf.add(np.full((1, 2), k), np.array([k]), np.array([k]), np.full((1, 2), k), np.array([0.0]))
    assert len(buf) == 5 and sorted(buf.action.tolist()) == [2, 3, 4, 5, 6]  # 0 and 1 evicted first


def small_cfg(**agent):
    a = {"num_envs": 4, "learning_starts": 200, "batch_size": 32, "buffer_size": 20000, "target_sync": 50,
         "guided_episodes": 4, "epsilon_decay_episodes": 8, "shared_layers": [32, 64, 32], "stream_layers": [32, 16],
         "demonstrations": {"episodes": 4, "pretrain_updates": 20}}  # the recipe's path, at a test's size
    a.update(agent)
    return load_config(None, {"agent": a})


class Stop(Exception):
    pass


def test_torch_threads_restores_the_callers_count():
    from pipelines.agents.stage import torch_threads

    before = torch.get_num_threads()
    with torch_threads(1):
        assert torch.get_num_threads() == 1
    assert torch.get_num_threads() == before


def test_every_per_slot_array_of_the_simulator_is_checkpointed():
    """A state array the checkpoint forgets makes a resumed run drift (the jerk term's previous
    acceleration once did): every array with one row per slot that a step changes is saved."""
    from pipelines.agents.stage import SIM_ARRAYS
    from pipelines.sim.core import BatchedSimulator

    cfg = load_config(None, {"sim": {"observation": {"reaction_cue_s": 2.0}}})
    env = VectorLongitudinalEnv(3, cfg, seed=1)
    env.reset(seed=1)
    changed: set = set()
    before = {k: np.array(v, copy=True) for k, v in vars(env.sim).items() if isinstance(v, np.ndarray)}
    for a in np.random.default_rng(0).integers(0, 6, 40):  # past the 0.5 s delay's queue
        env.step(np.full(3, a))
        changed |= {
            k for k, v in vars(env.sim).items()
            if isinstance(v, np.ndarray) and v.shape[:1] == (3,) and not np.array_equal(v, before[k], equal_nan=True)
        }
    assert isinstance(env.sim, BatchedSimulator) and {"prev_acc", "since_danger", "lag_age"} <= set(SIM_ARRAYS)
    assert changed - set(SIM_ARRAYS) == set()


def test_resume_equals_uninterrupted(tmp_path):
    """A batch of two seeds killed at a checkpoint and resumed into fresh objects (built with
    other seeds) ends where the uninterrupted batch ends: logs, selections and weights."""
    cfg = small_cfg()
    cs = [DQNConfig.from_config(cfg, "dd-dqn", 3), DQNConfig.from_config(cfg, "dueling", 4)]
    envs = lambda seeds: [VectorLongitudinalEnv(c.num_envs, cfg, seed=sd) for c, sd in zip(cs, seeds)]

    def selector(learner, bests):  # what train_batch's selection keeps: when it ran and on which weights
        def select(s, state):
            w = float(sum(v.double().sum() for v in learner.online.seed_state(s).values()))
            bests[s].trace.append({"episode": state.episodes, "weights_sum": w})
        return select

    fresh_best = lambda: [Selection() for _ in cs]
    torch.manual_seed(0)
    a1, best1 = Learner(cs), fresh_best()
    full = train(a1, envs([3, 4]), episodes=10, select=selector(a1, best1), select_every=2, select_after=4)
    saved = {}

    def checkpoint(states):
        torch.save(snapshot(learner, env, states, ["d", "d"], [{}, {}], best), tmp_path / "ck.pt")
        saved["episodes"] = [st.episodes for st in states]
        raise Stop

    learner, env, best = Learner(cs), envs([3, 4]), fresh_best()
    with pytest.raises(Stop):
        train(learner, env, episodes=10, checkpoint=checkpoint, checkpoint_every=5, select=selector(learner, best),
              select_every=2, select_after=4)
    other = [dataclasses.replace(c, seed=c.seed + 90) for c in cs]  # fresh objects, other seeds
    learner, env, best = Learner(other), envs([99, 98]), fresh_best()
    states = restore(learner, env, torch.load(tmp_path / "ck.pt", weights_only=True), best)
    assert [st.episodes for st in states] == saved["episodes"] and max(saved["episodes"]) >= 5
    resumed = train(learner, env, episodes=10, states=states, select=selector(learner, best), select_every=2,
                    select_after=4)
    strip = lambda log: [{k: v for k, v in r.items() if k != "steps_per_s"} for r in log]
    for s in range(2):
        assert strip(resumed[s].log) == strip(full[s].log)
        assert best[s].trace == best1[s].trace and best1[s].trace[0]["episode"] >= 4
        for k, v in full[s].final_weights.items():
            assert torch.equal(v, resumed[s].final_weights[k])


def test_exported_policy_is_the_validation_best_snapshot(tmp_path):
    from pipelines.agents.stage import validation_score
    from pipelines.rollout import evaluation_seeds, validation_seeds

    cfg = small_cfg(episodes=16, select_after=8, select_every=2, select_scenarios=6, learning_starts=300)
    art = train_one(cfg, ArtifactStore(tmp_path), "dd-dqn", 0)
    import pandas as pd

    sel = pd.read_csv(art.file("selection.csv"))  # at the first step with >= 8, >= 10, ... finished episodes
    assert sel.episode.iloc[0] >= 8 and sel.episode.is_monotonic_increasing and len(sel) >= 3
    net, meta = load_policy(art)
    # selection plays the validation scenarios of the config the agent trains in
    trained_in = training_config(cfg)
    again = validation_score(trained_in, GreedyPolicy(net), validation_seeds(cfg, 6))
    order = (["val_worst_family"] if cfg["agent"]["select_by"] == "worst_family" else []) + ["val_success", "val_return"]
    best = sel.sort_values(order, ascending=False).iloc[0]
    assert meta["selected_episode"] == art.summary["selected_episode"] == int(best.episode)
    assert again == pytest.approx((best.val_success, best.val_return))
    assert not set(validation_seeds(cfg, 6)) & set(evaluation_seeds(cfg, 1000))


def test_final_round_keeps_the_screenings_best_and_exports_the_best_on_fresh_scenarios():
    """Selection with a final round, by hand: the k best screening scores are kept (ties: the
    earlier), the final round decides, and a checkpoint round trip keeps all of it."""
    sel = Selection(keep=2)
    weights = lambda e: (lambda: {"w": torch.tensor([float(e)])})
    for episode, score in [(10, [0.5]), (20, [0.9]), (30, [0.7]), (40, [0.9]), (50, [0.6])]:
        sel.offer(episode, {"val_success": score[0]}, score, weights(episode))
    assert [c["episode"] for c in sel.candidates] == [20, 40] and sel.episode == 20  # 40 ties 20: later
    meta, w = sel.state()
    again = Selection(keep=2)
    again.load(json.loads(json.dumps(meta)), w)
    final = {20: 0.93, 40: 0.97}  # the later snapshot is better on more scenarios
    for one in (sel, again):
        one.decide(lambda wt: {"val_success": final[int(wt["w"].item())]}, lambda r: [r["val_success"]])
        assert one.episode == 40 and float(one.weights["w"]) == 40.0 and [r["episode"] for r in one.final] == [20, 40]
    sel.decide(lambda wt: pytest.fail("decided twice"), lambda r: [0])  # done once (a resumed run)
    off = Selection()  # keep 0: today's selection, nothing kept beyond the best
    off.offer(1, {}, [0.1], weights(1))
    off.decide(lambda wt: pytest.fail("no final round"), lambda r: [0])
    assert off.candidates == [] and off.episode == 1


def test_exported_policy_is_the_final_rounds_best(tmp_path):
    from pipelines.agents.stage import final_seeds, validation_score
    from pipelines.rollout import validation_seeds

    cfg = small_cfg(episodes=16, select_after=8, select_every=2, select_scenarios=6, learning_starts=300,
                    select_final=2, select_final_scenarios=8)
    assert not set(final_seeds(cfg)) & set(validation_seeds(cfg, 6)) and len(final_seeds(cfg)) == 8
    art = train_one(cfg, ArtifactStore(tmp_path), "dd-dqn", 0)
    import pandas as pd

    final = pd.read_csv(art.file("selection_final.csv"))
    screen = pd.read_csv(art.file("selection.csv"))
    order = ["val_worst_family", "val_success", "val_return"]
    assert len(final) == 2 and set(final.episode) <= set(screen.episode)
    top = screen.sort_values(order, ascending=False, kind="stable").episode.iloc[:2]
    assert set(final.episode) == set(top)
    best = final.sort_values(order, ascending=False, kind="stable").iloc[0]
    net, meta = load_policy(art)
    assert meta["selected_episode"] == int(best.episode)
    again = validation_score(training_config(cfg), GreedyPolicy(net), final_seeds(cfg))
    assert again == pytest.approx((best.val_success, best.val_return))


@pytest.mark.slow
def test_quick_dd_dqn_learns(tmp_path):
    # the learner on the default reward less its comfort term and IDM's dynamic gap: an exploring
    # agent's jerk charges (hundreds per episode) drown a 96-episode curve, and the guided phase's
    # full-throttle approaches are charged unsafe_distance under the dynamic gap (a level shift of
    # the early returns, not a slower learner); the recipe with both: README 14.-15., 22.
    # γ 0.97, not the default 0.99: a 5 s horizon's values form over more than 96 episodes (at 0.99
    # these seeds gained -54 / 41 / 258, at 0.97 they pass; with lr 0 they lose 47 / 207 / 64).
    # This curve tests the learner; the default's γ was chosen on 1000-episode runs (README 23.)
    cfg = load_config(None, {"agent": {"num_envs": 16, "learning_starts": 2000, "guided_episodes": 20,
                                       "epsilon_decay_episodes": 40, "gamma": 0.97},
                             "sim": {"reward": {"jerk": 0.0, "approach_decel_mps2": 0.0}}})
    # three seeds trained as one batch (each exactly as alone, tests/test_seed_batch.py): one seed's
    # 96-episode curve is an anecdote (seed 0 gained 104 with the 100 m radar and lost 33 with the
    # 200 m one, seeds 1 and 2 gained 244-772 with either), the mean over seeds is the learner's
    seeds = (0, 1, 2)
    configs = [DQNConfig.from_config(cfg, "dd-dqn", s) for s in seeds]
    states = train(Learner(configs), [VectorLongitudinalEnv(c.num_envs, cfg, seed=c.seed) for c in configs], episodes=96)
    gains = [np.mean([r["return"] for r in st.log[-16:]]) - np.mean([r["return"] for r in st.log[:16]]) for st in states]
    assert np.mean(gains) > 150 and sum(g > 100 for g in gains) >= 2, gains


def test_train_one_exports_a_loadable_policy_and_refuses_changed_resume(tmp_path):
    cfg = small_cfg(episodes=6, checkpoint_every=3)
    store = ArtifactStore(tmp_path)
    art = train_one(cfg, store, "dueling", 0)
    net, meta = load_policy(art)
    assert meta["dueling"] and not meta["double"]
    assert net(torch.zeros(1, meta["n_obs"])).shape == (1, 6)
    ck = next((tmp_path / "agent" / ".checkpoints").glob("*/checkpoint.pt"))
    other = small_cfg(episodes=6, checkpoint_every=3, lr=0.01)
    # same key path is derived from params, so a changed config finds no checkpoint of its own;
    # point it at this one to check the refusal
    from pipelines.agents.stage import train_params

    from pipelines.agents.stage import batch_key

    key = store.key("agent", train_params(other, "dueling", 0, "scripted"), {})
    ck_new = tmp_path / "agent" / ".checkpoints" / batch_key([key]) / "checkpoint.pt"
    ck_new.parent.mkdir(parents=True)
    ck_new.write_bytes(ck.read_bytes())
    with pytest.raises(DrowsyError, match=r"another configuration \(differs in args.dqn.lr"):
        train_one(other, store, "dueling", 0, resume=True)


def test_bad_algorithm_and_incompatible_policy(tmp_path):
    with pytest.raises(ConfigError, match="--algo"):
        validate(load_config(None), ["ddqn-plus"])
    (tmp_path / "policy.json").write_text(json.dumps({"n_obs": 7, "n_actions": 6, "shared_layers": [8],
                                                       "stream_layers": [8], "dueling": True}))
    torch.save({}, tmp_path / "policy.pt")
    with pytest.raises(DrowsyError, match="observations of size 7"):
        load_policy(tmp_path)
    assert set(ALGOS) == {"dqn", "double", "dueling", "dd-dqn", "dd-dqn-blind"}


def test_training_leaves_the_process_random_state_and_threads_alone():
    """No process-wide side effects: a detector fit and an agent's construction seed torch only
    inside ``fork_rng``, touch no numpy global state and restore the thread count; and the same
    seed still gives the same weights."""
    from pipelines.detect.cv import fit_fold

    torch.manual_seed(12345)
    np.random.seed(54321)
    torch_state, np_state, threads = torch.get_rng_state(), np.random.get_state()[1].copy(), torch.get_num_threads()
    rng = np.random.default_rng(0)
    X, y = rng.standard_normal((24, 6, 3)).astype(np.float32), np.arange(24) % 2
    hp = {"units": 4, "layers": 1, "dropout": 0.3, "l2": 0.0, "lr": 1e-2, "batch_size": 8}
    settings = {"max_epochs": 2, "patience": 2, "device": "cpu", "threshold": 0.5}
    idx = np.arange(24)
    a = fit_fold(X, y, "lstm", hp, idx[:12], idx[12:18], idx[18:], idx[18:], settings, seed=3)
    b = fit_fold(X, y, "lstm", hp, idx[:12], idx[12:18], idx[18:], idx[18:], settings, seed=3)
    agent1 = Learner([DQNConfig.from_config(small_cfg(), "dd-dqn", 7)])
    agent2 = Learner([DQNConfig.from_config(small_cfg(), "dd-dqn", 7)])
    assert torch.equal(torch.get_rng_state(), torch_state)
    assert np.array_equal(np.random.get_state()[1], np_state)
    assert torch.get_num_threads() == threads
    assert np.array_equal(a["holdout_prob"], b["holdout_prob"])
    for (k, v), w in zip(agent1.online.state_dict().items(), agent2.online.state_dict().values()):
        assert torch.equal(v, w), k


def test_the_plotting_backend_is_chosen_in_one_place():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    users = [p.relative_to(root).as_posix() for p in (root / "pipelines").rglob("*.py")
             if "matplotlib.use(" in p.read_text()]
    assert users == ["pipelines/plotting.py"]


def test_the_manifest_says_where_training_time_went_and_the_artefact_does_not(tmp_path):
    """Wall-clock parts (benchmarks/profile_agent.py) are recorded in the manifest only: the
    artefact's files stay the same however fast the machine (a second store gets the same bytes)."""
    from pipelines.agents.dqn import PROFILE_PARTS

    cfg = small_cfg(episodes=8, select_after=4, select_every=2, select_scenarios=4, learning_starts=300)
    art = train_one(cfg, ArtifactStore(tmp_path / "a"), "dd-dqn", 0)
    prof = art.manifest["profile"]
    assert set(PROFILE_PARTS) | {"other", "wall", "runs"} == set(prof) and prof["runs"] == 1
    assert prof["select"] > 0 and prof["update"] > 0 and prof["simulate"] > 0
    assert sum(prof[k] for k in PROFILE_PARTS) <= prof["wall"] + 0.05 and prof["other"] >= -0.05
    assert "_profile" not in art.summary and "profile" not in art.summary
    again = train_one(cfg, ArtifactStore(tmp_path / "b"), "dd-dqn", 0)
    assert {n: m["sha256"] for n, m in again.manifest["files"].items()} == {
        n: m["sha256"] for n, m in art.manifest["files"].items()
    }


def test_training_scenario_is_what_the_agent_trains_and_selects_in_and_nothing_else(tmp_path):
    """agent.training_scenario's ranges reach training, demonstrations and selection exactly as if
    sim.scenario held them, while the config the evaluation reads keeps its own ranges."""
    from pipelines.agents.settings import training_config
    from pipelines.agents.stage import train_params

    mix = {"kinds": ["low_friction_stop"], "weights": [1.0]}
    snow = {"low_friction_stop": {"mu": [0.22], "speed_mps": [[9.0, 11.0]]}}
    a = {"episodes": 4, "select_every": 2, "select_after": 2, "select_scenarios": 2, "training_scenario": {}}
    plain = load_config(None, {"sim": {"scenario": mix}, "agent": small_cfg(**a).agent.to_dict()})
    moved = load_config(None, {"sim": {"scenario": {**mix, **snow}}, "agent": plain.agent.to_dict()})
    switched = load_config(
        None, {"sim": {"scenario": mix}, "agent": {**plain.agent.to_dict(), "training_scenario": snow}}
    )
    assert switched.sim.scenario.low_friction_stop.mu == [0.6, 0.3]  # the evaluation's ranges stay
    assert training_config(switched).sim.scenario.low_friction_stop.mu == [0.22]
    assert training_config(plain) is plain
    store = ArtifactStore(tmp_path)
    logs = {}
    for name, cfg in {"plain": plain, "moved": moved, "switched": switched}.items():
        art = train_one(cfg, store, "dqn", 0)
        logs[name] = ((art.path / "log.csv").read_text(), (art.path / "selection.csv").read_text())
    assert logs["switched"] == logs["moved"]
    assert logs["switched"][0] != logs["plain"][0]
    keys = {store.key("agent", train_params(c, "dqn", 0, "scripted"), {}) for c in (plain, moved, switched)}
    assert len(keys) == 3  # the switch is in the key (and not confused with the moved ranges)


@pytest.mark.parametrize(
    "override, named",
    [
        ({"cut_in": {"gap_fraction": [0.2, 1.2]}}, "agent.training_scenario.cut_in.gap_fraction"),
        ({"cut_in": {"speed": [20.0, 30.0]}}, "agent.training_scenario.cut_in.speed"),
        ({"kinds": ["cut_in"]}, "agent.training_scenario' must be ranges of sim.scenario"),
        ({"cut_in": {"slower_mps": [9.0, 30.0]}}, "agent.training_scenario.cut_in.slower_mps"),
    ],
)
def test_bad_training_scenario_is_refused_naming_its_key(override, named):
    with pytest.raises(ConfigError, match=named.replace(".", r"\.")):
        validate(load_config(None, {"agent": {"training_scenario": override}}), [])
