"""drowsy monitor: the live path gives the offline numbers, copes with bad signal and bad input."""

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT
from helpers import drowsy, monitor_setup
from pipelines.config import merge
from pipelines import monitor as M
from pipelines import stream as S
from pipelines.data import read_edf
from pipelines.detect.final import detect_recording
from pipelines.errors import ConfigError
from pipelines.extract import detect_rpeaks

FS = 128


@pytest.fixture(scope="module")
def setup(trained, world):
    return monitor_setup(trained, world)


def feed(mon, x, rng):
    """Push ``x`` in random chunks of 1 to 3000 samples, as a live sender would."""
    updates, i = [], 0
    while i < x.size:
        n = int(rng.integers(1, 3000))
        updates += mon.push(x[i : i + n])
        i += n
    return updates + mon.close()


@pytest.mark.slow
def test_live_updates_equal_the_offline_timeline(setup):
    cfg, det, _, path = setup
    offline, rec = detect_recording(path, det, cfg, overlap=0.9)
    L = int(round(det.meta["window_s"] * FS))
    mon = M.DrowsinessMonitor(det, cfg, stride=int(round(L * 0.1)))
    live = feed(mon, rec.ecg, np.random.default_rng(0))
    assert [u.time_s for u in live] == offline.time_s.tolist()
    assert np.allclose([u.probability for u in live], offline.probability, atol=1e-6, equal_nan=True)
    assert [u.quality for u in live] == offline.quality.tolist()
    # clean synthetic ECG: every θ known once the calibration period (the personal baseline) is over
    B = det.meta["baseline"]["baseline_s"]
    assert {u.quality for u in live if u.window_start_s >= B} == {"ok"}
    assert {u.quality for u in live if u.window_start_s < B} == {M.CALIBRATING}


def test_each_capsule_is_computed_once(setup):
    cfg, det, _, path = setup
    rec = read_edf(path)
    mon = M.DrowsinessMonitor(det, cfg)  # default stride: the capsule spacing
    ups = feed(mon, rec.ecg[: FS * 900], np.random.default_rng(1))
    n_caps = len(det.meta["cnm"]["capsule_starts"])
    assert len(ups) > 10
    # the first window computes all its capsules, every later one exactly one new capsule (the
    # personal baseline's reference grid is counted apart: each of its capsules once too)
    assert mon.capsules_computed == n_caps + len(ups) - 1
    assert mon.reference_computed == len(mon.ref_starts) == len(set(mon.ref_starts.tolist()))
    assert np.diff([u.time_s for u in ups]).round(3).tolist() == [round(mon.stride / FS, 3)] * (len(ups) - 1)


def test_segmented_beats_agree_with_the_whole_recording(setup):
    cfg, _, _, path = setup
    rec = read_edf(path)
    e = cfg["extract"]
    _, whole = detect_rpeaks(rec.ecg, FS, e["clean_method"], e["peak_method"], e["correct_peaks"])
    seg = M.segmented_rpeaks(rec.ecg, FS, cfg)
    assert abs(seg.size - whole.size) <= 2
    nearest = np.abs(seg[:, None] - whole[None, :]).min(1)
    assert (nearest == 0).mean() > 0.98  # the same sample for nearly every beat
    assert (nearest <= 13).mean() > 0.999  # 100 ms


def test_signal_loss_marks_theta_unknown_never_crashes(setup):
    cfg, det, _, path = setup
    x = read_edf(path).ecg[: FS * 1200].copy()
    x[FS * 400 : FS * 405] = np.nan  # lost samples (a gap in the stream)
    x[FS * 800 : FS * 830] = 0.0  # leads off: a flat line
    mon = M.DrowsinessMonitor(det, cfg)
    ups = feed(mon, x, np.random.default_rng(2))
    by_quality = {q: [u for u in ups if u.quality == q] for q in ("ok", "nan", "flat")}
    for q, (lo, hi) in {"nan": (400, 405), "flat": (800, 830)}.items():
        assert by_quality[q], q
        for u in by_quality[q]:  # exactly the windows that overlap the bad stretch (segment-wise)
            assert u.theta is None and np.isnan(u.probability)
            assert u.window_start_s < hi + cfg["monitor"]["segment_s"] and u.time_s > lo - cfg["monitor"]["segment_s"]
    far = [u for u in ups if u.time_s < 380 or (450 + 120 < u.window_start_s + 120 and u.time_s < 780)]
    B = det.meta["baseline"]["baseline_s"]
    assert far and all(u.quality == "ok" and u.theta in (0, 1) for u in far if u.window_start_s >= B)
    assert all(u.quality == M.CALIBRATING for u in far if u.window_start_s < B)


def test_rate_watch_and_stream_resampler():
    w = S.RateWatch(128, 0.05)
    w.add(0, now=0.0)
    w.add(128 * 5, now=5.0)
    assert w.mismatch(now=5.0) is None  # too early to judge
    w.add(128 * 6, now=11.0)
    assert w.mismatch(now=11.0) is None  # 1408 samples in 11 s: the declared 128 Hz
    assert w.mismatch(now=30.0) == pytest.approx(1408 / 30)  # a sender that slowed down
    # 360 Hz -> 128 Hz in 1 s blocks, fed in odd chunk sizes, equals whole-signal polyphase
    from scipy import signal

    t = np.arange(360 * 30) / 360
    x = np.sin(2 * np.pi * 1.3 * t) + 0.3 * np.sin(2 * np.pi * 7 * t)
    r = S.StreamResampler(360, 128)
    parts, i = [], 0
    for n in [1, 500, 77, 3000, 360, 9999, 10000]:
        parts.append(r.push(x[i : i + n]))
        i += n
    parts.append(r.push(np.zeros(0), final=True))
    y = np.concatenate(parts)
    ref = signal.resample_poly(x, 16, 45)
    assert y.size == ref.size == 128 * 30
    assert np.abs(y[128:-128] - ref[128:-128]).max() < 1e-3
    with pytest.raises(ConfigError, match="--rate 100.5"):
        S.StreamResampler(100.5, 128)


def test_monitor_validates_its_settings(setup):
    cfg, det, _, _ = setup
    bad = merge(cfg, {"monitor": {"pad_s": 0.0}}, "test")
    with pytest.raises(ConfigError, match="monitor.pad_s"):
        M.DrowsinessMonitor(det, bad)


def cli(args, stdin=None, cwd=None):
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run([sys.executable, "-m", "drowsycli.main", *args], input=stdin, capture_output=True,
                          cwd=cwd or ROOT, env=env, timeout=300)


@pytest.mark.slow
def test_stdin_float32_stream_gives_the_offline_timeline_and_a_valid_csv(setup, tmp_path):
    cfg, det, det_art, path = setup
    rec = read_edf(path)
    x = rec.ecg[: FS * 600]
    csv = tmp_path / "live.csv"
    res = cli(["--config", str(ROOT / "configs/quick.yaml"), "monitor", "-", "--format", "f32", "--detector",
               str(det_art.path), "--overlap", "0.9", "--out", str(csv)], stdin=x.astype("<f4").tobytes())
    assert res.returncode == 0, (res.stdout + res.stderr).decode()[-2000:]
    live = pd.read_csv(csv)
    assert list(live.columns) == list(S.CSV_COLUMNS)
    mon = M.DrowsinessMonitor(det, cfg, stride=int(round(det.meta["window_s"] * FS * 0.1)))
    ref = mon.push(x.astype(np.float32).astype(float)) + mon.close()
    assert live.sample_time_s.tolist() == [u.time_s for u in ref]
    assert np.allclose(live.probability, [u.probability for u in ref], atol=1e-5, equal_nan=True)
    assert live.quality.tolist() == [u.quality for u in ref] and "calibrating" in set(live.quality)
    assert (live.latency_ms > 0).all()
    # text input ending mid-sample / with junk: one line, non-zero exit, the CSV keeps its header
    # (these two in this process, helpers.drowsy: how the bytes arrive is not what they check)
    junk = b"".join(f"{v:.5f}\n".encode() for v in x[:5000]) + b"lead off\n"
    res = drowsy("monitor", "-", "--detector", det_art.path, "--out", csv, stdin=junk)
    err = res.stdout + res.stderr
    assert res.returncode == 2 and "standard input line 5001: 'lead off' is not a number" in err
    assert "Traceback" not in err and csv.read_text().splitlines()[0] == ",".join(S.CSV_COLUMNS)
    res = drowsy("monitor", "-", "--format", "f32", "--detector", det_art.path,
                 stdin=x[:1000].astype("<f4").tobytes() + b"\x00\x01")
    assert res.returncode == 2 and "ended mid-sample (2 of 4 bytes" in res.stdout + res.stderr


def test_monitor_cli_rejects_bad_arguments_before_work(tmp_path):
    for args, needle in [
        (["monitor", "-", "--speed", "-1"], "--speed -1"),
        (["monitor", "-", "--format", "wav"], "--format wav"),
        (["monitor", "-", "--rate", "0"], "--rate 0"),
        (["monitor", str(tmp_path / "none.edf")], "recording not found"),
    ]:
        res = drowsy("--artifacts", str(tmp_path / "art"), *args)  # in this process (helpers.drowsy)
        assert res.returncode == 2 and needle in res.stdout + res.stderr, args
    assert not (tmp_path / "art").exists()


def test_a_nan_feature_is_imputed_by_the_detector_not_a_bad_signal(setup, monkeypatch):
    """Some HRV features are NaN for some capsules with plenty of beats, in training too; the
    detector imputes them with its training median. The monitor must not call that signal loss
    (a stricter check once marked 12 % of the default cohort's windows unknown)."""
    from pipelines import hrv

    cfg, det, _, path = setup
    real = hrv.hrv_capsules

    def with_a_nan(*args, **kwargs):
        table = real(*args, **kwargs)
        table[det.meta["features"][0]] = np.nan
        return table

    monkeypatch.setattr(hrv, "hrv_capsules", with_a_nan)
    x = read_edf(path).ecg[: FS * 600]
    ups = [u for u in M.DrowsinessMonitor(det, cfg).push(x) if u.quality != M.CALIBRATING]
    assert ups and all(u.quality == "ok" and u.theta in (0, 1) for u in ups)
    assert all(np.isfinite(u.probability) for u in ups)


def test_without_a_terminal_a_stall_is_said_and_garbage_samples_warn_nothing(setup):
    """Piped output has no status line to redraw: a silent sender gets its own line; random
    float32 bytes (NaN payloads, infinities) are lost samples, not a RuntimeWarning per chunk."""
    import time

    _, _, det_art, _ = setup
    args = [sys.executable, "-m", "drowsycli.main", "monitor", "-", "--detector", str(det_art.path)]
    proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            cwd=ROOT, env={**os.environ, "COLUMNS": "200"})
    banner = b""
    while b"on standard input" not in banner:  # the monitor is up and reading (torch imported)
        line = proc.stdout.readline()
        assert line, banner.decode()
        banner += line
    time.sleep(4.0)  # silent for twice monitor.stall_s (2 s)
    out = banner.decode() + proc.communicate(input=b"", timeout=120)[0].decode()
    assert "monitor: no samples for 2 s: stream stalled" in out, out[-2000:]
    assert proc.returncode == 2 and "no complete window" in out
    res = drowsy("monitor", "-", "--format", "f32", "--detector", det_art.path,  # in this process, its warning filters
                 stdin=np.random.default_rng(0).bytes(4 * 128 * 300))
    err = res.stdout + res.stderr
    assert "RuntimeWarning" not in err and "Traceback" not in err, err[-2000:]
    assert res.returncode == 2 and "no window with a usable signal" in err
