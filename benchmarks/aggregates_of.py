"""The across-seeds aggregates (IQM, stratified-bootstrap intervals, probability of improvement,
performance profiles: ``pipelines/evaluate/aggregates.py``) of an evaluation that was made before
they existed, from its per-episode ``evaluation.csv``; the same function ``drowsy evaluate``
calls, so the numbers are the ones a fresh evaluation of the same episodes would write.

    .venv/bin/python benchmarks/aggregates_of.py artifacts/evaluate/<key>/evaluation.csv \\
        --out docs/example-report/aggregates.md [--figure docs/example-report/report_figures/performance_profile.png]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.config import load_config  # noqa: E402


def main() -> None:
    from pipelines.evaluate.aggregates import aggregates, markdown, plot_profiles

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evaluation_csv", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--out", type=Path, default=None, help="write the markdown section here")
    ap.add_argument("--figure", type=Path, default=None, help="write the performance-profile figure here")
    args = ap.parse_args()
    if not args.evaluation_csv.is_file():
        sys.exit(f"{args.evaluation_csv}: no such file (expected an evaluate artefact's evaluation.csv)")
    cfg = load_config(None, parse_sets(args.set))
    agg = aggregates(pd.read_csv(args.evaluation_csv), cfg)
    text = "\n".join(markdown(agg, cfg)) + "\n"
    if args.out:
        args.out.write_text(text)
    if args.figure:
        plot_profiles(agg, args.figure, cfg.evaluate.aggregates.metrics[0])
    print(text)


if __name__ == "__main__":
    main()
