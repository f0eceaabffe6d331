"""``drowsy evaluate``: the paired evaluation as a cached stage."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..cache import Artifact, ArtifactStore
from ..progress import Progress, ensure
from ..reads import stage_function
from ..rollout import Group, evaluation_seeds
from ..settings import Settings
from ..sim.scenarios import draw_scenario, suite_kinds
from ..stages import cache_params
from .aggregates import aggregates, plot_profiles
from .aggregates import markdown as aggregates_markdown
from .euroncap import euroncap_markdown, euroncap_size, euroncap_table
from .figures import figures
from .markdown import markdown
from .runs import rollouts
from .settings import STAGE, check_policies, hard_fraction, resolve_policies, suites_for, validate
from .studies import heldout_study, robustness
from .tables import tables


@stage_function(STAGE)
def evaluate(
    cfg: Settings,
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
    # the Euro NCAP suite enumerates its test points (each `repeats` times) instead of drawing
    suite_seeds = {su: evaluation_seeds(cfg, euroncap_size(cfg)) if su == "euroncap" else seeds for su in suites}
    mix = {}
    for su in suites:
        kinds = suite_kinds(cfg, su)
        kinds_drawn = [draw_scenario(s, cfg, kinds).kind for s in suite_seeds[su]]
        mix[su] = pd.Series(kinds_drawn).value_counts(normalize=True).to_dict()
    paper_hard = hard_fraction(cfg)
    resolved = resolve_policies(cfg, policies, agent_runs)
    params = cache_params(cfg, STAGE, policies=policies, n=n_scenarios, suites=suites, drowsiness=provider_key)
    inputs = {f"{p}/{s}": art.key for p in policies if p in agent_runs for s, art in agent_runs[p].items()}
    inputs.update({f"heldout/{f}": art.key for f, art in sorted(heldout_runs.items())})
    step_s = cfg.sim.dt * cfg.sim.decision_every
    batch = cfg.evaluate.batch
    impairment = (
        "the driver's true state" if cfg.sim.drowsiness.impairment_from == "true" else "the detector's θ (paper)"
    )

    def build(tmp: Path) -> dict:
        rows, dyn = [], {}
        tasks = [
            (su, name, agent_seed, cond, a, a == 0 and name == policies[0] and agent_seed == min(by_seed))
            for su in suites
            for name, by_seed in resolved.items()
            for agent_seed in by_seed
            for cond in ("drowsy", "alert")
            for a in range(0, len(suite_seeds[su]), batch)
        ]
        groups = [
            (
                Group(
                    resolved[name][agent_seed],
                    suite_seeds[su][a : a + batch],
                    cond,
                    suite_kinds(cfg, su),
                    batch if first else 0,
                ),
                None,
            )
            for su, name, agent_seed, cond, a, first in tasks
        ]
        with progress.task(
            f"evaluate: {len(policies)} policies x {n_scenarios} x 2 x {len(suites)} suite(s)", total=len(tasks)
        ) as adv:
            for (su, name, agent_seed, cond, _, first), (part, traces) in zip(
                tasks, rollouts(cfg, provider, groups, adv)
            ):
                rows += [dict(r, policy=name, agent_seed=agent_seed, suite=su) for r in part]
                if first:
                    dyn[(su, cond)] = traces
        df = pd.DataFrame(rows)
        df.to_csv(tmp / "evaluation.csv", index=False)
        tabs = tables(df)
        tabs.summary.to_csv(tmp / "evaluation_summary.csv", index=False)
        tabs.paired.to_csv(tmp / "evaluation_paired.csv", index=False)
        tabs.families.to_csv(tmp / "evaluation_families.csv", index=False)
        tabs.seeds.to_csv(tmp / "evaluation_seeds.csv", index=False)
        tabs.ablation.to_csv(tmp / "evaluation_ablation.csv", index=False)
        if "euroncap" in suites:
            ncap = euroncap_table(df, cfg)
            ncap.to_csv(tmp / "euroncap.csv", index=False)
            ncap_md = euroncap_markdown(ncap, cfg)
        else:
            ncap_md = []
        agg = aggregates(df, cfg)
        agg.estimates.to_csv(tmp / "evaluation_aggregates.csv", index=False)
        agg.improvement.to_csv(tmp / "evaluation_improvement.csv", index=False)
        agg.profiles.to_csv(tmp / "performance_profiles.csv", index=False)
        plot_profiles(agg, tmp / "performance_profile.png", cfg.evaluate.aggregates.metrics[0])
        source = (
            "detector timelines (DEW segments: drowsy driver, NSRW segments: alert driver)"
            if provider is not None
            else "scripted (θ = the driver's true state)"
        )
        robust = None
        if cfg.evaluate.robustness:
            robust = robustness(cfg, {k: v[min(v)] for k, v in resolved.items()}, provider, tmp, progress)
            algo = cfg.evaluate.heldout_algo
            if heldout_runs and algo in resolved:
                from ..agents.policy import greedy_from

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
            markdown(tabs, mix, n_scenarios, source, impairment, robust, ncap_md + aggregates_markdown(agg, cfg))
        )
        shown = "stress" if "stress" in suites else suites[0]  # the suite figures() draws
        figures(df, dyn, policies[0], suite_seeds[shown][:batch], suites, tmp, step_s)
        summary = {
            "scenarios": n_scenarios,
            "suites": suites,
            "mix": mix,
            "paper_hard_fraction": paper_hard,
            "drowsiness": source,
            "impairment": impairment,
            "table": tabs.summary.to_dict(orient="records"),
            "ablation": tabs.ablation.to_dict(orient="records"),
        }
        return summary

    return store.publish(STAGE, params, inputs, build, force=force, progress=progress)
