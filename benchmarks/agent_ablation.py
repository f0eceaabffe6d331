"""The agent recipe's ablation: DD-DQN trained with components switched on one at a time, several
training seeds each, scored per stress family (and the paper suite) on the *tuning* scenario
stream, drowsy and alert, with θ = the driver's true state. Nothing here reads an evaluation
seed; every recipe choice in the README's "Making the agent learn" is made from this table.

Variants are named ``NAME=KEY:VALUE,KEY:VALUE`` (config keys, values read as YAML); the
seeds of one variant train together (``dqn.Learner``), variants run on separate cores.

    .venv/bin/python benchmarks/agent_ablation.py --seeds 0 1 2 --episodes 300 --scenarios 300 \\
        --variant base= --variant demos=agent.demonstrations.episodes:200 [--out ablation.csv]

``idm-aware`` and ``idm`` are scored on the same scenarios beside them.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402
from joblib import Parallel, delayed  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.config import load_config  # noqa: E402


def parse_variant(text: str) -> tuple[str, dict]:
    name, _, spec = text.partition("=")
    return name, parse_sets([item for item in spec.split(",") if item], sep=":")


def merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = merge(out.get(k, {}), v) if isinstance(v, dict) else v
    return out


def score(cfg: dict, policy, name: str, seed, n: int, provider=None) -> list[dict]:
    from pipelines.rollout import run_episodes
    from pipelines.seeds import scenario_ids
    from pipelines.sim.scenarios import suite_kinds

    ids = scenario_ids("tuning", cfg["seed"], n)
    rows = []
    for suite in ("stress", "paper"):
        for cond in ("drowsy", "alert"):
            d = pd.DataFrame(run_episodes(cfg, policy, ids, cond, provider, suite_kinds(cfg, suite))[0])
            groups = [("all " + suite, d)] + (list(d.groupby("kind")) if suite == "stress" else [])
            for fam, g in groups:
                rows.append(
                    {
                        "variant": name,
                        "seed": seed,
                        "family": fam,
                        "condition": cond,
                        "n": len(g),
                        "success": g.success_paper.mean(),
                        "success_ours": g.success_ours.mean(),
                        "rms_jerk": g.rms_jerk.mean(),
                    }
                )
    return rows


def run_variant(
    name: str,
    overrides: dict,
    seeds: list[int],
    episodes: int,
    n: int,
    artifacts: str,
    drowsiness: str = "scripted",
    timelines: str | None = None,
    algo: str = "dd-dqn",
) -> list[dict]:
    """Train ``seeds`` of DD-DQN under ``overrides`` and score them. ``drowsiness``: scripted (θ =
    truth) or detector (θ from the detector's timelines of the training half of the drivers, in
    training, selection and scoring alike; the evaluation half stays with ``drowsy evaluate``)."""
    from pipelines.agents.policy import greedy_from
    from pipelines.agents.stage import train_batch
    from pipelines.cache import ArtifactStore
    from pipelines.timelines import drowsiness_source

    base = {"agent": {"episodes": episodes, "drowsiness": drowsiness, "n_jobs": 1}}
    cfg = load_config(None, merge(base, overrides))
    store = ArtifactStore(artifacts)
    if timelines and drowsiness == "detector":  # a timelines artefact named by its directory
        from pipelines.timelines import theta_source

        provider, theta_key = theta_source(cfg, store.load_path(timelines, "timelines"), "train")
    else:
        provider, theta_key = drowsiness_source(cfg, store, drowsiness, "train")
    t0 = time.perf_counter()
    arts = train_batch([(cfg, algo, s) for s in seeds], store, theta_provider=provider, theta_key=theta_key)
    wall = time.perf_counter() - t0
    rows = []
    for s, art in zip(seeds, arts):
        for r in score(cfg, greedy_from(art, cfg), name, s, n, provider):
            r["train_s"] = round(wall, 1)
            rows.append(r)
    return rows


def markdown(df: pd.DataFrame) -> str:
    """The README's ablation table: per variant, mean success over seeds (%) per stress family,
    drowsy / alert, the worst seed on the whole stress suite, RMS jerk and training wall time."""
    fams = ["cut_in", "highway_stop", "low_friction_stop", "all stress", "all paper"]
    head = "| variant | seeds | " + " | ".join(f"{f} drowsy / alert" for f in fams)
    head += " | worst seed, stress drowsy | RMS jerk, stress drowsy / alert | train (s) |"
    lines = [head, "|" + "---|" * (len(fams) + 5)]
    for name, g in df.groupby("variant", sort=False):
        m = g.groupby(["family", "condition"]).success.mean()
        cells = [f"{100 * m[(f, 'drowsy')]:.1f} / {100 * m[(f, 'alert')]:.1f}" for f in fams]
        stress = g[(g.family == "all stress") & (g.condition == "drowsy")]
        jerk = g[g.family == "all stress"].groupby("condition").rms_jerk.mean()
        seeds = g.seed.nunique() if g.seed.iloc[0] != "-" else "-"
        train = g.train_s.iloc[0] if "train_s" in g and g.train_s.notna().any() else float("nan")
        lines.append(
            f"| {name} | {seeds} | " + " | ".join(cells)
            + f" | {100 * stress.success.min():.1f} | {jerk['drowsy']:.2f} / {jerk['alert']:.2f} | {train:.0f} |"
        )
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--variant", action="append", default=[], help="NAME=KEY:VALUE,... (config overrides)")
    ap.add_argument("--baselines", action="store_true", help="also score idm and idm-aware")
    ap.add_argument("--drowsiness", default="scripted", choices=["scripted", "detector"],
                    help="θ in training and scoring: truth, or the detector's (training half of the drivers)")
    ap.add_argument("--timelines", default=None, metavar="DIR",
                    help="with --drowsiness detector: the timelines artefact θ comes from (default: resolved in --artifacts)")
    ap.add_argument("--algo", default="dd-dqn", choices=["dd-dqn", "dd-dqn-blind"],
                    help="the learner (dd-dqn-blind: its θ ablation, for the θ-helps comparison)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--artifacts", default="artifacts")
    ap.add_argument("--out", default=None)
    ap.add_argument("--table", nargs="+", metavar="CSV", help="print the markdown table of earlier runs' CSVs")
    args = ap.parse_args()
    if args.table:
        print(markdown(pd.concat([pd.read_csv(f, dtype={"seed": str}) for f in args.table])))
        return
    variants = [parse_variant(v) for v in args.variant]
    jobs = [
        delayed(run_variant)(
            name, ov, args.seeds, args.episodes, args.scenarios, args.artifacts, args.drowsiness, args.timelines, args.algo
        )
        for name, ov in variants
    ]
    rows = [r for part in Parallel(n_jobs=args.jobs)(jobs) for r in part]
    if args.baselines:
        from pipelines.sim.controllers import make_baseline

        cfg = load_config(None)
        for b in ("idm", "idm-aware"):
            rows += score(cfg, make_baseline(b, cfg), b, "-", args.scenarios)
    df = pd.DataFrame(rows)
    if args.out:
        df.to_csv(args.out, index=False)
    mean = df.groupby(["variant", "family", "condition"], sort=False)[["success", "success_ours", "rms_jerk"]].mean()
    lo = df.groupby(["variant", "family", "condition"], sort=False)["success"].min()
    table = mean.assign(worst_seed=lo).unstack("condition")
    pd.set_option("display.width", 200)
    print(table.round(3).to_string())


if __name__ == "__main__":
    main()
