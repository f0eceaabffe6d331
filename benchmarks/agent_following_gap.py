"""Where do DD-DQN runs follow in the stress suite? Trained runs on the *tuning* stream's stress
scenarios (never trained, selected or evaluated on), drowsy, θ = the driver's true state: per
family, the collisions, the share of moving decisions (ego above 0.5 m/s) with the gap beyond the
reward's d_max (the band `catch_up` pays from) and beyond d_max + `sim.reward.lagging_margin_m`,
and the mean gap over the reward's d_max. A stronger `catch_up` pulls a follower towards the band's
edge, and the hard cut-ins then start closer (README "Making the agent learn" 23.).

    .venv/bin/python benchmarks/agent_following_gap.py --run NAME=DIR [--run NAME=DIR ...] [--scenarios 600]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.core import reward_d_max  # noqa: E402
from pipelines.sim.scenarios import STRESS_KINDS  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, metavar="NAME=DIR", help="a DD-DQN run (repeat)")
    ap.add_argument("--scenarios", type=int, default=600)
    args = ap.parse_args()
    if args.scenarios < 1:
        sys.exit(f"error: --scenarios {args.scenarios}: expected a positive count")
    runs = []
    for spec in args.run:
        name, sep, path = spec.partition("=")
        if not sep or not name or not (Path(path) / "policy.pt").is_file():
            sys.exit(f"error: --run {spec!r}: expected NAME=DIR, DIR an agent run directory holding policy.pt")
        runs.append((name, Path(path)))
    cfg = load_config(None)
    ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
    margin = cfg.sim.reward.lagging_margin_m
    rows = []
    for name, path in runs:
        played, tr = run_episodes(cfg, greedy_from(str(path), cfg), ids, "drowsy", None, STRESS_KINDS,
                                  keep_traces=len(ids))
        d = pd.DataFrame(played)
        moving = tr["ego_speed"] > 0.5
        d_max = reward_d_max(cfg.sim.reward, tr["ego_speed"], tr["theta_true"].astype(bool))
        for kind in STRESS_KINDS:
            m = moving & (d.kind == kind).to_numpy()[None, :]
            gap, band = tr["gap"][m], d_max[m]
            rows.append({"run": name, "family": kind, "episodes": int((d.kind == kind).sum()),
                         "collisions": int(d.collision[d.kind == kind].sum()),
                         "beyond d_max": round(float((gap > band).mean()), 4),
                         f"beyond d_max + {margin:g} m": round(float((gap > band + margin).mean()), 4),
                         "mean gap / d_max": round(float((gap / band).mean()), 3)})
    pd.set_option("display.width", 200)
    print(f"stress suite, {args.scenarios} tuning scenarios, drowsy, θ = truth; moving decisions (ego > 0.5 m/s)")
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
