"""Where a policy's RMS jerk comes from: the squared jerk of the decision steps' accelerations
(the evaluation's ``rms_jerk``), split by whether the step was an emergency (the reward's
``required_decel`` danger: closing that needs more than ``required_decel_from`` x mu g to stop
in the gap left) or calm driving. On the *tuning* stress scenarios, θ = truth.

A comfort term can only lower the calm share without costing safety; if most of the jerk is
braking that the danger calls for, penalising it trades collisions for comfort.

    .venv/bin/python benchmarks/jerk_where.py [--policy NAME=DIR ...] [--baselines] [--scenarios 300]
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path
from types import SimpleNamespace

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.config import load_config  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.core import start_batch  # noqa: E402
from pipelines.sim.scenarios import suite_kinds  # noqa: E402


def jerk_split(cfg, policy, ids: list[int], condition: str) -> dict:
    """Sum of squared jerk (and step counts) in danger and calm steps, over the episodes' lives."""
    from pipelines.rollout import bind

    sim = start_batch(cfg, ids, condition, None, suite_kinds(cfg, "stress"))
    if hasattr(policy, "bind"):
        policy = bind(copy.copy(policy), SimpleNamespace(speed_limit=sim.speed_limit, mu_g=sim.mu_g))
    step_s = cfg.sim.dt * cfg.sim.decision_every
    n, B = sim.n_decisions, sim.B
    v = np.full((n + 1, B), np.nan)
    danger = np.zeros((n, B), bool)
    v[0] = sim.ego_v.copy()
    alive, obs = np.ones(B, bool), sim.observe()
    for t in range(n):
        obs, _, term, trunc, info = sim.step(policy(obs))
        v[t + 1] = np.where(alive, info["ego_speed"], np.nan)
        danger[t] = alive & (info["reward_terms"]["required_decel"] < 0)
        alive &= ~(term | trunc)
        if not alive.any():
            break
    acc = np.diff(v, axis=0) / step_s  # acc[t]: over decision step t
    jerk = np.diff(acc, axis=0) / step_s  # jerk[t]: step t+1 against step t
    ok = ~np.isnan(jerk)
    # a jerk belongs to the emergency if either of its two steps was one (braking onset and release)
    emerg = (danger[1:] | danger[:-1]) & ok
    j2 = np.where(ok, jerk, 0.0) ** 2
    return {
        "steps": int(ok.sum()),
        "danger_steps": int(emerg.sum()),
        "j2_danger": float(j2[emerg].sum()),
        "j2_calm": float(j2[ok & ~emerg].sum()),
        "rms_jerk_pooled": float(np.sqrt(j2[ok].mean())),
        "rms_jerk_calm": float(np.sqrt(j2[ok & ~emerg].mean())),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=DIR")
    ap.add_argument("--baselines", action="store_true", help="also idm and idm-aware")
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    from pipelines.agents.policy import greedy_from
    from pipelines.sim.controllers import make_baseline

    cfg = load_config(None)
    policies = [(n, greedy_from(d, cfg)) for n, d in (p.split("=", 1) for p in args.policy)]
    if args.baselines:
        policies += [(b, make_baseline(b, cfg)) for b in ("idm", "idm-aware")]
    ids = scenario_ids("tuning", cfg.seed, args.scenarios)
    rows = []
    for name, pol in policies:
        for cond in ("drowsy", "alert"):
            r = jerk_split(cfg, pol, ids, cond)
            r.update(policy=name, condition=cond, danger_share=r["j2_danger"] / (r["j2_danger"] + r["j2_calm"]))
            rows.append(r)
            print(name, cond, {k: round(v, 3) if isinstance(v, float) else v for k, v in r.items()}, flush=True)
    df = pd.DataFrame(rows)
    if args.out:
        df.to_csv(args.out, index=False)
    print(df.round(3).to_string(index=False))


if __name__ == "__main__":
    main()
