"""Why does a DD-DQN run stand still behind a car that drives away? One run on the *tuning*
stream's paper-suite scenarios (never trained, selected or evaluated on), drowsy, θ = the
driver's true state. It answers two questions (README "Making the agent learn" 23.):

* Does the reward prefer standing still? The episodes the run falls short of keep-up in are
  replayed, in the same batch, by the run, by ``idm-aware`` and by any ``--compare`` runs,
  under the configured reward and with ``sim.reward.approach_decel_mps2`` at 0: mean return and
  distance ratio of each.
* What do the run's values say there? At every stand-still decision (the ego below 0.2 m/s, the
  lead above 1 m/s, the gap above the reward's d_max) the mean Q of each action and how often
  each is the argmax, for the run and each ``--compare`` run on the same observations.

    .venv/bin/python benchmarks/agent_standstill.py artifacts/agent/<key> \\
        [--compare ns10=artifacts/agent/<key>] [--scenarios 1000]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import torch  # noqa: E402
from agent_keep_up import standing_still  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.kernel import ACTION_NAMES  # noqa: E402
from pipelines.sim.scenarios import PAPER_KINDS  # noqa: E402


class Recorder:
    """A policy that keeps every observation it is shown (decisions x slots x columns)."""

    def __init__(self, policy):
        self.policy, self.seen = policy, []

    def __call__(self, obs):
        self.seen.append(np.array(np.atleast_2d(obs), np.float32))
        return self.policy(obs)


def run_dir(text: str) -> Path:
    p = Path(text)
    if not (p / "policy.pt").is_file():
        sys.exit(f"error: {text}: holds no policy.pt (expected an agent run directory)")
    return p


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", help="the DD-DQN run directory to examine")
    ap.add_argument("--compare", action="append", default=[], metavar="NAME=DIR", help="another run (repeat)")
    ap.add_argument("--scenarios", type=int, default=1000)
    args = ap.parse_args()
    if args.scenarios < 1:
        sys.exit(f"error: --scenarios {args.scenarios}: expected a positive count")
    run = run_dir(args.run)
    others = []
    for spec in args.compare:
        name, sep, path = spec.partition("=")
        if not sep or not name:
            sys.exit(f"error: --compare {spec!r}: expected NAME=DIR")
        others.append((name, run_dir(path)))
    cfg = load_config(None)
    ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
    agent = greedy_from(str(run), cfg)
    rec = Recorder(agent)
    rows, tr = run_episodes(cfg, rec, ids, "drowsy", None, PAPER_KINDS, keep_traces=len(ids))
    ratio = np.array([r["ego_distance_m"] / r["lead_distance_m"] for r in rows])
    short = [sd for sd, x in zip(ids, ratio) if x < cfg.sim.keep_up_fraction]
    print(f"{run.name}: {len(short)} of {len(ids)} drowsy paper-suite episodes short of keep-up")

    # 1. the reward's view: every policy on the whole batch (the radar noise is the batch's),
    #    then the short episodes' returns
    table = []
    for ad in (cfg.sim.reward.approach_decel_mps2, 0.0):
        c = load_config(None, {"sim": {"reward": {"approach_decel_mps2": ad}}})
        players = [(run.name, agent), ("idm-aware", make_baseline("idm-aware", c))]
        players += [(name, greedy_from(str(p), c)) for name, p in others]
        for name, pol in players:
            d = pd.DataFrame(run_episodes(c, pol, ids, "drowsy", None, PAPER_KINDS)[0]).set_index("scenario_id")
            d = d.loc[short]
            table.append({"approach_decel_mps2": ad, "policy": name, "episodes": len(d),
                          "mean return": round(float(d["return"].mean()), 1),
                          "mean distance ratio": round(float((d.ego_distance_m / d.lead_distance_m).mean()), 3),
                          "collisions": int(d.collision.sum())})
    print("\nthe short episodes, replayed in the same batch (drowsy, θ = truth):")
    print(pd.DataFrame(table).to_string(index=False))

    # 2. the values at the stand-still decisions
    seen = np.stack(rec.seen)
    n = min(seen.shape[0], tr["ego_speed"].shape[0])
    still = standing_still(tr)[:n]
    # every drowsy start from rest stands a few decisions while the delay holds the first throttle
    # back: the short episodes' stand-still decisions apart from the others'
    is_short = np.isin(np.asarray(ids), short)
    nets = [(run.name, agent)] + [(name, greedy_from(str(p), cfg)) for name, p in others]
    for label, cols in (("episodes short of keep-up", is_short), ("the other episodes", ~is_short)):
        mask = still & cols[None, :]
        print(f"\n{label}: {int(mask.sum())} stand-still decisions in {int(mask.any(axis=0).sum())} episodes")
        if not mask.any():
            continue
        brake, throttle = float(tr["brake"][:n][mask].mean()), float(tr["throttle"][:n][mask].mean())
        print(f"applied there: brake {brake:.2f}, throttle {throttle:.2f} (means)")
        x = torch.from_numpy(np.ascontiguousarray(seen[:n][mask]))
        out = []
        for name, pol in nets:
            with torch.no_grad():
                q = pol._q(x).numpy()
            share = np.bincount(q.argmax(1), minlength=len(ACTION_NAMES)) / len(q)
            for a, action in enumerate(ACTION_NAMES):
                out.append({"policy": name, "action": action, "mean Q": round(float(q[:, a].mean()), 2),
                            "argmax share": round(float(share[a]), 3)})
        print(pd.DataFrame(out).pivot(index="action", columns="policy").reindex(ACTION_NAMES).to_string())


if __name__ == "__main__":
    main()
