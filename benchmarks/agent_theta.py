"""Where θ from the detector helps and where it hurts: trained policies on the *tuning* scenario
stream (never trained, selected or evaluated on), drowsy and alert, with θ drawn from the
detector's timelines of the **training half** of the drivers (what training and selection see;
the evaluation half stays with ``drowsy evaluate``). Each drowsy episode is split by how much of
it the detector flagged: missed (θ = 0 throughout), partly, fully. The question it answers: does
an agent that sees θ fail where θ misses, and does it gain where θ is right?

    .venv/bin/python benchmarks/agent_theta.py --policy dd-dqn=artifacts/agent/<key> ... \\
        --policy blind=artifacts/agent/<key> [--baselines] [--scenarios 1000] [--skip 0] [--out theta.csv]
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


def provider_for(cfg, artifacts: str, part: str, timelines: str | None = None):
    from pipelines.cache import ArtifactStore
    from pipelines.pipeline import resolve
    from pipelines.timelines import theta_provider

    store = ArtifactStore(artifacts)
    tls = store.load_path(timelines, "timelines") if timelines else resolve("timelines", cfg, store)
    return theta_provider(cfg, tls, part)


class AssumeDrowsy:
    """A policy that sees θ = 1 whatever the detector says: how a rule that always budgets for
    the drowsy delay fares, drowsy (the detector's misses cannot reach it) and alert (what the
    caution costs)."""

    def __init__(self, inner):
        self.inner = inner

    def __copy__(self):  # the runner binds a copy per simulator: the inner rule's binding with it
        import copy

        return AssumeDrowsy(copy.copy(self.inner))

    def bind(self, sim):
        self.inner.bind(sim)
        return self

    def __call__(self, obs):
        from pipelines.sim.core import OBS_SCALE, THETA

        o = np.array(np.atleast_2d(obs), dtype=np.float32, copy=True)
        o[:, THETA] = 1.0 / OBS_SCALE[THETA]
        return self.inner(o)


class Reactive(AssumeDrowsy):
    """A policy that sees θ = 1 while the observation's ``reaction_lag`` is on (the pedals lagged
    the chosen action within ``sim.observation.reaction_cue_s``), θ as it is otherwise: whether
    the drowsy delay, seen in the vehicle, recovers the detector's misses."""

    def __copy__(self):
        import copy

        return Reactive(copy.copy(self.inner))

    def __call__(self, obs):
        from pipelines.sim.core import OBS_SCALE, THETA

        o = np.array(np.atleast_2d(obs), dtype=np.float32, copy=True)
        o[:, THETA] = np.maximum(o[:, THETA], o[:, -1] / OBS_SCALE[THETA])
        return self.inner(o)


def score(cfg, policy, name: str, ids: list[int], provider) -> pd.DataFrame:
    from pipelines.rollout import run_episodes
    from pipelines.sim.scenarios import suite_kinds

    out = []
    for cond in ("drowsy", "alert"):
        rows, _ = run_episodes(cfg, policy, ids, cond, provider, suite_kinds(cfg, "stress"))
        out.append(pd.DataFrame(rows).assign(policy=name))
    return pd.concat(out, ignore_index=True)


def caught(frac: float) -> str:
    return "missed" if frac == 0 else ("fully" if frac >= 0.999 else "partly")


def main() -> None:
    from pipelines.agents.policy import greedy_from
    from pipelines.seeds import scenario_ids

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--policy", action="append", default=[], metavar="NAME=DIR", help="a policy artefact (repeat)")
    ap.add_argument("--baselines", action="store_true", help="also score idm and idm-aware")
    ap.add_argument("--assume-drowsy", action="store_true",
                    help="also score idm-aware seeing θ = 1 throughout (idm-aware-assume-drowsy)")
    ap.add_argument("--reactive", action="store_true",
                    help="also score idm-aware seeing θ = 1 while reaction_lag is on (idm-reactive; needs "
                         "--set sim.observation.reaction_cue_s=S)")
    ap.add_argument("--timelines", default=None, metavar="DIR",
                    help="a timelines artefact to take θ from (default: resolved in --artifacts)")
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--skip", type=int, default=0,
                    help="score tuning scenarios SKIP .. SKIP+SCENARIOS-1 (fresh ones for a confirmation)")
    ap.add_argument("--part", default="train", choices=["train"], help="the drivers' half θ comes from")
    ap.add_argument("--artifacts", default="artifacts")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    if args.scenarios < 1:
        sys.exit(f"error: --scenarios {args.scenarios}: expected a positive count")
    if args.skip < 0:
        sys.exit(f"error: --skip {args.skip}: expected a count >= 0")
    cfg = load_config(None, parse_sets(args.set))
    provider = provider_for(cfg, args.artifacts, args.part, args.timelines)
    ids = scenario_ids("tuning", cfg.seed, args.skip + args.scenarios)[args.skip :]
    frames = []
    for spec in args.policy:
        name, _, path = spec.partition("=")
        frames.append(score(cfg, greedy_from(path, cfg), name, ids, provider))
    if args.baselines:
        from pipelines.sim.controllers import make_baseline

        for b in ("idm", "idm-aware"):
            frames.append(score(cfg, make_baseline(b, cfg), b, ids, provider))
    if args.assume_drowsy:
        from pipelines.sim.controllers import make_baseline

        policy = AssumeDrowsy(make_baseline("idm-aware", cfg))
        frames.append(score(cfg, policy, "idm-aware-assume-drowsy", ids, provider))
    if args.reactive:
        from pipelines.sim.controllers import make_baseline
        from pipelines.sim.core import REACTION, observation_of

        if observation_of(cfg)[-1] != REACTION:
            sys.exit("--reactive: the observation has no reaction_lag column; set sim.observation.reaction_cue_s > 0")
        frames.append(score(cfg, Reactive(make_baseline("idm-aware", cfg)), "idm-reactive", ids, provider))
    df = pd.concat(frames, ignore_index=True)
    df["theta"] = np.where(df.condition == "drowsy", df.drowsy_detected_fraction.map(caught), "alert")
    if args.out:
        summary(df).to_csv(args.out)
    print(report(df))


def summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per policy, condition, θ coverage and family: episodes, collisions, failures by our
    definition (collision or not keeping up) and mean RMS jerk (what ``--out`` writes)."""
    out = df.assign(collisions=df.collision.astype(int), failures_ours=(~df.success_ours).astype(int))
    out = out.groupby(["policy", "condition", "theta", "kind"], sort=False).agg(
        episodes=("collisions", "size"), collisions=("collisions", "sum"),
        failures_ours=("failures_ours", "sum"), rms_jerk=("rms_jerk", "mean"),
    )
    return out.round(4)


def report(df: pd.DataFrame) -> str:
    """Collisions per policy by θ coverage and by family (drowsy), and success per condition."""
    pd.set_option("display.width", 200)
    drowsy = df[df.condition == "drowsy"].assign(collisions=lambda d: d.collision.astype(int))
    n = drowsy[drowsy.policy == drowsy.policy.iloc[0]].groupby("theta").size()
    by_theta = drowsy.pivot_table(index="policy", columns="theta", values="collisions", aggfunc="sum", sort=False)
    by_kind = drowsy.pivot_table(index="policy", columns="kind", values="collisions", aggfunc="sum", sort=False)
    succ = df.pivot_table(index="policy", columns="condition", values="success_paper", aggfunc="mean", sort=False)
    ours = df.pivot_table(index="policy", columns=["condition", "kind"], values="success_ours", aggfunc="mean",
                          sort=False)
    jerk = df.pivot_table(index="policy", columns="condition", values="rms_jerk", aggfunc="mean", sort=False)
    return "\n".join([
        f"drowsy episodes per θ coverage: {n.to_dict()}",
        "\ndrowsy collisions by θ coverage:", by_theta.to_string(),
        "\ndrowsy collisions by family:", by_kind.to_string(),
        "\nsuccess (paper definition, %):", (100 * succ).round(2).to_string(),
        "\nsuccess (ours: no collision and kept up, %) by family:", (100 * ours).round(2).to_string(),
        "\nRMS jerk (m/s3):", jerk.round(3).to_string(),
    ])


if __name__ == "__main__":
    main()
