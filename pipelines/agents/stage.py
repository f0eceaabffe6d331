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
from ..config import digest, merge
from ..errors import DrowsyError
from ..progress import Progress, ensure
from ..reads import stage_function
from ..rollout import validation_seeds
from ..settings import Settings
from ..sim.core import observation_of
from ..stages import cache_params
from .dqn import DQNConfig, Learner, SeedState, batch_signature, config_dict, train
from .policy import GreedyPolicy, torch_threads
from .selection import Selection, final_seeds, selection_key, validation_record, validation_score  # noqa: F401
from .settings import training_config, validate  # noqa: F401  (validate re-exported: the stage's checks)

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
    "prev_acc",
    "prev_throttle_cmd",
    "since_danger",
    "lag_age",
]


# --------------------------------------------------------------------------- checkpoints
def _np_state(gen: np.random.Generator) -> str:
    return json.dumps(gen.bit_generator.state)


def _set_np_state(gen: np.random.Generator, s: str) -> None:
    gen.bit_generator.state = json.loads(s)


def _env_state(env) -> dict:
    sim = env.sim
    return {
        "sim": {k: torch.from_numpy(np.asarray(getattr(sim, k)).copy()) for k in SIM_ARRAYS},
        "sim_rng": _np_state(sim.rng),
        "env_next_seed": env._next_seed,
        "env_stream_seed": env.stream_seed,
        "env_slot_seed": torch.from_numpy(env.slot_seed.copy()),
        "env_returns": torch.from_numpy(env.returns.copy()),
        "env_lengths": torch.from_numpy(env.lengths.copy()),
    }


def _set_env_state(env, e: dict) -> None:
    for k in SIM_ARRAYS:
        setattr(env.sim, k, e["sim"][k].numpy().copy())
    _set_np_state(env.sim.rng, e["sim_rng"])
    env._next_seed, env.stream_seed = int(e["env_next_seed"]), int(e["env_stream_seed"])
    env.slot_seed, env.returns, env.lengths = (
        e[k].numpy().copy() for k in ("env_slot_seed", "env_returns", "env_lengths")
    )
    env.draw_theta_masks(np.arange(env.num_envs))  # θ dropout / false alarm of the episodes in flight


def _state_out(st: SeedState) -> dict:
    out = {
        "obs": torch.from_numpy(st.obs.copy()),
        "episodes": st.episodes,
        "steps": st.steps,
        "below": torch.from_numpy(st.below.copy()),
        "last_loss": st.last_loss,
        "next_checkpoint": st.next_checkpoint,
        "next_select": st.next_select,
        "log_json": json.dumps(st.log),
    }
    if st.final_weights is not None:
        out["final_weights"] = st.final_weights
    return out


def _state_in(s: dict) -> SeedState:
    return SeedState(
        obs=s["obs"].numpy().copy(),
        below=s["below"].numpy().copy(),
        episodes=int(s["episodes"]),
        steps=int(s["steps"]),
        log=json.loads(s["log_json"]),
        last_loss=float(s["last_loss"]),
        next_checkpoint=int(s["next_checkpoint"]),
        next_select=int(s["next_select"]),
        final_weights=s.get("final_weights"),
    )


def snapshot(
    learner: Learner,
    envs: list,
    states: list[SeedState],
    digests: list[str],
    params: list[dict],
    bests: list[Selection],
) -> dict:
    """Everything a batch of seeds needs to continue exactly: the stacked networks and Adam
    moments, and per seed its replay memory, generators, simulator and loop state."""
    return {
        "params_digests": list(digests),
        "params_json": [json.dumps(p, sort_keys=True, default=str) for p in params],
        "learner": learner.state_dict(),
        "torch_rng": torch.get_rng_state(),
        "seeds": [
            {
                "best_json": json.dumps(best.state()[0]),
                "best_weights": best.state()[1],
                "buffer": buf.state_dict(),
                "agent_rng": _np_state(rng),
                "env": _env_state(env),
                "state": _state_out(st),
            }
            for buf, rng, env, st, best in zip(learner.buffers, learner.rngs, envs, states, bests)
        ],
    }


def restore(learner: Learner, envs: list, ck: dict, bests: list[Selection]) -> list[SeedState]:
    learner.load_state_dict(ck["learner"])
    torch.set_rng_state(ck["torch_rng"])
    states = []
    for one, buf, rng, env, best in zip(ck["seeds"], learner.buffers, learner.rngs, envs, bests):
        best.load(json.loads(one["best_json"]), one["best_weights"])
        buf.load_state_dict(one["buffer"])
        _set_np_state(rng, one["agent_rng"])
        _set_env_state(env, one["env"])
        states.append(_state_in(one["state"]))
    return states


def _differing(a: dict, b: dict, prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out += _differing(va, vb, f"{prefix}{k}.")
        elif va != vb:
            out.append(f"{prefix}{k}")
    return out


# --------------------------------------------------------------------------- runs
def make_env(cfg: Settings, c: DQNConfig, theta_provider=None):
    from ..sim.env import VectorLongitudinalEnv

    return VectorLongitudinalEnv(
        c.num_envs,
        cfg,
        theta_provider=theta_provider,
        seed=c.seed,
        blind=c.blind,
        theta_dropout=c.theta_dropout,
        theta_false_alarm=c.theta_false_alarm,
    )


def demonstrations(cfg: Settings, c: DQNConfig, theta_provider=None):
    """The expert's episodes for seed ``c.seed``: the training mix on the demonstration stream
    (pipelines/seeds.py), θ as this seed's environment would give it."""
    from ..sim.controllers import make_baseline
    from ..sim.env import VectorLongitudinalEnv
    from .replay import collect_demonstrations

    env = VectorLongitudinalEnv(c.num_envs, cfg, theta_provider=theta_provider, seed=c.seed, stream="demonstration")
    # the expert's standstill gap: the baselines' IDM stops 4.8 m behind a stopped car, inside the
    # reward's 5 m d_min floor, which the reward then punishes every step to the episode's end
    # while a slow collision would end it; demonstrated, that teaches that stopping does not pay
    expert_cfg = cfg
    baselines = {k: cfg.baselines[k] for k in cfg.baselines}  # read here: in the key
    if c.demo_min_gap_m is not None:
        expert_cfg = merge(
            cfg, {"baselines": dict(baselines, min_gap_m=c.demo_min_gap_m)}, "the expert's standstill gap"
        )
    expert = make_baseline(c.demo_expert, expert_cfg)
    return collect_demonstrations(env, expert, c.demo_episodes, blind=c.blind)


def algo_seeds(cfg: Settings, algo: str) -> list[int]:
    """The training seeds of ``algo``: ``agent.algo_seeds[algo]`` where set, else ``agent.seeds``."""
    return list(cfg.agent.algo_seeds.get(algo) or cfg.agent.seeds)


def train_params(cfg: Settings, algo: str, seed: int, theta_key: str) -> dict:
    """What a training run's artefact depends on (its cache key): the config it trains in."""
    cfg = training_config(cfg)
    return cache_params(
        cfg, STAGE, algo=algo, seed=seed, dqn=config_dict(DQNConfig.from_config(cfg, algo, seed)), drowsiness=theta_key
    )


def batch_key(member_keys: list[str]) -> str:
    """The checkpoint name of a batch of runs (its members' artefact keys, in order)."""
    return digest({"batch": list(member_keys)})


@stage_function(STAGE)
def train_one(
    cfg: Settings,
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
    """One training run (a batch of one)."""
    return train_batch(
        [(cfg, algo, seed)],
        store,
        resume=resume,
        force=force,
        theta_provider=theta_provider,
        theta_key=theta_key,
        progress=progress,
    )[0]


@stage_function(STAGE)
def train_batch(
    members: list[tuple[Settings, str, int]],
    store: ArtifactStore,
    *,
    resume: bool = False,
    force: bool = False,
    theta_provider=None,
    theta_key: str = "scripted",
    progress: Progress | None = None,
) -> list[Artifact]:
    """Train the runs ``(cfg, algo, seed)`` as one batched computation (``dqn.Learner``) and
    publish one artefact per run, each the artefact that run makes when trained alone.

    The members must share every agent setting but seed, the Double switch and the θ
    ablation (``dqn.batch_signature``); their configs may differ elsewhere (the held-out
    family agents train in other scenario mixes). Runs already cached are not retrained.
    """
    progress = ensure(progress)
    params = [train_params(cfg, algo, seed, theta_key) for cfg, algo, seed in members]  # in their training configs
    # each run trains (and is selected) in its training config: agent.training_scenario's ranges
    members = [(training_config(cfg), algo, seed) for cfg, algo, seed in members]
    configs = [DQNConfig.from_config(cfg, algo, seed) for cfg, algo, seed in members]
    entries: list[tuple[dict, dict[str, str]]] = [(p, {}) for p in params]
    if len({batch_signature(c) for c in configs}) > 1:
        raise DrowsyError("train_batch: the runs of one batch must share every agent setting but seed, double, blind")

    def build(todo: list[int], tmps: list[Path]) -> list[dict]:
        keys = [store.key(STAGE, params[n], {}) for n in todo]
        # the batch's own lock: `cache clear` sees its checkpoints as live while it trains
        with torch_threads(1), store.lock(STAGE, batch_key(keys)):
            return _train([members[n] for n in todo], [configs[n] for n in todo], [params[n] for n in todo], tmps)

    def _train(ms, cs, ps, tmps) -> list[dict]:
        keys = [store.key(STAGE, p, {}) for p in ps]
        ck_dir = store.root / STAGE / ".checkpoints" / batch_key(keys)
        ck_file = ck_dir / "checkpoint.pt"
        learner = Learner(cs)
        envs = [make_env(cfg, c, theta_provider) for (cfg, _, _), c in zip(ms, cs)]
        t_start = time.perf_counter()
        if cs[0].demo_episodes:
            learner.set_demonstrations([demonstrations(cfg, c, theta_provider) for (cfg, _, _), c in zip(ms, cs)])
            learner.seconds["demonstrations"] += time.perf_counter() - t_start
        bests = [Selection(keep=cfg.agent.select_final if cfg.agent.select_every else 0) for cfg, _, _ in ms]
        states = None
        names = ", ".join(f"{algo} seed {seed}" for _, algo, seed in ms)
        if resume and ck_file.exists():
            ck = torch.load(ck_file, weights_only=True)
            if ck["params_digests"] != [digest(p) for p in ps] and not force:
                changed = []
                for old_json, p, d in zip(ck["params_json"], ps, ck["params_digests"]):
                    if d != digest(p):
                        changed += _differing(json.loads(old_json), json.loads(json.dumps(p, default=str)))
                raise DrowsyError(
                    f"{ck_file}: checkpoint was written with another configuration (differs in "
                    f"{', '.join(list(dict.fromkeys(changed))[:8])}); "
                    "use --force to start over"
                )
            states = restore(learner, envs, ck, bests)
            progress.message(f"train-agent {names}: resuming at episode {', '.join(str(st.episodes) for st in states)}")

        def save(sts):
            ck_dir.mkdir(parents=True, exist_ok=True)
            part = ck_dir / "checkpoint.pt.tmp"
            torch.save(snapshot(learner, envs, sts, [digest(p) for p in ps], ps, bests), part)
            part.replace(ck_file)

        ag = ms[0][0]["agent"]
        val_seeds = [validation_seeds(cfg, cfg.agent.select_scenarios) for cfg, _, _ in ms]

        def select(s, st):
            cfg = ms[s][0]
            policy = GreedyPolicy(learner.online.network(s), blind=cs[s].blind)
            record = validation_record(cfg, policy, val_seeds[s], theta_provider)
            bests[s].offer(st.episodes, record, selection_key(cfg, record), lambda: learner.online.seed_state(s))

        total = sum(c.episodes for c in cs)
        label = f"train-agent {names}" if len(ms) == 1 else f"train-agent {len(ms)} runs together ({names})"
        with progress.task(label, total=total) as advance:
            if states is not None:
                advance(sum(st.episodes for st in states))
            states = train(
                learner,
                envs,
                episodes=cs[0].episodes,
                states=states,
                on_episode=lambda s, row: advance(1),
                checkpoint=save,
                checkpoint_every=ag["checkpoint_every"],
                select=select if ag["select_every"] else None,
                select_every=ag["select_every"],
                select_after=ag["select_after"],
            )
        t_final = time.perf_counter()
        for s, ((cfg, _, _), c) in enumerate(zip(ms, cs)):  # the final round of selection, if any
            ids = final_seeds(cfg)
            bests[s].decide(
                lambda w, cfg=cfg, c=c, ids=ids: validation_record(cfg, policy_of(c, w), ids, theta_provider),
                lambda record, cfg=cfg: selection_key(cfg, record),
            )
        learner.seconds["select"] += time.perf_counter() - t_final
        wall = time.perf_counter() - t_start
        profile = {k: round(v, 2) for k, v in learner.seconds.items()}
        profile.update(other=round(wall - sum(learner.seconds.values()), 2), wall=round(wall, 2), runs=len(ms))
        return [
            dict(_write_run(tmp, cfg, algo, seed, c, st, best), _profile=profile)
            for (cfg, algo, seed), c, st, best, tmp in zip(ms, cs, states, bests, tmps)
        ]

    return store.publish_many(STAGE, entries, build, force=force and not resume, progress=progress)


def policy_of(c: DQNConfig, weights: dict) -> GreedyPolicy:
    """The greedy policy of one seed's snapshot ``weights``."""
    from .networks import QNetwork

    net = QNetwork(c.n_obs, 6, c.shared_layers, c.stream_layers, c.dueling)
    net.load_state_dict(weights)
    return GreedyPolicy(net.eval(), blind=c.blind)


def _write_run(tmp: Path, cfg: Settings, algo: str, seed: int, c: DQNConfig, state: SeedState, best: Selection) -> dict:
    """One run's artefact files and summary."""
    log = pd.DataFrame(state.log)
    w = cfg.agent.smoothing
    log["return_mean10"] = log["return"].rolling(w, min_periods=1).mean().round(4)
    log["return_min10"] = log["return"].rolling(w, min_periods=1).min().round(4)
    log.drop(columns=["steps_per_s"]).to_csv(tmp / "log.csv", index=False)  # wall-clock rates are not data
    # the exported policy: the snapshot that did best on the validation scenarios (the last one
    # when selection is off or never ran)
    weights = best.weights or state.final_weights
    assert weights is not None  # a finished run has its final weights
    torch.save({k: v.cpu() for k, v in weights.items()}, tmp / "policy.pt")
    if best.trace:
        pd.DataFrame(best.trace).to_csv(tmp / "selection.csv", index=False)
    if best.final:  # the final round: the screening's best snapshots on fresh validation scenarios
        pd.DataFrame(best.final).to_csv(tmp / "selection_final.csv", index=False)
    (tmp / "policy.json").write_text(
        json.dumps(
            {
                "algo": algo,
                "double": c.double,
                "dueling": c.dueling,
                "blind": c.blind,
                "shared_layers": c.shared_layers,
                "stream_layers": c.stream_layers,
                "n_obs": c.n_obs,
                "observation": observation_of(cfg),
                "n_actions": 6,
                "seed": seed,
                "episodes": c.episodes,
                "selected_episode": best.episode or int(len(log)),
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
        "steps": int(state.steps),
        "final_return_mean10": float(log["return_mean10"].iloc[-1]),
        "final_return_min10": float(log["return_min10"].iloc[-1]),
        "collisions_last100": int(last.collision.sum()),
        "kept_up_last100": int(last.kept_up.sum()),
        "selected_episode": best.episode or int(len(log)),
        "selected_val_success": best.record["val_success"] if best.record else None,
    }
