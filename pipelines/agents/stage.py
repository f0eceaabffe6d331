"""``drowsy train-agent``: train the DQN family on the batched simulator, with checkpoints,
exact resume, the paper's comparison figure and the exported policy artefact.

Checkpoints (every ``agent.checkpoint_every`` episodes) hold the networks, the
optimiser, the replay memory and its position, the simulator's complete state and
every random generator, under ``<artifacts>/agent/.checkpoints/<key>/`` (outside the
atomic build directory, so they survive a killed run). ``--resume`` continues from
the last one and reaches the same result as an uninterrupted run with the same seed;
a checkpoint written under another configuration is refused, naming the keys that
differ, unless ``--force``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from ..cache import Artifact, ArtifactStore
from ..config import digest
from ..errors import DrowsyError
from ..plotting import pyplot
from ..progress import Progress, ensure
from ..rollout import run_episodes, validation_seeds
from ..stages import cache_params, stage_function
from ..stats import t_interval
from .dqn import Agent, DQNConfig, config_dict, train
from .policy import GreedyPolicy, torch_threads
from .settings import validate  # noqa: F401  (re-exported: the stage's checks)

STAGE = "agent"
SIM_ARRAYS = [
    "t",
    "ego_x",
    "ego_v",
    "lead_x",
    "thr",
    "brk",
    "prev_brake_cmd",
    "prev_excess",
    "lead_start",
    "prev_action",
    "history",
    "lead_v",
    "theta_det",
    "theta_true",
    "d_rel",
    "v_rel",
    "mu_g",
    "speed_limit",
    "cut_step",
    "cut_frac",
]


# --------------------------------------------------------------------------- checkpoints
def _np_state(gen: np.random.Generator) -> str:
    return json.dumps(gen.bit_generator.state)


def _set_np_state(gen: np.random.Generator, s: str) -> None:
    gen.bit_generator.state = json.loads(s)


def snapshot(agent: Agent, env, state: dict, params_digest: str, params: dict, best: dict) -> dict:
    sim = env.sim
    return {
        "best_json": json.dumps({k: v for k, v in best.items() if k != "weights"}),
        "best_weights": best["weights"] or {},
        "params_digest": params_digest,
        "params_json": json.dumps(params, sort_keys=True, default=str),
        "online": agent.online.state_dict(),
        "target": agent.target.state_dict(),
        "opt": agent.opt.state_dict(),
        "buffer": agent.buffer.state_dict(),
        "updates": agent.updates,
        "agent_rng": _np_state(agent.rng),
        "torch_rng": torch.get_rng_state(),
        "sim": {k: torch.from_numpy(np.asarray(getattr(sim, k)).copy()) for k in SIM_ARRAYS},
        "sim_rng": _np_state(sim.rng),
        "env_next_seed": env._next_seed,
        "env_stream_seed": env.stream_seed,
        "env_slot_seed": torch.from_numpy(env.slot_seed.copy()),
        "env_returns": torch.from_numpy(env.returns.copy()),
        "env_lengths": torch.from_numpy(env.lengths.copy()),
        "state": {
            "obs": torch.from_numpy(state["obs"].copy()),
            "episodes": state["episodes"],
            "steps": state["steps"],
            "below": torch.from_numpy(state["below"].copy()),
            "last_loss": state["last_loss"],
            "next_checkpoint": state["next_checkpoint"],
            "next_select": state["next_select"],
            "log_json": json.dumps(state["log"]),
        },
    }


def restore(agent: Agent, env, ck: dict, best: dict) -> dict:
    best.update(json.loads(ck["best_json"]), weights=ck["best_weights"] or None)
    agent.online.load_state_dict(ck["online"])
    agent.target.load_state_dict(ck["target"])
    agent.opt.load_state_dict(ck["opt"])
    agent.buffer.load_state_dict(ck["buffer"])
    agent.updates = int(ck["updates"])
    _set_np_state(agent.rng, ck["agent_rng"])
    torch.set_rng_state(ck["torch_rng"])
    for k in SIM_ARRAYS:
        setattr(env.sim, k, ck["sim"][k].numpy().copy())
    _set_np_state(env.sim.rng, ck["sim_rng"])
    env._next_seed, env.stream_seed = int(ck["env_next_seed"]), int(ck["env_stream_seed"])
    env.slot_seed, env.returns, env.lengths = (
        ck[k].numpy().copy() for k in ("env_slot_seed", "env_returns", "env_lengths")
    )
    s = ck["state"]
    return {
        "obs": s["obs"].numpy().copy(),
        "episodes": int(s["episodes"]),
        "steps": int(s["steps"]),
        "below": s["below"].numpy().copy(),
        "last_loss": float(s["last_loss"]),
        "next_checkpoint": int(s["next_checkpoint"]),
        "next_select": int(s["next_select"]),
        "log": json.loads(s["log_json"]),
        "t0": time.perf_counter(),
    }


def _differing(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differing(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


# --------------------------------------------------------------------------- one run
def make_env(cfg: dict, c: DQNConfig, theta_provider=None):
    from ..sim.env import VectorLongitudinalEnv

    return VectorLongitudinalEnv(c.num_envs, cfg, theta_provider=theta_provider, seed=c.seed, blind=c.blind)


def algo_seeds(cfg: dict, algo: str) -> list[int]:
    """The training seeds of ``algo``: ``agent.algo_seeds[algo]`` where set, else ``agent.seeds``."""
    return list(cfg["agent"]["algo_seeds"].get(algo) or cfg["agent"]["seeds"])


def train_params(cfg: dict, algo: str, seed: int, theta_key: str) -> dict:
    """What a training run's artefact depends on (its cache key)."""
    return cache_params(
        cfg, STAGE, algo=algo, seed=seed, dqn=config_dict(DQNConfig.from_config(cfg, algo, seed)), drowsiness=theta_key
    )


@stage_function(STAGE)
def train_one(
    cfg: dict,
    store: ArtifactStore,
    algo: str,
    seed: int,
    *,
    resume: bool = False,
    force: bool = False,
    theta_provider=None,
    theta_key: str = "scripted",
    progress: Progress | None = None,
) -> Artifact:
    progress = ensure(progress)
    c = DQNConfig.from_config(cfg, algo, seed)
    ag = cfg["agent"]
    selection = {k: ag[k] for k in ("select_every", "select_after", "select_scenarios")}
    params = train_params(cfg, algo, seed, theta_key)
    key = store.key(STAGE, params, {})
    ck_dir = store.root / STAGE / ".checkpoints" / key
    ck_file = ck_dir / "checkpoint.pt"

    def build(tmp: Path) -> dict:
        with torch_threads(1):
            return _train(tmp)

    def _train(tmp: Path) -> dict:
        agent, env = Agent(c), make_env(cfg, c, theta_provider)
        best: dict = {"episode": None, "score": None, "trace": [], "weights": None}
        state = None
        if resume and ck_file.exists():
            ck = torch.load(ck_file, weights_only=True)
            if ck["params_digest"] != digest(params) and not force:
                old = json.loads(ck["params_json"])
                raise DrowsyError(
                    f"{ck_file}: checkpoint was written with another configuration (differs in "
                    f"{', '.join(_differing(old, json.loads(json.dumps(params, default=str)))[:8])}); "
                    "use --force to start over"
                )
            state = restore(agent, env, ck, best)
            progress.message(f"train-agent {algo}: resuming at episode {state['episodes']}")

        def save(st):
            ck_dir.mkdir(parents=True, exist_ok=True)
            part = ck_dir / "checkpoint.pt.tmp"
            torch.save(snapshot(agent, env, st, digest(params), params, best), part)
            part.replace(ck_file)

        val_seeds = validation_seeds(cfg, selection["select_scenarios"])

        def select(st):
            success, ret = validation_score(cfg, GreedyPolicy(agent.online, blind=c.blind), val_seeds, theta_provider)
            best["trace"].append({"episode": st["episodes"], "val_success": success, "val_return": ret})
            if best["score"] is None or [success, ret] > best["score"]:
                best.update(
                    episode=st["episodes"],
                    score=[success, ret],
                    weights={k: v.detach().clone() for k, v in agent.online.state_dict().items()},
                )

        with progress.task(f"train-agent {algo} (seed {seed})", total=c.episodes) as advance:
            if state is not None:
                advance(state["episodes"])
            state = train(
                agent,
                env,
                episodes=c.episodes,
                state=state,
                on_episode=lambda row: advance(1),
                checkpoint=save,
                checkpoint_every=ag["checkpoint_every"],
                select=select if selection["select_every"] else None,
                select_every=selection["select_every"],
                select_after=selection["select_after"],
            )
        log = pd.DataFrame(state["log"])
        w = cfg["agent"]["smoothing"]
        log["return_mean10"] = log["return"].rolling(w, min_periods=1).mean().round(4)
        log["return_min10"] = log["return"].rolling(w, min_periods=1).min().round(4)
        log.drop(columns=["steps_per_s"]).to_csv(tmp / "log.csv", index=False)  # wall-clock rates are not data
        # the exported policy: the snapshot that did best on the validation scenarios (the last one
        # when selection is off or never ran)
        weights = best["weights"] or agent.online.state_dict()
        torch.save({k: v.cpu() for k, v in weights.items()}, tmp / "policy.pt")
        if best["trace"]:
            pd.DataFrame(best["trace"]).to_csv(tmp / "selection.csv", index=False)
        (tmp / "policy.json").write_text(
            json.dumps(
                {
                    "algo": algo,
                    "double": c.double,
                    "dueling": c.dueling,
                    "blind": c.blind,
                    "shared_layers": c.shared_layers,
                    "stream_layers": c.stream_layers,
                    "n_obs": 5,
                    "n_actions": 6,
                    "seed": seed,
                    "episodes": c.episodes,
                    "selected_episode": best["episode"] or int(len(log)),
                },
                indent=2,
                sort_keys=True,
            )
            + "\n"
        )
        last = log.tail(100)
        return {
            "algo": algo,
            "seed": seed,
            "episodes": int(len(log)),
            "steps": int(state["steps"]),
            "final_return_mean10": float(log["return_mean10"].iloc[-1]),
            "final_return_min10": float(log["return_min10"].iloc[-1]),
            "collisions_last100": int(last.collision.sum()),
            "kept_up_last100": int(last.kept_up.sum()),
            "selected_episode": best["episode"] or int(len(log)),
            "selected_val_success": best["score"][0] if best["score"] else None,
        }

    art = store.publish(STAGE, params, {}, build, force=force and not resume, progress=progress)
    return art


def validation_score(cfg: dict, policy, seeds: list[int], theta_provider=None) -> tuple[float, float]:
    """(success, mean return) of the greedy ``policy`` over ``seeds``, drowsy and alert each: the
    evaluation's own metrics (no collision and keeping up), on scenarios the evaluation never uses."""
    rows = []
    for condition in ("drowsy", "alert"):
        rows += run_episodes(cfg, policy, seeds, condition, theta_provider)[0]
    return (
        round(float(np.mean([r["success_ours"] for r in rows])), 6),
        round(float(np.mean([r["return"] for r in rows])), 4),
    )


# --------------------------------------------------------------------------- comparison
@stage_function("agent-comparison")
def comparison(
    cfg: dict, store: ArtifactStore, runs: dict[tuple[str, int], Artifact], *, progress: Progress | None = None
) -> Artifact:
    """The paper's training figure: min and mean episode reward (10-episode moving window) per algorithm."""
    params = cache_params(cfg, "agent-comparison", runs=sorted(f"{a}/{s}" for a, s in runs))
    inputs = {f"{a}/{s}": art.key for (a, s), art in runs.items()}

    def build(tmp: Path) -> dict:
        plt = pyplot()
        rows = []
        for (algo, seed), art in sorted(runs.items()):
            log = pd.read_csv(art.file("log.csv"))
            rows.append(
                log.assign(algo=algo, seed=seed)[
                    ["algo", "seed", "episode", "return", "return_mean10", "return_min10", "collision"]
                ]
            )
        curves = pd.concat(rows)
        curves.to_csv(tmp / "training_curves.csv", index=False)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4), sharex=True)
        summary = {}
        for algo in dict.fromkeys(curves.algo):
            sub = curves[curves.algo == algo]
            for ax, col, title in (
                (axes[0], "return_min10", "minimum reward"),
                (axes[1], "return_mean10", "average reward"),
            ):
                piv = sub.pivot_table(index="episode", columns="seed", values=col)
                m = piv.mean(axis=1)
                label = {"dd-dqn": "DD-DQN", "dd-dqn-blind": "DD-DQN (blind)"}.get(algo, algo.upper())
                ax.plot(m.index, m, label=f"{label} ({piv.shape[1]} seed{'s' if piv.shape[1] > 1 else ''})", lw=1.2)
                if piv.shape[1] > 1:  # 95 % t interval of the mean across training seeds
                    band = np.array([t_interval(r.dropna())[1:] for _, r in piv.iterrows()])
                    ax.fill_between(m.index, band[:, 0], band[:, 1], alpha=0.2)
                ax.set(title=f"{title} (10-episode moving window)", xlabel="episode", ylabel="episode reward")
            last = sub.groupby("seed").tail(50)
            summary[algo] = {
                "mean_return_last50": round(float(last["return"].mean()), 2),
                "min10_last": round(float(sub.groupby("seed").tail(1).return_min10.mean()), 2),
                "collisions_last50": int(last.collision.sum()),
            }
        for ax in axes:
            ax.legend()
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(tmp / "training_comparison.png", dpi=120, metadata={"Software": None})
        plt.close(fig)
        ranking = sorted(summary, key=lambda a: -summary[a]["mean_return_last50"])
        return {"algorithms": summary, "order_by_mean_return_last50": ranking}

    return store.publish("agent-comparison", params, inputs, build, progress=progress)
