"""Why the learned agent fails cut-ins: the measurements behind the README's "Making the agent
learn", on the *tuning* scenario stream only (θ = the driver's true state).

1. **What the agent does after a cut-in**: the executed brake pressure over the 1.5 s after the
   new vehicle appears, in failures vs successes, drowsy and alert.
2. **What its network believes there**: Q(brake 1.0) - Q(brake 0.2) over the post-cut-in
   states it visits (and, for dueling nets, the value V against the spread of the advantages).
3. **What the reward pays**: open-loop strategies after the cut-in ("brake b for k steps, then
   1.0") scored with the configured reward and γ, over the same scenarios, so the return
   ranking of braking at once against braking gently first is measured, not worked by hand.
4. **The no-delay control**: the same policies with ``sim.drowsiness.delay_s`` = 0.

    .venv/bin/python benchmarks/agent_causes.py artifacts/agent/<key> [...] [--scenarios 300] \\
        [--set sim.reward.required_decel=1.0 ...]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import torch  # noqa: E402
from overrides import parse_sets  # noqa: E402

from pipelines.agents.policy import load_policy  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.core import ACTIONS, start_batch  # noqa: E402
from pipelines.sim.scenarios import draw_scenario, lead_switch_step  # noqa: E402


def cut_steps(cfg: dict, ids: list[int]) -> np.ndarray:
    k = cfg["sim"]["decision_every"]
    return np.array([lead_switch_step(draw_scenario(i, cfg, ["cut_in"]), cfg) // k for i in ids])


def rollout(cfg: dict, act, ids: list[int], condition: str) -> dict:
    """Every decision's observation, executed action and reward, and each episode's end."""
    sim = start_batch(cfg, ids, condition, None, ["cut_in"])
    n, B = sim.n_decisions, len(ids)
    obs_t, exe, rew = np.zeros((n, B, sim.observe().shape[1]), np.float32), np.full((n, B), -1), np.zeros((n, B))
    alive, collided, obs = np.ones(B, bool), np.zeros(B, bool), sim.observe()
    for t in range(n):
        a = act(obs, t, sim)
        obs_t[t] = obs
        obs, r, term, trunc, info = sim.step(a)
        exe[t] = np.where(alive, info["executed_action"], -1)
        rew[t] = np.where(alive, r, 0.0)
        collided |= alive & term
        alive &= ~(term | trunc)
        if not alive.any():
            break
    return {"obs": obs_t, "executed": exe, "reward": rew, "collided": collided}


def discounted(rew: np.ndarray, start: np.ndarray, gamma: float) -> np.ndarray:
    """Each episode's return from its cut-in step on, discounted to the cut-in."""
    n = rew.shape[0]
    out = np.zeros(rew.shape[1])
    for b, s in enumerate(start):
        w = gamma ** np.arange(n - s)
        out[b] = float(np.sum(w * rew[s:, b]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="*", help="policy artefact directories")
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    args = ap.parse_args()
    overrides = parse_sets(args.set)
    cfg = load_config(None, overrides)
    ids = scenario_ids("tuning", cfg["seed"], args.scenarios)
    cut = cut_steps(cfg, ids)
    gamma = cfg["agent"]["gamma"]
    window = int(round(1.5 / (cfg["sim"]["dt"] * cfg["sim"]["decision_every"])))

    # 3. what the reward pays for open-loop strategies after the cut-in (IDM before it)
    from pipelines.sim.controllers import bind, make_baseline

    print(f"## reward of open-loop strategies after the cut-in (gamma {gamma}; {args.scenarios} cut-ins)")
    rows = []
    for cond in ("alert", "drowsy"):
        for level, name in ((0, "1.0"), (2, "0.4"), (3, "0.2")):
            for hold in (0, 10, 20, 30, 600):  # decisions
                if (level == 0) != (hold == 0):  # "brake 1.0 now" once; the gentler levels held first
                    continue
                expert = make_baseline("idm", cfg)

                def act(obs, t, sim, level=level, hold=hold, expert=expert):
                    a = bind(expert, sim)(obs)
                    return np.where(t >= cut, np.where(t < cut + hold, level, 0), a)

                r = rollout(cfg, act, ids, cond)
                rows.append(
                    {
                        "condition": cond,
                        "strategy": f"brake {name} for {hold * 0.05:.1f} s, then 1.0" if hold else "brake 1.0 now",
                        "survive": 1 - r["collided"].mean(),
                        "return_from_cut_in": discounted(r["reward"], cut, gamma).mean(),
                    }
                )
    print(pd.DataFrame(rows).round(3).to_string(index=False))

    for path in args.policies:
        net, meta = load_policy(path, cfg)
        blind = bool(meta.get("blind"))

        def greedy(obs, t, sim, net=net, blind=blind):
            x = np.array(obs, np.float32)
            if blind:
                x[:, 4] = 0.0
            with torch.no_grad():
                return net(torch.from_numpy(x)).argmax(1).numpy()

        print(f"\n## {Path(path).name} ({meta.get('algo')}, seed {meta.get('seed')})")
        out = []
        for delay in (cfg["sim"]["drowsiness"]["delay_s"], 0.0):
            c2 = load_config(None, {**overrides, "sim": {**overrides.get("sim", {}), "drowsiness": {"delay_s": delay}}})
            for cond in ("drowsy", "alert"):
                r = rollout(c2, greedy, ids, cond)
                brake = np.where(r["executed"] >= 0, ACTIONS[np.maximum(r["executed"], 0), 1], np.nan)
                post = np.array([np.nanmean(brake[c : c + window, b]) for b, c in enumerate(cut)])
                obs = np.concatenate([r["obs"][c : c + window, b] for b, c in enumerate(cut)])
                with torch.no_grad():
                    q = net(torch.from_numpy(obs)).numpy()
                row = {
                    "delay_s": delay,
                    "condition": cond,
                    "survive": 1 - r["collided"].mean(),
                    "brake_after_cut_in_failures": np.nanmean(post[r["collided"]]) if r["collided"].any() else np.nan,
                    "brake_after_cut_in_successes": np.nanmean(post[~r["collided"]])
                    if (~r["collided"]).any()
                    else np.nan,
                    "Q(1.0)-Q(0.2)": float(np.mean(q[:, 0] - q[:, 3])),
                    "share Q(1.0)>Q(0.2)": float(np.mean(q[:, 0] > q[:, 3])),
                }
                if meta.get("dueling"):
                    z = net.trunk(torch.from_numpy(obs))
                    with torch.no_grad():
                        v = net.value(z).numpy()[:, 0]
                        adv = net.advantage(z).numpy()
                    row["|V|"] = float(np.mean(np.abs(v)))
                    row["A spread"] = float(np.mean(adv.max(1) - adv.min(1)))
                out.append(row)
        print(pd.DataFrame(out).round(3).to_string(index=False))


if __name__ == "__main__":
    main()
