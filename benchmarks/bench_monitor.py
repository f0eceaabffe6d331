"""drowsy monitor, measured: per-update compute latency, detection delay after a drowsy onset
(the synthetic cohort's ground truth), false alarms while alert, and agreement with the
offline timeline.

    .venv/bin/python benchmarks/bench_monitor.py [--detector DIR] [--recordings 6]

Each recording is replayed at full speed in random chunks (as a live sender would push them);
latency is the compute time of an update (its capsule's HRV, the network, and the share of the
R-peak segment that completed it). Delay: from an episode's onset (``_truth.json``) to the
first θ = 1 with the window ending inside ``[onset, end + 120 s]``; an episode without one is
missed. False alarms: θ = 1 in windows ending at least 300 s from every episode.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipelines import monitor as M  # noqa: E402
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
    chance: list[float] = []
    lat, delays, missed, alarms, alert_windows, max_diff, n_up = [], [], 0, 0, 0, 0.0, 0
    for path in files:
        rec = read_edf(path)
        truth = json.loads(path.with_name(f"{path.stem}_truth.json").read_text())["drowsy_episodes_s"]
        mon = M.DrowsinessMonitor(det, cfg)
        chunks = []
        i = 0
        while i < rec.ecg.size:
            n = int(rng.integers(16, 2048))
            chunks.append(M.Chunk(rec.ecg[i : i + n]))
            i += n
        ups: list = []

        def collect(u, flags, ups=ups) -> None:
            if u is not None:
                ups.append(u)

        M.run(mon, iter(chunks), on_update=collect)
        n_up += len(ups)
        lat += [u.latency_s * 1e3 for u in ups]
        t = np.array([u.time_s for u in ups])
        th = np.array([-1 if u.theta is None else u.theta for u in ups])
        shuffled = rng.permutation(th)  # chance: the same flag rate, no relation to the truth
        for onset, end in truth:
            inside = (t >= onset) & (t <= end + 120)
            hit = np.flatnonzero(inside & (th == 1))
            if hit.size:
                delays.append(t[hit[0]] - onset)
            else:
                missed += 1
            hit = np.flatnonzero(inside & (shuffled == 1))
            chance.append(t[hit[0]] - onset if hit.size else np.nan)
        far = np.ones(t.size, bool)
        for onset, end in truth:
            far &= (t < onset - 300) | (t > end + 300)
        alert_windows += int(far.sum())
        alarms += int((th[far] == 1).sum())
        stride = mon.stride
        offline, _ = detect_recording(path, det, cfg, overlap=1 - stride / mon.L)
        diff = np.abs(offline.probability.to_numpy() - [u.probability for u in ups])
        max_diff = max(max_diff, float(np.nanmax(diff)))
    lat_a = np.asarray(lat)
    n_ep = len(delays) + missed
    print(f"detector: {det.meta['model']} + {det.meta['cnm']['name']}; {len(files)} recordings, {n_up} updates, "
          f"stride {stride / det.meta['sampling_rate']:.1f} s")
    step_ms = stride / det.meta["sampling_rate"] * 1e3
    print(f"compute latency per update: median {np.median(lat_a):.1f} ms, p99 {np.percentile(lat_a, 99):.1f} ms, "
          f"max {lat_a.max():.1f} ms (capsule step {step_ms:.0f} ms)")
    if delays:
        d = np.asarray(delays)
        print(f"detection delay after a drowsy onset: median {np.median(d):.0f} s, IQR {np.percentile(d, 25):.0f}-"
              f"{np.percentile(d, 75):.0f} s; {len(delays)} of {n_ep} episodes detected "
              f"({len(delays) / max(1, n_ep) * 100:.0f} %)")
        c = np.asarray(chance)
        print(f"  chance (the same θ shuffled in time): median {np.nanmedian(c):.0f} s, "
              f"{np.isfinite(c).sum()} of {n_ep} detected")
    print(f"false alarms while alert (>= 300 s from any episode): {alarms} of {alert_windows} updates "
          f"({alarms / max(1, alert_windows) * 100:.1f} %)")
    print(f"live vs offline timeline: max |P difference| {max_diff:.2e}")


if __name__ == "__main__":
    main()
