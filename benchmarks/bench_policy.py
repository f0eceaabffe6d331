"""The greedy policy's forward: ``nn.Module`` dispatch per layer (before) against
``QNetwork.q_function`` (the same operations as one plain function), side by side in one run,
at the batch sizes rollouts use.

    .venv/bin/python benchmarks/bench_policy.py

Prints, per batch size, microseconds per call for both and their ratio; the Q-values are
checked equal bit for bit first.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from pipelines.agents.networks import QNetwork  # noqa: E402
from pipelines.config import load_config  # noqa: E402


def per_call_us(fn, x, reps: int) -> float:
    best = float("inf")
    for _ in range(5):  # best of five rounds: the machine's other work only ever adds time
        t = time.perf_counter()
        for _ in range(reps):
            fn(x)
        best = min(best, (time.perf_counter() - t) / reps * 1e6)
    return best


def main() -> None:
    torch.set_num_threads(1)  # as in every rollout (evaluate/runs.py)
    torch.manual_seed(0)
    agent = load_config(None).agent  # the default profile's network (the paper's sizes)
    net = QNetwork(5, 6, list(agent.shared_layers), list(agent.stream_layers), dueling=True)
    q = net.q_function()
    print("| batch | nn.Module (us) | q_function (us) | ratio |\n|---|---|---|---|")
    with torch.no_grad():
        for n in (1, 24, 100, 500):
            x = torch.randn(n, 5)
            assert torch.equal(q(x), net(x))
            old, new = per_call_us(net, x, 300), per_call_us(q, x, 300)
            print(f"| {n} | {old:.1f} | {new:.1f} | {old / new:.2f} |", flush=True)


if __name__ == "__main__":
    main()
