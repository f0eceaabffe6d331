"""The robustness studies (delay, impairment source, road friction) and the held-out-family study."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..config import merge
from ..plotting import pyplot
from ..rollout import Group, evaluation_seeds
from ..settings import Settings
from ..sim.scenarios import suite_kinds
from .runs import rollouts


def heldout_study(
    cfg: Settings, trained_with: Callable[[np.ndarray], np.ndarray], held_out: dict, provider, progress
) -> pd.DataFrame:
    """Each held-out family, drowsy and alert, on ``robustness_scenarios`` evaluation scenarios of
    that family only: the agent trained on the whole mix vs the same algorithm and seed trained
    without the family (``held_out[family]``)."""
    e = cfg.evaluate
    seeds = evaluation_seeds(cfg, e.robustness_scenarios)
    cells = [
        (fam, label, policy, cond)
        for fam, pol in held_out.items()
        for label, policy in (("trained with it", trained_with), ("held out in training", pol))
        for cond in ("drowsy", "alert")
    ]
    groups = [(Group(policy, seeds, cond, [fam]), None) for fam, _, policy, cond in cells]
    rows = []
    with progress.task("evaluate: held-out families", total=len(groups)) as adv:
        for (fam, label, _, cond), (part, _) in zip(cells, rollouts(cfg, provider, groups, adv)):
            d = pd.DataFrame(part)
            rows.append(
                {
                    "suite": fam,
                    "study": "heldout_family",
                    "value": f"{label}, {cond}",
                    "policy": e.heldout_algo,
                    "success_paper": round(d.success_paper.mean(), 4),
                    "success_ours": round(d.success_ours.mean(), 4),
                    "time_below_dmin_s": round(d.time_below_dmin_s.mean(), 3),
                }
            )
    return pd.DataFrame(rows)


def robustness(cfg: Settings, policies: dict, provider, out: Path, progress) -> pd.DataFrame:
    """Delay sweep, impairment from truth vs detector, road friction; drowsy condition, on
    ``evaluate.robustness_suites`` (``evaluate.robustness_scenarios`` evaluation scenarios each)."""

    e = cfg.evaluate
    studies = {
        "delay_s": [({"drowsiness": {"delay_s": d}}, d) for d in e.delays_s],
        "impairment_from": [({"drowsiness": {"impairment_from": m}}, m) for m in ("detected", "true")],
        "road_mu": [({"road": {"mu": mu}}, name) for name, mu in e.frictions.items()],
    }
    seeds = evaluation_seeds(cfg, e.robustness_scenarios)
    rows = []
    tasks = [
        (su, study, override, value, name)
        for su in e.robustness_suites
        for study, settings in studies.items()
        for override, value in settings
        for name in policies
    ]
    with progress.task("evaluate: robustness studies", total=len(tasks)) as adv:
        groups = [
            (
                Group(policies[name], seeds, "drowsy", suite_kinds(merge(cfg, {"sim": override}, "robustness"), su)),
                override,
            )
            for su, _, override, _, name in tasks
        ]
        results = [rows for rows, _ in rollouts(cfg, provider, groups, adv)]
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
