"""What a detector's false alarm does to an alert driver's agent: DD-DQN runs on *tuning* scenarios
of one stress family with an alert driver (no delay) while θ is held at 0 (a correct detector) or
at 1 (a false alarm throughout), beside ``idm-aware`` on the same scenarios. Nothing here reads an
evaluation seed or chooses anything.

    .venv/bin/python benchmarks/false_alarm.py DIR [DIR ...] [--family cut_in] [--scenarios 600] [--out CSV]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import Group, run_groups  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402


def held(theta: int, n: int):
    """A θ source that reports ``theta`` on every decision step; the driver's state is the condition's."""

    def provider(seed: int, condition: str | None = None):
        return np.full(n, theta, np.int8), np.full(n, 1 if condition == "drowsy" else 0, np.int8)

    return provider


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", help="DD-DQN run directories (seeds of one recipe)")
    ap.add_argument("--family", default="cut_in")
    ap.add_argument("--scenarios", type=int, default=600)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    cfg = load_config(None)
    if args.family not in cfg.sim.scenario.kinds:
        sys.exit(f"--family: expected one of {', '.join(cfg.sim.scenario.kinds)}, got {args.family!r}")
    n = int(round(cfg.sim.episode_s / (cfg.sim.dt * cfg.sim.decision_every)))
    ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
    pols = {f"dd-dqn {Path(p).name}": greedy_from(p, cfg) for p in args.policies}
    pols["idm-aware"] = make_baseline("idm-aware", cfg)
    rows = []
    for theta in (0, 1):
        groups = [Group(pol, ids, "alert", [args.family]) for pol in pols.values()]
        for name, (episodes, _) in zip(pols, run_groups(cfg, groups, held(theta, n))):
            d = pd.DataFrame(episodes)
            rows.append({"policy": name, "theta_held": theta, "n": len(d), "collisions": int(d.collision.sum()),
                         "success": d.success_paper.mean(), "mean_brake": d.mean_brake.mean(),
                         "min_ttc_s": d.min_ttc_s.median(), "rms_jerk": d.rms_jerk.mean()})
    df = pd.DataFrame(rows)
    if args.out:
        df.to_csv(args.out, index=False)
    pd.set_option("display.width", 200)
    print(f"alert driver, {args.family}, {args.scenarios} tuning scenarios, θ held at 0 or 1")
    print(df.to_string(index=False))


if __name__ == "__main__":
    main()
