"""A synthetic cohort shaped exactly like the Drivers Drowsiness Database.

Per subject and trial it writes ``{ID}_{trial}.edf`` (4 EEG, 2 EOG and 1 ECG
channel, 16-bit, 128 Hz), ``{ID}_{trial}_annotations.edf`` (EDF+ annotations of
the button presses) and, so that R-peak detection can be scored, the ground
truth beside it: ``{ID}_{trial}_rpeaks.npy`` (sample index of every beat) and
``{ID}_{trial}_truth.json`` (drowsy episodes, ectopic beats, artefacts).

The heartbeat model
-------------------
The beat-to-beat interval is an integral-pulse-frequency-modulation style sum of

* a subject-specific resting interval ``60 / hr`` with a slow random trend,
* a low-frequency (0.04-0.15 Hz, baroreflex) narrow-band oscillation,
* respiratory sinus arrhythmia at the subject's breathing rate (HF band),
* small white beat-to-beat jitter,

and drowsiness before each button press shifts the autonomic balance by a
subject-specific amount whose size and sign vary between drivers (on average
the heart slows a little, vagal HF amplitude grows, LF amplitude shrinks), with
a gradual onset and a press that comes late or early relative to the episode.
Two influences unrelated to drowsiness act in alert and drowsy stretches alike:
slow fluctuations of heart rate and HRV (posture, stress, talking) and a drift
with time on task. The effect sizes are of the order HRV studies of drowsiness
report (see the config's comments), so that the classes overlap as they do in
real drivers: mean heart rate alone is near chance across drivers, HRV features
are better, and nothing is perfect. Each beat is drawn with a sum-of-Gaussians
P-QRS-T morphology (McSharry et al. 2003) whose QT scales with the interval,
plus baseline wander, mains interference, muscle noise, occasional premature
ventricular beats with a compensatory pause, and short motion artefacts.

All parameters are in the ``synth`` section of the config and documented in
the README.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from joblib import Parallel, delayed

from .config import digest, require, validates
from .errors import DataError
from .progress import Progress, ensure
from .settings import Settings, plain
from .settings.sections import SynthSettings
from .threads import cores, released, worker_pool

COHORT_FILE = "cohort.json"
EEG_LABELS = ["EEG Fp1", "EEG Fp2", "EEG C3", "EEG C4"]
EOG_LABELS = ["EOG LOC", "EOG ROC"]
ECG_LABEL = "ECG DIII"


def subject_ids(n_subjects: int, seed: int) -> list[str]:
    """DDDB-style IDs: two digits and a sex letter (``01M``, ``02F``...)."""
    rng = np.random.default_rng([seed, 7919])
    sexes = rng.choice(["M", "F"], size=n_subjects)
    return [f"{i + 1:02d}{s}" for i, s in enumerate(sexes)]


@validates
def validate(cfg: Settings) -> None:
    s = cfg.synth
    require(s.subjects >= 1, "synth.subjects", "at least 1", s.subjects)
    require(s.trials >= 1, "synth.trials", "at least 1", s.trials)
    require(s.minutes >= 5, "synth.minutes", "at least 5", s.minutes)
    require(s.sampling_rate >= 64, "synth.sampling_rate", "at least 64 Hz", s.sampling_rate)
    lo, hi = s.events_per_hour
    require(0 <= lo <= hi, "synth.events_per_hour", "[low, high] with 0 <= low <= high", s.events_per_hour)
    d, nu = s.drowsy, s.nuisance
    for key in ("episode_s", "ramp_s", "press_latency_s"):
        v = d[key]
        ok = isinstance(v, list) and len(v) == 2 and v[0] <= v[1] and (key == "press_latency_s" or v[0] > 0)
        require(ok, f"synth.drowsy.{key}", "[low, high] seconds with low <= high (positive, but the latency)", v)
    for key in ("hr_change_bpm", "log_hf_gain", "log_lf_gain", "resp_slowing"):
        v = d[key]
        require(isinstance(v, list) and len(v) == 2 and v[1] >= 0, f"synth.drowsy.{key}", "[mean, sd >= 0]", v)
    p = nu.period_s
    require(
        isinstance(p, list) and len(p) == 2 and 0 < p[0] < p[1],
        "synth.nuisance.period_s",
        "[shortest, longest] seconds with 0 < shortest < longest",
        p,
    )
    for key in ("hr_bpm", "log_hf_sd", "log_lf_sd"):
        require(nu[key] >= 0, f"synth.nuisance.{key}", "non-negative", nu[key])


# --------------------------------------------------------------------------- subject model
@dataclass(frozen=True)
class Subject:
    sid: str
    hr_bpm: float
    lf_ms: float
    hf_ms: float
    resp_hz: float
    lf_hz: float
    drowsy_hr_change_bpm: float  # the full drowsy shift of this driver (its sign varies)
    drowsy_log_hf_gain: float
    drowsy_log_lf_gain: float
    drowsy_resp_slowing: float
    r_amp_mv: float


def draw_subject(sid: str, index: int, s: SynthSettings, seed: int) -> Subject:
    rng = np.random.default_rng([seed, 101, index])
    d = s.drowsy
    return Subject(
        sid=sid,
        hr_bpm=float(np.clip(rng.normal(s.hr_mean_bpm, s.hr_sd_bpm), 48, 100)),
        lf_ms=float(s.lf_ms * rng.lognormal(0, s.hrv_between_subject_sd)),
        hf_ms=float(s.hf_ms * rng.lognormal(0, s.hrv_between_subject_sd)),
        resp_hz=float(rng.uniform(*s.resp_hz)),
        lf_hz=float(rng.uniform(*s.lf_hz)),
        drowsy_hr_change_bpm=float(rng.normal(*d["hr_change_bpm"])),
        drowsy_log_hf_gain=float(rng.normal(*d["log_hf_gain"])),
        drowsy_log_lf_gain=float(rng.normal(*d["log_lf_gain"])),
        drowsy_resp_slowing=float(np.clip(rng.normal(*d["resp_slowing"]), -0.2, 0.5)),
        r_amp_mv=float(rng.uniform(*s.r_amp_mv)),
    )


# --------------------------------------------------------------------------- one trial
def _band_noise(rng, n: int, fs: float, lo: float, hi: float) -> np.ndarray:
    """Unit-variance Gaussian noise band-limited to [lo, hi] Hz."""
    from scipy import signal  # here, not at the top: config checks import this module

    sos = signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")
    x = signal.sosfiltfilt(sos, rng.standard_normal(n))
    return x / (x.std() + 1e-12)


def draw_events(rng, duration_s: float, s: SynthSettings) -> np.ndarray:
    """Button presses: more frequent as the drive goes on, a minimum gap apart."""
    lo, hi = s.events_per_hour
    n = rng.poisson(rng.uniform(lo, hi) * duration_s / 3600.0)
    start = s.events_quiet_start_s
    if n == 0 or duration_s <= start + 60:
        return np.zeros(0)
    # density rising linearly with time: inverse-CDF sampling of p(t) ∝ t on [start, end]
    u = rng.uniform(size=4 * n)
    t = start + (duration_s - 10 - start) * np.sqrt(u)
    t = np.sort(t)
    keep = [t[0]]
    for x in t[1:]:
        if x - keep[-1] >= s.events_min_gap_s:
            keep.append(x)
    kept = np.array(keep)
    if kept.size > n:
        kept = np.sort(rng.choice(kept, size=n, replace=False))
    return np.round(kept, 3)


def drowsiness_level(t: np.ndarray, events: np.ndarray, rng, s: SynthSettings) -> tuple[np.ndarray, list]:
    """d(t) in [0, 1] and the exact episodes ``[onset, end]``: each press ends an episode that
    ramps up gradually (its own ramp time) and ends ``press_latency_s`` before the press (a
    drawn latency, negative: the press comes before the episode's end), then recovers."""
    d = np.zeros_like(t)
    episodes = []
    dd = s.drowsy
    for e in events:
        dur = rng.uniform(*dd["episode_s"])
        end = e - rng.uniform(*dd["press_latency_s"])
        onset = max(0.0, end - dur)
        ramp = min(rng.uniform(*dd["ramp_s"]), max(end - onset, 1e-3))
        level = np.clip((t - onset) / ramp, 0, 1) * (t <= end)
        after = (t > end) & (t < end + dd["recovery_s"])
        level[after] = 1 - (t[after] - end) / dd["recovery_s"]
        d = np.maximum(d, level)
        episodes.append([round(float(onset), 3), round(float(end), 3)])
    return d, episodes


def beat_times(subject: Subject, duration_s: float, d_fn, rng, s: SynthSettings) -> tuple[np.ndarray, np.ndarray]:
    """Beat times (s) and a per-beat flag for premature (ectopic) beats."""
    grid_fs = 4.0
    n = int(duration_s * grid_fs) + 8
    tg = np.arange(n) / grid_fs
    d = d_fn(tg)
    hours = tg / 3600.0
    nu, tot = s.nuisance, s.time_on_task
    slow = (1.0 / nu["period_s"][1], 1.0 / nu["period_s"][0])  # the nuisance band (Hz)
    # heart rate: the subject's rest, the drowsy shift, time on task and unrelated slow changes
    hr = (
        subject.hr_bpm
        + subject.drowsy_hr_change_bpm * d
        + tot["hr_bpm_per_hour"] * hours
        + nu["hr_bpm"] * _band_noise(rng, n, grid_fs, *slow)
    )
    rr_base = 60.0 / np.clip(hr, 35.0, 150.0)
    trend = s.trend_ms / 1000.0 * _band_noise(rng, n, grid_fs, 1e-4 * 4, 0.004)
    lf = _band_noise(rng, n, grid_fs, max(0.04, subject.lf_hz - 0.02), subject.lf_hz + 0.02)
    resp_rate = subject.resp_hz * (1 + 0.05 * _band_noise(rng, n, grid_fs, 0.001, 0.02))
    resp_rate = resp_rate * (1 - subject.drowsy_resp_slowing * d)
    resp_phase = 2 * np.pi * np.cumsum(resp_rate) / grid_fs
    # the oscillations' amplitudes, multiplicatively (ln units): the same three influences
    log_lf = subject.drowsy_log_lf_gain * d + tot["log_lf_per_hour"] * hours
    log_hf = subject.drowsy_log_hf_gain * d + tot["log_hf_per_hour"] * hours
    log_lf = log_lf + nu["log_lf_sd"] * _band_noise(rng, n, grid_fs, *slow)
    log_hf = log_hf + nu["log_hf_sd"] * _band_noise(rng, n, grid_fs, *slow)
    lf_amp = subject.lf_ms / 1000.0 * np.exp(log_lf)
    hf_amp = subject.hf_ms / 1000.0 * np.exp(log_hf)
    rr_grid = rr_base + trend + lf_amp * lf + hf_amp * np.sqrt(2) * np.sin(resp_phase)

    jitter = s.jitter_ms / 1000.0
    n_beats_max = int(duration_s / 0.3) + 10
    noise = rng.standard_normal(n_beats_max) * jitter
    ectopic_draw = rng.uniform(size=n_beats_max)
    times = np.empty(n_beats_max)
    ectopic = np.zeros(n_beats_max, dtype=bool)
    t, k = rng.uniform(0.1, 0.8), 0
    pending_pause = 0.0
    while t < duration_s - 0.5 and k < n_beats_max:
        times[k] = t
        rr = rr_grid[min(int(t * grid_fs), n - 1)] + noise[k]
        if pending_pause:
            rr, pending_pause = pending_pause, 0.0
        elif ectopic_draw[k] < s.ectopic_per_beat:
            # a premature beat follows after 65 % of the interval, then a compensatory pause
            ectopic[k + 1 if k + 1 < n_beats_max else k] = True
            pending_pause = 1.35 * rr
            rr = 0.65 * rr
        t += max(rr, 0.3)
        k += 1
    return times[:k], ectopic[:k]


# (offset s, width s, amplitude relative to R) of P, Q, R, S, T; T scales with sqrt(RR)
_WAVES = np.array(
    [
        [-0.20, 0.025, 0.12],
        [-0.028, 0.010, -0.10],
        [0.0, 0.013, 1.0],
        [0.028, 0.010, -0.20],
        [0.26, 0.050, 0.28],
    ]
)
_PVC = np.array([[0.0, 0.035, 1.3], [0.09, 0.04, -0.5], [0.32, 0.07, -0.35]])


def render_ecg(times: np.ndarray, ectopic: np.ndarray, n: int, fs: float, r_amp: float) -> np.ndarray:
    ecg = np.zeros(n)
    rr = np.diff(times, append=times[-1] + np.median(np.diff(times)))
    half = int(0.6 * fs)
    offsets = np.arange(-half, half + 1)
    for waves, mask in ((_WAVES, ~ectopic), (_PVC, ectopic)):
        if not mask.any():
            continue
        bt = times[mask]
        qt = np.sqrt(np.clip(rr[mask], 0.3, 2.0))[:, None]
        centre = np.round(bt * fs).astype(np.int64)
        idx = centre[:, None] + offsets[None, :]
        tt = idx / fs - bt[:, None]
        wave = np.zeros(idx.shape)
        for off, width, amp in waves:
            scale = qt if off > 0.1 else 1.0
            wave += amp * np.exp(-0.5 * ((tt - off * scale) / (width * scale)) ** 2)
        ok = (idx >= 0) & (idx < n)
        np.add.at(ecg, idx[ok], r_amp * wave[ok])
    return ecg


def add_noise(ecg: np.ndarray, fs: float, rng, s: SynthSettings, duration_s: float) -> tuple[np.ndarray, list]:
    n = ecg.size
    nz = s.noise
    t = np.arange(n) / fs
    wander = nz["baseline_mv"] * _band_noise(rng, n, fs, 0.05, 0.5)
    mains = nz["mains_mv"] * np.sin(2 * np.pi * nz["mains_hz"] * t + rng.uniform(0, 2 * np.pi))
    muscle = nz["muscle_mv"] * _band_noise(rng, n, fs, 20.0, min(60.0, fs / 2 - 1))
    out = ecg + wander + mains + muscle
    artefacts = []
    n_art = rng.poisson(nz["artefacts_per_hour"] * duration_s / 3600.0)
    for _ in range(n_art):
        dur = rng.uniform(*nz["artefact_s"])
        start = rng.uniform(0, max(duration_s - dur, 1))
        i0, i1 = int(start * fs), min(int((start + dur) * fs), n)
        burst = rng.standard_normal(i1 - i0).cumsum()
        burst = (burst - burst.mean()) / (burst.std() + 1e-12) * nz["artefact_mv"]
        out[i0:i1] += burst
        artefacts.append([round(start, 3), round(start + dur, 3)])
    return out, artefacts


def _other_channels(rng, n: int, fs: float) -> list[np.ndarray]:
    """EEG (µV, 1/f-like) and EOG (µV, slow drifts and blinks): realistic enough to be read."""
    from scipy import signal

    chans = []
    b, a = signal.butter(1, 1.0, fs=fs)
    for _ in EEG_LABELS:
        white = rng.standard_normal(n)
        chans.append(20 * signal.lfilter(b, a, white) / 0.2 + 5 * white)
    for _ in EOG_LABELS:
        slow = signal.lfilter(*signal.butter(1, 0.3, fs=fs), rng.standard_normal(n))
        chans.append(60 * slow / (slow.std() + 1e-12))
    return chans


def synth_trial(subject: Subject, index: int, trial: int, cfg: Settings, dest: Path) -> dict:
    """Generate and write one trial; returns its truth record."""
    import pyedflib

    s = cfg.synth
    seed = cfg.seed
    fs = float(s.sampling_rate)
    duration_s = s.minutes * 60.0
    n = int(round(duration_s * fs))
    rng = np.random.default_rng([seed, 202, index, trial])
    events = draw_events(rng, duration_s, s)
    d_rng = np.random.default_rng([seed, 303, index, trial])
    episodes_holder = {}

    def d_fn(tg):
        level, episodes_holder["episodes"] = drowsiness_level(tg, events, d_rng, s)
        return level

    times, ectopic = beat_times(subject, duration_s, d_fn, rng, s)
    ecg = render_ecg(times, ectopic, n, fs, subject.r_amp_mv)
    ecg, artefacts = add_noise(ecg, fs, rng, s, duration_s)
    stem = f"{subject.sid}_{trial}"

    signals = _other_channels(rng, n, fs) + [ecg * 1000.0]  # ECG in µV
    labels = EEG_LABELS + EOG_LABELS + [ECG_LABEL]
    headers: list[dict[str, Any]] = []
    for label, x in zip(labels, signals):
        lim = float(np.ceil(np.abs(x).max() * 1.05 + 1))
        headers.append(
            {
                "label": label,
                "dimension": "uV",
                "sample_frequency": fs,
                "physical_max": lim,
                "physical_min": -lim,
                "digital_max": 32767,
                "digital_min": -32768,
                "transducer": "",
                "prefilter": "",
            }
        )
    writer = pyedflib.EdfWriter(str(dest / f"{stem}.edf"), len(signals), file_type=pyedflib.FILETYPE_EDF)
    try:
        writer.setSignalHeaders(headers)
        writer.setStartdatetime(_fixed_start(index, trial))
        writer.setPatientCode(subject.sid)
        writer.writeSamples([np.ascontiguousarray(x) for x in signals])
    finally:
        writer.close()
    ann = pyedflib.EdfWriter(str(dest / f"{stem}_annotations.edf"), 0, file_type=pyedflib.FILETYPE_EDFPLUS)
    try:
        ann.setStartdatetime(_fixed_start(index, trial))
        for e in events:
            ann.writeAnnotation(float(e), -1, "drowsiness button")
    finally:
        ann.close()
    rpeaks = np.round(times * fs).astype(np.int64)
    np.save(dest / f"{stem}_rpeaks.npy", rpeaks[rpeaks < n])
    truth = {
        "subject": subject.sid,
        "trial": trial,
        "events_s": [float(e) for e in events],
        "drowsy_episodes_s": episodes_holder.get("episodes", []),
        "ectopic_beats": int(ectopic.sum()),
        "motion_artefacts_s": artefacts,
        "subject_model": subject.__dict__,
    }
    (dest / f"{stem}_truth.json").write_text(json.dumps(plain(truth), indent=2, sort_keys=True) + "\n")
    return truth


def _fixed_start(index: int, trial: int):
    import datetime as dt

    return dt.datetime(2023, 1, 1 + index % 28, 9 + trial, 0, 0)


# --------------------------------------------------------------------------- the cohort
def cohort_params(cfg: Settings) -> dict:
    return {"seed": cfg.seed, "synth": plain(cfg.synth)}


_ANNOUNCED: set[str] = set()


def existing_cohort(dest: Path, cfg: Settings) -> dict | None:
    """The cohort record if ``dest`` already holds this exact cohort, complete."""
    meta_path = dest / COHORT_FILE
    if not meta_path.is_file():
        return None
    try:
        meta = json.loads(meta_path.read_text())
    except ValueError:
        return None
    if meta.get("params_digest") != digest(cohort_params(cfg)):
        return None
    for name, size in meta.get("files", {}).items():
        p = dest / name
        if not p.is_file() or p.stat().st_size != size:
            return None
    return meta


def synthesize(dest: str | Path, cfg: Settings, progress: Progress | None = None, force: bool = False) -> dict:
    """Write the synthetic DDDB cohort into ``dest`` (atomically) and return its record.

    Examples
    --------
    >>> from pipelines.config import load_config
    >>> cfg = load_config("configs/quick.yaml", {"synth": {"subjects": 1, "trials": 1, "minutes": 10}})
    >>> meta = synthesize("/tmp/drowsy-doc-cohort", cfg)
    >>> sorted(meta["files"])[:2]
    ['01M_1.edf', '01M_1_annotations.edf']
    """
    validate(cfg)
    progress = ensure(progress)
    dest = Path(dest)
    if not force:
        meta = existing_cohort(dest, cfg)
        if meta is not None:
            if str(dest.resolve()) not in _ANNOUNCED:  # once per process, not once per upstream lookup
                _ANNOUNCED.add(str(dest.resolve()))
                progress.message(f"synth: cohort in {dest} is complete and matches the config (nothing generated)")
            return meta
    if dest.exists() and any(dest.iterdir()) and not (dest / COHORT_FILE).exists():
        raise DataError(f"{dest}: directory exists and is not a drowsy synthetic cohort; choose another --dest")
    s = cfg.synth
    ids = subject_ids(s.subjects, cfg.seed)
    subjects = [draw_subject(sid, i, s, cfg.seed) for i, sid in enumerate(ids)]
    jobs = [(subj, i, trial) for i, subj in enumerate(subjects) for trial in range(1, s.trials + 1)]
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.parent / f".tmp-{dest.name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    tmp.mkdir()
    try:
        n_jobs = min(s.n_jobs if s.n_jobs > 0 else cores(), len(jobs))
        truths = []
        with progress.task("synth: generating trials", total=len(jobs)) as advance:
            with worker_pool(n_jobs, ("scipy.signal", "pipelines.synth")):
                results = Parallel(n_jobs=n_jobs, return_as="generator")(
                    delayed(released(synth_trial))(subj, i, trial, cfg, tmp) for subj, i, trial in jobs
                )
                for truth in results:
                    truths.append(truth)
                    advance(1)
        files = {p.name: p.stat().st_size for p in sorted(tmp.iterdir())}
        meta = {
            "kind": "drowsy synthetic DDDB cohort",
            "params_digest": digest(cohort_params(cfg)),
            "params": cohort_params(cfg),
            "subjects": ids,
            "trials": s.trials,
            "events": int(sum(len(t["events_s"]) for t in truths)),
            "files": files,
        }
        (tmp / COHORT_FILE).write_text(json.dumps(plain(meta), indent=2, sort_keys=True) + "\n")
        if dest.exists():
            aside = dest.parent / f".trash-{dest.name}-{uuid.uuid4().hex[:8]}"
            os.rename(dest, aside)
            shutil.rmtree(aside, ignore_errors=True)
        os.rename(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    progress.message(f"synth: wrote {len(jobs)} trials ({meta['events']} drowsiness events) to {dest}")
    return meta
