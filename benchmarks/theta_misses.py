"""Which drowsy episodes does θ miss, and would a lower alarm level find them? On one half of the
detector's timelines, the episodes the agents' θ source draws (``pipelines.timelines``: segments
of ``sim.episode_s`` ending at a button press, and alert segments far from any), counted directly, with no
agent: the share of drowsy episodes whose θ is 0 throughout (a miss) and the share of alert
episodes with θ = 1 at least once (a false alarm), for the detector's own decisions and for
decisions raised wherever the probability reaches each ``--levels`` value.

    .venv/bin/python benchmarks/theta_misses.py --timelines ARTIFACTS/timelines/KEY [--part train]
        [--levels 0.5 0.3 0.1] [--out CSV]

``--part train`` (the default) is the half that training and policy selection use; nothing is
chosen here, so the evaluation half may be counted as a diagnosis.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pipelines.cache import ArtifactStore, CacheError  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.sim.drowsiness import from_timeline  # noqa: E402
from pipelines.timelines import theta_provider  # noqa: E402


def count(provider, level: float | None) -> dict:
    """Misses and false alarms over ``provider``'s pool, decisions raised at ``level`` if given."""
    rates = {}
    for cond in ("drowsy", "alert"):
        hits = []
        for tl, offset in provider.pool[cond]:
            if level is not None:
                raised = (tl.decision == 1) | (tl.probability.fillna(0.0) >= level)
                tl = tl.assign(decision=raised.astype(np.int8))
            detected, _ = from_timeline(tl, offset, provider.n, provider.step_s)
            hits.append(detected.max() == 1)
        rates[cond] = (len(hits), float(np.mean(hits)))
    return {
        "level": "detector" if level is None else level,
        "drowsy_episodes": rates["drowsy"][0],
        "missed": round(1.0 - rates["drowsy"][1], 4),
        "alert_episodes": rates["alert"][0],
        "false_alarm": round(rates["alert"][1], 4),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--timelines", type=Path, required=True, help="a timelines artefact directory")
    ap.add_argument("--part", choices=("train", "evaluate"), default="train")
    ap.add_argument("--levels", type=float, nargs="*", default=[0.5, 0.4, 0.3, 0.2, 0.15, 0.1])
    ap.add_argument("--out", type=Path)
    a = ap.parse_args(argv)
    try:  # the store's own check: a damaged artefact or another stage's is refused by name
        timelines = ArtifactStore(a.timelines.parent.parent).load_path(a.timelines, "timelines")
    except CacheError as e:
        ap.error(f"--timelines: {e}")
    bad = [x for x in a.levels if not 0.0 < x < 1.0]
    if bad:
        ap.error(f"--levels: expected probabilities strictly between 0 and 1, got {bad[0]:g}")
    provider = theta_provider(load_config(None, {}), timelines, a.part)
    rows = pd.DataFrame([count(provider, lv) for lv in [None, *a.levels]])
    print(f"{a.part} half of {a.timelines.name} ({provider.split}); an episode is {provider.n} decisions")
    print(rows.to_string(index=False))
    if a.out:
        rows.to_csv(a.out, index=False)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
