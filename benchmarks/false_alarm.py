"""What a detector's false alarm does to an alert driver's agent: DD-DQN runs on *tuning* scenarios
of one stress family with an alert driver (no delay) while θ is held at 0 (a correct detector) or
at 1 (a false alarm throughout), beside ``idm-aware`` on the same scenarios. Nothing here reads an
evaluation seed or chooses anything.

    .venv/bin/python benchmarks/false_alarm.py DIR [DIR ...] [--family cut_in] [--scenarios 600] [--out CSV]
        [--set KEY=VALUE]
        [--explain]

``--explain`` replays each run's collisions under the false alarm and prints, from the event on,
the true gap beside what the radar reported, the closing speed, the action taken and the six
Q-values, and beside them the Q-values of the same observations with θ = 0: whether the
intruder was seen, and what θ alone changes in what the network expects.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import Group, run_groups  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.core import THETA, start_groups  # noqa: E402
from pipelines.sim.kernel import ACTIONS  # noqa: E402
from pipelines.sim.scenarios import draw_scenario  # noqa: E402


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
    ap.add_argument("--explain", action="store_true", help="replay the collisions under θ = 1 and print Q-values")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a config key (the policies' observation: sim.observation.*)")
    args = ap.parse_args()
    cfg = load_config(None, parse_sets(args.set))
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
            rows.append(
                {
                    "policy": name,
                    "theta_held": theta,
                    "n": len(d),
                    "collisions": int(d.collision.sum()),
                    "success": d.success_paper.mean(),
                    "mean_brake": d.mean_brake.mean(),
                    "min_ttc_s": d.min_ttc_s.median(),
                    "rms_jerk": d.rms_jerk.mean(),
                }
            )
    df = pd.DataFrame(rows)
    if args.out:
        df.to_csv(args.out, index=False)
    pd.set_option("display.width", 200)
    print(f"alert driver, {args.family}, {args.scenarios} tuning scenarios, θ held at 0 or 1")
    print(df.to_string(index=False))
    if args.explain:
        for name, pol in pols.items():
            if name != "idm-aware":
                explain(cfg, name, pol, ids, args.family, n)


def explain(cfg, name: str, policy, ids: list[int], family: str, n: int, steps: int = 12) -> None:
    """The run's collisions with θ held at 1: per decision step from the event, the gap, the radar's
    d_rel, the closing speed, the action, and the Q-values as observed and with θ set to 0."""
    import torch

    sim, _ = start_groups(cfg, [(ids, "alert", [family])], held(1, n))  # the slots rollout gives them
    names = sim.obs_names
    d_col, v_col = names.index("d_rel"), names.index("v_rel")
    obs = sim.observe()
    seen, qs, q0s, acts, gaps = [], [], [], [], []
    alive, collided = np.ones(sim.B, bool), np.zeros(sim.B, bool)
    for _ in range(n):
        with torch.no_grad():
            q = policy.net(torch.from_numpy(obs)).numpy()
            off = obs.copy()
            off[:, THETA] = 0.0
            q0 = policy.net(torch.from_numpy(off)).numpy()
        a = q.argmax(1)
        seen.append(obs * sim.obs_scale)
        qs.append(q)
        q0s.append(q0)
        acts.append(a)
        gaps.append(sim.gap().copy())
        obs, _, term, trunc, _ = sim.step(a)
        collided |= alive & term
        alive &= ~(term | trunc)
    seen_a, q_a, q0_a, act_a, gap_a = map(np.array, (seen, qs, q0s, acts, gaps))
    step_s = cfg.sim.dt * cfg.sim.decision_every
    label = " ".join(f"{t:g}/{b:g}" for t, b in ACTIONS)
    print(f"\n{name}: {int(collided.sum())} collisions with θ held at 1; Q columns: throttle/brake {label}")
    for i in np.flatnonzero(collided):
        k = int(round(draw_scenario(ids[i], cfg, [family]).event_time_s / step_s))
        print(f"  scenario {ids[i]}, event at decision step {k}")
        for t in range(max(0, k - 1), min(n, k + steps)):
            o = seen_a[t, i]
            print(
                f"    t{t:4d} gap {gap_a[t, i]:6.1f} d_rel {o[d_col]:6.1f} closing {-o[v_col]:5.1f}"
                f" action {act_a[t, i]}  Q "
                + " ".join(f"{x:6.1f}" for x in q_a[t, i])
                + "  | θ=0: "
                + " ".join(f"{x:6.1f}" for x in q0_a[t, i])
            )


if __name__ == "__main__":
    main()
