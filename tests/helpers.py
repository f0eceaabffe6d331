"""Helpers shared by the test modules: writing recordings, running the CLI, checking its
one-line errors. (Fixtures live in conftest.py; these are plain functions.)"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyedflib

from conftest import ROOT


def write_edf(path, signals, labels, fs, dims=None, events=None):
    w = pyedflib.EdfWriter(str(path), len(signals), file_type=pyedflib.FILETYPE_EDF)
    heads = []
    for i, (x, lab) in enumerate(zip(signals, labels)):
        lim = float(np.abs(x).max() + 1)
        heads.append({"label": lab, "dimension": (dims or ["mV"] * len(signals))[i], "sample_frequency": fs,
                      "physical_max": lim, "physical_min": -lim, "digital_max": 32767, "digital_min": -32768,
                      "transducer": "", "prefilter": ""})
    w.setSignalHeaders(heads)
    w.writeSamples([np.ascontiguousarray(x, dtype=float) for x in signals])
    w.close()
    if events is not None:
        a = pyedflib.EdfWriter(str(path.with_name(path.stem + "_annotations.edf")), 0,
                               file_type=pyedflib.FILETYPE_EDFPLUS)
        for e in events:
            a.writeAnnotation(float(e), -1, "button")
        a.close()


def sine_ecg(fs, seconds):
    t = np.arange(int(fs * seconds)) / fs
    return np.sin(2 * np.pi * 1.2 * t)


def drowsy(*args, env_artifacts=None, cwd=None):
    cmd = [sys.executable, "-m", "drowsycli.main", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=cwd or ROOT, timeout=300)


def assert_clean_failure(res, *needles):
    assert res.returncode != 0, res.stdout + res.stderr
    err = res.stderr.strip()
    assert "Traceback" not in res.stderr + res.stdout
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), err
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


def monitor_setup(trained, world):
    """(config, detector, detector artefact, a quick-cohort recording) for the live-monitor tests."""
    from pipelines.detect.final import Detector

    cfg, _, _, det_art = trained
    path = world[3] / "cohort" / "02M_1.edf"
    if not path.exists():
        path = sorted((world[3] / "cohort").glob("*_1.edf"))[1]
    return cfg, Detector(det_art), det_art, path
