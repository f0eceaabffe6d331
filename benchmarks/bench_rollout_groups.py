"""The evaluation's rollouts: one simulator call per (policy, seed, condition) group (before)
against ``run_groups``, every group of a pack in one simulator with one stacked forward per
network shape (after), side by side in one run, on the default profile's simulator and network.

    .venv/bin/python benchmarks/bench_rollout_groups.py [--scenarios 100] [--rounds 3]

The groups are the default evaluation's: 5 + 5 seeds of the dueling shape (DD-DQN and its blind
ablation), 3 + 3 + 3 of DQN, Double and Dueling, IDM, IDM-aware and the rule, each drowsy and
alert, on one chunk of ``--scenarios`` stress-suite scenarios (random networks: the cost does not
depend on the weights). Prints seconds per round for both (best of ``--rounds``, interleaved) and
the ratio; the rows are checked equal first.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipelines.agents.networks import QNetwork  # noqa: E402
from pipelines.agents.policy import GreedyPolicy  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import Group, evaluation_seeds, run_episodes, run_groups  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.core import N_ACTIONS, history_of, observation_names  # noqa: E402
from pipelines.sim.scenarios import suite_kinds  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenarios", type=int, default=100)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)  # as in every rollout (evaluate/runs.py)
    cfg = load_config(None)
    a = cfg.agent
    n_obs = len(observation_names(history_of(cfg)))
    torch.manual_seed(0)
    policies = []
    for dueling, seeds in ((True, 5), (True, 5), (False, 3), (False, 3), (True, 3)):
        for _ in range(seeds):
            q = QNetwork(n_obs, N_ACTIONS, list(a.shared_layers), list(a.stream_layers), dueling)
            policies.append(GreedyPolicy(q.eval()))
    policies += [make_baseline(name, cfg) for name in ("idm", "idm-aware", "rule")]
    seeds, kinds = evaluation_seeds(cfg, args.scenarios), suite_kinds(cfg, "stress")
    groups = [Group(p, seeds, cond, kinds) for p in policies for cond in ("drowsy", "alert")]

    def before():
        return [run_episodes(cfg, g.policy, g.seeds, g.condition, None, g.kinds)[0] for g in groups]

    def after():
        return [rows for rows, _ in run_groups(cfg, groups, None)]

    assert before() == after(), "the grouped rollout changed a row"
    best = {"before": float("inf"), "after": float("inf")}
    for _ in range(args.rounds):  # interleaved, best of the rounds: other work only ever adds time
        for name, fn in (("before", before), ("after", after)):
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    print(f"{len(groups)} groups x {args.scenarios} scenarios, {cfg.sim.episode_s:g}-s episodes")
    print(f"one simulator per group: {best['before']:.2f} s;  grouped: {best['after']:.2f} s;  "
          f"ratio {best['before'] / best['after']:.2f}x")


if __name__ == "__main__":
    main()
