"""A probe for the agent issue (#27): DD-DQN trained on wider cut-in and low-friction ranges than
any config names (closer and slower cut-ins, snow at mu 0.22), then scored by
``agent_variants.py`` on the same variants as the default recipe. The evaluation's ranges stay
frozen; this asks only whether the network can learn the harder physics when it meets it.

    .venv/bin/python benchmarks/agent_wide_training.py --seeds 0 1 --artifacts artifacts
    .venv/bin/python benchmarks/agent_variants.py artifacts/agent/<key> ... --scenarios 300
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from agent_ablation import run_variant  # noqa: E402

# training ranges only (overrides of sim.scenario.<family>); none of these is in a config
WIDE = {
    "cut_in": {"gap_fraction": [0.2, 0.4], "slower_mps": [9.0, 17.0]},
    "low_friction_stop": {"mu": [0.6, 0.22]},
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--episodes", type=int, default=1000)
    ap.add_argument("--artifacts", default="artifacts")
    args = ap.parse_args()
    rows = run_variant("wide", {"sim": {"scenario": WIDE}}, args.seeds, args.episodes, 200, args.artifacts)
    print(f"trained {len(args.seeds)} seeds in {rows[0]['train_s']:.0f} s; policies under {args.artifacts}/agent")


if __name__ == "__main__":
    main()
