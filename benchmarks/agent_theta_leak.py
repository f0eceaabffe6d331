"""Does the blind twin need θ? How much of the driver's impairment its own observation shows.

Under ``sim.observation.history`` the observation carries the actuators' applied throttle and
brake and the last chosen commands. While the driver is drowsy the pedals execute the choice made
``delay_s`` earlier, so whenever the agent changed its choice recently the applied pedals
disagree with its newest command: the vehicle shows the delay (15.'s ``reaction_cue_s`` makes
the same signal a column). A blind agent (θ hidden) can then learn "drowsy" from its own
observation, and θ has little left to add.

This measures it on the *tuning* stress scenarios (θ = truth, scripted). Each policy drives its
own episodes, drowsy and alert, in every stress family. A probe fitted on the steps of half the
scenarios and scored (ROC-AUC) on the other half predicts the driver's true state from the
observation **without θ**:

* ``paper`` / ``paper_gb``: the paper's four non-θ columns (the control: no history, no pedals),
  through a logistic regression / gradient-boosted trees;
* ``history`` / ``history_gb``: the whole blind observation (what the blind twin sees); the trees
  find the interactions (pedals against commands) that a linear probe misses;
* ``history_no_pedals_gb``: the history without the two applied pedals;
* ``rule``: one number, |applied pedal command - newest command|, not fitted.

Each is scored over all living steps, per family, and at the moment that decides cut-ins: the
decision step at which the new vehicle appears. Also reported: the share of steps whose newest
command differs from the one ``delay_s`` earlier (when the pedals can show the delay at all), and
the policy's own median time headway at the cut-in, drowsy and alert (whether it drives
differently when the driver is drowsy).

    .venv/bin/python benchmarks/agent_theta_leak.py NAME=POLICY_DIR [...] [--scenarios 200] \\
        [--out leak.csv]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.config import load_config  # noqa: E402

FAMILIES = ("cut_in", "highway_stop", "low_friction_stop")


def drive(cfg, policy, ids: list[int], family: str, condition: str) -> dict:
    """Every living decision's observation and the driver's true state; the cut-in's step."""
    from pipelines.sim.core import start_batch
    from pipelines.sim.scenarios import draw_scenario, lead_switch_step

    sim = start_batch(cfg, ids, condition, None, [family])
    n, B = sim.n_decisions, len(ids)
    obs = sim.observe()
    rows_obs, rows_true, rows_t, rows_ep = [], [], [], []
    alive = np.ones(B, bool)
    for t in range(n):
        _, true = sim.theta()
        rows_obs.append(obs[alive])
        rows_true.append(true[alive].astype(bool))
        rows_t.append(np.full(alive.sum(), t))
        rows_ep.append(np.flatnonzero(alive))
        obs, _, term, trunc, _ = sim.step(policy(obs))
        alive &= ~(term | trunc)
        if not alive.any():
            break
    k = cfg.sim.decision_every
    cut = (
        np.array([lead_switch_step(draw_scenario(i, cfg, [family]), cfg) // k for i in ids])
        if family == "cut_in"
        else np.full(B, -1)
    )
    return {
        "obs": np.concatenate(rows_obs),
        "true": np.concatenate(rows_true),
        "t": np.concatenate(rows_t),
        "ep": np.concatenate(rows_ep),
        "cut": cut,
    }


def auc(y: np.ndarray, s: np.ndarray) -> float:
    from sklearn.metrics import roc_auc_score

    return float(roc_auc_score(y, s)) if 0 < y.sum() < len(y) else float("nan")


def main() -> None:
    from sklearn.ensemble import HistGradientBoostingClassifier
    from sklearn.linear_model import LogisticRegression
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from pipelines.agents.policy import greedy_from
    from pipelines.seeds import scenario_ids
    from pipelines.sim.core import APPLIED_NAMES, N_BASE_OBS, OBS_NAMES, OBS_SCALE, THETA, observation_of

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policy", nargs="+", metavar="NAME=DIR")
    ap.add_argument("--scenarios", type=int, default=200, help="tuning scenarios per family and condition")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    cfg = load_config(None, {"agent": {"drowsiness": "scripted"}})
    names = observation_of(cfg)
    if "command_1_ago" not in names:
        sys.exit("agent_theta_leak: the profile's observation has no history (sim.observation.history: 0)")
    thr, brk, newest = names.index(APPLIED_NAMES[0]), names.index(APPLIED_NAMES[1]), names.index("command_1_ago")
    paper = [i for i in range(N_BASE_OBS) if i != THETA]  # ego speed, previous action, d_rel, v_rel
    history = [i for i in range(len(names)) if i != THETA]
    no_pedals = [i for i in history if names[i] not in APPLIED_NAMES]  # the commands without the pedals
    EGO_V, D_REL = OBS_NAMES.index("ego_speed"), OBS_NAMES.index("d_rel")  # noqa: N806
    lag = int(round(cfg.sim.drowsiness.delay_s / (cfg.sim.dt * cfg.sim.decision_every)))
    ids = scenario_ids("tuning", cfg.seed, args.scenarios)
    half = np.arange(len(ids)) % 2 == 0  # probe fitted on even scenarios, scored on odd ones
    rows = []
    for spec in args.policy:
        if "=" not in spec or not Path(spec.split("=", 1)[1]).is_dir():
            sys.exit(f"agent_theta_leak: {spec!r}: expected NAME=DIR, DIR a policy's artefact directory")
        name, path = spec.split("=", 1)
        policy = greedy_from(path, cfg)
        parts = []
        for family in FAMILIES:
            for condition in ("drowsy", "alert"):
                d = drive(cfg, policy, ids, family, condition)
                d["family"] = family
                parts.append(d)
        X = np.concatenate([p["obs"] for p in parts])
        y = np.concatenate([p["true"] for p in parts])
        train = np.concatenate([half[p["ep"]] for p in parts])
        at_cut = np.concatenate([p["t"] == p["cut"][p["ep"]] for p in parts])
        fam = np.concatenate([np.full(len(p["t"]), p["family"]) for p in parts])
        # the rule: the applied pedals against the newest command (throttle - brake)
        rule = np.abs((X[:, thr] - X[:, brk]) - X[:, newest])
        # when the delay is visible at all: the newest command differs from the one `lag` ago
        older = f"command_{lag}_ago"
        moving = X[:, newest] != X[:, names.index(older)] if older in names else np.full(len(y), np.nan)
        scores = {"rule": rule}
        probes = (
            ("paper", paper, lambda: make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))),
            ("history", history, lambda: make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))),
            # a nonlinear probe: the delay shows in interactions (pedals against commands)
            ("paper_gb", paper, lambda: HistGradientBoostingClassifier(random_state=0)),
            ("history_gb", history, lambda: HistGradientBoostingClassifier(random_state=0)),
            ("history_no_pedals_gb", no_pedals, lambda: HistGradientBoostingClassifier(random_state=0)),
        )
        for label, cols, make in probes:
            probe = make()
            probe.fit(X[train][:, cols], y[train])
            scores[label] = probe.predict_proba(X[:, cols])[:, 1]
        test = ~train
        row = {
            "policy": name,
            "steps": int(test.sum()),
            "drowsy_share": round(float(y[test].mean()), 3),
            "changing_share": round(float(np.nanmean(moving[test])), 3),
        }
        for label, s in scores.items():
            row[f"auc_{label}"] = round(auc(y[test], s[test]), 3)
            row[f"auc_{label}_at_cut"] = round(auc(y[test & at_cut], s[test & at_cut]), 3)
        for family in FAMILIES:
            m = test & (fam == family)
            row[f"auc_history_gb_{family}"] = round(auc(y[m], scores["history_gb"][m]), 3)
        # does the policy itself drive differently when drowsy? its time headway at the cut-in
        headway = X[:, D_REL] * OBS_SCALE[D_REL] / np.maximum(X[:, EGO_V] * OBS_SCALE[EGO_V], 1.0)
        for condition, is_drowsy in (("drowsy", True), ("alert", False)):
            m = at_cut & (y == is_drowsy)
            row[f"headway_at_cut_{condition}_s"] = round(float(np.median(headway[m])), 3)
        rows.append(row)
        print(", ".join(f"{k} {v}" for k, v in row.items()), flush=True)
    if args.out:
        pd.DataFrame(rows).to_csv(args.out, index=False)


if __name__ == "__main__":
    main()
