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


def drowsy(*args, cwd=None, process=False, stdin: bytes = b""):
    """``drowsy ARGS`` as a user types it: its exit code, stdout and stderr (a CompletedProcess).

    By default the CLI's own entry point (``drowsycli.main.run``) runs in this process, with
    ``sys.argv``, the working directory, stdin (``stdin``'s bytes, no terminal) and both streams as a fresh
    process would have them, and Python's default warning filters printing to its stderr (so a
    library's warning still breaks a one-line error). That saves the ~2 s a new interpreter
    spends importing torch and NeuroKit2 per command. ``process=True`` runs a real subprocess:
    for what only a process shows (import-time output, signals, stdin as a pipe);
    ``tests/test_end_to_end.py`` runs every command of the chain and of the tour that way."""
    if process:
        cmd = [sys.executable, "-m", "drowsycli.main", *map(str, args)]
        res = subprocess.run(cmd, capture_output=True, input=stdin, cwd=cwd or ROOT, timeout=300)
        return subprocess.CompletedProcess(cmd, res.returncode, res.stdout.decode(), res.stderr.decode())
    return run_in_process([str(a) for a in args], cwd or ROOT, stdin)


def run_in_process(args: list[str], cwd, stdin: bytes = b"") -> subprocess.CompletedProcess:
    import contextlib
    import io
    import os
    import traceback
    import warnings

    from drowsycli.main import run

    out, err = io.StringIO(), io.StringIO()
    code = 0
    here, argv, saved_stdin = os.getcwd(), sys.argv, sys.stdin

    def show(message, category, filename, lineno, file=None, line=None):
        err.write(warnings.formatwarning(message, category, filename, lineno, line))

    try:
        os.chdir(cwd)
        sys.argv, sys.stdin = ["drowsy", *args], io.TextIOWrapper(io.BytesIO(stdin))
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            warnings.resetwarnings()  # a fresh interpreter's filters, not pytest's
            for action, category in (("ignore", DeprecationWarning), ("ignore", PendingDeprecationWarning),
                                     ("ignore", ImportWarning), ("ignore", ResourceWarning)):
                warnings.simplefilter(action, category)
            warnings.showwarning = show
            try:
                run()
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except BaseException:  # what the interpreter does with an uncaught exception
                traceback.print_exc(file=err)
                code = 1
    finally:
        os.chdir(here)
        sys.argv, sys.stdin = argv, saved_stdin
    return subprocess.CompletedProcess(["drowsy", *args], code, out.getvalue(), err.getvalue())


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
