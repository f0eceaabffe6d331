"""How trained policies do per suite and family on the *tuning* scenario stream (never trained
on, never used for selection, never evaluated on), drowsy and alert, θ = the driver's true
state. The tool behind the README's "Choosing the agent" table; every agent setting is chosen
with it, never on evaluation seeds.

    .venv/bin/python benchmarks/agent_suites.py artifacts/agent/<key> [...] [--scenarios 300]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import pandas as pd  # noqa: E402

from pipelines.agents.policy import greedy_from  # noqa: E402
from pipelines.config import load_config  # noqa: E402
from pipelines.rollout import run_episodes  # noqa: E402
from pipelines.seeds import scenario_ids  # noqa: E402
from pipelines.sim.controllers import make_baseline  # noqa: E402
from pipelines.sim.scenarios import suite_kinds  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("policies", nargs="*", help="policy artefact directories")
    ap.add_argument("--scenarios", type=int, default=300)
    ap.add_argument("--config", default=None)
    args = ap.parse_args()
    cfg = load_config(args.config)
    seeds = scenario_ids("tuning", cfg["seed"], args.scenarios)
    pols = {Path(p).name: greedy_from(p) for p in args.policies}
    pols.update({"idm": make_baseline("idm", cfg), "idm-aware": make_baseline("idm-aware", cfg)})
    rows = []
    for suite in ("paper", "stress"):
        for name, pol in pols.items():
            for cond in ("drowsy", "alert"):
                d = pd.DataFrame(run_episodes(cfg, pol, seeds, cond, None, suite_kinds(cfg, suite))[0])
                row = {"suite": suite, "policy": name, "condition": cond, "success": round(d.success_paper.mean(), 3),
                       "success_ours": round(d.success_ours.mean(), 3)}
                row.update(d.groupby("kind").success_paper.mean().round(3).to_dict())
                rows.append(row)
    print(pd.DataFrame(rows).to_string(index=False))


if __name__ == "__main__":
    main()
