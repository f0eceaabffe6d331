"""Does a recipe keep up? Trained DD-DQN seeds of one or more recipes on the *tuning* stream's
paper-suite scenarios (never trained, selected or evaluated on), drowsy and alert, θ = the
driver's true state, beside ``idm-aware``: success by the paper's definition and by ours (no
collision *and* ego distance >= ``sim.keep_up_fraction`` of the lead's), per kind, and how far
short the episodes that did not keep up end. The evaluation's paper-suite ``success_ours`` on
the tuning side, where a recipe may be chosen (README "Making the agent learn" 22.).

    .venv/bin/python benchmarks/agent_keep_up.py --recipe ns10=DIR,DIR,DIR --recipe approach=DIR,DIR,DIR \\
        [--scenarios 600] [--out rows.csv]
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
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.scenarios import PAPER_KINDS  # noqa: E402


def parse_recipe(text: str) -> tuple[str, list[Path]]:
    name, sep, dirs = text.partition("=")
    paths = [Path(d) for d in dirs.split(",") if d]
    if not sep or not name or not paths:
        sys.exit(f"error: --recipe {text!r}: expected NAME=DIR[,DIR...]")
    for p in paths:
        if not (p / "policy.pt").is_file():
            sys.exit(f"error: --recipe {name}: {p} holds no policy.pt (expected an agent run directory)")
    return name, paths


def standing_still(tr: dict) -> np.ndarray:
    """Per decision and episode: the ego stands (below 0.2 m/s) while the lead drives (above 1 m/s)
    and the gap is open (above the reward's d_max)."""
    return (tr["ego_speed"] < 0.2) & (tr["lead_speed"] > 1.0) & (tr["gap"] > tr["d_max"])


def standstill(tr: dict, step_s: float):
    """Per episode: the seconds the ego stands (below 0.2 m/s) while the lead drives (above 1 m/s)
    and the gap is open (above the reward's d_max), and the mean brake it holds meanwhile (NaN
    where it never does). The stand-still behind a car pulling away of README 22. and 23."""
    still = standing_still(tr)
    seconds = still.sum(axis=0) * step_s
    held = np.where(still, tr["brake"], 0.0).sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        brake = np.where(still.any(axis=0), held / still.sum(axis=0), np.nan)
    return seconds.round(3), brake.round(4)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--recipe", action="append", required=True, metavar="NAME=DIR[,DIR...]",
                    help="a recipe's DD-DQN run directories (repeat)")
    ap.add_argument("--scenarios", type=int, default=600)
    ap.add_argument("--out", default=None, help="per-episode rows as CSV")
    args = ap.parse_args()
    if args.scenarios < 1:
        sys.exit(f"error: --scenarios {args.scenarios}: expected a positive count")
    recipes = [parse_recipe(r) for r in args.recipe]  # every directory checked before any work
    cfg = load_config(None)
    ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
    players = [(name, p.name, greedy_from(str(p), cfg)) for name, paths in recipes for p in paths]
    players.append(("idm-aware", "idm-aware", make_baseline("idm-aware", cfg)))
    rows = []
    for recipe, run, pol in players:
        for cond in ("drowsy", "alert"):
            played, tr = run_episodes(cfg, pol, ids, cond, None, PAPER_KINDS, keep_traces=len(ids))
            d = pd.DataFrame(played)
            d["standstill_s"], d["brake_at_standstill"] = standstill(tr, cfg.sim.dt * cfg.sim.decision_every)
            d["recipe"], d["run"], d["condition"] = recipe, run, cond
            rows.append(d)
    df = pd.concat(rows, ignore_index=True)
    df["distance_ratio"] = df.ego_distance_m / df.lead_distance_m
    if args.out:
        df[["recipe", "run", "condition", "kind", "scenario_id", "collision", "success_paper", "kept_up",
            "success_ours", "distance_ratio", "mean_following_distance_m", "rms_jerk", "standstill_s",
            "brake_at_standstill"]].to_csv(args.out, index=False)
    pd.set_option("display.width", 200)
    g = df.groupby(["recipe", "condition", "kind"], sort=False)
    table = pd.DataFrame({"n": g.size(), "success_paper %": (100 * g.success_paper.mean()).round(2),
                          "success_ours %": (100 * g.success_ours.mean()).round(2),
                          "not kept up": g.kept_up.apply(lambda k: int((k == 0).sum())),
                          "following m": g.mean_following_distance_m.mean().round(1)})
    print(f"paper suite, {args.scenarios} tuning scenarios per run, θ = truth")
    print(table.to_string())
    short = df[df.kept_up == 0]
    if len(short):
        print("\nepisodes that did not keep up: ego distance / lead distance")
        print(short.groupby(["recipe", "condition", "kind"]).distance_ratio.describe()[["count", "min", "50%", "max"]]
              .round(3).to_string())
        print("\nstanding still while the lead drives away (s): episodes short of keep-up / the others")
        df["short"] = df.kept_up == 0
        print(df.groupby(["recipe", "condition", "short"]).standstill_s.describe()[["count", "mean", "max"]]
              .round(2).to_string())


if __name__ == "__main__":
    main()
