"""Does seeing θ help? A recipe's DD-DQN seeds against its blind twin's (θ hidden), on the
*tuning* stress scenarios, paired by (scenario, training seed), with θ = the driver's true state
(the issue's test; ``drowsy evaluate --drowsiness scripted`` runs it on the evaluation stream)
or the detector's (``--timelines``). Exact McNemar over the pairs, drowsy and alert.

    .venv/bin/python benchmarks/agent_theta_helps.py --pair 0=DD_DIR,BLIND_DIR --pair 1=... \\
        [--scenarios 300] [--timelines DIR --artifacts DIR] [--set KEY=VALUE] [--out pairs.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.config import load_config  # noqa: E402


def main() -> None:
    from agent_theta import provider_for

    from pipelines.agents.policy import greedy_from
    from pipelines.rollout import Group, run_groups
    from pipelines.seeds import scenario_ids
    from pipelines.sim.scenarios import suite_kinds
    from pipelines.stats import mcnemar

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pair", action="append", required=True, metavar="SEED=DD_DIR,BLIND_DIR",
                    help="one training seed's DD-DQN and blind policy artefacts (repeat)")
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--timelines", default=None, metavar="DIR", help="θ from these timelines (default: θ = truth)")
    ap.add_argument("--artifacts", default="artifacts")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    cfg = load_config(None, parse_sets(args.set))
    provider = provider_for(cfg, args.artifacts, "train", args.timelines) if args.timelines else None
    ids = scenario_ids("tuning", cfg.seed, args.scenarios)
    cells = [
        (seed, arm, path, cond)
        for seed, _, dirs in (spec.partition("=") for spec in args.pair)
        for arm, path in zip(("dd-dqn", "blind"), dirs.split(","))
        for cond in ("drowsy", "alert")
    ]
    kinds = suite_kinds(cfg, "stress")
    # every (seed, arm, condition) in one simulator: each group's rows are those it gets alone
    played = run_groups(cfg, [Group(greedy_from(path, cfg), ids, cond, kinds) for _, _, path, cond in cells], provider)
    rows = []
    for (seed, arm, _, cond), (eps, _) in zip(cells, played):
        for e in eps:
            rows.append({"seed": seed, "arm": arm, "condition": cond, "scenario": e["scenario_id"], "kind": e["kind"],
                         "success": bool(e["success_paper"]), "rms_jerk": e["rms_jerk"]})
    df = pd.DataFrame(rows)
    wide = df.pivot_table(index=["condition", "kind", "seed", "scenario"], columns="arm", values="success").astype(bool)
    theta = "truth" if provider is None else "detector"
    print(f"θ = {theta}; {args.scenarios} tuning stress scenarios x {len(args.pair)} training seeds")
    out = []
    for (cond, kind), g in list(wide.groupby(level=["condition", "kind"])) + [
        ((c, "all stress"), wide.xs(c, level="condition", drop_level=False)) for c in ("drowsy", "alert")
    ]:
        dd_only, blind_only, p = mcnemar(g["dd-dqn"].to_numpy(), g["blind"].to_numpy())
        out.append({"condition": cond, "family": kind, "pairs": len(g), "dd_dqn": g["dd-dqn"].mean(),
                    "blind": g["blind"].mean(), "dd_only": dd_only, "blind_only": blind_only, "p": p})
    res = pd.DataFrame(out)
    pd.set_option("display.width", 200)
    print(res.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    jerk = df.groupby(["arm", "condition"]).rms_jerk.mean().unstack()
    print("\nRMS jerk (m/s3):\n" + jerk.round(3).to_string())
    if args.out:
        res.assign(theta=theta).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
