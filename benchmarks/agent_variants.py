"""Trained policies on variants of the stress families that no config names (wider, faster, closer,
more slippery than the frozen ranges they were trained and tuned on), on the *tuning* scenario
stream, drowsy and alert, θ = the driver's true state, beside ``idm`` and ``idm-aware``. A recipe
that only fits today's ranges shows here.

    .venv/bin/python benchmarks/agent_variants.py artifacts/agent/<key> [...] [--scenarios 300]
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
from pipelines.sim.controllers import make_baseline  # noqa: E402

# family -> (variant name, overrides of sim.scenario.<family>); none of these ranges is in a config
VARIANTS = {
    "cut_in": [
        ("faster (30-34 m/s)", {"speed_mps": [30.0, 34.0]}),
        ("closer (0.22-0.30 of the gap)", {"gap_fraction": [0.22, 0.30]}),
        ("slower intruder (12-16 m/s slower)", {"slower_mps": [12.0, 16.0]}),
    ],
    "highway_stop": [
        ("shorter headway (1.4-1.7 s)", {"headway_s": [1.4, 1.7]}),
        ("faster (32-36 m/s)", {"speed_mps": [32.0, 36.0]}),
    ],
    "low_friction_stop": [
        ("icier (mu 0.5 / 0.25)", {"mu": [0.5, 0.25]}),
        # beyond every training range tried (agent.training_scenario went down to 0.22); physically
        # hard: idm-aware itself survives ~82 % alert
        ("black ice (mu 0.5 / 0.18)", {"mu": [0.5, 0.18]}),
        ("shorter headway (1.4-1.7 s)", {"headway_s": [1.4, 1.7]}),
    ],
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="+", help="policy artefact directories (averaged: seeds of one recipe)")
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--out", default=None, help="per-seed rows as CSV")
    ap.add_argument("--only", nargs="+", metavar="VARIANT", help="score only these variants (names as printed)")
    ap.add_argument("--no-baselines", action="store_true", help="score the policies only, not idm and idm-aware")
    args = ap.parse_args()
    rows = []
    for family, variants in VARIANTS.items():
        for name, over in [("as configured (frozen ranges)", {})] + variants:
            if args.only and name not in args.only:
                continue
            cfg = load_config(None, {"sim": {"scenario": {family: over}}} if over else None)
            ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
            pols = {f"agent {Path(p).name}": greedy_from(p, cfg) for p in args.policies}
            if not args.no_baselines:
                pols.update({b: make_baseline(b, cfg) for b in ("idm", "idm-aware")})
            for pname, pol in pols.items():
                for cond in ("drowsy", "alert"):
                    d = pd.DataFrame(run_episodes(cfg, pol, ids, cond, None, [family])[0])
                    who = "DD-DQN" if pname.startswith("agent ") else pname
                    rows.append({"family": family, "variant": name, "policy": who, "run": pname,
                                 "condition": cond, "n": len(d), "success": d.success_paper.mean(),
                                 "collisions": int(d.collision.sum())})
    df = pd.DataFrame(rows)
    if args.out:
        df.to_csv(args.out, index=False)
    g = df.groupby(["family", "variant", "policy", "condition"], sort=False).success
    table = (100 * g.mean()).round(1).unstack("condition")[["drowsy", "alert"]]
    table["drowsy, worst seed"] = (100 * g.min()).round(1).unstack("condition")["drowsy"]
    pd.set_option("display.width", 200)
    print(table.to_string())


if __name__ == "__main__":
    main()
