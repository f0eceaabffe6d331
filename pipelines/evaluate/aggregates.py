"""Policies across training seeds the way the field now reports RL results (Agarwal et al.,
NeurIPS 2021; estimators in ``pipelines/rlstats.py``).

A suite's **tasks** are its (family, condition) cells; a policy's **runs** are its training
seeds (a rule-based policy is one run: it has no training variance, so its intervals have no
width). Each entry of the ``(runs, tasks)`` matrix is the run's success rate on the task's
evaluation scenarios. From the matrices: IQM, mean, median and optimality gap with stratified
bootstrap intervals; the probability that ``evaluate.aggregates.reference`` improves on every
other policy; the performance profile (share of runs x tasks above each success threshold).
The per-seed tables with t intervals stay beside these.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .. import rlstats
from ..config import require, validates
from ..settings import Settings

METRICS = ("success_paper", "success_ours")


@dataclass(frozen=True)
class Aggregates:
    """``estimates``: per suite, metric, policy and estimator, the value and interval;
    ``improvement``: P(reference > other) per suite, metric and other policy; ``profiles``: the
    performance profile per suite, metric, policy and τ."""

    estimates: pd.DataFrame
    improvement: pd.DataFrame
    profiles: pd.DataFrame


@validates
def validate(cfg: Settings) -> None:
    a = cfg.evaluate.aggregates
    require(
        isinstance(a.metrics, list) and len(a.metrics) >= 1 and set(a.metrics) <= set(METRICS),
        "evaluate.aggregates.metrics",
        f"a list among {', '.join(METRICS)}",
        a.metrics,
    )
    require(isinstance(a.reps, int) and a.reps >= 100, "evaluate.aggregates.reps", "an integer of at least 100", a.reps)
    require(0 < a.confidence < 1, "evaluate.aggregates.confidence", "in (0, 1)", a.confidence)
    require(
        0 <= a.profile_tau_min < a.profile_tau_max <= 1,
        "evaluate.aggregates.profile_tau_min / profile_tau_max",
        "0 <= min < max <= 1 (success rates)",
        [a.profile_tau_min, a.profile_tau_max],
    )
    from .settings import known_policies

    require(a.reference in known_policies(cfg), "evaluate.aggregates.reference", "a policy name", a.reference)
    require(
        isinstance(a.profile_points, int) and a.profile_points >= 2,
        "evaluate.aggregates.profile_points",
        "an integer of at least 2",
        a.profile_points,
    )


def score_matrices(df: pd.DataFrame, suite: str, metric: str) -> tuple[dict[str, np.ndarray], list[str]]:
    """{policy: (runs, tasks) success rates} for one suite, and the task names ("family/condition").
    A policy missing a task (it never met that family) is left out rather than scored on fewer tasks."""
    sub = df[df.suite == suite]
    cells = sub.groupby(["policy", "agent_seed", "kind", "condition"], sort=True)[metric].mean()
    tasks = sorted({(k, c) for _, _, k, c in cells.index})
    out = {}
    for policy in dict.fromkeys(sub.policy):
        per = cells.loc[policy].unstack(["kind", "condition"])
        if per.shape[1] != len(tasks) or per.isna().any().any():
            continue
        out[policy] = per[tasks].to_numpy(dtype=float)
    return out, [f"{k}/{c}" for k, c in tasks]


def _rng(seed: int, *names: str) -> np.random.Generator:
    """A bootstrap stream per (seed, suite, metric, policy ...): adding a policy leaves the others' intervals."""
    return np.random.default_rng([seed, *(zlib.crc32(n.encode()) for n in names)])


def aggregates(df: pd.DataFrame, cfg: Settings) -> Aggregates:
    """Every aggregate of the evaluation's per-episode rows (see the module docstring)."""
    a = cfg.evaluate.aggregates
    taus = np.linspace(a.profile_tau_min, a.profile_tau_max, a.profile_points)
    est, imp, prof = [], [], []
    for suite in dict.fromkeys(df.suite):
        for metric in a.metrics:
            mats, tasks = score_matrices(df, suite, metric)
            for policy, m in mats.items():
                base = {"suite": suite, "metric": metric, "policy": policy, "runs": m.shape[0], "tasks": len(tasks)}
                for name, fn in rlstats.AGGREGATES.items():
                    point, lo, hi = rlstats.interval(
                        m, fn, a.reps, a.confidence, _rng(cfg.seed, suite, metric, policy, name)
                    )
                    est.append({**base, "estimator": name, "value": float(point), "low": float(lo), "high": float(hi)})
                point, lo, hi = rlstats.interval(
                    m,
                    lambda s: rlstats.score_distribution(s, taus),
                    a.reps,
                    a.confidence,
                    _rng(cfg.seed, suite, metric, policy, "profile"),
                )
                prof += [
                    {**base, "tau": round(float(t), 6), "fraction": float(p), "low": float(l), "high": float(h)}
                    for t, p, l, h in zip(taus, point, lo, hi)
                ]
            ref = mats.get(a.reference)
            if ref is None:
                continue
            for other, m in mats.items():
                if other == a.reference:
                    continue
                prob, p_lo, p_hi = rlstats.improvement_interval(
                    ref, m, a.reps, a.confidence, _rng(cfg.seed, suite, metric, a.reference, other)
                )
                imp.append(
                    {
                        "suite": suite,
                        "metric": metric,
                        "policy": a.reference,
                        "other": other,
                        "runs": ref.shape[0],
                        "other_runs": m.shape[0],
                        "tasks": len(tasks),
                        "probability_of_improvement": prob,
                        "low": p_lo,
                        "high": p_hi,
                    }
                )
    return Aggregates(pd.DataFrame(est), pd.DataFrame(imp), pd.DataFrame(prof))


def markdown(agg: Aggregates, cfg: Settings) -> list[str]:
    """The report's section: per suite, IQM and optimality gap with intervals, P(improvement)."""
    if agg.estimates.empty:
        return []
    a = cfg.evaluate.aggregates
    pct = f"{100 * a.confidence:g} %"
    out = [
        "## Across training seeds, as Agarwal et al. (2021) ask",
        "",
        f"Tasks: a suite's (family, condition) cells; runs: training seeds (a rule-based policy is one run, so its "
        f"interval has no width). IQM = 25 % trimmed mean of all runs x tasks success rates; optimality gap = "
        f"1 - mean success; {pct} stratified-bootstrap percentile intervals ({a.reps} resamples of runs within "
        f"each task). P(improvement) = P({a.reference} > other) per task (Mann-Whitney), averaged over tasks.",
        "",
    ]
    e = agg.estimates
    for (suite, metric), g in e.groupby(["suite", "metric"], sort=False):
        out += [
            f"### Suite `{suite}`, {metric}",
            "",
            "| policy | runs | IQM | mean | median | optimality gap | "
            + (f"P({a.reference} > policy) |" if not agg.improvement.empty else ""),
            "|---|---:|---|---|---|---|" + ("---|" if not agg.improvement.empty else ""),
        ]
        imp = agg.improvement
        imp = imp[(imp.suite == suite) & (imp.metric == metric)].set_index("other") if not imp.empty else imp
        for policy, p in g.groupby("policy", sort=False):
            r = p.set_index("estimator")
            cells = [
                f"{r.value[k]:.4f} [{r.low[k]:.4f}, {r.high[k]:.4f}]"
                for k in ("iqm", "mean", "median", "optimality_gap")
            ]
            line = f"| {policy} | {int(p.runs.iloc[0])} | " + " | ".join(cells) + " |"
            if not agg.improvement.empty:
                if policy in imp.index:
                    q = imp.loc[policy]
                    line += f" {q.probability_of_improvement:.3f} [{q.low:.3f}, {q.high:.3f}] |"
                else:
                    line += " — |"
            out.append(line)
        out.append("")
    return out


def plot_profiles(agg: Aggregates, path: Path, metric: str) -> None:
    """One panel per suite: the share of runs x tasks above each τ with its band; one colour per policy."""
    from ..plotting import pyplot

    prof = agg.profiles[agg.profiles.metric == metric]
    if prof.empty:
        return
    plt = pyplot()
    suites = list(dict.fromkeys(prof.suite))
    fig, axes = plt.subplots(1, len(suites), figsize=(6 * len(suites), 4.2), squeeze=False)
    policies = list(dict.fromkeys(prof.policy))
    palette = plt.get_cmap("tab10" if len(policies) <= 10 else "tab20")
    for ax, suite in zip(axes[0], suites):
        for i, policy in enumerate(policies):
            g = prof[(prof.suite == suite) & (prof.policy == policy)]
            if g.empty:
                continue
            ax.plot(g.tau, g.fraction, color=palette(i), label=policy, drawstyle="steps-post")
            ax.fill_between(g.tau, g.low, g.high, color=palette(i), alpha=0.12, step="post")
        ax.set(xlabel=f"{metric} threshold τ", ylabel="share of runs x tasks above τ", title=f"suite {suite}")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Performance profiles (runs: training seeds; tasks: family x condition)", fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)
