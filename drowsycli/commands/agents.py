"""`drowsy train-agent` and `drowsy simulate`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from pipelines.inputs import seed_list, tensorboard_dir, writable_dir
from pipelines.stages import results_of

from ..app import FLAG, State, app, guarded
from ..ui import out


@app.command("train-agent")
@guarded
def train_agent(
    ctx: typer.Context,
    algo: str = typer.Option("dd-dqn", "--algo", help="dqn | double | dueling | dd-dqn | dd-dqn-blind | all."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes per run (default: agent.episodes)."),
    drowsiness: Optional[str] = typer.Option(None, "--drowsiness", help="detector | scripted."),
    seeds: Optional[str] = typer.Option(
        None, "--seeds", help="Comma-separated seeds (default: agent.seeds / agent.algo_seeds)."
    ),
    resume: bool = typer.Option(
        False, "--resume", metavar=FLAG, help="Continue an interrupted run from its checkpoint."
    ),
    force: bool = typer.Option(False, metavar=FLAG, help="Retrain (or resume despite a changed config)."),
    tensorboard: Optional[Path] = typer.Option(
        None, "--tensorboard", help="Also write the training curves as TensorBoard runs under DIR (tensorboard extra)."
    ),
) -> None:
    """Train DQN, Double-DQN, Dueling-DQN and/or DD-DQN on the simulator."""
    st: State = ctx.obj
    tb_dir = tensorboard_dir(tensorboard, st.config().paths.tensorboard_dir)
    over: dict = {"agent": {}}
    if episodes is not None:
        over["agent"]["episodes"] = episodes
    if drowsiness is not None:
        over["agent"]["drowsiness"] = drowsiness
    cfg = st.config(over)
    algos = cfg.agent.algos if algo == "all" else [algo]
    if seeds is not None:
        parsed = seed_list(seeds)
        cfg = st.config(
            # agent.algo_seeds names only the algorithms whose seeds differ from agent.seeds:
            # override those entries, and agent.seeds for every other algorithm
            dict(
                over,
                agent=dict(
                    over["agent"],
                    seeds=parsed,
                    algo_seeds={a: parsed for a in algos if a in cfg.agent.algo_seeds},
                ),
            )
        )
    from pipelines.agent_runs import heldout_runs
    from pipelines.agents.settings import validate
    from pipelines.pipeline import export_results

    validate(cfg, algos)  # before torch and the upstream stages
    # with every algorithm, also the held-out-family agents evaluate's robustness study needs
    # (batched with the runs of their shape instead of trained alone later)
    request = {"algos": tuple(algos), "extra": heldout_runs(cfg, algos) if algo == "all" else {}, "resume": resume}
    resolve = st.resolver()
    target = "agent-comparison" if len(algos) > 1 else "agent"
    st.announce("train-agent", {"agent", "agent-comparison"}, lambda: resolve(target, cfg, **request), cfg)
    runs = resolve("agent", cfg, force=force, **request)
    comp = resolve("agent-comparison", cfg, **request) if len(algos) > 1 else None
    out.print(
        "training episodes, by summary.json's names: final_return_mean10 / _min10 (the last 10 episodes' "
        "returns), collisions_last100"
    )
    for tag, art in runs.items():
        s = art.summary
        a, sd = (s["algo"], s["seed"]) if isinstance(tag, str) else tag
        which = f" {tag.split(':', 1)[1]} held out" if isinstance(tag, str) else ""
        out.print(
            f"{a} (seed {sd}{which}): episodes {s['episodes']}, final_return_mean10 {s['final_return_mean10']:.1f}, "
            f"final_return_min10 {s['final_return_min10']:.1f}, collisions_last100 {s['collisions_last100']}"
        )
        if tb_dir is not None:
            from pipelines.tensorboard import write_agent_run

            write_agent_run(tb_dir, f"agent-{a}-seed{sd}-{art.key[:8]}", art.path)
    if tb_dir is not None:
        out.print(f"tensorboard: {len(runs)} run(s) -> {tb_dir} (tensorboard --logdir {tb_dir})")
    if comp is not None:
        results = export_results(cfg, [comp], results_of("agent-comparison"))
        out.print(
            f"order by mean return (last 50 episodes): {', '.join(comp.summary['order_by_mean_return_last50'])}; "
            f"figure: {results / 'training_comparison.png'}"
        )


@app.command()
@guarded
def simulate(
    ctx: typer.Context,
    policy: str = typer.Option(
        "idm",
        "--policy",
        help="idm | idm-aware | idm-cautious | idm-reactive (needs sim.observation.reaction_cue_s) | rule | "
        "constant | random | a policy artefact directory.",
    ),
    scenarios: int = typer.Option(4, "--scenarios", help="How many scenarios."),
    drowsy: str = typer.Option("on", "--drowsy", help="on | off | detector."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Where the PNGs go (default: results/simulate)."),
) -> None:
    """Roll out a policy in the simulator: one PNG per scenario and a summary."""
    from pipelines.errors import ConfigError
    from pipelines.simulate import simulate as run

    st: State = ctx.obj
    cfg = st.config()
    if not 1 <= scenarios <= 10000:
        raise ConfigError(
            f"--scenarios {scenarios}: expected at least 1 and at most 10000 (one figure is written per scenario)"
        )
    target = out_dir or Path(cfg.paths.results_dir) / "simulate"
    writable_dir(target, "--out")
    summary = run(cfg, st.store(), policy, scenarios, drowsy, target, progress=st.progress)
    out.print(
        f"simulate {policy} ({drowsy}): {summary['collisions']} collision(s) in {scenarios} scenarios, "
        f"{summary['time_below_dmin_s']:.1f} s below d_min; radar error d_rel bias {summary['radar_bias_m']:+.3f} m "
        f"RMS {summary['radar_rms_m']:.3f} m, v_rel RMS {summary['radar_rms_mps']:.3f} m/s -> {target}"
    )
