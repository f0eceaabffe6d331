"""The evaluation's statistics: per policy and condition, per family, across training seeds, the θ ablation."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..stats import mcnemar, t_interval, wilcoxon_p, wilson


@dataclass(frozen=True)
class Tables:
    """What ``evaluation.md`` and the CSVs are made of (``tables(df)``)."""

    summary: pd.DataFrame
    paired: pd.DataFrame
    families: pd.DataFrame
    seeds: pd.DataFrame
    ablation: pd.DataFrame


def summarise(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Per (suite, policy, condition), pooled over training seeds; paired drowsy - alert tests."""

    rows = []
    for (suite, pol, cond), g in df.groupby(["suite", "policy", "condition"], sort=False):
        n = len(g)
        row = {"suite": suite, "policy": pol, "condition": cond, "episodes": n, "seeds": int(g.agent_seed.nunique())}
        for col in ("success_paper", "success_ours"):
            k = int(g[col].sum())
            lo, hi = wilson(k, n)
            row[col] = k / n
            row[f"{col}_ci"] = f"[{lo:.3f}, {hi:.3f}]"
        row.update(
            {
                "collisions": int(g.collision.sum()),
                "time_below_dmin_total_s": round(g.time_below_dmin_s.sum(), 2),
                "time_below_dmin_mean_s": round(g.time_below_dmin_s.mean(), 3),
                "mean_following_distance_m": round(g.mean_following_distance_m.mean(), 2),
                "mean_brake": round(g.mean_brake.mean(), 3),
                "mean_throttle": round(g.mean_throttle.mean(), 3),
                "return_mean": round(g["return"].mean(), 1),
                "return_median": round(g["return"].median(), 1),
                "acceleration_s": round(g.acceleration_s.mean(), 2),
                "braking_s": round(g.braking_s.mean(), 2),
                "following_s": round(g.following_s.mean(), 2),
                "min_ttc_median_s": round(g.min_ttc_s.median(), 2),
                "min_ttc_p5_s": round(g.min_ttc_s.quantile(0.05), 2),
                "rms_jerk": round(g.rms_jerk.mean(), 3),
                "brake_changes": round(g.brake_changes.mean(), 3),
                "drowsy_detected_fraction": round(g.drowsy_detected_fraction.mean(), 3),
            }
        )
        rows.append(row)
    paired = []
    for (suite, pol), g in df.groupby(["suite", "policy"], sort=False):
        d = g[g.condition == "drowsy"].set_index(["scenario_id", "agent_seed"])
        a = g[g.condition == "alert"].set_index(["scenario_id", "agent_seed"]).loc[d.index]
        for col in ("return", "time_below_dmin_s", "mean_following_distance_m", "mean_brake", "acceleration_s"):
            diff = d[col] - a[col]
            p = wilcoxon_p(d[col], a[col])
            paired.append(
                {
                    "suite": suite,
                    "policy": pol,
                    "metric": col,
                    "drowsy_minus_alert_mean": round(float(diff.mean()), 4),
                    "wilcoxon_p": p,
                }
            )
    return pd.DataFrame(rows), pd.DataFrame(paired)


def per_family(df: pd.DataFrame) -> pd.DataFrame:
    g = df.groupby(["suite", "kind", "policy", "condition"], sort=False)
    out = g.agg(
        episodes=("collision", "size"),
        success_paper=("success_paper", "mean"),
        success_ours=("success_ours", "mean"),
        collisions=("collision", "sum"),
        time_below_dmin_mean_s=("time_below_dmin_s", "mean"),
    ).reset_index()
    return out.round({"success_paper": 4, "success_ours": 4, "time_below_dmin_mean_s": 3})


# the values each per-seed quantity can take (its interval is clipped to them)
RANGES = {
    "success_paper": (0.0, 1.0),
    "success_ours": (0.0, 1.0),
    "time_below_dmin_s": (0.0, np.inf),
    "ret": (-np.inf, np.inf),
}


def across_seeds(df: pd.DataFrame) -> pd.DataFrame:
    """Learned agents: per-seed results and their mean with a 95 % t interval across seeds,
    clipped to the values each can take."""
    rows = []
    learned = df[df.agent_seed >= 0]
    for (suite, pol, cond), g in learned.groupby(["suite", "policy", "condition"], sort=False):
        per_seed = g.groupby("agent_seed").agg(
            success_paper=("success_paper", "mean"),
            success_ours=("success_ours", "mean"),
            time_below_dmin_s=("time_below_dmin_s", "mean"),
            ret=("return", "mean"),
        )
        row = {"suite": suite, "policy": pol, "condition": cond, "seeds": len(per_seed)}
        for col, bounds in RANGES.items():
            m, lo, hi = t_interval(per_seed[col], bounds)
            name = "return" if col == "ret" else col
            row[f"{name}_mean"], row[f"{name}_ci_low"], row[f"{name}_ci_high"] = round(m, 4), round(lo, 4), round(hi, 4)
        row["per_seed_success_paper"] = " / ".join(f"{v:.3f}" for v in per_seed.success_paper)
        row["per_seed_success_ours"] = " / ".join(f"{v:.3f}" for v in per_seed.success_ours)
        rows.append(row)
    return pd.DataFrame(rows)


def ablation(
    df: pd.DataFrame,
    agent: str = "dd-dqn",
    blind: str = "dd-dqn-blind",
    references: tuple[str, ...] = ("dd-dqn-blind", "idm", "idm-aware"),
) -> pd.DataFrame:
    """The paper's thesis on the stress suite, drowsy condition: does seeing θ help? Paired per
    (scenario, training seed) against the blind agent (the same seeds); against a rule-based
    reference, per scenario with the agent's first training seed only (pooling the seeds would
    count each reference episode several times and overstate the evidence)."""

    sub = df[(df.suite == "stress") & (df.condition == "drowsy")]
    if agent not in set(sub.policy):
        return pd.DataFrame()
    a = sub[sub.policy == agent]
    rows = []
    for ref in references:
        r = sub[sub.policy == ref]
        if r.empty:
            continue
        if ref == blind:
            m, seeds = a.merge(r, on=["scenario_id", "agent_seed"], suffixes=("", "_ref")), "all"
        else:
            first = a.agent_seed.min()
            m, seeds = a[a.agent_seed == first].merge(r, on="scenario_id", suffixes=("", "_ref")), str(first)
        for kind in ["all"] + sorted(set(m.kind)):
            mm = m if kind == "all" else m[m.kind == kind]
            n01, n10, p = mcnemar(mm.success_paper.to_numpy(), mm.success_paper_ref.to_numpy())
            diff = mm.time_below_dmin_s - mm.time_below_dmin_s_ref
            pw = wilcoxon_p(mm.time_below_dmin_s, mm.time_below_dmin_s_ref)
            rows.append(
                {
                    "agent": agent,
                    "reference": ref,
                    "agent_seeds": seeds,
                    "family": kind,
                    "pairs": len(mm),
                    "agent_success": round(float(mm.success_paper.mean()), 4),
                    "reference_success": round(float(mm.success_paper_ref.mean()), 4),
                    "agent_only_success": n01,
                    "reference_only_success": n10,
                    "mcnemar_p": p,
                    "below_dmin_diff_mean_s": round(float(diff.mean()), 3),
                    "wilcoxon_p": pw,
                }
            )
    return pd.DataFrame(rows)


def tables(df: pd.DataFrame) -> Tables:
    """Every table of the evaluation from its per-episode rows."""
    summary, paired = summarise(df)
    return Tables(summary, paired, per_family(df), across_seeds(df), ablation(df))
