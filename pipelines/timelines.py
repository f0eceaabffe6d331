"""The detector's timelines θ(t) over whole recordings, and the θ the agents see.

``timelines_stage`` runs every recording through a detector that never saw its driver (the
nested LOSO's outer-fold detectors, or the final detector over its hold-out drivers) and scores
the detector as an alarm (``pipelines.alarm``). ``theta_provider`` turns those timelines into
per-episode θ for training (one half of the drivers) and evaluation (the other half).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .cache import Artifact, ArtifactStore
from .progress import Progress, ensure
from .reads import stage_function
from .settings import Settings
from .stages import STAGES, cache_params


@stage_function("timelines")
def timelines_stage(
    cfg: Settings,
    store: ArtifactStore,
    inputs: dict,
    *,
    data_dir=None,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """Drowsiness timelines θ(t) that the agents see, every one out of sample: under
    ``detect.outer: loso`` each subject's recordings through the outer-fold detector that never
    saw that subject (``inputs["loso"]``, all subjects); under ``holdout``, the final detector
    (``inputs["detector"]``) over the recordings of its hold-out subjects."""
    import pandas as pd

    from .data import list_recordings
    from .detect.final import Detector
    from .extract import resolve_data_dir

    (source_stage,) = STAGES["timelines"].upstream_for(cfg)  # the LOSO study's detectors, or the final one
    det_art = inputs[source_stage]
    if source_stage == "loso":
        stems = None  # every recording
    else:
        held = pd.read_csv(det_art.file("holdout_predictions.csv"))
        stems = sorted({"_".join(w.split("_")[:2]) for w in held.window_id})
    data_path = resolve_data_dir(cfg, data_dir, progress, store=store)
    files = [p for p in list_recordings(data_path) if stems is None or p.stem in stems]
    overlap = cfg.evaluate.detector_overlap

    def detector_for(stem: str) -> Detector:
        if cfg.detect.outer != "loso":
            return Detector(det_art)
        subject = stem.split("_")[0]
        return Detector(det_art, f"outer_{subject}.json", f"outer_{subject}.pt")

    def build(tmp: Path) -> dict:
        from . import alarm

        rows, timelines = [], {}
        with ensure(progress).task(f"timelines: {len(files)} recordings", total=len(files)) as adv:
            for path in files:
                rows.append(timeline_of(path, detector_for(path.stem), cfg, overlap, tmp))
                tl = pd.read_csv(tmp / f"{path.stem}.csv")
                events = json.loads((tmp / f"{path.stem}.events.json").read_text())
                timelines[path.stem] = (tl, alarm.episodes_of(path, events, cfg.extract.window_s))
                adv(1)
        # the detector as an alarm on drivers it never saw (the report's "as an alarm" section)
        alarms = alarm.evaluate(timelines, cfg.alarm, cfg.seed)
        source = (
            "the outer-fold detector of the nested LOSO that never saw that driver"
            if cfg.detect.outer == "loso"
            else "the final detector (its hold-out drivers only)"
        )
        (tmp / "alarm.md").write_text(alarm.markdown(alarms, source))
        return {"recordings": rows, "overlap": overlap, "detectors": cfg.detect.outer, "alarm": alarms}

    return store.publish(
        "timelines", cache_params(cfg, "timelines"), {"detector": det_art.key}, build, force=force, progress=progress
    )


def timeline_of(path: Path, det, cfg: Settings, overlap: float, tmp: Path) -> dict:
    """One recording's timeline CSV (with the truth of each window) and its events, into ``tmp``."""
    from .detect.final import detect_recording

    tl, rec = detect_recording(path, det, cfg, overlap=overlap)
    ends = tl.time_s.to_numpy()
    truth = np.zeros(len(tl), dtype=bool)
    for e in rec.events_s:
        truth |= (ends >= e - cfg.extract.window_s) & (ends <= e)
    tl.assign(truth=truth.astype(int)).to_csv(tmp / f"{rec.stem}.csv", index=False)
    (tmp / f"{rec.stem}.events.json").write_text(json.dumps([float(e) for e in rec.events_s]))
    return {"recording": rec.stem, "windows": len(tl), "flagged": float(tl.decision.mean())}


def theta_provider(cfg: Settings, timelines: Artifact, part: str):
    """Episode drowsiness from the detector's timelines: DEW segments (ending at a button press:
    the driver is truly drowsy, θ is what the detector said) and NSRW segments (far from any
    press: truly alert), drawn from the scenario id, so a scenario replays with the same signal.

    ``part`` keeps training apart from evaluation: the timelines' subjects are split in two
    (``train``: training and policy selection; ``evaluate``: ``drowsy evaluate`` only). With a
    single subject the split is by recording, and ``provider.split`` says so."""
    import json

    import pandas as pd

    from .errors import DataError

    if part not in ("train", "evaluate"):
        raise ValueError(f"part must be train or evaluate, got {part!r}")
    s = cfg.sim
    step_s = s.dt * s.decision_every
    n = int(round(s.episode_s / step_s))
    names = sorted(x for x in timelines.manifest["files"] if x.endswith(".csv"))
    subjects = sorted({x.split("_")[0] for x in names})
    if len(subjects) >= 2:
        mine = set(subjects[0::2] if part == "train" else subjects[1::2])
        names, split = [x for x in names if x.split("_")[0] in mine], "by subject"
    elif len(names) >= 2:
        names, split = (names[0::2] if part == "train" else names[1::2]), "by recording (one subject only)"
    else:
        split = "none (one recording: training and evaluation share it)"
    pool: dict[str, list] = {"drowsy": [], "alert": []}
    for name in names:
        tl = pd.read_csv(timelines.path / name)
        events = json.loads((timelines.path / name.replace(".csv", ".events.json")).read_text())
        t0, t1 = tl.time_s.min(), tl.time_s.max()
        for e in events:
            if t0 <= e - s.episode_s and e <= t1:
                pool["drowsy"].append((tl, e - s.episode_s))
        for o in np.arange(t0, t1 - s.episode_s, s.episode_s):
            if all(abs(o - e) > 300 and abs(o + s.episode_s - e) > 300 for e in events):
                pool["alert"].append((tl, float(o)))
    if not pool["drowsy"] or not pool["alert"]:
        raise DataError(f"{timelines.path}: timelines ({part} part) hold no usable drowsy/alert segments for episodes")

    return ThetaProvider(pool, n, step_s, str(timelines.path), [x[:-4] for x in names], split)


class ThetaProvider:
    """``provider(seed, condition)`` -> (θ the detector reported, true drowsiness) per decision step,
    from one DEW (drowsy) or NSRW-like (alert) segment of the timelines, drawn from the seed."""

    def __init__(self, pool: dict[str, list], n: int, step_s: float, source: str, recordings: list[str], split: str):
        self.pool, self.n, self.step_s, self.source = pool, n, step_s, source
        self.pool_sizes = {k: len(v) for k, v in pool.items()}
        self.recordings, self.split = recordings, split

    def __call__(self, seed: int, condition: str | None = None) -> tuple[np.ndarray, np.ndarray]:
        from .sim.drowsiness import from_timeline

        rng = np.random.default_rng([seed, 4711])
        cond = condition or ("drowsy" if rng.uniform() < 0.5 else "alert")
        tl, offset = self.pool[cond][int(rng.integers(len(self.pool[cond])))]
        detected, _ = from_timeline(tl, offset, self.n, self.step_s, source=self.source)
        return detected, np.full(self.n, 1 if cond == "drowsy" else 0, dtype=np.int8)


def theta_source(cfg: Settings, tls: Artifact | None, part: str):
    """(provider, cache-key string) of ``part`` of the detector's timelines, or scripted θ
    (``(None, "scripted")``) without them."""
    if tls is None:
        return None, "scripted"
    return theta_provider(cfg, tls, part), f"detector:{tls.key}:{part}"


def drowsiness_source(
    cfg: Settings, store: ArtifactStore, setting: str, part: str, data_dir=None, progress: Progress | None = None
):
    """(provider, cache-key string): detector timelines (``part`` of them, resolved with their
    upstream) or scripted (None)."""
    from . import pipeline

    if setting != "detector":
        return None, "scripted"
    return theta_source(cfg, pipeline.resolve("timelines", cfg, store, data_dir, progress=progress), part)
