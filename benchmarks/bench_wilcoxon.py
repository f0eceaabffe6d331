"""The Wilcoxon signed-rank p of a small evaluation: SciPy's ``wilcoxon`` (its exact sign-flip
test calls the statistic once per flip in Python) against ``stats.wilcoxon_p`` (the same exact
test, every flip's rank sum in one array operation), side by side in one run, on paired samples
shaped like a 12-scenario evaluation's metrics (12 pairs, ties and zero differences).

    .venv/bin/python benchmarks/bench_wilcoxon.py [--tests 20] [--pairs 12]

Prints seconds for both and the ratio; every p-value is checked equal (to the bit) first.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from scipy.stats import wilcoxon  # noqa: E402

from pipelines.stats import wilcoxon_p  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tests", type=int, default=20)
    ap.add_argument("--pairs", type=int, default=12, help="13 at most: above, SciPy itself goes asymptotic")
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    # time below d_min (s) per scenario, drowsy against alert: many zeros, tenths of a second
    samples = [
        (rng.integers(0, 6, args.pairs) * 0.5, rng.integers(0, 6, args.pairs) * 0.5) for _ in range(args.tests)
    ]
    t0 = time.perf_counter()
    old = [float(wilcoxon(a, b).pvalue) for a, b in samples]
    t1 = time.perf_counter()
    new = [wilcoxon_p(a, b) for a, b in samples]
    t2 = time.perf_counter()
    assert old == new, "p-values differ"
    print(f"{args.tests} tests of {args.pairs} pairs: scipy {t1 - t0:.2f} s, wilcoxon_p {t2 - t1:.3f} s, "
          f"ratio {(t1 - t0) / (t2 - t1):.1f}x (p-values equal to the bit)")


if __name__ == "__main__":
    main()
