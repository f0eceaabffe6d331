"""What the radar's reach changes, side by side in one run: for each `sim.radar.range_m` given,
(1) the lead estimate's error at fixed gaps (the noisy radar's d_rel and v_rel against the truth,
a lead 5 m/s slower than an ego at 30 m/s; the same draws for every reach) and (2) the rule
baselines' drowsy and alert stress collisions on the *tuning* stream (θ = the driver's true state),
paired against the first reach given. The clutter model spreads a fixed count of road and spurious
returns over the range, so a longer reach thins the clutter near the car; README "Making the agent
learn" 23. (*seeing past 100 m*) reads its output.

    .venv/bin/python benchmarks/radar_range.py --range 100 --range 200 [--scenarios 2400] [--draws 20000]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.radar import sense  # noqa: E402
from pipelines.sim.scenarios import STRESS_KINDS  # noqa: E402
from pipelines.stats import mcnemar  # noqa: E402

GAPS_M = (10.0, 30.0, 60.0, 80.0)
V_EGO, V_LEAD = 30.0, 25.0


def estimate_error(cfg, draws: int) -> list[dict]:
    rows = []
    for gap in GAPS_M:
        rng = np.random.default_rng(0)  # the same draws for every reach: only the geometry differs
        d, v, seen = sense(np.full(draws, gap), np.full(draws, V_EGO), np.full(draws, V_LEAD), rng, cfg.sim.radar,
                           cfg.sim.dt)
        de, ve = d[seen] - gap, v[seen] - (V_LEAD - V_EGO)
        rows.append({"range_m": cfg.sim.radar.range_m, "gap_m": gap, "seen": round(float(seen.mean()), 4),
                     "d_rel bias m": round(float(de.mean()), 4), "d_rel sd m": round(float(de.std()), 4),
                     "v_rel bias m/s": round(float(ve.mean()), 4), "v_rel sd m/s": round(float(ve.std()), 4),
                     "v_rel |err| p99": round(float(np.quantile(np.abs(ve), 0.99)), 3)})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--range", dest="ranges", action="append", type=float, required=True, metavar="M",
                    help="a radar reach in metres (repeat; the first is the reference)")
    ap.add_argument("--scenarios", type=int, default=2400)
    ap.add_argument("--draws", type=int, default=20000)
    args = ap.parse_args()
    if len(args.ranges) < 2 or any(not r > 0 for r in args.ranges):
        sys.exit(f"error: --range {args.ranges}: expected at least two positive reaches in metres")
    for name, n in (("--scenarios", args.scenarios), ("--draws", args.draws)):
        if n < 1:
            sys.exit(f"error: {name} {n}: expected a positive count")
    errors, outcomes = [], {}
    for reach in args.ranges:
        cfg = load_config(None, {"sim": {"radar": {"range_m": reach, "mode": "noisy"}}})
        errors += estimate_error(cfg, args.draws)
        ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
        for policy in ("idm", "idm-aware"):
            for cond in ("drowsy", "alert"):
                played, _ = run_episodes(cfg, make_baseline(policy, cfg), ids, cond, None, STRESS_KINDS)
                outcomes[reach, policy, cond] = pd.DataFrame(played)[["kind", "collision"]]
    pd.set_option("display.width", 200)
    print("lead estimate error (noisy radar, ego 30 m/s, lead 25 m/s)")
    print(pd.DataFrame(errors).to_string(index=False))
    ref = args.ranges[0]
    rows = []
    for (reach, policy, cond), d in outcomes.items():
        base = outcomes[ref, policy, cond]
        for kind in STRESS_KINDS:
            m = (d.kind == kind).to_numpy()
            c, c0 = d.collision.to_numpy()[m], base.collision.to_numpy()[m]
            only_here, only_ref, p = mcnemar(c, c0)  # collided here only, at the reference only
            rows.append({"policy": policy, "condition": cond, "family": kind, "range_m": reach,
                         "episodes": int(m.sum()), "collisions": int(c.sum()), f"fail only at {ref:g} m": only_ref,
                         "fail only here": only_here, "p": round(p, 4)})
    print(f"\nbaselines on {args.scenarios} tuning stress scenarios, θ = truth, paired against {ref:g} m")
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
