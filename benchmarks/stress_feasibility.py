"""Is every stress family decided by the drowsy delay? IDM (delay-unaware) vs idm-aware, θ = truth.

Runs each family of the stress suite on the *tuning* scenario stream (never evaluated on),
drowsy and alert, with scripted θ (the driver's true state, so detector errors do not
enter), and checks the bounds of the evaluation issue: idm-aware >= 99.9 % success in both
conditions (the family is survivable by a policy that knows about the delay), idm >= 99.5 %
alert and <= 97 % drowsy (the delay decides). Prints one row per family and policy.

    .venv/bin/python benchmarks/stress_feasibility.py [--scenarios 2000] [--set key=value ...]
"""

from __future__ import annotations

import argparse
import sys

import pandas as pd

from pipelines.config import load_config, merge
from pipelines.rollout import run_episodes
from pipelines.seeds import scenario_ids
from pipelines.sim.controllers import make_baseline


def parse_set(items: list[str]) -> dict:
    import yaml

    over: dict = {}
    for item in items:
        key, _, value = item.partition("=")
        node = over
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    return over


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=None)
    ap.add_argument("--scenarios", type=int, default=2000)
    ap.add_argument("--families", nargs="*", default=None, help="only these stress families")
    ap.add_argument("--set", nargs="*", default=[], help="config overrides, e.g. sim.scenario.cut_in.headway_s=[1.6,2.4]")
    args = ap.parse_args()
    cfg = load_config(args.config)
    if args.set:
        cfg = merge(cfg, parse_set(args.set), "--set")
    seeds = scenario_ids("tuning", cfg["seed"], args.scenarios)
    rows = []
    for fam in args.families or cfg["sim"]["scenario"]["suites"]["stress"]:
        for name in ("idm", "idm-aware"):
            for cond in ("alert", "drowsy"):
                part, _ = run_episodes(cfg, make_baseline(name, cfg), seeds, cond, None, kinds=[fam])
                d = pd.DataFrame(part)
                rows.append({"family": fam, "policy": name, "condition": cond, "success": d.success_paper.mean(),
                             "collisions": int(d.collision.sum()), "kept_up": d.kept_up.mean(),
                             "below_dmin_s": round(d.time_below_dmin_s.mean(), 2)})
    t = pd.DataFrame(rows)
    print(t.to_string(index=False))
    ok = True
    for fam, g in t.groupby("family", sort=False):
        s = g.set_index(["policy", "condition"]).success
        checks = {"idm-aware drowsy >= 0.999": s[("idm-aware", "drowsy")] >= 0.999,
                  "idm-aware alert >= 0.999": s[("idm-aware", "alert")] >= 0.999,
                  "idm alert >= 0.995": s[("idm", "alert")] >= 0.995,
                  "idm drowsy <= 0.97": s[("idm", "drowsy")] <= 0.97}
        bad = [k for k, v in checks.items() if not v]
        ok &= not bad
        print(f"{fam}: " + ("all four bounds hold" if not bad else "FAILS " + "; ".join(bad)))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
