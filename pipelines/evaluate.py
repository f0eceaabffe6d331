"""``drowsy evaluate``: paired drowsy / alert evaluation of braking policies on fresh scenarios.

Scenarios come from the evaluation stream (``pipelines/seeds.py``), which nothing else
uses. Each runs twice per policy and training seed: drowsy (a DEW segment of the
detector's timeline: the driver is truly drowsy, θ is what the detector said) and alert
(an NSRW segment), so the two conditions are matched pairs. With
``sim.drowsiness.impairment_from: true`` the executed action is delayed whenever the
driver is truly drowsy, whatever θ says; ``--drowsiness scripted`` sets θ to the truth
(no detector errors), the setting of the feasibility check.

Both suites are reported (``--suite paper|stress|all``), per family. Success has two
definitions: the paper's (no collision within the episode) and ours, which also needs
the ego to keep up (distance travelled at least ``sim.keep_up_fraction`` of the lead's).
Learned agents are reported per training seed and across seeds (mean and 95 % t
interval); the θ ablation (``dd-dqn-blind``) is compared with DD-DQN and IDM by paired
McNemar tests on success and Wilcoxon tests on time below d_min.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .cache import Artifact, ArtifactStore
from .errors import DrowsyError
from .plotting import pyplot
from .progress import Progress, ensure
from .rollout import evaluation_seeds, run_episodes
from .sim.controllers import BASELINES, make_baseline
from .sim.scenarios import draw_scenario, suite_kinds
from .stages import cache_params, stage_function
from .stats import mcnemar, t_interval, wilcoxon_p, wilson
from .threads import released

STAGE = "evaluate"
SUITES = ["paper", "stress"]
PAPER = {
    "success_paper": 0.999,
    "mean_following_distance_m": (22.89, 22.90),
    "mean_brake": (0.28, 0.25),
    "return_mean": 1220,
    "return_median": 1217,
    "time_below_dmin_total_s": 0.9,
}


def validate(cfg: dict, suite: str, n_scenarios: int) -> None:
    """The evaluation's settings and arguments, before any work."""
    from .config import require
    from .sim.core import validate as validate_sim

    validate_sim(cfg)
    e = cfg["evaluate"]
    suites_for(suite)
    require(n_scenarios >= 1, "--scenarios / evaluate.scenarios", "at least 1", n_scenarios)
    require(e["batch"] >= 1, "evaluate.batch", "at least 1", e["batch"])
    require(e["n_jobs"] >= 0, "evaluate.n_jobs", "0 (all cores) or a positive count", e["n_jobs"])
    require(
        e["drowsiness"] in ("detector", "scripted"),
        "evaluate.drowsiness / --drowsiness",
        "detector or scripted",
        e["drowsiness"],
    )
    require(
        e["phase_speed_tolerance_mps"] >= 0,
        "evaluate.phase_speed_tolerance_mps",
        "non-negative",
        e["phase_speed_tolerance_mps"],
    )
    require(
        set(e["robustness_suites"]) <= set(SUITES),
        "evaluate.robustness_suites",
        f"names among {SUITES}",
        e["robustness_suites"],
    )
    require(e["robustness_scenarios"] >= 1, "evaluate.robustness_scenarios", "at least 1", e["robustness_scenarios"])
    hard = hard_fraction(cfg)
    if hard < e["hard_fraction_min"]:
        raise DrowsyError(
            f"the paper suite's mix has {hard:.1%} hard decelerations + emergency stops, below "
            f"evaluate.hard_fraction_min ({e['hard_fraction_min']:.0%}); raise their "
            "sim.scenario.weights"
        )
    step = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    for d in e["delays_s"]:
        require(
            d >= 0 and abs(d / step - round(d / step)) < 1e-9,
            "evaluate.delays_s",
            f"non-negative multiples of the decision step ({step:g} s)",
            e["delays_s"],
        )
    kinds = cfg["sim"]["scenario"]["kinds"]
    require(
        isinstance(e["heldout_families"], list)
        and set(e["heldout_families"]) <= set(kinds)
        and len(set(kinds) - set(e["heldout_families"])) >= 1,
        "evaluate.heldout_families",
        f"a list of families from sim.scenario.kinds ({', '.join(kinds)}), leaving at least one to train on",
        e["heldout_families"],
    )
    from .agents.settings import ALGOS

    require(e["heldout_algo"] in ALGOS, "evaluate.heldout_algo", f"one of {', '.join(ALGOS)}", e["heldout_algo"])
    require(
        all(0 < m <= 1.5 for m in e["frictions"].values()),
        "evaluate.frictions",
        "friction coefficients in (0, 1.5]",
        e["frictions"],
    )


def hard_fraction(cfg: dict) -> float:
    """Expected share of hard decelerations + emergency stops in the paper suite (from the weights)."""
    s = cfg["sim"]["scenario"]
    w = {k: (s["weights"][s["kinds"].index(k)] if k in s["kinds"] else 1.0) for k in s["suites"]["paper"]}
    return (w.get("hard_decel", 0.0) + w.get("emergency_stop", 0.0)) / max(sum(w.values()), 1e-12)


def suites_for(suite: str) -> list[str]:
    if suite not in SUITES + ["all"]:
        raise DrowsyError(f"--suite {suite!r}: expected paper, stress or all")
    return SUITES if suite == "all" else [suite]


def resolve_policies(cfg: dict, names: list[str], agent_runs: dict) -> dict:
    """{name: {training seed (-1 for rule-based): policy}}."""
    from .agents.policy import greedy_from

    out = {}
    for name in names:
        if name in BASELINES:
            out[name] = {-1: make_baseline(name, cfg)}
        elif name in agent_runs:
            out[name] = {seed: greedy_from(art, cfg) for seed, art in agent_runs[name].items()}
        elif Path(name).is_dir():
            out[name] = {-1: greedy_from(Path(name), cfg)}
        else:
            raise DrowsyError(
                f"unknown policy '{name}' (expected one of {', '.join(known_policies(cfg))} "
                "or a policy artefact directory)"
            )
    return out


def known_policies(cfg: dict) -> list[str]:
    from .agents.settings import ALGOS

    return list(ALGOS) + BASELINES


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


def _md_table(df: pd.DataFrame, cols: list[str]) -> list[str]:
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        out.append(
            "| "
            + " | ".join(
                f"{r[c]:.3g}"
                if isinstance(r[c], float) and c.endswith("_p")
                else (f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]))
                for c in cols
            )
            + " |"
        )
    return out


def markdown(
    table,
    paired,
    families,
    seeds_table,
    abl,
    mix: dict,
    n: int,
    source: str,
    impairment: str,
    robust: pd.DataFrame | None,
) -> str:
    cols = [
        "policy",
        "condition",
        "seeds",
        "success_paper",
        "success_paper_ci",
        "success_ours",
        "success_ours_ci",
        "collisions",
        "time_below_dmin_mean_s",
        "mean_following_distance_m",
        "mean_brake",
        "return_mean",
        "acceleration_s",
        "braking_s",
        "following_s",
        "min_ttc_p5_s",
    ]
    out = [
        f"# Evaluation: {n} scenarios per suite x 2 conditions per policy and training seed",
        "",
        f"Drowsiness: {source}; the reaction delay follows {impairment}.",
        "",
        "success_paper = no collision within the episode; success_ours = no collision *and* kept up with the "
        "lead (95 % Wilson intervals over all episodes of all training seeds). Phases (s per episode) follow "
        "the paper's rules on the true relative speed and gap.",
        "",
    ]
    for suite in dict.fromkeys(table.suite):
        out += [f"## Suite `{suite}`", "", "Mix: " + ", ".join(f"{k} {v:.1%}" for k, v in mix[suite].items()), ""]
        t = table[table.suite == suite]
        out += _md_table(t, cols) + [""]
        if suite == "paper":
            out += [
                "Paper (DD-DQN): success 99.9 %, following 22.89 / 22.90 m, brake 0.28 / 0.25 (drowsy / alert), "
                "return mean/median 1220/1217, 0.9 s below d_min in 30,000 s.",
                "",
            ]
        f = families[families.suite == suite]
        piv = f.pivot_table(index=["policy", "condition"], columns="kind", values="success_paper", sort=False)
        out += [
            f"### Success (paper definition) per family, suite `{suite}`",
            "",
            "| policy | condition | " + " | ".join(piv.columns) + " |",
            "|" + "---|" * (len(piv.columns) + 2),
        ]
        for (pol, cond), r in piv.iterrows():
            out.append(f"| {pol} | {cond} | " + " | ".join(f"{v:.3f}" for v in r) + " |")
        out.append("")
    if not seeds_table.empty:
        out += ["## Learned agents across training seeds (mean, 95 % t interval clipped to [0, 1] for rates)", ""]
        out += _md_table(
            seeds_table,
            [
                "suite",
                "policy",
                "condition",
                "seeds",
                "success_paper_mean",
                "success_paper_ci_low",
                "success_paper_ci_high",
                "per_seed_success_paper",
                "per_seed_success_ours",
                "time_below_dmin_s_mean",
                "return_mean",
            ],
        ) + [""]
    if not abl.empty:
        out += [
            "## Does seeing θ help? Stress suite, drowsy condition",
            "",
            "Paired McNemar (exact) on success, Wilcoxon on time below d_min; `agent_only_success` counts pairs "
            "the agent survived and the reference did not. Against the blind agent the pairs are (scenario, "
            "training seed); against rule-based policies, scenarios of the agent's first training seed.",
            "",
        ]
        out += _md_table(
            abl,
            [
                "reference",
                "agent_seeds",
                "family",
                "pairs",
                "agent_success",
                "reference_success",
                "agent_only_success",
                "reference_only_success",
                "mcnemar_p",
                "below_dmin_diff_mean_s",
                "wilcoxon_p",
            ],
        ) + [""]
    out += [
        "## Paired drowsy - alert differences (Wilcoxon signed-rank)",
        "",
        "| suite | policy | metric | mean difference | p |",
        "|---|---|---|---:|---:|",
    ]
    for _, r in paired.iterrows():
        out.append(f"| {r.suite} | {r.policy} | {r.metric} | {r.drowsy_minus_alert_mean:+.4f} | {r.wilcoxon_p:.3g} |")
    if robust is not None and not robust.empty:
        held = robust[robust.study == "heldout_family"]
        robust = robust[robust.study != "heldout_family"]
        out += ["", "## Robustness (drowsy condition)", ""]
        out += _md_table(
            robust, ["suite", "study", "value", "policy", "success_paper", "success_ours", "time_below_dmin_s"]
        )
        if not held.empty:
            out += [
                "",
                "## Held-out family (generalisation to a scenario family never seen in training)",
                "",
                "The same algorithm and seed, trained on the whole mix and on the mix without the family "
                "(neither its training nor its policy selection met it), on that family's evaluation scenarios.",
                "",
            ]
            out += _md_table(
                held.rename(columns={"suite": "family"}),
                ["family", "value", "policy", "success_paper", "success_ours", "time_below_dmin_s"],
            )
    return "\n".join(out) + "\n"


def plot_dynamics(traces: dict, path: Path, step_s: float, title: str) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    gap_top = 0.0
    for cond, color in (("alert", "tab:blue"), ("drowsy", "tab:orange")):
        tr = traces.get(cond)
        if not tr or tr["ego_speed"].shape[1] == 0:
            continue
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        v = tr["ego_speed"]
        axes[0].plot(t, np.nanmean(v, 1), color=color, label=f"ego speed ({cond})")
        # bands stay inside the physical range: a speed is >= 0, a command in [0, 1]
        axes[0].fill_between(
            t,
            np.clip(np.nanmean(v, 1) - np.nanstd(v, 1), 0, None),
            np.nanmean(v, 1) + np.nanstd(v, 1),
            color=color,
            alpha=0.2,
        )
        g = tr["gap"]
        lo, hi = np.nanpercentile(g, 10, axis=1), np.nanpercentile(g, 90, axis=1)
        axes[1].plot(t, np.nanmean(g, 1), color=color, label=f"relative distance ({cond}, mean)")
        axes[1].fill_between(t, lo, hi, color=color, alpha=0.15, label=f"10-90th percentile ({cond})")
        gap_top = max(gap_top, float(np.nanmax(hi)))
        for key, ls in (("throttle", "-"), ("brake", "--")):
            m, sd = np.nanmean(tr[key], 1), np.nanstd(tr[key], 1)
            axes[2].plot(t, m, ls, color=color, label=f"{key} ({cond})")
            axes[2].fill_between(t, np.clip(m - sd, 0, 1), np.clip(m + sd, 0, 1), color=color, alpha=0.1)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("gap (m)")
    if np.isfinite(gap_top) and gap_top > 0:
        axes[1].set_ylim(0, gap_top * 1.05)  # the band's scale, not the outliers': the means stay readable
    axes[2].set_ylim(-0.02, 1.02)
    axes[2].set(ylabel="command (0-1)", xlabel="time (s)")
    axes[0].set_title(title)
    for a in axes:
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=8, ncols=2)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def plot_pair(alert: dict, drowsy: dict, path: Path, step_s: float, title: str) -> None:
    import textwrap

    plt = pyplot()
    fig, axes = plt.subplots(2, 1, figsize=(10, 7.0), sharex=True)
    # the long description once, wrapped to the figure's width; the panels keep short titles
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=9)
    for ax, tr, name in ((axes[0], alert, "(a) alert driver"), (axes[1], drowsy, "(b) drowsy driver")):
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        ax.plot(t, tr["ego_speed"], label="ego speed (m/s)")
        ax.plot(t, tr["lead_speed"], label="lead speed (m/s)")
        ax.plot(t, np.clip(tr["gap"], 0, None) / 4, "k:", lw=0.8, label="gap / 4 (m)")
        ax2 = ax.twinx()
        ax2.plot(t, tr["throttle"], "g-", lw=0.8, label="throttle")
        ax2.plot(t, tr["brake"], "r-", lw=0.8, label="brake")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("command (0-1)")
        th = np.nan_to_num(tr["theta_detected"]) > 0.5
        # θ comes from the detector's timeline of a real (synthetic) drive: in the alert run it is
        # a false alarm, which the panel says rather than leaving the shading unexplained
        kind = "false alarms" if name.startswith("(a)") else "detections"
        ax.fill_between(
            t,
            0,
            1,
            where=th,
            transform=ax.get_xaxis_transform(),
            color="orange",
            alpha=0.15,
            label=f"θ = 1 (detector; {kind}, {th.mean() * 100:.0f} % of the time)",
        )
        ax.set(ylabel="speed (m/s)", title=name)
        ax.legend(loc="upper left", fontsize=8)
        ax2.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def check_policies(cfg: dict, policies: list[str]) -> None:
    """Policy names are checked before any upstream work."""
    known = known_policies(cfg)
    for name in policies:
        if name not in known and not Path(name).is_dir():
            raise DrowsyError(
                f"--policies: unknown policy '{name}' (expected one of {', '.join(known)} "
                "or a policy artefact directory)"
            )


@stage_function(STAGE)
def evaluate(
    cfg: dict,
    store: ArtifactStore,
    policies: list[str],
    agent_runs: dict,
    n_scenarios: int,
    provider=None,
    provider_key: str = "scripted",
    *,
    suite: str = "all",
    force: bool = False,
    progress: Progress | None = None,
    heldout_runs: dict | None = None,
) -> Artifact:
    """The paired evaluation (and, with ``evaluate.robustness``, the robustness studies and, given
    ``heldout_runs`` ({family: agent artefact trained without it}), the held-out-family study)."""
    progress = ensure(progress)
    validate(cfg, suite, n_scenarios)
    heldout_runs = heldout_runs or {}
    check_policies(cfg, policies)
    suites = suites_for(suite)
    seeds = evaluation_seeds(cfg, n_scenarios)
    mix = {}
    for su in suites:
        kinds = suite_kinds(cfg, su)
        mix[su] = pd.Series([draw_scenario(s, cfg, kinds).kind for s in seeds]).value_counts(normalize=True).to_dict()
    paper_hard = hard_fraction(cfg)
    resolved = resolve_policies(cfg, policies, agent_runs)
    params = cache_params(cfg, STAGE, policies=policies, n=n_scenarios, suites=suites, drowsiness=provider_key)
    inputs = {f"{p}/{s}": art.key for p in policies if p in agent_runs for s, art in agent_runs[p].items()}
    inputs.update({f"heldout/{f}": art.key for f, art in sorted(heldout_runs.items())})
    step_s = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    batch = cfg["evaluate"]["batch"]
    impairment = (
        "the driver's true state"
        if cfg["sim"]["drowsiness"]["impairment_from"] == "true"
        else "the detector's θ (paper)"
    )

    def build(tmp: Path) -> dict:
        rows, dyn = [], {}
        tasks = [
            (su, name, agent_seed, cond, a, a == 0 and name == policies[0] and agent_seed == min(by_seed))
            for su in suites
            for name, by_seed in resolved.items()
            for agent_seed in by_seed
            for cond in ("drowsy", "alert")
            for a in range(0, len(seeds), batch)
        ]
        jobs = [
            (resolved[name][agent_seed], seeds[a : a + batch], cond, suite_kinds(cfg, su), batch if first else 0)
            for su, name, agent_seed, cond, a, first in tasks
        ]
        with progress.task(
            f"evaluate: {len(policies)} policies x {n_scenarios} x 2 x {len(suites)} suite(s)", total=len(tasks)
        ) as adv:
            for (su, name, agent_seed, cond, _, first), (part, traces) in zip(
                tasks, rollouts(cfg, provider, jobs, adv)
            ):
                rows += [dict(r, policy=name, agent_seed=agent_seed, suite=su) for r in part]
                if first:
                    dyn[(su, cond)] = traces
        df = pd.DataFrame(rows)
        df.to_csv(tmp / "evaluation.csv", index=False)
        table, paired = summarise(df)
        families, seeds_table, abl = per_family(df), across_seeds(df), ablation(df)
        table.to_csv(tmp / "evaluation_summary.csv", index=False)
        paired.to_csv(tmp / "evaluation_paired.csv", index=False)
        families.to_csv(tmp / "evaluation_families.csv", index=False)
        seeds_table.to_csv(tmp / "evaluation_seeds.csv", index=False)
        abl.to_csv(tmp / "evaluation_ablation.csv", index=False)
        source = (
            "detector timelines (DEW segments: drowsy driver, NSRW segments: alert driver)"
            if provider is not None
            else "scripted (θ = the driver's true state)"
        )
        robust = None
        if cfg["evaluate"]["robustness"]:
            robust = robustness(cfg, {k: v[min(v)] for k, v in resolved.items()}, provider, tmp, progress)
            algo = cfg["evaluate"]["heldout_algo"]
            if heldout_runs and algo in resolved:
                from .agents.policy import greedy_from

                held = heldout_study(
                    cfg,
                    resolved[algo][min(resolved[algo])],
                    {f: greedy_from(a, cfg) for f, a in heldout_runs.items()},
                    provider,
                    progress,
                )
                held.to_csv(tmp / "heldout_families.csv", index=False)
                robust = pd.concat([robust, held], ignore_index=True)
        (tmp / "evaluation.md").write_text(
            markdown(table, paired, families, seeds_table, abl, mix, n_scenarios, source, impairment, robust)
        )
        _figures(df, dyn, policies[0], seeds[:batch], suites, tmp, step_s)
        summary = {
            "scenarios": n_scenarios,
            "suites": suites,
            "mix": mix,
            "paper_hard_fraction": paper_hard,
            "drowsiness": source,
            "impairment": impairment,
            "table": table.to_dict(orient="records"),
            "ablation": abl.to_dict(orient="records"),
        }
        return summary

    return store.publish(STAGE, params, inputs, build, force=force, progress=progress)


def _rollout(cfg, provider, policy, seeds, condition, kinds, keep):
    from .agents.policy import torch_threads

    with torch_threads(1):  # one thread per rollout: the same floats in a worker and in the main process
        return run_episodes(cfg, policy, seeds, condition, provider, kinds, keep_traces=keep)


def rollouts(cfg: dict, provider, jobs: list[tuple], advance=None):
    """``run_episodes`` for every (policy, seeds, condition, kinds, keep_traces) job, in order, on
    ``evaluate.n_jobs`` processes (0: all cores); the results do not depend on the count."""
    import os

    from joblib import Parallel, delayed

    n_jobs = min(cfg["evaluate"]["n_jobs"] or os.cpu_count() or 1, max(len(jobs), 1))
    if n_jobs == 1:
        gen = (_rollout(cfg, provider, *job) for job in jobs)
    else:
        rollout = delayed(released(_rollout))
        gen = Parallel(n_jobs=n_jobs, return_as="generator")(rollout(cfg, provider, *job) for job in jobs)
    for res in gen:
        if advance is not None:
            advance(1)
        yield res


def _figures(df, dyn, first_policy, shown_seeds, suites, tmp: Path, step_s: float) -> None:
    """Dynamics of the first policy's successful episodes; one drowsy / alert pair that differs."""
    su = "stress" if "stress" in suites else suites[0]
    first = df[
        (df.policy == first_policy)
        & (df.suite == su)
        & (df.agent_seed == df[df.policy == first_policy].agent_seed.min())
    ]
    d = first[first.condition == "drowsy"].set_index("scenario_id").loc[shown_seeds]
    a = first[first.condition == "alert"].set_index("scenario_id").loc[shown_seeds]
    ok = d.success_paper.to_numpy() & a.success_paper.to_numpy()
    successful = {c: {k: v[:, ok[: v.shape[1]]] for k, v in dyn[(su, c)].items()} for c in ("drowsy", "alert")}
    plot_dynamics(
        successful,
        tmp / "vehicle_dynamics.png",
        step_s,
        f"{first_policy}, suite {su}: successful episodes, mean ± std clipped to the physical range "
        "(gap: 10-90th percentile)",
    )
    # the pair to show: the scenario where the drowsy run differs most from the alert one
    # (time below d_min, then return), preferring pairs that both survived
    score = (
        np.abs(d.time_below_dmin_s.to_numpy() - a.time_below_dmin_s.to_numpy()) * 1000
        + np.abs(d["return"].to_numpy() - a["return"].to_numpy())
    ) + ok * 1e9
    pick = int(np.argmax(score))
    plot_pair(
        {k: v[:, pick] for k, v in dyn[(su, "alert")].items()},
        {k: v[:, pick] for k, v in dyn[(su, "drowsy")].items()},
        tmp / "drowsiness_impact.png",
        step_s,
        f"{first_policy}, {d.kind.iloc[pick]} scenario {shown_seeds[pick]}, the pair that differs most "
        f"(drowsy: {d.time_below_dmin_s.iloc[pick]:.2f} s below d_min, return {d['return'].iloc[pick]:.0f}; alert: "
        f"{a.time_below_dmin_s.iloc[pick]:.2f} s, {a['return'].iloc[pick]:.0f})",
    )


def _robust_one(cfg, provider, policy, seeds, suite, override):
    from .config import merge

    c = merge(cfg, {"sim": override}, "robustness")
    return _rollout(c, provider, policy, seeds, "drowsy", suite_kinds(c, suite), 0)[0]


def _robust_runs(cfg, provider, policies, seeds, tasks, advance):
    import os

    from joblib import Parallel, delayed

    n_jobs = min(cfg["evaluate"]["n_jobs"] or os.cpu_count() or 1, max(len(tasks), 1))
    calls = [(policies[name], seeds, su, override) for su, _, override, _, name in tasks]
    gen = (
        (_robust_one(cfg, provider, *c) for c in calls)
        if n_jobs == 1
        else Parallel(n_jobs=n_jobs, return_as="generator")(
            delayed(released(_robust_one))(cfg, provider, *c) for c in calls
        )
    )
    for res in gen:
        advance(1)
        yield res


def heldout_study(cfg: dict, trained_with: object, held_out: dict, provider, progress) -> pd.DataFrame:
    """Each held-out family, drowsy and alert, on ``robustness_scenarios`` evaluation scenarios of
    that family only: the agent trained on the whole mix vs the same algorithm and seed trained
    without the family (``held_out[family]``)."""
    e = cfg["evaluate"]
    seeds = evaluation_seeds(cfg, e["robustness_scenarios"])
    rows = []
    with progress.task("evaluate: held-out families", total=4 * len(held_out)) as adv:
        for fam, pol in held_out.items():
            for label, policy in (("trained with it", trained_with), ("held out in training", pol)):
                for cond in ("drowsy", "alert"):
                    d = pd.DataFrame(_rollout(cfg, provider, policy, seeds, cond, [fam], 0)[0])
                    rows.append(
                        {
                            "suite": fam,
                            "study": "heldout_family",
                            "value": f"{label}, {cond}",
                            "policy": e["heldout_algo"],
                            "success_paper": round(d.success_paper.mean(), 4),
                            "success_ours": round(d.success_ours.mean(), 4),
                            "time_below_dmin_s": round(d.time_below_dmin_s.mean(), 3),
                        }
                    )
                    adv(1)
    return pd.DataFrame(rows)


def robustness(cfg: dict, policies: dict, provider, out: Path, progress) -> pd.DataFrame:
    """Delay sweep, impairment from truth vs detector, road friction; drowsy condition, on
    ``evaluate.robustness_suites`` (``evaluate.robustness_scenarios`` evaluation scenarios each)."""

    e = cfg["evaluate"]
    studies = {
        "delay_s": [({"drowsiness": {"delay_s": d}}, d) for d in e["delays_s"]],
        "impairment_from": [({"drowsiness": {"impairment_from": m}}, m) for m in ("detected", "true")],
        "road_mu": [({"road": {"mu": mu}}, name) for name, mu in e["frictions"].items()],
    }
    seeds = evaluation_seeds(cfg, e["robustness_scenarios"])
    rows = []
    tasks = [
        (su, study, override, value, name)
        for su in e["robustness_suites"]
        for study, settings in studies.items()
        for override, value in settings
        for name in policies
    ]
    with progress.task("evaluate: robustness studies", total=len(tasks)) as adv:
        results = list(_robust_runs(cfg, provider, policies, seeds, tasks, adv))
    for (su, study, _, value, name), part in zip(tasks, results):
        d = pd.DataFrame(part)
        rows.append(
            {
                "suite": su,
                "study": study,
                "value": value,
                "policy": name,
                "success_paper": round(d.success_paper.mean(), 4),
                "success_ours": round(d.success_ours.mean(), 4),
                "time_below_dmin_s": round(d.time_below_dmin_s.mean(), 3),
            }
        )
    allrows = pd.DataFrame(rows)
    allrows.to_csv(out / "robustness.csv", index=False)
    plt = pyplot()
    # one colour per policy (the same in every study), one line style per suite
    names = list(dict.fromkeys(allrows.policy))
    palette = plt.get_cmap("tab10" if len(names) <= 10 else "tab20")
    colour = {n: palette(i % palette.N) for i, n in enumerate(names)}
    for study in studies:
        sub = allrows[allrows.study == study]
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
        for (su, name), g in sub.groupby(["suite", "policy"], sort=False):
            ls = "-" if su == "stress" else "--"
            style = {"color": colour[name], "marker": "o" if su == "stress" else "s", "label": f"{name} ({su})"}
            axes[0].plot(g.value.astype(str), g.success_paper, ls, **style)
            axes[1].plot(g.value.astype(str), g.time_below_dmin_s, ls, **style)
        axes[0].set(xlabel=study, ylabel="success (paper definition)", title=f"drowsy: success vs {study}")
        axes[1].set(xlabel=study, ylabel="time below d_min per episode (s)", title=f"time below d_min vs {study}")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(out / f"robustness_{study}.png", dpi=110, metadata={"Software": None})
        plt.close(fig)
    return allrows
