"""The hostile-input campaign of issue #29, committed: every case runs ``drowsy`` in a fresh
process, as a user would, and is classified by what came back.

    .venv/bin/python benchmarks/bad_input.py [--store DIR] [--jobs 2] [--timeout 60] [--only FAMILY]

Outcomes: ``clear`` (non-zero exit, an ``error:`` line, no traceback), ``internal`` (an
"internal error" or a traceback), ``hang`` (no exit within --timeout), ``accepted`` (exit 0 on
nonsense), ``refused`` (a valid control case that failed) and ``ok`` (a valid control case that
ran). The goal is 0 internal, 0 hang, 0 accepted, 0 refused. The cases are generated from the
defaults (every numeric setting, every null-free setting), the CLI's numeric options, damaged
copies of a real recording and of real artefacts (a quick-profile store built once, or
``--store``), the monitor's standard input and unwritable outputs.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pipelines.config import DEFAULT_CONFIG, _read_yaml  # noqa: E402

DROWSY = [sys.executable, "-m", "drowsycli.main"]


@dataclass
class Case:
    family: str
    args: list[str]
    valid: bool = False  # a control case: must run (exit 0)
    stdin: bytes | None = None
    files: dict = field(default_factory=dict)  # name -> text written into the case's directory
    check: object = None  # optional callable(workdir) -> str | None: a problem left behind


def leaves(node: dict, prefix: str = ""):
    for k, v in node.items():
        if isinstance(v, dict) and v:
            yield from leaves(v, f"{prefix}{k}.")
        else:
            yield f"{prefix}{k}", v


def nested(path: str, value) -> dict:
    out: dict = {}
    cur = out
    parts = path.split(".")
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return out


def yaml_text(path: str, literal: str) -> str:
    parts = path.split(".")
    lines = [f"{'  ' * i}{p}:" for i, p in enumerate(parts[:-1])]
    lines.append(f"{'  ' * (len(parts) - 1)}{parts[-1]}: {literal}")
    return "\n".join(lines) + "\n"


def config_cases(every: bool = False) -> list[Case]:
    """Every setting of the defaults damaged when the config loads: a number as .nan / .inf /
    -.inf, a non-null setting as null, a value as a mapping. By default each setting gets one
    damage, in turn (``--every``: all of them, about three times as many runs)."""
    defaults = _read_yaml(DEFAULT_CONFIG)
    nullable = {"cnm.configs", "detect.baseline.history_s", "detect.phase1_batch_size", "agent.demonstrations.min_gap_m"}
    cases = []
    for i, (path, value) in enumerate(leaves(defaults)):
        damages = []
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            damages += [("config: non-finite", lit) for lit in (".nan", ".inf", "-.inf")]
        if value is not None and path not in nullable and not path.startswith("detect.models."):
            damages.append(("config: stray null", "null"))
        if not isinstance(value, dict):
            damages.append(("config: wrong type", "{a: 1}"))
        for family, lit in damages if every else damages[i % len(damages) : i % len(damages) + 1]:
            cases.append(Case(family, ["--config", "bad.yaml", "config", "show"], files={"bad.yaml": yaml_text(path, lit)}))
    for text in ("\x00\x01\x02binary", "detect: [", "seed: 1\nseed: 2\n", "- a list\n", "extract:\n  window_s: 1e40\n",
                 "synth:\n  subjects: 100000000000\n", "agent:\n  buffer_size: 10000000000000\n"):
        cases.append(Case("config: malformed", ["--config", "bad.yaml", "config", "show"], files={"bad.yaml": text}))
    cases.append(Case("config: malformed", ["--config", "missing.yaml", "config", "show"]))
    cases.append(Case("config: control", ["--config", "quick", "config", "show"], valid=True))
    return cases


NUMERIC_OPTIONS = [
    (["synth", "--subjects"], ["0", "-1", "1e9", "nan", "", "1000000000"]),
    (["synth", "--minutes"], ["0", "-1", "inf", "nan", "1e9"]),
    (["synth", "--trials"], ["0", "-3", "1000000"]),
    (["evaluate", "--scenarios"], ["0", "-1", "1000000000000", "nan", ""]),
    (["simulate", "--scenarios"], ["0", "-1", "1000000000000"]),
    (["train-agent", "--episodes"], ["0", "-1", "nan", "1e30"]),
    (["train-agent", "--seeds"], ["", ",", "0,0", "-1", "1" * 41, "a,b"]),
    (["sweep-configs", "--configs"], ["", ",", "nosuch"]),
    (["sweep-configs", "--n-jobs"], ["-5", "nan"]),
    (["detect", "REC", "--overlap"], ["1", "-0.1", "nan", "inf"]),
    (["monitor", "REC", "--speed"], ["-1", "nan", "inf", "1e9"]),
    (["monitor", "-", "--rate"], ["0", "-128", "nan", "inf", "1e9"]),
    (["monitor", "-", "--format"], ["f64", ""]),
    (["evaluate", "--suite"], ["nosuch", ""]),
    (["evaluate", "--policies"], ["nosuch", ",", ""]),
    (["evaluate", "--drowsiness"], ["psychic"]),
    (["train-agent", "--algo"], ["nosuch", ""]),
    (["features", "--cnm"], ["nosuch", ""]),
    (["features", "--top-k"], ["0", "-1", "1000"]),
    (["cache", "verify"], ["bogusstage"]),
    (["cache", "clear", "--yes"], ["bogusstage"]),
    (["export", "nosuch", "out.pt"], [None]),
    (["export", "detector", "out.pt", "--format"], ["nosuch"]),
]


def option_cases(rec: str) -> list[Case]:
    cases = []
    for head, values in NUMERIC_OPTIONS:
        for v in values:
            args = ["--config", "quick", *[rec if a == "REC" else a for a in head]] + ([] if v is None else [v])
            cases.append(Case("options", args))
    cases.append(Case("options: control", ["--config", "quick", "train-agent", "--drowsiness", "scripted",
                                           "--algo", "dqn", "--episodes", "1", "--seeds", "0"], valid=True))
    return cases


def recording_cases(src: Path, store: Path) -> list[Case]:
    """Damaged copies of a real EDF, and WFDB headers with damaged fields."""
    det = str(next((store / "detector").glob("[0-9a-f]*")))
    cases = []
    edf = src.read_bytes()
    header_len = int(edf[184:192].decode().strip())
    damages = {
        "empty": b"",
        "truncated header": edf[:100],
        "truncated data": edf[: header_len + 1000],
        "text": b"this is not an EDF file\n" * 20,
        "random bytes": os.urandom(len(edf[:50000])),
        "zero records": edf[:236] + b"0".ljust(8) + edf[244:header_len],
        "record duration 0": edf[:244] + b"0".ljust(8) + edf[252:],
        "record duration -1": edf[:244] + b"-1".ljust(8) + edf[252:],
        "bad signal count": edf[:252] + b"abc".ljust(4) + edf[256:],
    }
    for name, blob in damages.items():
        for cmd in (["inspect", "rec.edf"], ["extract", "--data-dir", "."], ["detect", "rec.edf", "--detector", det]):
            args = ["--config", "quick", *cmd]
            cases.append(Case(f"recording: {name}", args, files={"rec.edf": blob}))
    hea = "rec 1 128 10000\nrec.dat 16 {gain}(0)/mV 16 0 0 0 0 ECG\n"
    for label, text in {
        "fs abc": "rec 1 abc 10000\nrec.dat 16 200(0)/mV 16 0 0 0 0 ECG\n",
        "fs -128": "rec 1 -128 10000\nrec.dat 16 200(0)/mV 16 0 0 0 0 ECG\n",
        "fs nan": "rec 1 nan 10000\nrec.dat 16 200(0)/mV 16 0 0 0 0 ECG\n",
        "fs 0.001": "rec 1 0.001 10000\nrec.dat 16 200(0)/mV 16 0 0 0 0 ECG\n",
        "sig_len -5": "rec 1 128 -5\nrec.dat 16 200(0)/mV 16 0 0 0 0 ECG\n",
        "gain nan": hea.format(gain="nan"),
        "format 80": "rec 1 128 10000\nrec.dat 80 200(0)/mV 16 0 0 0 0 ECG\n",
    }.items():
        cases.append(Case(f"recording: wfdb {label}", ["--config", "quick", "inspect", "rec.hea"],
                          files={"rec.hea": text, "rec.dat": bytes(20000)}))
    cases.append(Case("recording: annotation file", ["--config", "quick", "inspect", "rec_annotations.edf"],
                      files={"rec_annotations.edf": edf}))
    cases.append(Case("recording: control", ["--config", "quick", "inspect", "rec.edf"], valid=True,
                      files={"rec.edf": edf}))
    return cases


def monitor_cases(store: Path) -> list[Case]:
    det = next((store / "detector").glob("[0-9a-f]*"))
    base = ["--config", "quick", "--artifacts", str(store), "monitor", "-", "--detector", str(det)]
    rng_bytes = os.urandom(4 * 128 * 200)
    return [
        Case("monitor stdin", base, stdin=b""),
        Case("monitor stdin", base, stdin=b"   \n\n \n"),
        Case("monitor stdin", base, stdin=b"1" * 5_000_000 + b"\n"),
        Case("monitor stdin", base + ["--format", "f32"], stdin=rng_bytes),
        Case("monitor stdin", base + ["--format", "f32"], stdin=rng_bytes[:7]),
        Case("monitor stdin", base, stdin=b"0.1\n0.2\nlead off\n"),
        Case("monitor stdin", base, stdin=b"\xff\xfe\x00garbage\n" * 100),
    ]


def artefact_cases(store: Path) -> list[Case]:
    """Every file of the detector artefact truncated or with flipped bytes, used through the paths
    that read it: each must refuse (naming the file) or rebuild, never use it; --no-upstream must
    leave the store as it was."""
    cases = []
    det = next((store / "detector").glob("[0-9a-f]*"))
    for member in sorted(p.name for p in det.iterdir() if p.is_file()):
        for how in ("truncate", "flip"):
            cases.append(Case(f"artefact: {how}", ["export", "detector", "out.pt", "--from", "DET"],
                              files={"__damage__": json.dumps([str(det), member, how])}))
    return cases


def output_cases(rec: str) -> list[Case]:
    return [
        Case("outputs", ["--config", "quick", "--results", "/proc/x", "config", "show"]),
        Case("outputs", ["--config", "quick", "detect", rec, "--out", "/proc/x"]),
        Case("outputs", ["--config", "quick", "simulate", "--out", "/dev/null/x"]),
        Case("outputs", ["--config", "quick", "export", "detector", "/proc/x.pt"]),
        Case("outputs", ["config", "init", "/proc/x.yaml"]),
        Case("outputs", ["config", "init", "notyaml.txt"]),
    ]


def run(case: Case, timeout: float) -> tuple[Case, str, str]:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        args = list(case.args)
        for name, text in case.files.items():
            if name == "__damage__":
                det, member, how = json.loads(text)
                copy = work / "det"
                shutil.copytree(det, copy)
                blob = (copy / member).read_bytes()
                if how == "truncate":
                    blob = blob[: max(0, len(blob) // 2)]
                else:
                    mid = len(blob) // 2
                    blob = blob[:mid] + bytes(b ^ 0xFF for b in blob[mid : mid + 64]) + blob[mid + 64 :]
                (copy / member).write_bytes(blob)
                args = [str(copy) if a == "DET" else a for a in args]
            else:
                (work / name).write_bytes(text if isinstance(text, bytes) else text.encode())
        env = {**os.environ, "COLUMNS": "200", "DROWSY_ARTIFACTS": str(work / "artifacts")}
        try:
            res = subprocess.run(DROWSY + args, cwd=work, input=case.stdin or b"", capture_output=True,
                                 timeout=timeout, env={**env, "PYTHONPATH": str(ROOT)})
        except subprocess.TimeoutExpired:
            return case, "hang", ""
        out = (res.stdout + res.stderr).decode(errors="replace")
        lines = [x for x in out.splitlines() if x.strip()]
        if "Traceback" in out or "internal error" in out:
            kind = "internal"
        elif case.valid:
            kind = "ok" if res.returncode == 0 else "refused"
        elif res.returncode == 0:
            kind = "accepted"
        else:
            kind = "clear" if lines and any(x.startswith("error:") for x in lines[-3:]) else "unclear"
        return case, kind, (lines[-1] if lines else "")[:200]


def build_store(store: Path) -> None:
    for cmd in (["extract"], ["train-detector"]):
        subprocess.run(DROWSY + ["--config", "quick", "--artifacts", str(store), "-q", *cmd], cwd=ROOT, check=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--store", type=Path, default=None, help="a quick-profile artefact root with a detector")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--only", default=None, help="run only the families whose name starts with this")
    ap.add_argument("--every", action="store_true", help="every damage of every setting (about 3x the config runs)")
    args = ap.parse_args()
    store = args.store or Path(tempfile.mkdtemp(prefix="drowsy-bad-input-"))
    if not list((store / "detector").glob("[0-9a-f]*")):
        build_store(store)
    rec = ROOT / "data" / "dddb-synth-quick" / "01F_1.edf"
    if not rec.is_file():
        subprocess.run(DROWSY + ["--config", "quick", "synth"], cwd=ROOT, check=True)
    cases = (config_cases(args.every) + option_cases(str(rec)) + recording_cases(rec, store) + monitor_cases(store)
             + artefact_cases(store) + output_cases(str(rec)))
    if args.only:
        cases = [c for c in cases if c.family.startswith(args.only)]
    counts: dict[str, dict[str, int]] = {}
    shown: list[str] = []
    with ThreadPoolExecutor(args.jobs) as pool:
        for case, kind, last in pool.map(lambda c: run(c, args.timeout), cases):
            counts.setdefault(case.family, {}).setdefault(kind, 0)
            counts[case.family][kind] += 1
            if kind not in ("clear", "ok"):
                given = " ".join(str(t).replace("\n", " ")[:80] for n, t in case.files.items() if n.endswith(".yaml"))
                shown.append(f"  {kind:9s} drowsy {' '.join(case.args)[:120]}{'  [' + given + ']' if given else ''}  ->  {last}")
    total: dict[str, int] = {}
    print(f"{'family':34s} " + " ".join(f"{k:>9s}" for k in ("tried", "clear", "ok", "internal", "hang",
                                                                "accepted", "refused", "unclear")))
    for fam, c in counts.items():
        for k, v in c.items():
            total[k] = total.get(k, 0) + v
        print(f"{fam:34s} {sum(c.values()):9d} " + " ".join(f"{c.get(k, 0):9d}" for k in
                                                               ("clear", "ok", "internal", "hang", "accepted",
                                                                "refused", "unclear")))
    print(f"{'all':34s} {sum(total.values()):9d} " + " ".join(f"{total.get(k, 0):9d}" for k in
                                                              ("clear", "ok", "internal", "hang", "accepted",
                                                               "refused", "unclear")))
    for line in shown:
        print(line)


if __name__ == "__main__":
    main()
