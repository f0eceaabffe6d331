"""How long a bad argument takes to be refused, on an empty artefact root (target: < 2 s each).

Each case runs ``drowsy`` in a fresh process, as a user would, and the interpreter's own
start-up (``python -c pass``) and ``drowsy --help`` are timed beside them in the same run, so
the figures can be read against this machine's floor.

    .venv/bin/python benchmarks/bad_args.py
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = [
    ["evaluate", "--policies", "nosuch"],
    ["evaluate", "--suite", "nosuch"],
    ["evaluate", "--scenarios", "0"],
    ["evaluate", "--drowsiness", "psychic"],
    ["train-agent", "--algo", "nosuch"],
    ["train-agent", "--seeds", "0,1,1"],
    ["simulate", "--scenarios", "-1"],
    ["simulate", "--policy", "nosuch"],
    ["detect", "/nonexistent.edf"],
    ["sweep-configs", "--configs", "nosuch"],
    ["features", "--cnm", "nosuch"],
    ["sweep-configs", "--backend", "nosuch"],
    ["inspect", "/nonexistent.edf"],
]


def timed(cmd: list[str], cwd: str) -> tuple[float, int]:
    t0 = time.perf_counter()
    rc = subprocess.run(cmd, cwd=cwd, capture_output=True).returncode
    return time.perf_counter() - t0, rc


def main() -> None:
    drowsy = [sys.executable, "-m", "drowsycli.main"]
    with tempfile.TemporaryDirectory() as tmp:
        root = str(Path(tmp) / "art")
        floor, _ = timed([sys.executable, "-c", "pass"], tmp)
        helptime, _ = timed(drowsy + ["--help"], tmp)
        print(f"python start-up {floor:.2f} s; drowsy --help {helptime:.2f} s")
        worst = 0.0
        for case in CASES:
            t, rc = timed(drowsy + ["--artifacts", root] + case, tmp)
            worst = max(worst, t)
            print(f"{t:5.2f} s  rc {rc}  drowsy {' '.join(case)}")
        left = sorted(str(p.relative_to(tmp)) for p in Path(tmp).rglob("*"))
        print(f"worst {worst:.2f} s (target < 2 s; {worst / helptime:.1f}x drowsy --help); left behind: {left or 'nothing'}")


if __name__ == "__main__":
    main()
