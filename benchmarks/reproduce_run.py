"""Retrain one agent run from scratch and compare its exported policy, byte for byte, with the
run's own: is a trained artefact reproducible from its config, its seed and its θ timelines?

    .venv/bin/python benchmarks/reproduce_run.py RUN_DIR [--timelines DIR] [--config PROFILE] \\
        [--out STORE]

RUN_DIR is an ``agent`` artefact (its manifest names the algorithm, the seed and the θ source).
With ``--timelines`` θ comes from that timelines artefact (its key must be the one the run
names); without it the run must have been trained with scripted θ. Prints both checksums, the
selected episodes and whether the training logs agree. Run it from a checkout of the code to
test (``git worktree add``): the code, not only the config, is what is being reproduced.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def main() -> None:
    from pipelines.agents.stage import train_batch
    from pipelines.cache import ArtifactStore
    from pipelines.config import load_config
    from pipelines.timelines import theta_source

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="the agent artefact to reproduce")
    ap.add_argument("--timelines", type=Path, default=None, help="the timelines artefact its θ came from")
    ap.add_argument("--config", default=None, help="the profile it was trained with (default: default.yaml)")
    ap.add_argument("--out", type=Path, default=Path("reproduced"), help="the store the retrained run goes to")
    args = ap.parse_args()
    manifest = json.loads((args.run / "manifest.json").read_text())
    run = manifest["params"]["args"]
    cfg = load_config(args.config)
    provider, key = None, "scripted"
    if run["drowsiness"] != "scripted":
        if args.timelines is None:
            sys.exit(f"{args.run}: trained with θ {run['drowsiness']!r}; name its timelines with --timelines")
        provider, key = theta_source(cfg, ArtifactStore(args.timelines.parent.parent).load_path(
            args.timelines, "timelines"), run["drowsiness"].rsplit(":", 1)[1])
        if key != run["drowsiness"]:
            sys.exit(f"--timelines {args.timelines}: gives θ {key!r}, the run was trained with {run['drowsiness']!r}")
    t0 = time.perf_counter()
    (art,) = train_batch([(cfg, run["algo"], run["seed"])], ArtifactStore(args.out), theta_provider=provider,
                         theta_key=key)
    wall = time.perf_counter() - t0
    again = Path(art.path)
    mine, theirs = (json.loads((d / "summary.json").read_text()) for d in (again, args.run))
    same_policy = md5(again / "policy.pt") == md5(args.run / "policy.pt")
    same_log = (again / "log.csv").read_bytes() == (args.run / "log.csv").read_bytes()
    print(f"{run['algo']} seed {run['seed']}, θ {key}: retrained in {wall:.0f} s")
    print(f"  policy.pt  {md5(args.run / 'policy.pt')} (run)  {md5(again / 'policy.pt')} (retrained)")
    print(f"  selected episode {theirs.get('selected_episode')} (run)  {mine.get('selected_episode')} (retrained)")
    print(f"  same policy: {same_policy}; same training log: {same_log}")
    sys.exit(0 if same_policy and same_log else 1)


if __name__ == "__main__":
    main()
