"""The evaluate stage's own function on DD-DQN runs named by their directories (the evaluation
stream, the stress or the paper suite): for a study whose runs were trained by more than one script, e.g.
seeds 0-2 by ``benchmarks/agent_ablation.py`` and 3-4 by ``train-agent``, which ``drowsy
evaluate`` cannot gather under one key. Nothing here chooses anything; it only reports.

    .venv/bin/python benchmarks/evaluate_runs.py --run 0=DIR --run 1=DIR ... [--algo-run dqn:0=DIR ...] \\
        --drowsiness detector --timelines DIR [--scenarios 1000] [--artifacts DIR] \\
        [--heldout FAMILY=DIR --heldout-scenarios 300 --heldout-out CSV]

``--heldout``: also the evaluate stage's held-out-family study (``studies.heldout_study``) for
the lowest-seeded ``--run`` against a run of the same seed trained without that family.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from pipelines.config import load_config  # noqa: E402


def load_run(path: str):
    """An agent artefact from its directory (``ARTIFACTS/agent/KEY``), verified."""
    from pipelines.cache import ArtifactStore
    from pipelines.errors import CacheError

    try:
        return ArtifactStore(Path(path).parent.parent).load_path(path, "agent")
    except CacheError as exc:
        sys.exit(str(exc))


def main() -> None:
    from pipelines.agent_runs import evaluate_stage
    from pipelines.cache import ArtifactStore
    from pipelines.progress import SilentProgress

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, metavar="SEED=DIR", help="a DD-DQN run (repeat)")
    ap.add_argument("--blind", action="append", default=[], metavar="SEED=DIR", help="a dd-dqn-blind run (repeat)")
    ap.add_argument("--algo-run", action="append", default=[], metavar="ALGO:SEED=DIR",
                    help="a run of another algorithm (dqn, double, dueling; repeat)")
    ap.add_argument("--suite", default="stress", choices=["stress", "paper"])
    ap.add_argument("--drowsiness", choices=["detector", "scripted"], default="detector")
    ap.add_argument("--timelines", default=None, metavar="DIR", help="the timelines artefact (detector θ)")
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--policies", default=None, help="default: dd-dqn[,dd-dqn-blind],idm-aware,idm-cautious")
    ap.add_argument("--artifacts", default="artifacts", help="where the evaluation artefact is published")
    ap.add_argument("--heldout", action="append", default=[], metavar="FAMILY=DIR",
                    help="a DD-DQN run trained without FAMILY (the lowest --run seed's twin; repeat)")
    ap.add_argument("--heldout-scenarios", type=int, default=None,
                    help="evaluation scenarios per family and condition (default: evaluate.robustness_scenarios)")
    ap.add_argument("--heldout-out", default=None, metavar="CSV", help="the held-out study's rows")
    args = ap.parse_args()
    if args.drowsiness == "detector" and not args.timelines:
        sys.exit("--drowsiness detector needs --timelines DIR")
    over = {"evaluate": {"robustness": False, "drowsiness": args.drowsiness}}
    cfg = load_config(None, over)
    store = ArtifactStore(args.artifacts)
    # every argument checked and every run loaded before any work
    named = [("dd-dqn", spec) for spec in args.run] + [("dd-dqn-blind", spec) for spec in args.blind]
    for spec in args.algo_run:
        who, _, path = spec.partition("=")
        algo, _, seed = who.partition(":")
        if algo not in ("dqn", "double", "dueling") or not seed.isdigit():
            sys.exit(f"--algo-run: expected ALGO:SEED=DIR with ALGO dqn, double or dueling, got {spec!r}")
        named.append((algo, f"{seed}={path}"))
    runs = {}
    for algo, spec in named:
        seed, _, path = spec.partition("=")
        if not seed.isdigit() or not path:
            sys.exit(f"--run / --blind / --algo-run: expected SEED=DIR with SEED a non-negative integer, got {spec!r}")
        runs[(algo, int(seed))] = load_run(path)
    held_runs = {fam: load_run(path) for fam, _, path in (spec.partition("=") for spec in args.heldout)}
    others = sorted({a for a, _ in runs if a not in ("dd-dqn", "dd-dqn-blind")})
    default = ["dd-dqn"] + ["dd-dqn-blind"] * bool(args.blind) + others + ["idm-aware", "idm-cautious"]
    policies = args.policies or ",".join(default)
    inputs: dict = {"agent": runs}
    if args.drowsiness == "detector":
        inputs["timelines"] = store.load_path(args.timelines, "timelines")
    t = time.perf_counter()
    art = evaluate_stage(cfg, store, inputs, policies=policies.split(","), n_scenarios=args.scenarios,
                         suite=args.suite, progress=SilentProgress())
    print(f"{args.drowsiness}: {time.perf_counter() - t:.0f} s, {art.path}")
    if args.heldout:
        from pipelines import timelines
        from pipelines.agents.policy import greedy_from
        from pipelines.evaluate.studies import heldout_study

        if args.heldout_scenarios is not None:
            over["evaluate"]["robustness_scenarios"] = args.heldout_scenarios
            cfg = load_config(None, over)
        provider, _ = timelines.theta_source(cfg, inputs.get("timelines"), "evaluate")
        held = {fam: greedy_from(art, cfg) for fam, art in held_runs.items()}
        first = runs[("dd-dqn", min(s for a, s in runs if a == "dd-dqn"))]
        t = time.perf_counter()
        rows = heldout_study(cfg, greedy_from(first, cfg), held, provider, SilentProgress())
        print(rows.to_string(index=False))
        print(f"held-out study: {time.perf_counter() - t:.0f} s")
        if args.heldout_out:
            rows.to_csv(args.heldout_out, index=False)


if __name__ == "__main__":
    main()
