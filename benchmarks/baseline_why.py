"""Why the first minutes of a drive make a poor personal baseline on the synthetic cohort, and
what a running reference does instead (README, "The driver's own baseline").

    .venv/bin/python benchmarks/baseline_why.py [--cnm C6400_N6_M72]     # reads artifacts/ (make all)

Per recording, for heart rate and RMSSD: the driver's alert level (median over the
recording's NSRW capsules), the level the calibration period gives (median of the reference
capsules inside the first ``extract.baseline_s``), the level the running reference gives at
each NSRW (capsules ending before it, ``detect.baseline.history_s`` back), and the drowsy shift
(DEW median minus NSRW median). Printed: medians over recordings of the absolute errors, next
to the between-recording spread the baseline is there to remove. Labels are read here only to
measure; the baseline itself never reads one. A last line shows the cohort's median heart rate
over the first 20 minutes of the drive.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.features import load_features, load_reference  # noqa: E402
from pipelines.report import for_config  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cnm", default="C6400_N6_M72")
    ap.add_argument("--artifacts", default=str(ROOT / "artifacts"))
    args = ap.parse_args()
    warnings.simplefilter("ignore", RuntimeWarning)
    cfg = load_config(None)
    store = ArtifactStore(args.artifacts)
    arts = [r for r in store.list("hrv") if r["valid"]]
    art = next(
        (store.load_path(r["path"], "hrv") for r in arts
         if json.loads((r["path"] / "features.json").read_text())["cnm"] == args.cnm),
        None,
    )
    if art is None or for_config(store, "extract", cfg)[0] is None:
        sys.exit(f"no HRV artefact of {args.cnm} under {args.artifacts}: run make all first")
    X, names, rows = load_features(art)
    grids = load_reference(art)
    fs = float(cfg["data"]["sampling_rate"])
    C = int(json.loads(art.file("features.json").read_text())["C"])
    B = cfg["extract"]["baseline_s"] * fs
    H = (cfg["detect"]["baseline"]["history_s"] or 1e9) * fs
    print(f"{args.cnm}, {len(grids)} recordings; calibration period {cfg['extract']['baseline_s']:g} s, running "
          f"history {cfg['detect']['baseline']['history_s']} s")
    for feature in ("HR_Mean", "HRV_RMSSD"):
        j = names.index(feature)
        levels, initial, running, shift = [], [], [], []
        for (subject, trial), (starts, G) in grids.items():
            m = ((rows.subject.astype(str) == subject) & (rows.trial == trial)).to_numpy()
            x, y, t = X[m][:, :, j], rows.label[m].to_numpy(), rows.start_s[m].to_numpy() * fs
            alert = np.nanmedian(x[y == 0])
            levels.append(alert)
            initial.append(abs(np.nanmedian(G[starts + C <= B, j]) - alert))
            run = [np.nanmedian(G[(starts + C <= s) & (starts >= s - H), j]) for s in t[y == 0]]
            running.append(abs(np.median(run) - alert))
            shift.append(abs(np.nanmedian(x[y == 1]) - alert))
        print(f"{feature}: between-recording SD of the alert level {np.std(levels):.2f}; median |error| of the "
              f"calibration-period level {np.median(initial):.2f}, of the running level {np.median(running):.2f}; "
              f"median |drowsy shift| {np.median(shift):.2f}")
    # is the start of a drive special? the same 5-min level, taken at the start and mid-drive,
    # against the level 30-60 min in (no label read)
    j = names.index("HR_Mean")

    def level(starts, G, a, b):
        return np.nanmedian(G[(starts >= a * 60 * fs) & (starts + C <= b * 60 * fs), j])

    start_gap, mid_gap = [], []
    for starts, G in grids.values():
        ref = level(starts, G, 30, 60)
        start_gap.append(abs(level(starts, G, 0, 5) - ref))
        mid_gap.append(abs(level(starts, G, 60, 65) - ref))
    print(f"HR_Mean, median over recordings: |minutes 0-5 - minutes 30-60| {np.median(start_gap):.2f} bpm, "
          f"|minutes 60-65 - minutes 30-60| {np.median(mid_gap):.2f} bpm")


if __name__ == "__main__":
    main()
