"""DQN-family training speed, measured side by side in one run.

**Seeds trained together** (the default): S = 1, 3 and 5 DD-DQN seeds trained for the same
episodes as ``drowsy train-agent`` trains them: runs that share a network batched into one
``Learner`` (stacked networks, one backward pass and one fused Adam step for all), the
batches spread over the cores (``agent_runs.seed_batches``: S = 5 on 2 cores is a batch of 3
and a batch of 2, one process and one torch thread each). Beside them, S = 5 trained as
independent single-seed runs on the same cores (how the stage trained before). Prints wall
time, seeds per hour and the ratio to S = 1; each seed's result is the same either way
(tests/test_seed_batch.py). Then the seconds the gradient updates took inside those runs
(S = 1's, and S = 5's largest batch's) beside one update timed alone, and the floor they set:
the wall S = 5 would take were simulating and bookkeeping free for every added seed.

``--sb3``: also our env-steps/s against Stable-Baselines3's DQN at one gradient update per
environment step (the same network sizes, batch, learning rate, gamma, buffer and
learning-starts; SB3's DQN has no dueling head), with the bound any trainer meets there.

Run: ``.venv/bin/python benchmarks/bench_agent.py [--episodes 48] [--workers 2] [--repeat 3] [--sb3]``
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402

from pipelines.agents.dqn import DQNConfig, Learner, train  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.sim.env import LongitudinalBrakingEnv, VectorLongitudinalEnv  # noqa: E402
from pipelines.threads import denormals_flushed  # noqa: E402


def ours(cfg, steps: int) -> float:
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    c.gradient_steps = c.num_envs  # one update per environment step, as SB3 below
    env = VectorLongitudinalEnv(c.num_envs, cfg, seed=0)
    learner = Learner([c])
    t0 = time.perf_counter()
    states = None
    episodes = 0
    while states is None or states[0].steps < steps:
        episodes += 1
        states = train(learner, [env], episodes=episodes, states=states)
    return states[0].steps / (time.perf_counter() - t0)


def batch_wall(cfg, seeds: list[int], episodes: int, threads: int = 1) -> tuple[float, int, float]:
    """Seconds to train ``seeds`` (DD-DQN) as one batch for ``episodes`` episodes each, the
    gradient updates it made and the seconds those updates took (timed inside the run)."""
    torch.set_num_threads(threads)
    configs = [DQNConfig.from_config(cfg, "dd-dqn", s) for s in seeds]
    envs = [VectorLongitudinalEnv(c.num_envs, cfg, seed=c.seed) for c in configs]
    learner = Learner(configs)
    update, spent = learner.update, [0.0]

    def timed_update():
        t = time.perf_counter()
        out = update()
        spent[0] += time.perf_counter() - t
        return out

    learner.update = timed_update  # type: ignore[method-assign]
    t0 = time.perf_counter()
    train(learner, envs, episodes=episodes)
    return time.perf_counter() - t0, learner.updates, spent[0]


def seeds_study(cfg, episodes: int, workers: int, repeat: int) -> None:
    from joblib import Parallel, delayed

    from pipelines.agent_runs import seed_batches
    from pipelines.threads import released, worker_pool

    stack = contextlib.ExitStack()
    stack.enter_context(worker_pool(workers, ("torch", "numba", "pipelines.agents.dqn")))  # as the stage's
    Parallel(n_jobs=workers)(delayed(time.sleep)(0.5) for _ in range(workers))  # start them before timing

    def timed(batches: list[list[int]], threads: int = 1) -> tuple[float, float]:
        """Wall seconds, and the seconds the largest batch spent in gradient updates."""
        t0 = time.perf_counter()
        if len(batches) == 1:  # in this process, as the stage trains a lone batch
            results = [batch_wall(cfg, batches[0], episodes, threads)]
        else:
            with Parallel(n_jobs=workers) as p:
                results = p(delayed(released(batch_wall))(cfg, b, episodes, 1) for b in batches)
        wall = time.perf_counter() - t0
        return wall, max(r[2] for r in results)

    cases = []
    for S in (1, 3, 5):
        runs = [(cfg, "dd-dqn", s) for s in range(S)]
        batches = [[r[2] for r in b] for b in seed_batches(runs, workers)]
        cases.append((f"S={S}", batches, S, 1))
    cases.append(("S=5 independent", [[s] for s in range(5)], 5, 1))
    # reference: a lone seed given every core (the stage keeps one thread per run: results must
    # not depend on how many cores a machine has)
    cases.append((f"S=1, {workers} threads", [[0]], 1, workers))
    runs_timed: list[list[tuple[float, float]]] = [[] for _ in cases]
    for _ in range(repeat):  # interleaved, the fastest of each kept: machine noise hits all alike
        for k, (_, batches, _, threads) in enumerate(cases):
            runs_timed[k].append(timed(batches, threads))
    fastest = [min(r) for r in runs_timed]  # (wall, update seconds of the largest batch)
    rows = [(name, "+".join(str(len(b)) for b in batches), S, f[0]) for (name, batches, S, _), f in zip(cases, fastest)]
    base = rows[0][3]
    print(f"DD-DQN, {episodes} episodes per seed, {cfg['agent']['num_envs']} scenarios per vector step, "
          f"{workers} cores, one process and one torch thread per batch; fastest of {repeat}")
    print(f"{'':18}{'batches':>10}{'wall s':>9}{'seeds/hour':>12}{'wall / S=1':>12}")
    for name, layout, S, wall in rows:
        print(f"{name:18}{layout:>10}{wall:9.1f}{S * 3600 / wall:12.0f}{wall / base:12.2f}")
    s5 = rows[2][3]
    stack.close()
    # The arithmetic floor: the largest batch's gradient updates cost what they cost however
    # little simulating and bookkeeping do. Were every per-seed cost but the updates zero, S=5
    # would take S=1's wall plus the extra update time of its largest batch (timed inside the
    # runs above, where simulating runs between updates), and beside it one update timed alone,
    # back to back on a prefilled memory.
    largest = max(len(b) for b in cases[2][1])
    u1, u_big = fastest[0][1], fastest[2][1]
    floor = 1 + (u_big - u1) / base
    times: dict[int, list[float]] = {1: [], largest: []}
    for _ in range(repeat):  # interleaved, as above
        for k in times:
            times[k].append(update_seconds(cfg, k))
    alone = {k: min(t) for k, t in times.items()}
    print(f"gradient updates: {u1:.1f} s of S=1's {base:.1f} s; {u_big:.1f} s in S=5's batch of {largest} "
          f"({u_big / u1:.2f}x for {largest}x the seeds; one update timed alone: {alone[1] * 1e3:.2f} ms for 1 "
          f"seed, {alone[largest] * 1e3:.2f} ms for {largest}, {alone[largest] / alone[1]:.2f}x)")
    print(f"arithmetic floor: S=5 ({rows[2][1]}) takes >= {floor:.2f}x S=1 even if simulating and bookkeeping "
          f"cost nothing per added seed")
    print(f"seeds together: S=5 in {s5 / base:.2f}x the wall time of S=1 ({s5 / rows[4][3]:.2f}x of S=1 on "
          f"{workers} threads; goal <= 2), {rows[3][3] / s5:.2f}x faster than 5 independent runs")


def update_seconds(cfg, seeds: int = 1, n: int = 300) -> float:
    """Seconds per gradient update of a batch of ``seeds`` DD-DQN seeds on one thread, their
    replay memories prefilled: the update alone, no simulation, acting or bookkeeping.

    The DD-DQN update is dense float32 work (online forward + backward on the batch, two more
    forwards on the next states for the Double target, dueling streams): it bounds any trainer
    with the same network, batch and update ratio, whatever its overhead.
    """
    import numpy as np

    agent = Learner([DQNConfig.from_config(cfg, "dd-dqn", s) for s in range(seeds)])
    rng = np.random.default_rng(0)
    k = 5000
    for buf in agent.buffers:
        buf.add(rng.normal(size=(k, 5)).astype(np.float32), rng.integers(0, 6, k),
                rng.normal(size=k).astype(np.float32), rng.normal(size=(k, 5)).astype(np.float32),
                np.zeros(k, np.float32))
    with denormals_flushed():  # as training runs
        for _ in range(20):
            agent.update()
        t0 = time.perf_counter()
        for _ in range(n):
            agent.update()
    return (time.perf_counter() - t0) / n


def sb3(cfg, steps: int) -> float:
    from stable_baselines3 import DQN

    a = cfg["agent"]
    env = LongitudinalBrakingEnv(cfg)
    model = DQN("MlpPolicy", env, learning_rate=a["lr"], buffer_size=a["buffer_size"], batch_size=a["batch_size"],
                learning_starts=a["learning_starts"], gamma=a["gamma"], train_freq=1, gradient_steps=1,
                target_update_interval=a["target_sync"], exploration_fraction=0.5, seed=0, device="cpu",
                policy_kwargs={"net_arch": a["shared_layers"] + a["stream_layers"]}, verbose=0)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return steps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=48, help="episodes per seed in the seeds study")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="cores to use")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats of the seeds study")
    ap.add_argument("--sb3", action="store_true", help="also the per-step comparison with Stable-Baselines3")
    ap.add_argument("--steps", type=int, default=20000, help="environment steps of the --sb3 comparison")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(None, {"agent": {"learning_starts": 2000}})
    seeds_study(cfg, args.episodes, args.workers, args.repeat)
    if not args.sb3:
        return
    a = ours(cfg, args.steps)
    b = sb3(cfg, args.steps)
    print(f"{args.steps} environment steps, learning from step 2000, one update per environment step")
    print(f"stable-baselines3 DQN   {b:9.0f} env-steps/s")
    print(f"ours (DD-DQN, batched)  {a:9.0f} env-steps/s   ratio {a / b:.2f}x")
    ceiling = 1 / update_seconds(cfg)
    print(f"ceiling: DD-DQN updates alone {ceiling:9.0f} /s   = at most {ceiling / b:.2f}x SB3 at one update per step")


if __name__ == "__main__":
    main()
