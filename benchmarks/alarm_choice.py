"""The alarm rule's trade-off (``alarm.*``), on a tuning cohort's out-of-sample timelines.

    .venv/bin/python benchmarks/transfer_check.py --cohort-seed 101 --work artifacts-tuning-alarm
    .venv/bin/python benchmarks/alarm_choice.py --store artifacts-tuning-alarm/store

For every rule (consecutive updates x probability level x refractory period) it prints the
share of drowsy episodes detected, the median delay after onset and false alarms per hour of
alert driving (``pipelines/alarm.py``; the probability level replaces the detector's own
threshold when it is higher). A rule is chosen here, on drivers of a cohort nothing is
reported on, never on the default cohort's figures.

``--floor`` first prints what no rule on these timelines can beat: overlapping episodes merged
into bouts, the median delay from a bout's onset to the first single update whose probability
reaches each level (an alarm needs at least that update), and the share of alert updates
flagged by time on task (a start-up transient would fall; a detector's specificity does not).
It is a diagnosis, not a choice, so it may be run on the reported cohort's timelines.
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
    ap.add_argument("--floor", action="store_true", help="print the delay floor and the flag rate by time on task")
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
    if args.floor:
        floor(timelines, cfg["alarm"]["alert_margin_s"], cfg["alarm"]["grace_s"])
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


def bouts(episodes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Overlapping or touching episodes as one bout (an alarm cannot tell them apart)."""
    out: list[list[float]] = []
    for a, b in sorted(episodes):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def floor(timelines: dict, margin_s: float, grace_s: float) -> None:
    """A bout counts as reached by an update from its onset to ``grace_s`` after its end (the
    window ``alarm.score`` gives an alarm); alert updates are ``margin_s`` from every episode."""
    levels = [("own threshold", None), ("p >= 0.5", 0.5), ("p >= 0.8", 0.8), ("p >= 0.9", 0.9)]
    merged = {s: bouts(e) for s, (_, e) in timelines.items()}
    n_bouts = sum(map(len, merged.values()))
    print(f"\n{sum(len(e) for _, e in timelines.values())} episodes in {n_bouts} bouts")
    print("| first update at | bouts reached | median delay from bout onset (s) |\n|---|---|---|")
    for label, level in levels:
        delays, reached = [], 0
        for s, (f, _) in timelines.items():
            hit = f.decision == 1 if level is None else f.probability.fillna(0) >= level
            for a, b in merged[s]:
                t = f.time_s[hit & (f.time_s >= a) & (f.time_s <= b + grace_s)]
                if len(t):
                    reached += 1
                    delays.append(float(t.iloc[0] - a))
        med = float(pd.Series(delays).median()) if delays else float("nan")
        print(f"| {label} | {reached} of {n_bouts} | {med:.0f} |")
    print("\n| time on task (s) | alert updates | flagged |\n|---|---|---|")
    for lo, hi in ((0, 900), (900, 1800), (1800, 3600), (3600, float("inf"))):
        n = flagged = 0
        for f, e in timelines.values():
            alert = pd.Series(True, index=f.index)
            for a, b in e:
                alert &= (f.time_s < a - margin_s) | (f.time_s > b + margin_s)
            sel = alert & (f.time_s >= lo) & (f.time_s < hi)
            n += int(sel.sum())
            flagged += int((f.decision[sel] == 1).sum())
        print(f"| {lo:g}-{hi:g} | {n} | {flagged / max(n, 1):.1%} |")
    print()


if __name__ == "__main__":
    main()
