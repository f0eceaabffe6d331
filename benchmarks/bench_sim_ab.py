"""Two checkouts' simulators side by side, alternated (A B A B ...), each run in its own process:
the median env-steps/s of ``benchmarks/bench_sim.py``'s cases per checkout, and their ratio.

    .venv/bin/python benchmarks/bench_sim_ab.py OLD_CHECKOUT NEW_CHECKOUT [--rounds 5]

(``git worktree add /tmp/old <commit>`` gives an old checkout.)
"""

from __future__ import annotations

import argparse
import re
import statistics
import subprocess
import sys
from pathlib import Path


def run(tree: Path) -> dict[str, float]:
    text = subprocess.run(
        [sys.executable, str(tree / "benchmarks" / "bench_sim.py")], capture_output=True, text=True, check=True
    ).stdout
    return {m[1].strip(): float(m[2].replace(",", "")) for m in re.finditer(r"^(.{28}) +([\d,]+) env-steps/s", text, re.M)}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("old", type=Path)
    ap.add_argument("new", type=Path)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    rates: dict[str, dict[str, list[float]]] = {"old": {}, "new": {}}
    for _ in range(a.rounds):
        for side, tree in (("old", a.old), ("new", a.new)):
            for case, r in run(tree).items():
                rates[side].setdefault(case, []).append(r)
    for case in rates["old"]:
        o, n = statistics.median(rates["old"][case]), statistics.median(rates["new"][case])
        print(f"{case:28s} old {o:10,.0f}  new {n:10,.0f}  new/old {n / o:5.2f}  (median of {a.rounds})")


if __name__ == "__main__":
    main()
