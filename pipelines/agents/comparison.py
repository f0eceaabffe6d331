"""The ``agent-comparison`` stage: the paper's training figure over every run of ``train-agent
--algo all`` (minimum and mean episode reward, 10-episode moving window, per algorithm, with a
95 % t interval across training seeds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..cache import Artifact, ArtifactStore
from ..plotting import pyplot
from ..progress import Progress
from ..reads import stage_function
from ..settings import Settings
from ..stages import cache_params
from ..stats import t_interval


@stage_function("agent-comparison")
def comparison(
    cfg: Settings, store: ArtifactStore, runs: dict[tuple[str, int], Artifact], *, progress: Progress | None = None
) -> Artifact:
    """The paper's training figure: min and mean episode reward (10-episode moving window) per algorithm."""
    params = cache_params(cfg, "agent-comparison", runs=sorted(f"{a}/{s}" for a, s in runs))
    inputs = {f"{a}/{s}": art.key for (a, s), art in runs.items()}

    def build(tmp: Path) -> dict:
        plt = pyplot()
        rows = []
        for (algo, seed), art in sorted(runs.items()):
            log = pd.read_csv(art.file("log.csv"))
            rows.append(
                log.assign(algo=algo, seed=seed)[
                    ["algo", "seed", "episode", "return", "return_mean10", "return_min10", "collision"]
                ]
            )
        curves = pd.concat(rows)
        curves.to_csv(tmp / "training_curves.csv", index=False)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
        summary = {}
        for algo in dict.fromkeys(curves.algo):
            sub = curves[curves.algo == algo]
            for ax, col, title in (
                (axes[0], "return_min10", "minimum reward"),
                (axes[1], "return_mean10", "average reward"),
            ):
                piv = sub.pivot_table(index="episode", columns="seed", values=col)
                m = piv.mean(axis=1)
                label = {"dd-dqn": "DD-DQN", "dd-dqn-blind": "DD-DQN (blind)"}.get(algo, algo.upper())
                ax.plot(m.index, m, label=f"{label} ({piv.shape[1]} seed{'s' if piv.shape[1] > 1 else ''})", lw=1.2)
                if piv.shape[1] > 1:  # 95 % t interval of the mean across training seeds
                    band = np.array([t_interval(r.dropna())[1:] for _, r in piv.iterrows()])
                    ax.fill_between(m.index, band[:, 0], band[:, 1], alpha=0.2)
                ax.set(title=f"{title} (10-episode moving window)", xlabel="episode", ylabel="episode reward")
            last = sub.groupby("seed").tail(50)
            summary[algo] = {
                "mean_return_last50": round(float(last["return"].mean()), 2),
                "min10_last": round(float(sub.groupby("seed").tail(1).return_min10.mean()), 2),
                "collisions_last50": int(last.collision.sum()),
            }
        for ax in axes:
            ax.legend()
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(tmp / "training_comparison.png", dpi=120, metadata={"Software": None})
        plt.close(fig)
        ranking = sorted(summary, key=lambda a: -summary[a]["mean_return_last50"])
        return {"algorithms": summary, "order_by_mean_return_last50": ranking}

    return store.publish("agent-comparison", params, inputs, build, progress=progress)
