"""Policy selection: which training snapshot a run exports.

From episode ``agent.select_after`` on, every ``agent.select_every`` episodes the greedy policy
plays ``agent.select_scenarios`` validation scenarios (drowsy and alert each; scenarios that
neither training nor the evaluation ever draw) and is scored by ``selection_key``. With
``agent.select_final`` = k > 0 the k best snapshots of that screening are kept, and when the run
has finished each is scored again on ``agent.select_final_scenarios`` fresh validation scenarios;
the best of that final round is exported. The screening's winner is the best of many noisy
estimates (~35 scenarios per family and condition): its score is the luckiest, not the best
policy's, and the final round on more scenarios judges the few that remain (README, "Making
the agent learn").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..rollout import Group, run_groups
from ..seeds import scenario_ids
from ..settings import Settings


def validation_record(cfg: Settings, policy, seeds: list[int], theta_provider=None) -> dict:
    """The greedy ``policy`` over ``seeds``, drowsy and alert each, by the evaluation's own
    metric (no collision and keeping up), on scenarios the evaluation never uses: success over
    all of them, mean return, and the success of the worst (family, condition)."""
    # both conditions in one simulator: the rows each gets alone (rollout.run_groups)
    played = run_groups(cfg, [Group(policy, seeds, condition) for condition in ("drowsy", "alert")], theta_provider)
    rows = [row for part, _ in played for row in part]
    by_family = pd.DataFrame(rows).groupby(["kind", "condition"]).success_ours.mean()
    return {
        "val_success": round(float(np.mean([r["success_ours"] for r in rows])), 6),
        "val_return": round(float(np.mean([r["return"] for r in rows])), 4),
        "val_worst_family": round(float(by_family.min()), 6),
    }


def selection_key(cfg: Settings, record: dict) -> list[float]:
    """What policy selection maximises (``agent.select_by``): overall success, then return; or the
    worst family's success first, so that one failing family decides which snapshot is kept."""
    head = [record["val_worst_family"]] if cfg.agent.select_by == "worst_family" else []
    return head + [record["val_success"], record["val_return"]]


def validation_score(cfg: Settings, policy, seeds: list[int], theta_provider=None) -> tuple[float, float]:
    """(success, mean return) of ``validation_record``."""
    r = validation_record(cfg, policy, seeds, theta_provider)
    return r["val_success"], r["val_return"]


def final_seeds(cfg: Settings) -> list[int]:
    """The final round's validation scenarios: the stream's next ``select_final_scenarios`` after
    the screening's, so the two rounds never share a scenario."""
    a = cfg.agent
    return scenario_ids("validation", cfg.seed, a.select_scenarios + a.select_final_scenarios)[a.select_scenarios :]


@dataclass
class Selection:
    """One seed's policy selection: every validation score so far (``trace``), the best snapshot
    (its episode, score, validation record and weights) and, with a final round (``keep`` > 0),
    the ``keep`` best snapshots of the screening and their final scores."""

    episode: int | None = None
    score: list | None = None  # selection_key's, compared as a list
    record: dict | None = None
    trace: list[dict] = field(default_factory=list)
    weights: dict | None = None
    keep: int = 0
    candidates: list[dict] = field(default_factory=list)  # {"episode", "score", "weights"}, best first
    final: list[dict] = field(default_factory=list)  # the final round, one row per candidate

    def offer(self, episode: int, record: dict, score: list, weights) -> None:
        """A validation result: traced, and kept when it beats the best so far (``weights()``)
        or, with a final round, when it is among the ``keep`` best (ties: the earlier snapshot)."""
        self.trace.append({"episode": episode, **record})
        better = self.score is None or score > self.score
        in_top = self.keep and (len(self.candidates) < self.keep or score > self.candidates[-1]["score"])
        if not (better or in_top):
            return
        w = weights()
        if better:
            self.episode, self.score, self.record, self.weights = episode, score, record, w
        if in_top:
            self.candidates.append({"episode": episode, "score": score, "weights": w})
            self.candidates.sort(key=lambda c: c["score"], reverse=True)  # stable: the earlier first
            del self.candidates[self.keep :]

    def decide(self, rescore, key) -> None:
        """The final round: ``rescore(weights)`` -> validation record of each candidate (in
        episode order); the best by ``key(record)`` becomes the exported snapshot (ties: the
        earlier). Done once: a resumed run that has decided does not decide again."""
        if not self.keep or not self.candidates or self.final:
            return
        best = None
        for c in sorted(self.candidates, key=lambda c: c["episode"]):
            record = rescore(c["weights"])
            score = key(record)
            self.final.append({"episode": c["episode"], **record})
            if best is None or score > best[0]:
                best = (score, c, record)
        assert best is not None
        self.score, self.episode, self.record, self.weights = best[0], best[1]["episode"], best[2], best[1]["weights"]

    def state(self) -> tuple[dict, dict]:
        """(JSON-able state, weights) for a checkpoint."""
        meta = {
            "episode": self.episode,
            "score": self.score,
            "record": self.record,
            "trace": self.trace,
            "candidates": [{k: v for k, v in c.items() if k != "weights"} for c in self.candidates],
            "final": self.final,
        }
        weights = {"best": self.weights or {}, "candidates": [c["weights"] for c in self.candidates]}
        return meta, weights

    def load(self, meta: dict, weights: dict) -> None:
        self.episode, self.score, self.record = meta["episode"], meta["score"], meta["record"]
        self.trace, self.final = meta["trace"], meta.get("final", [])
        self.weights = weights["best"] or None
        kept = zip(meta.get("candidates", []), weights.get("candidates", []))
        self.candidates = [dict(c, weights=w) for c, w in kept]
