"""DD-DQN training speed: our trainer vs Stable-Baselines3's DQN, side by side in one run.

Both train for the same number of environment steps on ``drowsy/LongitudinalBraking-v0``
dynamics with the same network sizes (shared 128-256-128, then 128-64), batch size,
learning rate, gamma, buffer, learning-starts and one gradient update per environment
step of a vector step (SB3: ``train_freq=1, gradient_steps=1`` on a single env; ours:
``num_envs`` scenarios per vector step and ``gradient_steps = num_envs``, i.e. the same
updates per environment step). SB3's DQN has no dueling head; it trains the plain
Q-network of the same trunk. Prints env-steps/s for both and the ratio.

Run: ``.venv/bin/python benchmarks/bench_agent.py [--steps 20000]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import torch  # noqa: E402

from pipelines.agents.dqn import Agent, DQNConfig, train  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.sim.env import LongitudinalBrakingEnv, VectorLongitudinalEnv  # noqa: E402


def ours(cfg, steps: int) -> float:
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    c.gradient_steps = c.num_envs  # one update per environment step, as SB3 below
    env = VectorLongitudinalEnv(c.num_envs, cfg, seed=0)
    agent = Agent(c)
    agent.c.episodes = 10 ** 9
    t0 = time.perf_counter()
    state = None
    obs, _ = env.reset(seed=0)
    state = {"obs": obs, "episodes": 0, "steps": 0, "log": [], "below": __import__("numpy").zeros(c.num_envs),
             "last_loss": float("nan"), "t0": t0, "next_checkpoint": 0}
    while state["steps"] < steps:
        target = state["episodes"] + 1
        state = train(agent, env, episodes=target, state=state)
    return state["steps"] / (time.perf_counter() - t0)


def update_ceiling(cfg, n: int = 300) -> float:
    """Env-steps/s if simulating and acting cost nothing: one DD-DQN gradient update per step.

    The DD-DQN update is dense float32 work (online forward + backward on the batch, two more
    forwards on the next states for the Double target, dueling streams): this bounds any trainer
    with the same network, batch and update ratio, whatever its overhead.
    """
    import numpy as np

    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    agent = Agent(c)
    rng = np.random.default_rng(0)
    k = 5000
    agent.buffer.add(rng.normal(size=(k, 5)).astype(np.float32), rng.integers(0, 6, k),
                     rng.normal(size=k).astype(np.float32), rng.normal(size=(k, 5)).astype(np.float32),
                     np.zeros(k, np.float32))
    for _ in range(20):
        agent.update()
    t0 = time.perf_counter()
    for _ in range(n):
        agent.update()
    return n / (time.perf_counter() - t0)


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
    ap.add_argument("--steps", type=int, default=20000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = load_config(None, {"agent": {"learning_starts": 2000}})
    a = ours(cfg, args.steps)
    b = sb3(cfg, args.steps)
    print(f"{args.steps} environment steps, learning from step 2000, one update per environment step")
    print(f"stable-baselines3 DQN   {b:9.0f} env-steps/s")
    print(f"ours (DD-DQN, batched)  {a:9.0f} env-steps/s   ratio {a / b:.2f}x")
    ceiling = update_ceiling(cfg)
    print(f"ceiling: DD-DQN updates alone {ceiling:9.0f} /s   = at most {ceiling / b:.2f}x SB3 at one update per step")


if __name__ == "__main__":
    main()
