"""The tables of an agent study from an evaluation artefact's per-episode rows (``evaluation.csv``
of ``drowsy evaluate`` or ``benchmarks/evaluate_runs.py``): success (the paper's definition and
``success_ours``) and RMS jerk per policy, condition and stress family; per training seed with the
mean and 95 % t-interval over seeds; exact McNemar of DD-DQN against ``idm-aware`` (paired by
scenario) and against its blind twin (paired by scenario and training seed). Nothing here
chooses anything; it only reads and counts.

    .venv/bin/python benchmarks/study_tables.py ARTIFACTS/evaluate/KEY --out DIR --prefix detector
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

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


def paired(df: pd.DataFrame, other: str, on: list[str], name: str) -> pd.DataFrame:
    """Exact McNemar of DD-DQN against ``other`` per condition and family (and all families)."""
    m = df[df.policy == LEARNED].merge(df[df.policy == other], on=on, suffixes=("", "_other"))
    rows = []
    for cond in ("drowsy", "alert"):
        for kind in [*sorted(m.kind.unique()), "all"]:
            s = m[(m.condition == cond) & ((m.kind == kind) if kind != "all" else True)]
            a, b, p = mcnemar(s.success_paper.to_numpy(bool), s.success_paper_other.to_numpy(bool))
            rows.append(
                {"condition": cond, "family": kind, "pairs": len(s), "dd_dqn_only": a, f"{name}_only": b, "p": p}
            )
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
    tables = {"families": per_family(df), "seeds": per_seed(df)}
    if "idm-aware" in set(df.policy):
        tables["mcnemar_vs_idm_aware"] = paired(df, "idm-aware", ["scenario_id", "condition"], "idm_aware")
    if "dd-dqn-blind" in set(df.policy):
        tables["mcnemar_dd_dqn_vs_blind"] = paired(
            df, "dd-dqn-blind", ["scenario_id", "condition", "agent_seed"], "blind"
        )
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
