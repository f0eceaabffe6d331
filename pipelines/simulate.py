"""``drowsy simulate``: rollouts of one policy, a PNG per scenario, a summary."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .cache import ArtifactStore
from .errors import DrowsyError
from .progress import Progress, ensure
from .seeds import scenario_ids
from .settings import Settings
from .sim.controllers import BASELINES, bind, make_baseline
from .sim.core import start_batch
from .sim.scenarios import draw_scenario


def make_policy(name: str, cfg: Settings, store: ArtifactStore | None = None):
    if name in (*BASELINES, "constant", "random"):
        return make_baseline(name, cfg)
    if Path(name).is_dir():
        from .agents.policy import greedy_from

        if store is not None:  # a policy read by path is verified against its manifest's checksums
            store.load_path(Path(name), "agent")
        return greedy_from(Path(name), cfg)
    raise DrowsyError(
        f"--policy {name!r}: expected {', '.join(BASELINES)}, constant, random or a policy artefact directory"
    )


def simulate(
    cfg: Settings, store: ArtifactStore, policy: str, n: int, drowsy: str, out: Path, progress: Progress | None = None
) -> dict:
    # every argument checked before any work (the detector's timelines may take minutes)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise DrowsyError(f"--scenarios {n!r}: expected a positive number of scenarios")
    if drowsy not in ("on", "off", "detector"):
        raise DrowsyError(f"--drowsy {drowsy!r}: expected on, off or detector")
    pol = make_policy(policy, cfg, store)
    from .plotting import pyplot

    plt = pyplot()
    progress = ensure(progress)
    provider = None
    if drowsy == "detector":
        from .pipeline import resolve
        from .timelines import theta_provider

        provider = theta_provider(cfg, resolve("timelines", cfg, store, progress=progress), "train")
    s = cfg.sim
    step_s = s.dt * s.decision_every
    seeds = scenario_ids("simulate", cfg.seed, n)
    condition = "alert" if drowsy == "off" else "drowsy"
    sim = start_batch(cfg, seeds, condition, provider, sim_seed=cfg.seed)
    bind(pol, sim)
    obs, alive = sim.observe(), np.ones(n, bool)
    keys = ["ego_speed", "lead_speed", "gap", "d_min", "d_max", "throttle", "brake", "theta_detected", "d_rel", "v_rel"]
    steps: dict[str, list] = {k: [] for k in keys}
    collisions = np.zeros(n, bool)
    for _ in range(sim.n_decisions):
        obs, r, term, trunc, info = sim.step(pol(obs))
        for k in keys:
            steps[k].append(np.where(alive, info[k], np.nan))
        collisions |= alive & term
        alive &= ~(term | trunc)
        if not alive.any():
            break
    tr = {k: np.array(v) for k, v in steps.items()}
    out.mkdir(parents=True, exist_ok=True)
    t = np.arange(tr["gap"].shape[0]) * step_s
    for i, sd in enumerate(seeds):
        sc = draw_scenario(sd, cfg)
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        axes[0].plot(t, tr["ego_speed"][:, i], label="ego")
        axes[0].plot(t, tr["lead_speed"][:, i], label="lead")
        axes[0].set_ylabel("speed (m/s)")
        axes[1].plot(t, tr["gap"][:, i], label="gap (true)")
        axes[1].plot(t, tr["d_rel"][:, i], ".", ms=1.5, label="d_rel (radar)")
        axes[1].fill_between(t, tr["d_min"][:, i], tr["d_max"][:, i], alpha=0.2, color="green", label="[d_min, d_max]")
        axes[1].set_ylabel("distance (m)")
        axes[2].plot(t, tr["throttle"][:, i], label="throttle")
        axes[2].plot(t, tr["brake"][:, i], label="brake")
        axes[2].set(ylabel="command (0-1)", xlabel="time (s)")
        for ax in axes:
            ax.fill_between(
                t,
                0,
                1,
                where=np.nan_to_num(tr["theta_detected"][:, i]) > 0.5,
                transform=ax.get_xaxis_transform(),
                color="orange",
                alpha=0.15,
            )
            ax.legend(fontsize=8, loc="upper right")
        axes[0].set_title(
            f"{policy}, scenario {sd} ({sc.kind}), drowsy {drowsy}" + (" — COLLISION" if collisions[i] else "")
        )
        fig.tight_layout()
        fig.savefig(out / f"scenario_{sd}.png", dpi=100, metadata={"Software": None})
        plt.close(fig)
    seen = ~np.isnan(tr["gap"]) & (tr["gap"] < s.radar.range_m) & (tr["d_rel"] < s.radar.range_m)
    err = (tr["d_rel"] - tr["gap"])[seen]
    verr = (tr["v_rel"] - (tr["lead_speed"] - tr["ego_speed"]))[seen]
    below = np.nansum(tr["gap"] < tr["d_min"]) * step_s
    return {
        "collisions": int(collisions.sum()),
        "time_below_dmin_s": float(below),
        "radar_bias_m": float(err.mean()) if err.size else 0.0,
        "radar_rms_m": float(np.sqrt(np.mean(err**2))) if err.size else 0.0,
        "radar_rms_mps": float(np.sqrt(np.mean(verr**2))) if verr.size else 0.0,
    }
