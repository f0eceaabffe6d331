"""The tables of an agent study from an evaluation artefact's per-episode rows (``evaluation.csv``
of ``drowsy evaluate`` or ``benchmarks/evaluate_runs.py``): success (the paper's definition and
``success_ours``) and RMS jerk per policy, condition and stress family; per training seed with the
mean and 95 % t-interval over seeds; the evaluate stage's own θ ablation (``ablation``: exact
McNemar against the blind twin per scenario and training seed, against ``idm-aware`` on the first
seed); and, to compare with studies tabulated before (README 16.), McNemar against ``idm-aware``
pooled over every seed, drowsy and alert, which counts each rule episode once per seed and so
overstates the evidence (the stage pairs the first seed only for that reason). Nothing here
chooses anything; it only reads and counts.

    .venv/bin/python benchmarks/study_tables.py ARTIFACTS/evaluate/KEY --out DIR --prefix detector
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

from pipelines.evaluate.tables import ablation  # noqa: E402
from pipelines.stats import mcnemar, t_interval  # noqa: E402

LEARNED = "dd-dqn"


def per_family(df: pd.DataFrame) -> pd.DataFrame:
    return (
        df.groupby(["policy", "condition", "kind"])
        .agg(
            n=("success_paper", "size"),
            success=("success_paper", "mean"),
            success_ours=("success_ours", "mean"),
            rms_jerk=("rms_jerk", "mean"),
        )
        .reset_index()
    )


def per_seed(df: pd.DataFrame) -> pd.DataFrame:
    return (
        df.groupby(["policy", "agent_seed", "condition"])
        .agg(success=("success_paper", "mean"), rms_jerk=("rms_jerk", "mean"))
        .reset_index()
    )


def pooled_vs_rule(df: pd.DataFrame, rule: str = "idm-aware") -> pd.DataFrame:
    """Exact McNemar of every DD-DQN seed against ``rule`` per condition and family (and all),
    each rule episode paired with every seed's episode of its scenario."""
    m = df[df.policy == LEARNED].merge(df[df.policy == rule], on=["scenario_id", "condition"], suffixes=("", "_other"))
    rows = []
    for cond in ("drowsy", "alert"):
        for kind in [*sorted(m.kind.unique()), "all"]:
            s = m[(m.condition == cond) & ((m.kind == kind) if kind != "all" else True)]
            a, b, p = mcnemar(s.success_paper.to_numpy(bool), s.success_paper_other.to_numpy(bool))
            rows.append({"condition": cond, "family": kind, "pairs": len(s), "dd_dqn_only": a, "rule_only": b, "p": p})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evaluation", help="an evaluate artefact's directory (holds evaluation.csv)")
    ap.add_argument("--out", required=True, help="where the CSVs go")
    ap.add_argument("--prefix", required=True, help="the CSVs' name prefix, e.g. detector or truth")
    ap.add_argument("--suite", default="stress")
    args = ap.parse_args()
    src = Path(args.evaluation) / "evaluation.csv"
    if not src.is_file():
        sys.exit(f"{args.evaluation}: no evaluation.csv (expected an evaluate artefact's directory)")
    df = pd.read_csv(src)
    df = df[df.suite == args.suite]
    if df.empty or LEARNED not in set(df.policy):
        sys.exit(f"{src}: no {LEARNED} rows on suite {args.suite!r}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    tables = {"families": per_family(df), "seeds": per_seed(df), "ablation": ablation(df)}
    if "idm-aware" in set(df.policy):
        tables["mcnemar_vs_idm_aware_pooled"] = pooled_vs_rule(df)
    for name, t in tables.items():
        t.to_csv(out / f"{args.prefix}_{name}.csv", index=False)
        print(f"== {name}\n{t.to_string(index=False)}")
    seeds = tables["seeds"]
    for (pol, cond), s in seeds[seeds.policy.str.startswith(LEARNED)].groupby(["policy", "condition"]):
        m, lo, hi = t_interval(100 * s.success, (0.0, 100.0))
        j, jlo, _ = t_interval(s.rms_jerk)
        per = " / ".join(f"{100 * v:.1f}" for v in s.success)
        print(f"{pol} {cond}: {per} %; mean {m:.2f} [{lo:.2f}, {hi:.2f}]; RMS jerk {j:.2f} ± {j - jlo:.2f}")


if __name__ == "__main__":
    main()
