"""Why a drowsiness onset just before a cut-in costs DD-DQN more than its blind twin: how each
arm drives at the moment the driver turns drowsy (README "Making the agent learn" 21.).

Tuning cut-ins only, θ = truth, the driver alert until ``--onset-before-event`` seconds before
the cut-in and drowsy (θ and the 0.5 s delay) from then on, as ``agent_theta_helps.py
--onset-before-event`` plays them. For every (scenario, training seed) it records, at the
onset's decision step, the ego speed, the time headway to the vehicle ahead, the applied
throttle and brake and the newest command, then whether the episode ends in a collision.
Printed: the medians per arm, over all pairs and over the pairs that only one arm fails.

    .venv/bin/python benchmarks/onset_cut_in.py --pair 0=DD_DIR,BLIND_DIR --pair 1=... \\
        [--scenarios 600] [--onset-before-event 0.5] [--out rows.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.config import load_config  # noqa: E402


def drive(cfg, policy, ids: list[int], provider) -> pd.DataFrame:
    """One arm's drowsy cut-ins: the state at the onset's decision step, and the outcome."""
    from pipelines.sim.core import ACTIONS, start_batch

    sim = start_batch(cfg, ids, "drowsy", provider, ["cut_in"])
    onset = np.array([int(np.argmax(provider(i, "drowsy")[1])) for i in ids])
    state = {k: np.full(len(ids), np.nan) for k in ("speed_mps", "headway_s", "throttle", "brake", "command")}
    crashed = np.zeros(len(ids), bool)
    alive = np.ones(len(ids), bool)
    obs = sim.observe()
    for t in range(sim.n_decisions):
        action = policy(obs)
        now = alive & (onset == t)
        if now.any():
            v = sim.ego_v[now]
            state["speed_mps"][now] = v
            state["headway_s"][now] = sim.gap()[now] / np.maximum(v, 1.0)
            state["throttle"][now], state["brake"][now] = sim.thr[now], sim.brk[now]
            state["command"][now] = ACTIONS[action[now], 0] - ACTIONS[action[now], 1]
        obs, _, term, trunc, _ = sim.step(action)
        crashed |= alive & term
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return pd.DataFrame({"scenario": ids, **state, "collision": crashed})


def main() -> None:
    from agent_theta_helps import onset_provider

    from pipelines.agents.policy import greedy_from
    from pipelines.seeds import scenario_ids
    from pipelines.sim.scenarios import draw_scenario, suite_kinds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pair", action="append", required=True, metavar="SEED=DD_DIR,BLIND_DIR")
    ap.add_argument("--scenarios", type=int, default=600, help="tuning stress scenarios drawn (cut-ins are kept)")
    ap.add_argument("--onset-before-event", type=float, default=0.5, metavar="S")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if not np.isfinite(args.onset_before_event) or args.onset_before_event < 0:
        ap.error("--onset-before-event: expected seconds >= 0")
    arms = []
    for spec in args.pair:
        seed, _, dirs = spec.partition("=")
        if dirs.count(",") != 1 or not all(Path(d).is_dir() for d in dirs.split(",")):
            ap.error(f"--pair {spec!r}: expected SEED=DD_DIR,BLIND_DIR, two policy artefact directories")
        arms += [(seed, arm, path) for arm, path in zip(("dd-dqn", "blind"), dirs.split(","))]
    cfg = load_config(None)
    kinds = suite_kinds(cfg, "stress")
    # the same cut-ins agent_theta_helps.py plays: the stress suite's tuning draws that are cut-ins
    ids = [i for i in scenario_ids("tuning", cfg.seed, args.scenarios) if draw_scenario(i, cfg, kinds).kind == "cut_in"]
    provider = onset_provider(cfg, ["cut_in"], args.onset_before_event)
    parts = [drive(cfg, greedy_from(path, cfg), ids, provider).assign(seed=seed, arm=arm) for seed, arm, path in arms]
    df = pd.concat(parts, ignore_index=True)
    wide = df.pivot_table(index=["seed", "scenario"], columns="arm", values="collision").astype(bool)
    groups = {
        "all pairs": wide.index,
        "only DD-DQN crashes": wide.index[wide["dd-dqn"] & ~wide["blind"]],
        "only blind crashes": wide.index[~wide["dd-dqn"] & wide["blind"]],
    }
    cols = ["speed_mps", "headway_s", "throttle", "brake", "command"]
    keyed = df.set_index(["seed", "scenario"])
    print(f"{len(ids)} tuning cut-ins x {len(args.pair)} seeds; onset {args.onset_before_event:g} s before the cut-in")
    rows = []
    for name, idx in groups.items():
        for arm in ("dd-dqn", "blind"):
            sub = keyed[keyed.arm == arm].loc[idx]
            rows.append({"pairs": name, "n": len(sub), "arm": arm, "collisions": int(sub.collision.sum()),
                         **{c: sub[c].median() for c in cols},
                         "full_throttle_share": float((sub.throttle > 0.9).mean()) if len(sub) else np.nan})
    res = pd.DataFrame(rows)
    pd.set_option("display.width", 200)
    print(res.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    if args.out:
        df.to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
