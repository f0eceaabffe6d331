"""Time to target: wall-clock training time until a policy's validation success reaches a target,
ours (DD-DQN, the default agent settings) vs Stable-Baselines3's DQN, side by side in one run.

Same environment dynamics, reward and observation (our simulator; SB3 on the Gymnasium env
``drowsy/LongitudinalBraking-v0``, scripted drowsiness), the same network sizes (SB3 has no
dueling head: its Q-network is our trunk and stream stacked, 128-256-128-128-64). SB3 runs
twice: with the settings the RL Baselines3 Zoo documents for a comparable discrete-control task
(DQN on LunarLander: lr 6.3e-4, batch 128, buffer 50k, train_freq 4, gradient_steps -1, target
every 250 steps, gamma 0.99, exploration 12 % to 0.1) and with ours where SB3 has them. Success
is the evaluation's own (no collision *and* keeping up with the lead) over the validation
scenarios of the default mix, drowsy and alert. Not the paper's (no collision alone): an
untrained network that only ever brakes never collides, and scores 1.000 on it (measured; the
script prints the untrained score for both definitions);
the clock stops while a policy is being evaluated, and each side stops at ``--budget`` s of
training. The last line reads ``time-to-target: ours X s, sb3 Y s, ratio R`` (``>`` where a side
never reached the target within the budget; then the best success it reached is printed).

Run: ``.venv/bin/python benchmarks/time_to_target.py [--budget 300] [--target 0.99]``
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
from pipelines.agents.policy import GreedyPolicy  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import run_episodes, validation_seeds  # noqa: E402
from pipelines.sim.env import LongitudinalBrakingEnv, VectorLongitudinalEnv  # noqa: E402


class Clock:
    """Training time only: evaluation pauses it."""

    def __init__(self):
        self.spent, self.t0 = 0.0, time.perf_counter()

    def pause(self):
        self.spent += time.perf_counter() - self.t0

    def resume(self):
        self.t0 = time.perf_counter()

    def now(self):
        return self.spent + time.perf_counter() - self.t0


def success(cfg, policy, seeds, key: str = "success_ours") -> float:
    rows = []
    for condition in ("drowsy", "alert"):
        rows += run_episodes(cfg, policy, seeds, condition, None)[0]
    return float(np.mean([r[key] for r in rows]))


class Reached(Exception):
    pass


def ours(cfg, seeds, budget, target, every_episodes):
    torch.set_num_threads(1)
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    env = VectorLongitudinalEnv(c.num_envs, cfg, seed=0)
    learner = Learner([c])
    clock, trace = Clock(), []

    def select(_, state):
        clock.pause()
        s = success(cfg, GreedyPolicy(learner.online.network(0)), seeds)
        trace.append((clock.spent, state.steps, s))
        clock.resume()
        if s >= target or clock.spent >= budget:
            raise Reached

    try:
        train(learner, [env], episodes=10**9, select=select, select_every=every_episodes, select_after=every_episodes)
    except Reached:
        pass
    return trace


def sb3(cfg, seeds, budget, target, every_steps, settings):
    from stable_baselines3 import DQN
    from stable_baselines3.common.callbacks import BaseCallback

    torch.set_num_threads(1)
    env = LongitudinalBrakingEnv(cfg)
    model = DQN("MlpPolicy", env, seed=0, verbose=0, device="cpu", **settings)
    clock, trace = Clock(), []

    class Every(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % every_steps:
                return True
            clock.pause()
            s = success(cfg, lambda obs: model.predict(obs, deterministic=True)[0], seeds)
            trace.append((clock.spent, self.num_timesteps, s))
            clock.resume()
            return not (s >= target or clock.spent >= budget)

    model.learn(total_timesteps=10**8, callback=Every())
    return trace


def reached(trace, target):
    hits = [t for t, _, s in trace if s >= target]
    best = max((s for *_, s in trace), default=float("nan"))
    return (hits[0] if hits else None), best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--budget", type=float, default=300.0, help="training seconds per side")
    ap.add_argument("--target", type=float, default=0.99)
    ap.add_argument("--validation", type=int, default=50, help="validation scenarios per condition")
    ap.add_argument("--every-episodes", type=int, default=25, help="ours: evaluate every N episodes")
    args = ap.parse_args()
    cfg = load_config(None)
    a = cfg["agent"]
    seeds = validation_seeds(cfg, args.validation)
    steps_per_episode = int(round(cfg["sim"]["episode_s"] / (cfg["sim"]["dt"] * cfg["sim"]["decision_every"])))
    every_steps = args.every_episodes * steps_per_episode  # the same evaluation cadence in env steps
    net = dict(net_arch=list(a["shared_layers"]) + list(a["stream_layers"]))
    zoo = dict(learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0, gamma=0.99,
               target_update_interval=250, train_freq=4, gradient_steps=-1, exploration_fraction=0.12,
               exploration_final_eps=0.1, policy_kwargs=net)
    decay_steps = (a["guided_episodes"] + a["epsilon_decay_episodes"]) * steps_per_episode
    mine = dict(learning_rate=a["lr"], batch_size=a["batch_size"], buffer_size=a["buffer_size"],
                learning_starts=a["learning_starts"], gamma=a["gamma"],
                train_freq=a["num_envs"] * a["train_every"], gradient_steps=a["gradient_steps"],
                target_update_interval=a["target_sync"] * a["num_envs"] * a["train_every"],
                exploration_fraction=decay_steps / 10**8 * 1.0, exploration_final_eps=a["epsilon_end"],
                policy_kwargs=net)
    blank = GreedyPolicy(Learner([DQNConfig.from_config(cfg, "dd-dqn", 0)]).online.network(0))
    print(f"an untrained DD-DQN network scores {success(cfg, blank, seeds, 'success_paper'):.3f} (paper definition) "
          f"and {success(cfg, blank, seeds):.3f} (ours, the one used here) on these {2 * len(seeds)} "
          "validation episodes")
    results = {}
    for name, fn in (("ours", lambda: ours(cfg, seeds, args.budget, args.target, args.every_episodes)),
                     ("sb3 (zoo settings)", lambda: sb3(cfg, seeds, args.budget, args.target, every_steps, zoo)),
                     ("sb3 (our settings)", lambda: sb3(cfg, seeds, args.budget, args.target, every_steps, mine))):
        trace = fn()
        hit, best = reached(trace, args.target)
        results[name] = (hit, best, trace)
        last = trace[-1] if trace else (0, 0, float("nan"))
        status = f"reached {args.target:.2f} after {hit:.0f} s" if hit is not None else "not reached"
        print(f"{name:>20}: {status}; best validation success {best:.3f}; {len(trace)} evaluations, "
              f"{last[1]:,} env steps in {last[0]:.0f} s", flush=True)

    levels = [0.5, 0.7, 0.8, 0.9, args.target]
    print("training seconds to reach a validation success of " + ", ".join(f"{v:.2f}" for v in levels) + ":")
    for name, (_, _, trace) in results.items():
        cells = []
        for v in levels:
            hit = reached(trace, v)[0]
            cells.append(f"{hit:6.0f}" if hit is not None else f">{args.budget:5.0f}")
        print(f"{name:>20}: " + " ".join(cells))

    def shown(hit):
        return f"{hit:.0f}" if hit is not None else f">{args.budget:.0f}"

    o, _, _ = results["ours"]
    s = min((results[k][0] for k in results if k != "ours" and results[k][0] is not None), default=None)
    if o is not None and s is not None:
        ratio = f"{s / o:.2f}"
    elif o is not None:
        ratio = f">{args.budget / o:.2f}"
    elif s is not None:
        ratio = f"<{s / args.budget:.2f}"
    else:
        ratio = "n/a (neither side reached the target)"
    print(f"time-to-target: ours {shown(o)} s, sb3 {shown(s)} s, ratio {ratio}")


if __name__ == "__main__":
    main()
