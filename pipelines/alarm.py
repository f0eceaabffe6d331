"""The detector as an alarm: drowsy episodes caught, how late, and false alarms per hour of
alert driving, on drivers the detector never saw (the timelines' out-of-sample detectors).

An **alarm** is raised when θ = 1 on ``alarm.consecutive`` consecutive updates, and not again
within ``alarm.refractory_s`` of the last one. A drowsy **episode** is the synthetic cohort's
ground truth (``_truth.json`` beside a recording: ``drowsy_episodes_s``) or, for a real
recording, the DEW before each button press (``[press - window_s, press]``). An episode is
detected by the first alarm in ``[onset, end + grace_s]``; its delay is that alarm's time minus
the onset. **Alert driving** is every update at least ``alert_margin_s`` from every episode;
false alarms are the alarms raised there, per hour of it.

**Chance**: the same θ sequence circularly shifted in time by a random offset (at least
``alarm.min_shift_s``), recording by recording, ``alarm.shuffles`` times: it keeps the
detector's flag rate and its runs, and breaks only the link to the episodes. The p-value is the
share of shifts that detect at least as many episodes (one-sided, with the +1 correction).
Intervals: subject bootstrap (drivers resampled with their recordings), 95 % percentile.

Examples
--------
>>> import numpy as np
>>> t = np.arange(0, 600, 10.0)
>>> theta = ((t >= 200) & (t < 260)).astype(int)
>>> raise_alarms(t, theta, consecutive=2, refractory_s=120).tolist()
[210.0]
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from .config import require, validates
from .settings import Settings
from .settings.sections import AlarmSettings


@validates
def validate(cfg: Settings) -> None:
    a = cfg.alarm
    c = a.consecutive
    require(isinstance(c, int) and c >= 1, "alarm.consecutive", "an integer >= 1", c)
    for key in ("refractory_s", "grace_s", "alert_margin_s", "min_shift_s"):
        v = a[key]
        require(isinstance(v, (int, float)) and 0 <= v < float("inf"), f"alarm.{key}", "a finite number >= 0", v)
    for key in ("shuffles", "bootstrap"):
        v = a[key]
        require(isinstance(v, int) and 10 <= v <= 100000, f"alarm.{key}", "an integer from 10 to 100000", v)


def raise_alarms(time_s: np.ndarray, theta: np.ndarray, *, consecutive: int, refractory_s: float) -> np.ndarray:
    """Alarm times: the update completing ``consecutive`` θ = 1 in a row, at most one per
    ``refractory_s`` (θ unknown counts as not drowsy)."""
    run, last, out = 0, -np.inf, []
    for t, th in zip(np.asarray(time_s, dtype=float), np.asarray(theta)):
        run = run + 1 if th == 1 else 0
        if run >= consecutive and t - last >= refractory_s:
            out.append(t)
            last = t
            run = 0
    return np.asarray(out, dtype=float)


def episodes_of(recording: Path, events_s: list[float], window_s: float) -> list[tuple[float, float]]:
    """Ground-truth episodes where the synthetic cohort wrote them, else the DEW of each press."""
    truth = recording.with_name(f"{recording.stem}_truth.json")
    if truth.is_file():
        return [(float(a), float(b)) for a, b in json.loads(truth.read_text())["drowsy_episodes_s"]]
    return [(float(e) - window_s, float(e)) for e in events_s]


def score(time_s: np.ndarray, alarms: np.ndarray, episodes: list[tuple[float, float]], a: AlarmSettings) -> dict:
    """One recording: episodes detected and their delays, false alarms and alert hours."""
    delays = []
    for onset, end in episodes:
        hit = alarms[(alarms >= onset) & (alarms <= end + a.grace_s)]
        delays.append(float(hit[0] - onset) if hit.size else np.nan)
    far = np.ones(len(time_s), bool)
    fa_ok = np.ones(len(alarms), bool)
    for onset, end in episodes:
        far &= (time_s < onset - a.alert_margin_s) | (time_s > end + a.alert_margin_s)
        fa_ok &= (alarms < onset - a.alert_margin_s) | (alarms > end + a.alert_margin_s)
    step = float(np.median(np.diff(time_s))) if len(time_s) > 1 else 0.0
    return {
        "episodes": len(episodes),
        "detected": int(np.isfinite(delays).sum()),
        "delays": delays,
        "false_alarms": int(fa_ok.sum()),
        "alert_h": float(far.sum() * step / 3600),
    }


def evaluate(timelines: dict[str, tuple[pd.DataFrame, list[tuple[float, float]]]], a: AlarmSettings, seed: int) -> dict:
    """Every recording's timeline (``time_s``, ``decision``) with its episodes: the alarm's
    figures, their subject-bootstrap intervals and the circular-shift chance test."""
    rng = np.random.default_rng([seed, 5051])

    def run(shift: dict[str, int] | None = None) -> dict[str, dict]:
        out = {}
        for name, (tl, eps) in timelines.items():
            t = tl.time_s.to_numpy(dtype=float)
            th = tl.decision.to_numpy()
            if shift is not None:
                th = np.roll(th, shift[name])
            al = raise_alarms(t, th, consecutive=a.consecutive, refractory_s=a.refractory_s)
            out[name] = score(t, al, eps, a)
        return out

    observed = run()
    n = {k: len(tl) for k, (tl, _) in timelines.items()}
    step = {k: float(np.median(np.diff(tl.time_s))) if len(tl) > 1 else 1.0 for k, (tl, _) in timelines.items()}
    chance = []
    for _ in range(a.shuffles):
        shift = {}
        for k in timelines:
            lo = min(int(np.ceil(a.min_shift_s / step[k])), max(0, n[k] // 2))
            shift[k] = int(rng.integers(lo, max(lo + 1, n[k] - lo))) if n[k] > 1 else 0
        chance.append(_totals(run(shift)))
    obs = _totals(observed)
    det_chance = np.array([c["detected"] for c in chance])
    subjects = sorted({k.split("_")[0] for k in timelines})
    boot = []
    for _ in range(a.bootstrap):
        pick = rng.choice(subjects, size=len(subjects), replace=True)
        boot.append(
            _totals({f"{k}#{i}": v for i, s in enumerate(pick) for k, v in observed.items() if k.split("_")[0] == s})
        )

    def ci(key: str) -> list[float]:
        vals = np.array([b[key] for b in boot], dtype=float)
        vals = vals[np.isfinite(vals)]
        return (
            [round(float(np.percentile(vals, 2.5)), 4), round(float(np.percentile(vals, 97.5)), 4)]
            if vals.size
            else [float("nan"), float("nan")]
        )

    return {
        "recordings": len(timelines),
        "subjects": len(subjects),
        **{k: obs[k] for k in ("episodes", "detected", "false_alarms")},
        "alert_h": round(obs["alert_h"], 3),
        "detected_fraction": obs["detected_fraction"],
        "detected_fraction_ci95": ci("detected_fraction"),
        "median_delay_s": obs["median_delay_s"],
        "median_delay_s_ci95": ci("median_delay_s"),
        "false_alarms_per_h": obs["false_alarms_per_h"],
        "false_alarms_per_h_ci95": ci("false_alarms_per_h"),
        "chance_detected_fraction": float(det_chance.mean() / max(1, obs["episodes"])),
        "chance_median_delay_s": float(np.nanmedian([c["median_delay_s"] for c in chance])),
        "chance_false_alarms_per_h": float(np.mean([c["false_alarms_per_h"] for c in chance])),
        "p_value_vs_shifted": float((1 + (det_chance >= obs["detected"]).sum()) / (1 + len(chance))),
        "shuffles": len(chance),
        "rule": {k: a[k] for k in ("consecutive", "refractory_s", "grace_s", "alert_margin_s")},
    }


def _totals(per: dict[str, dict]) -> dict:
    eps = sum(v["episodes"] for v in per.values())
    det = sum(v["detected"] for v in per.values())
    delays = [d for v in per.values() for d in v["delays"] if np.isfinite(d)]
    fa = sum(v["false_alarms"] for v in per.values())
    hours = sum(v["alert_h"] for v in per.values())
    return {
        "episodes": eps,
        "detected": det,
        "detected_fraction": det / eps if eps else float("nan"),
        "median_delay_s": float(np.median(delays)) if delays else float("nan"),
        "false_alarms": fa,
        "alert_h": hours,
        "false_alarms_per_h": fa / hours if hours else float("nan"),
    }


def markdown(s: dict, source: str) -> str:
    def iv(k: str, fmt: str = ".2f") -> str:
        lo, hi = s[f"{k}_ci95"]
        return f"[{lo:{fmt}}, {hi:{fmt}}]"

    r = s["rule"]
    return "\n".join(
        [
            "# The detector as an alarm (drivers it never saw)",
            "",
            f"{s['recordings']} recordings of {s['subjects']} drivers, each through {source}. An alarm: θ = 1 on "
            f"{r['consecutive']} consecutive updates, at most one per {r['refractory_s']:g} s; an episode is detected "
            f"by an alarm between its onset and {r['grace_s']:g} s after its end; false alarms: alarms at least "
            f"{r['alert_margin_s']:g} s from every episode, per hour of that alert driving. Intervals: subject "
            "bootstrap 95 %. Chance: the same θ circularly shifted in time (recording by recording), "
            f"{s['shuffles']} shifts.",
            "",
            "| | Detector | Chance (θ shifted in time) |",
            "|---|---|---|",
            f"| Drowsy episodes detected | {s['detected']} of {s['episodes']} = {s['detected_fraction']:.1%} "
            f"{iv('detected_fraction')} | {s['chance_detected_fraction']:.1%} |",
            f"| Median delay after onset | {s['median_delay_s']:.0f} s {iv('median_delay_s', '.0f')} | "
            f"{s['chance_median_delay_s']:.0f} s |",
            f"| False alarms per hour of alert driving | {s['false_alarms_per_h']:.2f} {iv('false_alarms_per_h')} "
            f"({s['false_alarms']} in {s['alert_h']:.1f} h) | {s['chance_false_alarms_per_h']:.2f} |",
            f"| One-sided p, episodes detected vs shifted | {s['p_value_vs_shifted']:.4f} | |",
            "",
        ]
    )
