"""``drowsy evaluate``: paired drowsy / alert evaluation of braking policies on fresh scenarios.

Scenarios are drawn once from the seed (seeds far from those seen in training). Each
runs twice per policy: drowsy (θ from the detector's timeline over a DEW segment, or
scripted "on") and alert (an NSRW segment, or scripted "off"), so the two conditions
are matched pairs. Success has two definitions: the paper's (no collision within
the episode) and ours, which also needs the ego to keep up (distance travelled at
least ``sim.keep_up_fraction`` of the lead's), so a policy that never leaves the
start line cannot score.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .cache import Artifact, ArtifactStore
from .errors import DrowsyError
from .progress import Progress, ensure
from .sim.controllers import IDMController, SlowDownWhenDrowsy
from .sim.core import start_batch
from .sim.scenarios import draw_scenario

STAGE = "evaluate"
EVAL_SEED_OFFSET = 10_000_000
VALIDATION_SEED_OFFSET = 20_000_000
BASELINES = ["idm", "idm-aware", "rule"]
PAPER = {"success_paper": 0.999, "mean_following_distance_m": (22.89, 22.90), "mean_brake": (0.28, 0.25),
         "return_mean": 1220, "return_median": 1217, "time_below_dmin_total_s": 0.9}


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half


def scenario_seeds(cfg: dict, n: int) -> list[int]:
    return [EVAL_SEED_OFFSET + cfg["seed"] * 100_000 + i for i in range(n)]


def validation_seeds(cfg: dict, n: int) -> list[int]:
    """Scenarios for choosing among training snapshots: never trained on, never evaluated on."""
    return [VALIDATION_SEED_OFFSET + cfg["seed"] * 100_000 + i for i in range(n)]


def run_episodes(cfg: dict, policy, seeds: list[int], condition: str, provider, kinds=None,
                 keep_traces: int = 0) -> tuple[list[dict], dict]:
    """Simulate ``seeds`` (batched) under ``condition``; per-episode metrics and a few traces."""
    s = cfg["sim"]
    step_s = s["dt"] * s["decision_every"]
    sim = start_batch(cfg, seeds, condition, provider, kinds)
    n = sim.n_decisions
    B = len(seeds)
    alive = np.ones(B, bool)
    keys = ["ego_speed", "lead_speed", "gap", "throttle", "brake", "d_min", "theta_detected", "theta_true"]
    tr = {k: np.full((n, B), np.nan) for k in keys}
    ret, collided, phase = np.zeros(B), np.zeros(B, bool), np.zeros((n, B), dtype="<U12")
    ego_d, lead_d = np.zeros(B), np.zeros(B)
    obs = sim.observe()
    for t in range(n):
        act = policy(obs)
        obs, r, term, trunc, info = sim.step(act)
        for k in keys:
            tr[k][t] = np.where(alive, info[k], np.nan)
        phase[t] = np.where(alive, info["phase"], "")
        ret += np.where(alive, r, 0.0)
        ego_d = np.where(alive, info["ego_distance"], ego_d)
        lead_d = np.where(alive, info["lead_distance"], lead_d)
        collided |= alive & term
        alive &= ~(term | trunc)
        if not alive.any():
            break
    rows = []
    for i, sd in enumerate(seeds):
        gap, v, lv = tr["gap"][:, i], tr["ego_speed"][:, i], tr["lead_speed"][:, i]
        ok = ~np.isnan(gap)
        closing = (v - lv)[ok]
        ttc = np.where(closing > 0.1, gap[ok] / np.maximum(closing, 1e-9), np.inf)
        acc = np.diff(v[ok]) / step_s
        jerk = np.diff(acc) / step_s if acc.size > 1 else np.zeros(1)
        brake = tr["brake"][ok, i]
        ph = phase[ok, i]
        sc = draw_scenario(sd, cfg, kinds)
        kept = bool(ego_d[i] >= s["keep_up_fraction"] * lead_d[i])
        rows.append({"scenario_id": sd, "kind": sc.kind, "condition": condition, "collision": bool(collided[i]),
                     "success_paper": not collided[i], "kept_up": kept, "success_ours": (not collided[i]) and kept,
                     "return": round(float(ret[i]), 4),
                     "time_below_dmin_s": round(float(np.sum(gap[ok] < tr["d_min"][ok, i]) * step_s), 3),
                     "mean_following_distance_m": round(float(np.mean(gap[ok])), 4),
                     "mean_brake": round(float(np.mean(brake)), 4),
                     "mean_throttle": round(float(np.mean(tr["throttle"][ok, i])), 4),
                     "acceleration_s": round(float(np.sum(ph == "acceleration") * step_s), 3),
                     "braking_s": round(float(np.sum(ph == "braking") * step_s), 3),
                     "following_s": round(float(np.sum(ph == "following") * step_s), 3),
                     "min_ttc_s": round(float(min(ttc.min(), 99.0)), 4),
                     "rms_jerk": round(float(np.sqrt(np.mean(jerk ** 2))), 4),
                     "brake_changes": round(float(np.abs(np.diff(brake)).sum()), 4),
                     "drowsy_detected_fraction": round(float(np.nanmean(tr["theta_detected"][ok, i])), 4),
                     "ego_distance_m": round(float(ego_d[i]), 3), "lead_distance_m": round(float(lead_d[i]), 3)})
    traces = {k: v[:, :keep_traces] for k, v in tr.items()} if keep_traces else {}
    return rows, traces


def resolve_policies(cfg: dict, store: ArtifactStore, names: list[str], agent_runs: dict) -> dict:
    from .agents.stage import GreedyPolicy, load_policy

    out = {}
    for name in names:
        if name == "idm":
            out[name] = IDMController(cfg)
        elif name == "idm-aware":
            out[name] = IDMController(cfg, aware=True)
        elif name == "rule":
            out[name] = SlowDownWhenDrowsy(cfg)
        elif name in agent_runs:
            out[name] = GreedyPolicy(load_policy(agent_runs[name])[0])
        elif Path(name).is_dir():
            out[name] = GreedyPolicy(load_policy(Path(name))[0])
        else:
            raise DrowsyError(f"unknown policy '{name}' (expected dqn, double, dueling, dd-dqn, idm, idm-aware, "
                              "rule or a policy artefact directory)")
    return out


def summarise(df: pd.DataFrame) -> pd.DataFrame:
    from scipy.stats import wilcoxon

    rows = []
    for (pol, cond), g in df.groupby(["policy", "condition"], sort=False):
        n = len(g)
        row = {"policy": pol, "condition": cond, "episodes": n}
        for col in ("success_paper", "success_ours"):
            k = int(g[col].sum())
            lo, hi = wilson(k, n)
            row[col] = k / n
            row[f"{col}_ci"] = f"[{lo:.3f}, {hi:.3f}]"
        row.update({"collisions": int(g.collision.sum()), "time_below_dmin_total_s": round(g.time_below_dmin_s.sum(), 2),
                    "time_below_dmin_mean_s": round(g.time_below_dmin_s.mean(), 3),
                    "mean_following_distance_m": round(g.mean_following_distance_m.mean(), 2),
                    "mean_brake": round(g.mean_brake.mean(), 3), "mean_throttle": round(g.mean_throttle.mean(), 3),
                    "return_mean": round(g["return"].mean(), 1), "return_median": round(g["return"].median(), 1),
                    "acceleration_s": round(g.acceleration_s.mean(), 2), "braking_s": round(g.braking_s.mean(), 2),
                    "following_s": round(g.following_s.mean(), 2), "min_ttc_median_s": round(g.min_ttc_s.median(), 2),
                    "min_ttc_p5_s": round(g.min_ttc_s.quantile(0.05), 2), "rms_jerk": round(g.rms_jerk.mean(), 3),
                    "brake_changes": round(g.brake_changes.mean(), 3)})
        rows.append(row)
    table = pd.DataFrame(rows)
    paired = []
    for pol, g in df.groupby("policy", sort=False):
        d = g[g.condition == "drowsy"].set_index("scenario_id")
        a = g[g.condition == "alert"].set_index("scenario_id").loc[d.index]
        for col in ("return", "time_below_dmin_s", "mean_following_distance_m", "mean_brake", "acceleration_s"):
            diff = d[col] - a[col]
            try:
                p = float(wilcoxon(d[col], a[col]).pvalue) if np.any(diff != 0) else 1.0
            except ValueError:
                p = float("nan")
            paired.append({"policy": pol, "metric": col, "drowsy_minus_alert_mean": round(float(diff.mean()), 4),
                           "wilcoxon_p": p})
    return table, pd.DataFrame(paired)


def markdown(table: pd.DataFrame, paired: pd.DataFrame, mix: dict, n: int, source: str) -> str:
    cols = ["policy", "condition", "success_paper", "success_paper_ci", "success_ours", "success_ours_ci",
            "collisions", "time_below_dmin_total_s", "mean_following_distance_m", "mean_brake", "return_mean",
            "return_median", "acceleration_s", "min_ttc_p5_s"]
    out = [f"# Evaluation: {n} scenarios x 2 conditions per policy", "",
           f"Drowsiness: {source}. Scenario mix: " + ", ".join(f"{k} {v:.1%}" for k, v in mix.items()), "",
           "success_paper = no collision within 30 s; success_ours = no collision *and* kept up with the lead "
           "(95 % Wilson intervals).", "", "| " + " | ".join(cols) + " | paper (DD-DQN) |",
           "|" + "---|" * (len(cols) + 1)]
    for _, r in table.iterrows():
        paper = ""
        if r.policy == "dd-dqn":
            i = 0 if r.condition == "drowsy" else 1
            paper = (f"success 99.9 %, following {PAPER['mean_following_distance_m'][i]} m, brake "
                     f"{PAPER['mean_brake'][i]}, return mean/median 1220/1217, 0.9 s below d_min in 30,000 s")
        cells = [f"{r[c]:.3f}" if isinstance(r[c], float) else str(r[c]) for c in cols]
        out.append("| " + " | ".join(cells) + f" | {paper} |")
    out += ["", "## Paired drowsy - alert differences (Wilcoxon signed-rank)", "",
            "| policy | metric | mean difference | p |", "|---|---|---:|---:|"]
    for _, r in paired.iterrows():
        out.append(f"| {r.policy} | {r.metric} | {r.drowsy_minus_alert_mean:+.4f} | {r.wilcoxon_p:.3g} |")
    return "\n".join(out) + "\n"


def plot_dynamics(traces: dict, path: Path, step_s: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for cond, color in (("alert", "tab:blue"), ("drowsy", "tab:orange")):
        tr = traces.get(cond)
        if not tr:
            continue
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        v = tr["ego_speed"]
        axes[0].plot(t, np.nanmean(v, 1), color=color, label=f"ego speed ({cond})")
        axes[0].fill_between(t, np.nanmean(v, 1) - np.nanstd(v, 1), np.nanmean(v, 1) + np.nanstd(v, 1), color=color,
                             alpha=0.2)
        g = tr["gap"]
        axes[1].plot(t, np.nanmean(g, 1), color=color, label=f"relative distance ({cond})")
        axes[1].fill_between(t, np.nanmin(g, 1), np.nanmax(g, 1), color=color, alpha=0.15)
        for key, ls in (("throttle", "-"), ("brake", "--")):
            m, sd = np.nanmean(tr[key], 1), np.nanstd(tr[key], 1)
            axes[2].plot(t, m, ls, color=color, label=f"{key} ({cond})")
            axes[2].fill_between(t, m - sd, m + sd, color=color, alpha=0.1)
    axes[0].set_ylabel("speed (m/s)")
    axes[1].set_ylabel("gap (m)")
    axes[2].set(ylabel="command (0-1)", xlabel="time (s)")
    axes[0].set_title(title)
    for a in axes:
        a.legend(fontsize=8, ncols=2)
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def plot_pair(alert: dict, drowsy: dict, path: Path, step_s: float, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for ax, tr, name in ((axes[0], alert, "(a) alert"), (axes[1], drowsy, "(b) drowsy")):
        t = np.arange(tr["ego_speed"].shape[0]) * step_s
        ax.plot(t, tr["ego_speed"], label="ego speed (m/s)")
        ax.plot(t, tr["lead_speed"], label="lead speed (m/s)")
        ax2 = ax.twinx()
        ax2.plot(t, tr["throttle"], "g-", lw=0.8, label="throttle")
        ax2.plot(t, tr["brake"], "r-", lw=0.8, label="brake")
        ax2.set_ylim(-0.05, 1.05)
        ax2.set_ylabel("command (0-1)")
        th = np.nan_to_num(tr["theta_detected"]) > 0.5
        ax.fill_between(t, 0, 1, where=th, transform=ax.get_xaxis_transform(), color="orange", alpha=0.15,
                        label="drowsy (detected)")
        ax.set(ylabel="speed (m/s)", title=f"{name} — {title}")
        ax.legend(loc="upper left", fontsize=8)
        ax2.legend(loc="upper right", fontsize=8)
    axes[1].set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110, metadata={"Software": None})
    plt.close(fig)


def evaluate(cfg: dict, store: ArtifactStore, policies: list[str], agent_runs: dict, n_scenarios: int,
             provider=None, provider_key: str = "scripted", *, force: bool = False,
             progress: Progress | None = None) -> Artifact:
    progress = ensure(progress)
    seeds = scenario_seeds(cfg, n_scenarios)
    kinds = pd.Series([draw_scenario(s, cfg).kind for s in seeds]).value_counts(normalize=True).to_dict()
    hard = kinds.get("hard_decel", 0) + kinds.get("emergency_stop", 0)
    if hard < cfg["evaluate"]["hard_fraction_min"]:
        raise DrowsyError(f"scenario mix has {hard:.1%} hard decelerations + emergency stops, below "
                          f"evaluate.hard_fraction_min ({cfg['evaluate']['hard_fraction_min']:.0%}); "
                          "raise their sim.scenario.weights")
    resolved = resolve_policies(cfg, store, policies, agent_runs)
    params = {"policies": policies, "n": n_scenarios, "sim": cfg["sim"], "drowsiness": provider_key,
              "seed": cfg["seed"], "robustness": cfg["evaluate"]["robustness"]}
    inputs = {p: agent_runs[p].key for p in policies if p in agent_runs}
    step_s = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    batch = cfg["evaluate"]["batch"]

    def build(tmp: Path) -> dict:
        rows, dyn = [], {}
        with progress.task(f"evaluate: {len(policies)} policies x {n_scenarios} x 2", total=len(policies) * 2) as adv:
            for name, pol in resolved.items():
                for cond in ("drowsy", "alert"):
                    for a in range(0, len(seeds), batch):
                        part, traces = run_episodes(cfg, pol, seeds[a:a + batch], cond, provider,
                                                    keep_traces=batch if a == 0 else 0)
                        rows += [dict(r, policy=name) for r in part]
                        if a == 0 and name == policies[0]:
                            dyn[cond] = traces
                    adv(1)
        df = pd.DataFrame(rows)
        df.to_csv(tmp / "evaluation.csv", index=False)
        table, paired = summarise(df)
        table.to_csv(tmp / "evaluation_summary.csv", index=False)
        paired.to_csv(tmp / "evaluation_paired.csv", index=False)
        source = "detector timelines (DEW / NSRW segments)" if provider is not None else "scripted on / off"
        (tmp / "evaluation.md").write_text(markdown(table, paired, kinds, n_scenarios, source))
        first = df[df.policy == policies[0]]
        ok = (first[first.condition == "drowsy"].success_paper.to_numpy()[:batch] &
              first[first.condition == "alert"].success_paper.to_numpy()[:batch])
        successful = {c: {k: v[:, ok[: v.shape[1]]] for k, v in dyn[c].items()} for c in dyn}
        plot_dynamics(successful, tmp / "vehicle_dynamics.png", step_s,
                      f"{policies[0]}: successful episodes, mean ± std (gap: min-max)")
        drowsy_frac = first[first.condition == "drowsy"].drowsy_detected_fraction.to_numpy()[:batch]
        pick = int(np.argmax(drowsy_frac * ok[: drowsy_frac.size])) if ok.any() else 0
        plot_pair({k: v[:, pick] for k, v in dyn["alert"].items()}, {k: v[:, pick] for k, v in dyn["drowsy"].items()},
                  tmp / "drowsiness_impact.png", step_s, f"{policies[0]}, scenario {seeds[pick]}")
        summary = {"scenarios": n_scenarios, "mix": kinds, "hard_fraction": hard, "drowsiness": source,
                   "table": table.to_dict(orient="records")}
        if cfg["evaluate"]["robustness"]:
            summary["robustness"] = robustness(cfg, resolved, seeds, provider, tmp, progress)
        return summary

    return store.publish(STAGE, params, inputs, build, force=force, progress=progress)


def robustness(cfg: dict, policies: dict, seeds: list[int], provider, out: Path, progress) -> dict:
    """Delay sweep, impairment from truth vs detector, road friction, held-out lead profiles."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .config import merge

    e = cfg["evaluate"]
    studies = {"delay_s": [({"drowsiness": {"delay_s": d}}, d) for d in e["delays_s"]],
               "impairment_from": [({"drowsiness": {"impairment_from": m}}, m) for m in ("detected", "true")],
               "road": [({"road": {"mu": mu}}, name) for name, mu in e["frictions"].items()]}
    results = {}
    for study, settings in studies.items():
        rows = []
        for override, value in settings:
            c = merge(cfg, {"sim": override}, "robustness")
            for name, pol in policies.items():
                part, _ = run_episodes(c, pol, seeds[: e["batch"]], "drowsy", provider)
                d = pd.DataFrame(part)
                rows.append({"study": study, "value": value, "policy": name, "success_ours": d.success_ours.mean(),
                             "success_paper": d.success_paper.mean(), "time_below_dmin_s": d.time_below_dmin_s.mean()})
        results[study] = rows
    held = e["heldout_kinds"]
    rows = []
    for name, pol in policies.items():
        part, _ = run_episodes(cfg, pol, seeds[: e["batch"]], "drowsy", provider, kinds=held)
        d = pd.DataFrame(part)
        rows.append({"study": "heldout_kinds", "value": ",".join(held), "policy": name,
                     "success_ours": d.success_ours.mean(), "success_paper": d.success_paper.mean(),
                     "time_below_dmin_s": d.time_below_dmin_s.mean()})
    results["heldout_kinds"] = rows
    allrows = pd.DataFrame([r for rs in results.values() for r in rs])
    allrows.to_csv(out / "robustness.csv", index=False)
    for study in ("delay_s", "impairment_from", "road"):
        sub = allrows[allrows.study == study]
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
        for name, g in sub.groupby("policy", sort=False):
            axes[0].plot(g.value.astype(str), g.success_ours, marker="o", label=name)
            axes[1].plot(g.value.astype(str), g.time_below_dmin_s, marker="o", label=name)
        axes[0].set(xlabel=study, ylabel="success (ours)", title=f"success vs {study}")
        axes[1].set(xlabel=study, ylabel="time below d_min per episode (s)", title=f"time below d_min vs {study}")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(out / f"robustness_{study}.png", dpi=110, metadata={"Software": None})
        plt.close(fig)
    return {k: v for k, v in results.items()}
