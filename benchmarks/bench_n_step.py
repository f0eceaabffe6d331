"""What ``agent.n_step`` costs: one DD-DQN seed trained for the same episodes with the one-step
target (``n_step: 1``, the paper's) and with n-step returns, side by side in one run, interleaved
repeats, the fastest of each kept; then one replay ``sample`` of a training batch alone. Prints
seconds and the ratio to one-step.

Run: ``.venv/bin/python benchmarks/bench_n_step.py [--n 10] [--episodes 300] [--repeat 2]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import torch  # noqa: E402

from pipelines.agents.dqn import DQNConfig, Learner, train  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.sim.env import VectorLongitudinalEnv  # noqa: E402


def trained(n_step: int, episodes: int) -> tuple[float, Learner]:
    cfg = load_config(None, {"agent": {"n_step": n_step, "drowsiness": "scripted"}})
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    learner = Learner([c])
    env = VectorLongitudinalEnv(c.num_envs, cfg, seed=c.seed)
    t0 = time.perf_counter()
    train(learner, [env], episodes=episodes)
    return time.perf_counter() - t0, learner


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10, help="the n-step length to compare with one-step")
    ap.add_argument("--episodes", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=2)
    args = ap.parse_args()
    if args.n < 2 or args.episodes < 1 or args.repeat < 1:
        sys.exit("--n must be >= 2, --episodes and --repeat >= 1")
    torch.set_num_threads(1)
    walls: dict[int, list[float]] = {1: [], args.n: []}
    learners = {}
    for _ in range(args.repeat):
        for n in walls:
            w, learners[n] = trained(n, args.episodes)
            walls[n].append(w)
    base = min(walls[1])
    print(f"DD-DQN, 1 seed, {args.episodes} episodes, 1 thread (fastest of {args.repeat})")
    for n, w in walls.items():
        print(f"  n_step {n:>3}: {min(w):7.1f} s  x{min(w) / base:.2f}")
    buf, c = learners[args.n].buffers[0], learners[args.n].configs[0]
    rng = np.random.default_rng(0)
    for n in walls:  # the same filled buffer read both ways
        t0 = time.perf_counter()
        for _ in range(200):
            buf.sample(c.batch_size, rng, n_step=n, gamma=c.gamma)
        us = (time.perf_counter() - t0) / 200 * 1e6
        print(f"  one replay sample of {c.batch_size}, n_step {n:>3}: {us:7.0f} µs")


if __name__ == "__main__":
    main()
