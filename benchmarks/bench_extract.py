"""Time `synth` and `extract` on the default synthetic cohort (10 subjects x 2 trials x 120 min).

Prints wall-clock seconds for generating the cohort and for extract with one worker
and with all cores, side by side in one run, the parallel speed-up, and how far each
is under the 2-minute target. Nothing is cached between the measured runs (each uses
a fresh artefact root). Run: ``.venv/bin/python benchmarks/bench_extract.py``
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pipelines.cache import ArtifactStore  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.extract import extract  # noqa: E402
from pipelines.synth import synthesize  # noqa: E402

TARGET_S = 120.0


def main() -> None:
    cfg = load_config(None)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        t0 = time.perf_counter()
        synthesize(tmp / "cohort", cfg, force=True)
        t_synth = time.perf_counter() - t0
        hours = cfg["synth"]["subjects"] * cfg["synth"]["trials"] * cfg["synth"]["minutes"] / 60
        timings = {}
        for n_jobs in (1, os.cpu_count() or 1):
            run_cfg = dict(cfg, extract=dict(cfg["extract"], n_jobs=n_jobs))
            t0 = time.perf_counter()
            art = extract(run_cfg, ArtifactStore(tmp / f"art{n_jobs}"), tmp / "cohort")
            timings[n_jobs] = time.perf_counter() - t0
        s = art.summary
    print(f"cohort: {hours:.0f} h of recordings, {s['windows']} windows ({s['dew']} DEW / {s['nsrw']} NSRW)")
    print(f"synth            {t_synth:7.1f} s   ({TARGET_S / t_synth:5.1f}x under the {TARGET_S:.0f} s target)")
    for n_jobs, t in timings.items():
        print(f"extract n_jobs={n_jobs}  {t:7.1f} s   ({TARGET_S / t:5.1f}x under the target, "
              f"{hours * 3600 / t:,.0f}x real time)")
    one, many = timings[1], timings[max(timings)]
    print(f"parallel speed-up: {one / many:.2f}x on {max(timings)} cores")


if __name__ == "__main__":
    main()
