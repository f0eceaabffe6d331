"""drowsy monitor over Lab Streaming Layer, on loopback: an outlet here pushes a real recording of
the quick cohort, the monitor (a subprocess, as a lab runs it) reads it with --lsl and publishes θ
with --publish, and an inlet here reads the published stream back. Skipped with the reason where
pylsl is missing or this machine's network stack cannot carry LSL (the test's own outlet cannot
be resolved)."""

import os
import subprocess
import sys
import threading
import time
import uuid

import numpy as np
import pandas as pd
import pytest

from conftest import ROOT
from helpers import drowsy, monitor_setup
from pipelines import monitor as M
from pipelines import stream as S
from pipelines.data import read_edf
from pipelines.errors import ConfigError, DataError

pylsl = pytest.importorskip("pylsl", reason="the optional lsl extra (pylsl) is not installed")

FS = 128


def ecg_outlet(name, rate=FS, labels=("ECG",)):
    info = pylsl.StreamInfo(name, "ECG", len(labels), rate, "float32", f"test-{name}")
    chans = info.desc().append_child("channels")
    for label in labels:
        ch = chans.append_child("channel")
        ch.append_child_value("label", label)
        ch.append_child_value("unit", "mV")
    out = pylsl.StreamOutlet(info, chunk_size=0, max_buffered=7200)
    if not pylsl.resolve_byprop("name", name, 1, 3.0):
        pytest.skip("LSL cannot resolve a stream on this machine's loopback (no usable network stack for it)")
    return out


@pytest.fixture(scope="module")
def setup(trained, world):
    return monitor_setup(trained, world)


def start_monitor(args):
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.Popen([sys.executable, "-m", "drowsycli.main", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, cwd=ROOT, env=env)


def monitor_over_lsl(det_art, out, samples, stamps, csv):
    """Start the monitor on the outlet's stream (600 s of it), push ``samples`` at ``stamps`` as
    fast as LSL takes them, and return the monitor's CSV (the flag "nan" kept as a string)."""
    name = out.get_info().name()
    proc = start_monitor(["--config", str(ROOT / "configs/quick.yaml"), "monitor", "--lsl", name, "--duration",
                          "600", "--detector", str(det_art.path), "--overlap", "0.9", "--out", str(csv)])
    while not out.have_consumers():
        assert proc.poll() is None, proc.stdout.read().decode()[-2000:]
        time.sleep(0.05)
    block = np.asarray(samples, dtype=np.float32).reshape(-1, 1)
    for i in range(0, block.shape[0], 4096):
        out.push_chunk(block[i : i + 4096], list(stamps[i : i + 4096]))
    output = proc.communicate(timeout=300)[0].decode()
    assert proc.returncode == 0, output[-2000:]
    return pd.read_csv(csv, keep_default_na=False, na_values=[""])


def read_back(name, stop, got):
    """Pull the published θ stream until ``stop`` is set (an inlet drops what it has not pulled
    when its outlet goes away, so it pulls continuously)."""
    found = pylsl.resolve_byprop("name", name, 1, 60.0)
    assert found, f"the monitor never published '{name}'"
    inlet = pylsl.StreamInlet(found[0], recover=False)
    got["info"] = inlet.info(5.0)
    inlet.open_stream(5.0)
    got["ready"].set()
    from pylsl.util import LostError

    while not stop.is_set():
        try:
            block, stamps = inlet.pull_chunk(timeout=0.1)
        except LostError:
            return
        got["samples"] += block
        got["stamps"] += stamps


@pytest.mark.slow
def test_lsl_stream_gives_the_offline_timeline_and_theta_is_published(setup, tmp_path):
    cfg, det, det_art, path = setup
    x = read_edf(path).ecg[: FS * 600].astype(np.float32)
    tag = uuid.uuid4().hex[:8]
    ecg_name, theta_name = f"ecg-{tag}", f"theta-{tag}"
    out = ecg_outlet(ecg_name, labels=("Resp", "ECG"))  # two channels: the ECG is chosen by its label
    csv = tmp_path / "live.csv"
    proc = start_monitor(["--config", str(ROOT / "configs/quick.yaml"), "monitor", "--lsl", f"name={ecg_name}",
                          "--publish", theta_name, "--duration", "600", "--detector", str(det_art.path),
                          "--overlap", "0.9", "--out", str(csv)])
    got = {"samples": [], "stamps": [], "ready": threading.Event()}
    stop = threading.Event()
    reader = threading.Thread(target=read_back, args=(theta_name, stop, got), daemon=True)
    reader.start()
    assert got["ready"].wait(60), "no published stream to subscribe to"
    while not out.have_consumers():
        time.sleep(0.05)
    t0 = pylsl.local_clock()
    stamps = t0 + np.arange(x.size) / FS
    both = np.column_stack([np.zeros_like(x), x])
    for i in range(0, x.size, 2048):  # faster than real time, with exact timestamps
        out.push_chunk(both[i : i + 2048], stamps[i : i + 2048].tolist())
    try:
        output = proc.communicate(timeout=300)[0].decode()
    finally:
        stop.set()
        reader.join(10)
    assert proc.returncode == 0, output[-2000:]
    assert "LSL stream" in output and "channel 'ECG'" in output
    live = pd.read_csv(csv)
    mon = M.DrowsinessMonitor(det, cfg, stride=int(round(det.meta["window_s"] * FS * 0.1)))
    ref = mon.push(x.astype(float)) + mon.close()
    assert live.sample_time_s.tolist() == [u.time_s for u in ref]
    assert np.allclose(live.probability, [u.probability for u in ref], atol=1e-5, equal_nan=True)
    assert live.quality.tolist() == [u.quality for u in ref] and "calibrating" in set(live.quality)
    # the published stream: one sample per update, the CSV's numbers, stamped with the LSL time
    # of each window's last sample
    info = got["info"]
    assert info.type() == "Drowsiness" and info.nominal_srate() == pylsl.IRREGULAR_RATE
    pub = np.asarray(got["samples"], dtype=float)
    assert pub.shape == (len(live), 3)
    theta = live.theta.to_numpy(dtype=float)
    assert np.array_equal(np.isnan(pub[:, 0]), np.isnan(theta)) and np.allclose(pub[:, 0], theta, equal_nan=True)
    assert np.allclose(pub[:, 1], live.probability, atol=1e-6, equal_nan=True)
    codes = [M.QUALITY_ORDER.index(q) if q in M.QUALITY_ORDER else len(M.QUALITY_ORDER) for q in live.quality]
    assert pub[:, 2].tolist() == codes
    assert np.allclose(got["stamps"], t0 + live.sample_time_s - 1 / FS, atol=1e-3)


@pytest.mark.slow
def test_a_gap_in_the_timestamps_is_flagged_as_lost_samples(setup, tmp_path):
    """Ten seconds missing from an LSL stream (the timestamps jump): the windows over them get
    the NaN flag as lost samples on standard input do, and the timeline keeps its clock."""
    cfg, det, det_art, path = setup
    x = read_edf(path).ecg[: FS * 600].astype(np.float32)
    hole = slice(FS * 400, FS * 410)
    keep = np.ones(x.size, bool)
    keep[hole] = False
    out = ecg_outlet(f"ecg-{uuid.uuid4().hex[:8]}")
    stamps = (pylsl.local_clock() + np.arange(x.size) / FS)[keep]
    live = monitor_over_lsl(det_art, out, x[keep], stamps, tmp_path / "gap.csv")
    lost = x.astype(float)
    lost[hole] = np.nan
    mon = M.DrowsinessMonitor(det, cfg, stride=int(round(det.meta["window_s"] * FS * 0.1)))
    ref = mon.push(lost) + mon.close()
    assert live.sample_time_s.tolist() == [u.time_s for u in ref]
    assert live.quality.tolist() == [u.quality for u in ref]
    over = (live.sample_time_s > 400) & (live.sample_time_s - det.meta["window_s"] < 410)
    assert over.any() and (live.quality[over] == "nan").all() and live.theta[over].isna().all()


def test_fill_gaps_by_hand():
    from pipelines.lsl import fill_gaps

    stamps = np.array([0.0, 0.01, 0.02, 0.06, 0.07])  # 100 Hz, three samples missing before 0.06
    got = fill_gaps(np.arange(5.0), stamps, None, 100.0, 0.005)
    assert np.array_equal(np.isnan(got), [False, False, False, True, True, True, False, False])
    assert np.array_equal(got[~np.isnan(got)], np.arange(5.0))
    assert np.array_equal(fill_gaps(np.arange(2.0), np.array([0.1, 0.11]), 0.09, 100.0, 0.005), [0.0, 1.0])
    # jitter inside the tolerance is not a gap
    assert fill_gaps(np.arange(3.0), np.array([0.0, 0.013, 0.02]), None, 100.0, 0.005).size == 3


def test_lsl_queries_and_missing_streams_fail_with_one_line(tmp_path):
    from pipelines.lsl import parse_query, resolve_ecg

    assert parse_query("name=ECG1") == ("name", "ECG1") and parse_query("BioSemi") == ("name", "BioSemi")
    assert parse_query("source_id=abc=1") == ("source_id", "abc=1")
    with pytest.raises(ConfigError, match="expected name=NAME, type=TYPE or source_id=ID"):
        parse_query("rate=128")
    other = ecg_outlet(f"other-{uuid.uuid4().hex[:8]}")
    with pytest.raises(DataError, match=r"no LSL stream with name 'nosuch-[0-9a-f]+' within 0.5 s \(streams seen: .*other-"):
        resolve_ecg(f"name=nosuch-{uuid.uuid4().hex[:8]}", 0.5, 10, None)
    del other
    irregular = pylsl.StreamOutlet(pylsl.StreamInfo(f"irr-{uuid.uuid4().hex[:6]}", "ECG", 1, 0.0, "float32"))
    with pytest.raises(DataError, match="nominal rate 0 Hz; an ECG stream needs a regular rate"):
        resolve_ecg(f"name={irregular.get_info().name()}", 3.0, 10, None)
    for args, needle in [
        (["monitor"], "exactly one of them"),
        (["monitor", "-", "--lsl", "name=x"], "exactly one of them"),
        (["monitor", "--lsl", "rate=1"], "expected name=NAME"),
        (["monitor", "--lsl", "x", "--rate", "128"], "an LSL stream declares its own rate"),
        (["monitor", "--lsl", "x", "--duration", "0"], "--duration 0"),
    ]:
        res = drowsy("--artifacts", tmp_path / "art", *args)  # in this process (helpers.drowsy)
        assert res.returncode == 2 and needle in res.stdout + res.stderr and "Traceback" not in res.stderr, args
    assert not (tmp_path / "art").exists()


def test_missing_extra_is_named(monkeypatch):
    import builtins

    from pipelines.lsl import require_pylsl

    real = builtins.__import__

    def no_pylsl(name, *a, **k):
        if name == "pylsl":
            raise ImportError(name)
        return real(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_pylsl)
    with pytest.raises(ConfigError, match=r"--lsl needs the optional 'lsl' extra \(pip install 'drowsy\[lsl\]'"):
        require_pylsl("--lsl")


def test_rate_watch_judges_lsl_timestamps():
    w = S.RateWatch(128, 0.05)
    w.add(4096, now=100.0)  # the first chunk only starts the clock
    w.add(128 * 20, now=120.0)
    assert w.mismatch(now=120.0) is None
    w.add(128 * 20, now=160.0)  # a sender whose clock says 40 s for 20 s of samples at 128 Hz
    assert w.mismatch(now=160.0) == pytest.approx(128 * 40 / 60)


@pytest.mark.slow
def test_a_stream_at_another_rate_is_resampled_as_stdin_is(setup, tmp_path):
    """A 256 Hz LSL stream for a 128 Hz detector: the monitor resamples it in the same one-second
    polyphase blocks as standard input at --rate 256, so its timeline is that of the resampled samples."""
    from scipy import signal

    cfg, det, det_art, path = setup
    x = read_edf(path).ecg[: FS * 600]
    fast = signal.resample_poly(x, 2, 1).astype(np.float32)
    out = ecg_outlet(f"ecg-{uuid.uuid4().hex[:8]}", rate=2 * FS)
    stamps = pylsl.local_clock() + np.arange(fast.size) / (2 * FS)
    live = monitor_over_lsl(det_art, out, fast, stamps, tmp_path / "fast.csv")
    rs = S.StreamResampler(2 * FS, FS)
    y = np.concatenate([rs.push(fast.astype(float)), rs.push(np.zeros(0), final=True)])
    mon = M.DrowsinessMonitor(det, cfg, stride=int(round(det.meta["window_s"] * FS * 0.1)))
    ref = mon.push(y) + mon.close()
    assert live.sample_time_s.tolist() == [u.time_s for u in ref]
    assert np.allclose(live.probability, [u.probability for u in ref], atol=1e-5, equal_nan=True)
    assert live.quality.tolist() == [u.quality for u in ref]
