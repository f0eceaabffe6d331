"""How much the DD-DQN result depends on the training seed: train one agent per seed with the
default profile (cached in ``artifacts/agent`` like ``drowsy train-agent``) and evaluate each
on the same 1000 *tuning* scenarios (a stream of their own: never trained on, never used for
policy selection, never evaluated on), drowsy and alert, with the detector's drowsiness from the
training subjects. Every tuning study (γ, reward weights) runs here, never on evaluation seeds.

The pipeline's headline numbers come from ``agent.seeds[0]`` only; this prints the spread
across seeds so that one lucky seed is not mistaken for the method.

Run: ``.venv/bin/python benchmarks/agent_seeds.py [--seeds 0 1 2] [--scenarios 1000]
[--set agent.gamma=0.95 ...]`` (``--set`` overrides a config key, the value read as YAML).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.agents.stage import train_one  # noqa: E402
from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.timelines import drowsiness_source  # noqa: E402
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.stats import wilson  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--algo", default="dd-dqn")
    ap.add_argument("--artifacts", default="artifacts")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    args = ap.parse_args()
    overrides = parse_sets(args.set)
    cfg = load_config(None, overrides)
    store = ArtifactStore(args.artifacts)
    provider, key = drowsiness_source(cfg, store, cfg["agent"]["drowsiness"], "train")
    seeds = scenario_ids("tuning", cfg["seed"], args.scenarios)
    rows = []
    for seed in args.seeds:
        art = train_one(cfg, store, args.algo, seed, theta_provider=provider, theta_key=key)
        policy = greedy_from(art, cfg)
        for cond in ("drowsy", "alert"):
            d = pd.DataFrame(run_episodes(cfg, policy, seeds, cond, provider)[0])
            k = int(d.success_ours.sum())
            lo, hi = wilson(k, len(d))
            rows.append({"seed": seed, "condition": cond, "success_ours": k / len(d), "ci95": f"[{lo:.3f}, {hi:.3f}]",
                         "collisions": int(d.collision.sum()), "not_kept_up": int((~d.kept_up).sum()),
                         "selected_episode": art.summary.get("selected_episode")})
    table = pd.DataFrame(rows)
    print(f"{args.algo}, default profile{' with ' + ', '.join(args.set) if args.set else ''}, "
          f"{args.scenarios} tuning scenarios per condition (training mix)")
    print(table.to_string(index=False))
    for cond in ("drowsy", "alert"):
        s = table[table.condition == cond].success_ours
        print(f"{cond:6s}: mean success {np.mean(s):.4f}, min {np.min(s):.4f} over {len(s)} seeds")


if __name__ == "__main__":
    main()
