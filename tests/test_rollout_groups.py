"""Rollout groups played in one simulator give each group exactly what it gets alone.

``run_groups`` packs several ``run_episodes`` calls into one batched simulator (the evaluation's
policies x seeds x conditions): each group keeps its own radar stream, the rule-based policies
act on their own rows bound to their own scenarios, and greedy Q-networks of one shape act
through one stacked forward. Every row and trace must be bit for bit the one of the group alone.
"""

import numpy as np
import pytest
import torch
from conftest import ROOT

from pipelines.agents.networks import QNetwork
from pipelines.agents.policy import GreedyPolicy
from pipelines.config import load_config
from pipelines.evaluate.runs import pack, rollouts
from pipelines.rollout import Group, run_episodes, run_groups
from pipelines.sim.controllers import make_baseline
from pipelines.sim.core import N_ACTIONS, GroupedGenerator, history_of, observation_names
from pipelines.sim.scenarios import suite_kinds

CFG = load_config(ROOT / "configs" / "quick.yaml", {"sim": {"episode_s": 12.0}})
N_OBS = len(observation_names(history_of(CFG)))


def net(seed: int, dueling: bool, shared=(32, 32)) -> QNetwork:
    torch.manual_seed(seed)
    return QNetwork(N_OBS, N_ACTIONS, list(shared), [16], dueling).eval()


@pytest.fixture(scope="module")
def setting():
    cfg = CFG
    a, b = net(1, True), net(2, True)
    idm = make_baseline("idm-aware", cfg)  # one controller in several groups, as the evaluation does
    stress = suite_kinds(cfg, "stress")
    groups = [
        Group(GreedyPolicy(a), list(range(100, 106)), "drowsy", stress, keep_traces=2),
        Group(GreedyPolicy(a), list(range(100, 106)), "alert", stress),
        Group(GreedyPolicy(b), list(range(100, 106)), "drowsy", stress),
        Group(GreedyPolicy(b, blind=True), list(range(100, 106)), "drowsy", stress),
        Group(idm, list(range(100, 106)), "drowsy", stress),
        Group(idm, list(range(200, 204)), "alert", None),  # the paper's mix, another size
        Group(GreedyPolicy(net(3, False)), list(range(200, 204)), "drowsy", None),  # another shape
        Group(GreedyPolicy(net(4, True, (24,))), list(range(100, 106)), "alert", stress),
    ]
    alone = [run_episodes(cfg, g.policy, g.seeds, g.condition, None, g.kinds, g.keep_traces) for g in groups]
    return cfg, groups, alone


def same(x, y) -> bool:
    rows_x, traces_x = x
    rows_y, traces_y = y
    return rows_x == rows_y and traces_x.keys() == traces_y.keys() and all(
        np.array_equal(traces_x[k], traces_y[k], equal_nan=True) for k in traces_x
    )


def test_groups_played_together_are_each_played_as_alone(setting):
    cfg, groups, alone = setting
    together = run_groups(cfg, groups, None)
    assert len(together) == len(groups)
    for i, (x, y) in enumerate(zip(together, alone)):
        assert same(x, y), f"group {i} differs from its run alone"
    # the groups are not one another's copies: the check above could fail
    returns = [tuple(r["return"] for r in alone[i][0]) for i in (0, 1, 2, 4)]
    assert len(set(returns)) == 4
    assert together[0][1]["gap"].shape[1] == 2 and not together[1][1]


def test_the_runner_gives_the_same_results_however_it_packs(setting):
    cfg, groups, alone = setting
    for slots, n_jobs in ((1, 1), (10, 1), (10_000, 1), (13, 2)):
        c = load_config(ROOT / "configs" / "quick.yaml",
                        {"sim": {"episode_s": 12.0}, "evaluate": {"rollout_slots": slots, "n_jobs": n_jobs}})
        got = list(rollouts(c, None, [(g, None) for g in groups]))
        assert all(same(x, y) for x, y in zip(got, alone)) and len(got) == len(alone), (slots, n_jobs)


def test_packs_hold_one_simulator_setting_within_the_slot_budget(setting):
    _, groups, _ = setting
    mixed = [(g, None) for g in groups[:3]] + [(g, {"road": {"mu": 0.3}}) for g in groups[3:]]
    packs = pack(mixed, 12, 1)
    assert [i for p in packs for i in p] == list(range(len(groups)))  # every group once, in order
    for p in packs:
        assert len({str(mixed[i][1]) for i in p}) == 1
        assert len(p) == 1 or sum(len(mixed[i][0].seeds) for i in p) <= 12
    assert len(pack(mixed, 10_000, 4)) >= 4  # enough packs for the workers


def test_a_grouped_radar_stream_refuses_a_partial_draw():
    gen = GroupedGenerator([np.random.default_rng(0), np.random.default_rng(1)], [2, 3])
    assert gen.random((5, 4)).shape == (5, 4)
    with pytest.raises(ValueError, match="all 5 slots"):
        gen.standard_normal((1, 4))
