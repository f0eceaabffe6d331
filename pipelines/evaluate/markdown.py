"""``evaluation.md``: the tables in words."""

from __future__ import annotations

import pandas as pd

from .tables import Tables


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
    tables: Tables,
    mix: dict,
    n: int,
    source: str,
    impairment: str,
    robust: pd.DataFrame | None,
    aggregates: list[str] | None = None,
) -> str:
    """``evaluation.md`` from the evaluation's tables, its scenario mix and where θ came from."""
    table, paired, families, seeds_table, abl = (
        tables.summary,
        tables.paired,
        tables.families,
        tables.seeds,
        tables.ablation,
    )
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
    out += aggregates or []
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
