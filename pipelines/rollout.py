"""Episodes of a policy on the batched simulator, and the per-episode metrics.

Training (policy selection), evaluation and the benchmark scripts all roll out through
``run_episodes``, on scenario ids from ``pipelines/seeds.py``; ``run_groups`` plays several
``run_episodes`` calls in one simulator (the evaluation's many policies, seeds and conditions),
with the same rows as each call alone.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .seeds import scenario_ids
from .settings import Settings
from .sim.controllers import bind
from .sim.core import COAST, THETA, start_groups
from .sim.scenarios import draw_scenario


def evaluation_seeds(cfg: Settings, n: int) -> list[int]:
    """The scenarios ``drowsy evaluate`` reports on (used by nothing else)."""
    return scenario_ids("evaluation", cfg.seed, n)


def validation_seeds(cfg: Settings, n: int) -> list[int]:
    """Scenarios for choosing among training snapshots and for tuning: never trained on, never
    evaluated on."""
    return scenario_ids("validation", cfg.seed, n)


def phases(gap, ego_v, lead_v, d_min, d_max, tol: float) -> np.ndarray:
    """The paper's three phases from the relative speed ``v_rel = v_ego - v_lead`` and gap:
    acceleration while ``v_rel < 0`` (the ego is slower), braking while ``d < d_min`` and
    ``v_rel > 0``, following while ``|v_rel| <= tol`` inside ``[d_min, d_max]``; "other" else."""
    v_rel = ego_v - lead_v
    return np.where(
        v_rel < -tol,
        "acceleration",
        np.where(
            (gap < d_min) & (v_rel > tol),
            "braking",
            np.where((np.abs(v_rel) <= tol) & (gap >= d_min) & (gap <= d_max), "following", "other"),
        ),
    )


@dataclass(frozen=True)
class Group:
    """What one ``run_episodes`` call plays: a policy on scenarios ``seeds`` under ``condition``
    (drawn from ``kinds``), keeping the first ``keep_traces`` episodes' traces."""

    policy: Callable[[np.ndarray], np.ndarray]
    seeds: list[int]
    condition: str
    kinds: list[str] | None = None
    keep_traces: int = 0


def run_episodes(
    cfg: Settings, policy, seeds: list[int], condition: str, provider, kinds=None, keep_traces: int = 0
) -> tuple[list[dict], dict]:
    """Simulate ``seeds`` (batched) under ``condition``; per-episode metrics and a few traces."""
    return run_groups(cfg, [Group(policy, seeds, condition, kinds, keep_traces)], provider)[0]


class _Actor:
    """Every group's actions from one observation matrix. Greedy Q-network policies of one network
    shape (and group size) act through one ``StackedQNetwork`` forward, which computes each
    network's slice exactly as the network alone (tests/test_seed_batch.py); any other policy is
    called on its group's rows, bound to its group's scenarios."""

    def __init__(self, groups: list[Group], slots: list[slice], sim):
        from .agents.networks import QNetwork
        from .agents.policy import GreedyPolicy

        self.slots = slots
        self.singles: list[tuple[int, Callable[[np.ndarray], np.ndarray]]] = []
        stacks: dict[tuple, list[int]] = {}
        for i, g in enumerate(groups):
            p = g.policy
            if isinstance(p, GreedyPolicy) and isinstance(p.net, QNetwork):
                stacks.setdefault((repr(p.net.shape), len(g.seeds)), []).append(i)
            else:  # a copy: one controller may play several groups, each bound to its own scenarios
                view = SimpleNamespace(speed_limit=sim.speed_limit[slots[i]], mu_g=sim.mu_g[slots[i]])
                self.singles.append((i, bind(copy.copy(p), view) if hasattr(p, "bind") else p))
        self.stacks = []
        for members in stacks.values():
            if len(members) == 1:  # alone: the policy's own forward
                self.singles.append((members[0], groups[members[0]].policy))
                continue
            from .agents.networks import StackedQNetwork

            net = StackedQNetwork([groups[i].policy.net for i in members]).eval()  # type: ignore[attr-defined]
            rows = np.concatenate([np.arange(sim.B)[slots[i]] for i in members])
            blind = [j for j, i in enumerate(members) if groups[i].policy.blind]  # type: ignore[attr-defined]
            self.stacks.append((members, net, rows, blind))

    def __call__(self, obs: np.ndarray, live: np.ndarray) -> np.ndarray:
        import torch

        act = np.full(obs.shape[0], COAST, dtype=np.int64)  # a finished group's slots coast
        for i, policy in self.singles:
            if live[i]:
                act[self.slots[i]] = policy(obs[self.slots[i]])
        for members, net, rows, blind in self.stacks:
            x = obs[rows].reshape(len(members), -1, obs.shape[1])
            x[blind, :, THETA] = 0.0  # the θ ablation (GreedyPolicy's blind)
            with torch.no_grad():
                q = net(torch.from_numpy(x))
            for j, i in enumerate(members):
                act[self.slots[i]] = q[j].argmax(1).numpy()
        return act


def run_groups(cfg: Settings, groups: list[Group], provider) -> list[tuple[list[dict], dict]]:
    """``run_episodes`` of every group, played together in one simulator: each group's rows and
    traces are the ones it gets alone (tested), at about the cost of one call."""
    s = cfg.sim
    step_s = s.dt * s.decision_every
    sim, slots = start_groups(cfg, [(g.seeds, g.condition, g.kinds) for g in groups], provider)
    actor = _Actor(groups, slots, sim)
    n = sim.n_decisions
    B = sim.B
    alive = np.ones(B, bool)
    live = np.ones(len(groups), bool)  # a group plays until all its episodes have ended, as alone
    keys = ["ego_speed", "lead_speed", "gap", "throttle", "brake", "d_min", "d_max", "theta_detected", "theta_true"]
    tr = {k: np.full((n, B), np.nan) for k in keys}
    ret, collided = np.zeros(B), np.zeros(B, bool)
    ego_d, lead_d = np.zeros(B), np.zeros(B)
    delayed = np.zeros(B)
    impact = np.zeros(B)  # closing speed (m/s) at the collision, 0 without one
    obs = sim.observe()
    for t in range(n):
        act = actor(obs, live)
        obs, r, term, trunc, info = sim.step(act)
        for k in keys:
            tr[k][t] = np.where(alive, info[k], np.nan)
        delayed += alive & (info["executed_action"] != info["chosen_action"])
        ret += np.where(alive, r, 0.0)
        ego_d = np.where(alive, info["ego_distance"], ego_d)
        lead_d = np.where(alive, info["lead_distance"], lead_d)
        impact = np.where(alive & term, np.maximum(info["ego_speed"] - info["lead_speed"], 0.0), impact)
        collided |= alive & term
        alive &= ~(term | trunc)
        live = np.array([alive[sl].any() for sl in slots])
        if not live.any():
            break
    tol = cfg.evaluate.phase_speed_tolerance_mps
    out = []
    for g, sl in zip(groups, slots):
        rows = []
        for i, sd in zip(range(sl.start, sl.stop), g.seeds):
            gap, v, lv = tr["gap"][:, i], tr["ego_speed"][:, i], tr["lead_speed"][:, i]
            ok = ~np.isnan(gap)
            closing = (v - lv)[ok]
            ttc = np.where(closing > 0.1, gap[ok] / np.maximum(closing, 1e-9), np.inf)
            acc = np.diff(v[ok]) / step_s
            jerk = np.diff(acc) / step_s if acc.size > 1 else np.zeros(1)
            brake = tr["brake"][ok, i]
            ph = phases(gap[ok], v[ok], lv[ok], tr["d_min"][ok, i], tr["d_max"][ok, i], tol)
            sc = draw_scenario(sd, cfg, g.kinds)
            kept = bool(ego_d[i] >= s.keep_up_fraction * lead_d[i])
            rows.append(
                {
                    "scenario_id": sd,
                    "kind": sc.kind,
                    "condition": g.condition,
                    "collision": bool(collided[i]),
                    "impact_speed_mps": round(float(impact[i]), 3),
                    "success_paper": not collided[i],
                    "kept_up": kept,
                    "success_ours": (not collided[i]) and kept,
                    "return": round(float(ret[i]), 4),
                    "time_below_dmin_s": round(float(np.sum(gap[ok] < tr["d_min"][ok, i]) * step_s), 3),
                    "mean_following_distance_m": round(float(np.mean(gap[ok])), 4),
                    "mean_brake": round(float(np.mean(brake)), 4),
                    "mean_throttle": round(float(np.mean(tr["throttle"][ok, i])), 4),
                    "acceleration_s": round(float(np.sum(ph == "acceleration") * step_s), 3),
                    "braking_s": round(float(np.sum(ph == "braking") * step_s), 3),
                    "following_s": round(float(np.sum(ph == "following") * step_s), 3),
                    "min_ttc_s": round(float(min(ttc.min(), 99.0)), 4),
                    "rms_jerk": round(float(np.sqrt(np.mean(jerk**2))), 4),
                    "brake_changes": round(float(np.abs(np.diff(brake)).sum()), 4),
                    "drowsy_detected_fraction": round(float(np.nanmean(tr["theta_detected"][ok, i])), 4),
                    "drowsy_true_fraction": round(float(np.nanmean(tr["theta_true"][ok, i])), 4),
                    "delayed_steps": int(delayed[i]),
                    "ego_distance_m": round(float(ego_d[i]), 3),
                    "lead_distance_m": round(float(lead_d[i]), 3),
                }
            )
        keep = g.keep_traces
        traces = {k: v[:, sl][:, :keep] for k, v in tr.items()} if keep else {}
        out.append((rows, traces))
    return out
