"""drowsy monitor, measured: per-update compute latency, agreement with the offline timeline,
and the alarm figures (``pipelines/alarm.py``: episodes detected, delay after onset, false
alarms per hour of alert driving, against the same θ shifted in time).

    .venv/bin/python benchmarks/bench_monitor.py [--detector DIR] [--recordings 6]

Each recording is replayed at full speed in random chunks (as a live sender would push them);
latency is the compute time of an update (its capsule's HRV, the network, and the share of the
R-peak segment that completed it). The detector is the final one (default: the newest), which
was trained on most of these drivers: the alarm figures here are in-sample for them. The
report's "as an alarm" section gives them on drivers the detector never saw (the timelines'
outer-fold detectors).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipelines import alarm  # noqa: E402
from pipelines import monitor as M  # noqa: E402
from pipelines import stream as S  # noqa: E402
from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.data import read_edf  # noqa: E402
from pipelines.detect.final import Detector, detect_recording  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--detector", type=Path, help="detector artefact (default: the newest under artifacts/)")
    ap.add_argument("--data", type=Path, default=ROOT / "data/dddb-synth")
    ap.add_argument("--recordings", type=int, default=6)
    ap.add_argument("--config", default="default")
    a = ap.parse_args()
    cfg = load_config(a.config)
    store = ArtifactStore(ROOT / "artifacts")
    art = store.load_path(a.detector, "detector") if a.detector else store.latest("detector")
    det = Detector(art)
    files = sorted(p for p in a.data.glob("*.edf") if not p.stem.endswith("_annotations"))[: a.recordings]
    rng = np.random.default_rng(0)
    lat, max_diff, n_up = [], 0.0, 0
    timelines: dict = {}
    for path in files:
        rec = read_edf(path)
        mon = M.DrowsinessMonitor(det, cfg)
        chunks = []
        i = 0
        while i < rec.ecg.size:
            n = int(rng.integers(16, 2048))
            chunks.append(S.Chunk(rec.ecg[i : i + n]))
            i += n
        ups: list = []

        def collect(u, flags, ups=ups) -> None:
            if u is not None:
                ups.append(u)

        S.run(mon, iter(chunks), on_update=collect)
        n_up += len(ups)
        lat += [u.latency_s * 1e3 for u in ups]
        tl = pd.DataFrame({"time_s": [u.time_s for u in ups],
                           "decision": [0 if u.theta is None else u.theta for u in ups]})
        timelines[path.stem] = (tl, alarm.episodes_of(path, list(rec.events_s), det.meta["window_s"]))
        stride = mon.stride
        offline, _ = detect_recording(path, det, cfg, overlap=1 - stride / mon.L)
        diff = np.abs(offline.probability.to_numpy() - [u.probability for u in ups])
        max_diff = max(max_diff, float(np.nanmax(diff)))
    lat_a = np.asarray(lat)
    print(f"detector: {det.meta['model']} + {det.meta['cnm']['name']}; {len(files)} recordings, {n_up} updates, "
          f"stride {stride / det.meta['sampling_rate']:.1f} s")
    step_ms = stride / det.meta["sampling_rate"] * 1e3
    print(f"compute latency per update: median {np.median(lat_a):.1f} ms, p99 {np.percentile(lat_a, 99):.1f} ms, "
          f"max {lat_a.max():.1f} ms (capsule step {step_ms:.0f} ms)")
    a = alarm.evaluate(timelines, cfg["alarm"], cfg["seed"])
    print(alarm.markdown(a, "the final detector (in-sample for the drivers it was trained on)"))
    print(f"live vs offline timeline: max |P difference| {max_diff:.2e}")


if __name__ == "__main__":
    main()
