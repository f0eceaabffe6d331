"""Does seeing θ help? A recipe's DD-DQN seeds against its blind twin's (θ hidden), on the
*tuning* stress scenarios, paired by (scenario, training seed), with θ = the driver's true state
(the issue's test; ``drowsy evaluate --drowsiness scripted`` runs it on the evaluation stream)
or the detector's (``--timelines``). Exact McNemar over the pairs, drowsy and alert.

``--onset-before-event S`` (θ = truth only) asks what the blind twin cannot read off the vehicle:
in a drowsy episode the driver is alert until ``S`` seconds before the scenario's event (the
cut-in, the reveal of the stopped car) and drowsy from then on, θ and the 0.5 s delay together;
alert episodes stay alert. With a small ``S`` the delay has had no time to show in the ego's
motion when the hazard arrives (README "Making the agent learn" 20., 21.). ``--shown`` says what
the agent observes of it: ``truth`` (θ turns on with the driver), ``never`` (θ = 0 throughout:
the same network, blind at run time) or ``always`` (θ = 1 from the episode's start, as if warned
before the onset); the delay follows the driver either way.

    .venv/bin/python benchmarks/agent_theta_helps.py --pair 0=DD_DIR,BLIND_DIR --pair 1=... \\
        [--scenarios 300] [--timelines DIR --artifacts DIR | --onset-before-event S [--shown W]] \\
        [--set KEY=VALUE] [--out pairs.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.config import load_config  # noqa: E402


def onset_provider(cfg, kinds: list[str], lead_s: float, shown: str = "truth"):
    """θ (observed, true) per scenario: the driver drowsy from ``lead_s`` before the event when
    the condition is drowsy, alert throughout otherwise; observed as ``shown`` says."""
    from pipelines.sim.scenarios import draw_scenario

    step_s = cfg.sim.dt * cfg.sim.decision_every
    n = int(round(cfg.sim.episode_s / step_s))

    def provider(seed: int, condition: str):
        theta = np.zeros(n, dtype=np.int8)
        if condition != "drowsy":
            return theta, theta.copy()
        onset = draw_scenario(seed, cfg, kinds).event_time_s - lead_s
        theta[max(0, int(np.ceil(onset / step_s - 1e-9))) :] = 1
        observed = theta.copy() if shown == "truth" else np.full(n, shown == "always", dtype=np.int8)
        return observed, theta

    return provider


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
    ap.add_argument("--onset-before-event", type=float, default=None, metavar="S",
                    help="drowsy episodes turn drowsy S s before the event (θ = truth only)")
    ap.add_argument("--shown", choices=("truth", "never", "always"), default="truth",
                    help="with --onset-before-event: what the agent observes of θ in drowsy episodes")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    onset = args.onset_before_event
    if onset is not None and (args.timelines or not np.isfinite(onset) or onset < 0):
        ap.error("--onset-before-event: expected seconds >= 0, and θ = truth (no --timelines)")
    if args.shown != "truth" and onset is None:
        ap.error("--shown: only with --onset-before-event")
    cfg = load_config(None, parse_sets(args.set))
    kinds = suite_kinds(cfg, "stress")
    if args.timelines:
        provider = provider_for(cfg, args.artifacts, "train", args.timelines)
    else:
        provider = onset_provider(cfg, kinds, onset, args.shown) if onset is not None else None
    ids = scenario_ids("tuning", cfg.seed, args.scenarios)
    cells = [
        (seed, arm, path, cond)
        for seed, _, dirs in (spec.partition("=") for spec in args.pair)
        for arm, path in zip(("dd-dqn", "blind"), dirs.split(","))
        for cond in ("drowsy", "alert")
    ]
    # every (seed, arm, condition) in one simulator: each group's rows are those it gets alone
    played = run_groups(cfg, [Group(greedy_from(path, cfg), ids, cond, kinds) for _, _, path, cond in cells], provider)
    rows = []
    for (seed, arm, _, cond), (eps, _) in zip(cells, played):
        for e in eps:
            rows.append({"seed": seed, "arm": arm, "condition": cond, "scenario": e["scenario_id"], "kind": e["kind"],
                         "success": bool(e["success_paper"]), "rms_jerk": e["rms_jerk"]})
    df = pd.DataFrame(rows)
    wide = df.pivot_table(index=["condition", "kind", "seed", "scenario"], columns="arm", values="success").astype(bool)
    theta = ("detector" if args.timelines else "truth" if onset is None
             else f"truth, onset {onset:g} s before the event, shown: {args.shown}")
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
