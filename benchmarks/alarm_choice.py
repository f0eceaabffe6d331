"""The alarm rule's trade-off (``alarm.*``), on a tuning cohort's out-of-sample timelines.

    .venv/bin/python benchmarks/transfer_check.py --cohort-seed 101 --work artifacts-tuning-alarm
    .venv/bin/python benchmarks/alarm_choice.py --store artifacts-tuning-alarm/store

For every rule (consecutive updates x probability level x refractory period) it prints the
share of drowsy episodes detected, the median delay after onset and false alarms per hour of
alert driving (``pipelines/alarm.py``; the probability level replaces the detector's own
threshold when it is higher). A rule is chosen here, on drivers of a cohort nothing is
reported on, never on the default cohort's figures.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines import alarm  # noqa: E402
from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config, merge  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="artefact root holding a timelines artefact")
    ap.add_argument("--data", default=None, help="the cohort's directory (truth files); default: beside the store")
    args = ap.parse_args()
    cfg = load_config(None)
    store = ArtifactStore(args.store)
    tl = store.latest("timelines")
    if tl is None:
        sys.exit(f"{args.store}: no timelines artefact (run benchmarks/transfer_check.py first)")
    data = Path(args.data) if args.data else next(Path(args.store).parent.glob("cohort-seed*"))
    timelines = {}
    for name in sorted(n for n in tl.manifest["files"] if n.endswith(".csv")):
        stem = name[:-4]
        frame = pd.read_csv(tl.path / name)
        events = json.loads((tl.path / f"{stem}.events.json").read_text())
        timelines[stem] = (frame, alarm.episodes_of(data / f"{stem}.edf", events, cfg["extract"]["window_s"]))
    print(f"{len(timelines)} recordings from {tl.path.name}; cohort {data.name}")
    print("| consecutive | P level | refractory_s | detected | median delay (s) | false alarms / alert h |")
    print("|---|---|---|---|---|---|")
    for k, level, refractory in itertools.product([1, 2, 3, 4, 6], [0.0, 0.6, 0.7, 0.8, 0.9], [120.0, 300.0]):
        over = {"consecutive": k, "refractory_s": refractory, "shuffles": 10, "bootstrap": 10}
        rule = merge(cfg, {"alarm": over}, "alarm choice").alarm
        shown = {
            s: (f.assign(decision=((f.decision == 1) & (f.probability.fillna(0) >= level)).astype(int)), e)
            for s, (f, e) in timelines.items()
        }
        r = alarm.evaluate(shown, rule, 0)
        lvl = "own" if level == 0 else f"{level:.1f}"
        print(f"| {k} | {lvl} | {refractory:g} | {r['detected_fraction']:.1%} | {r['median_delay_s']:.0f} | "
              f"{r['false_alarms_per_h']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
