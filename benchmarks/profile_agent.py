"""Where `train-agent`'s time goes: the parts of each batch of seeds trained together, from the
"profile" its artefacts' manifests record (wall seconds of the process that trained them).

    python benchmarks/profile_agent.py [ARTIFACTS]     # default: artifacts

Parts: demonstrations (the expert's episodes), pretrain (DQfD's updates on them), act (the
networks choosing actions), simulate (the simulator and the replay memory), update (gradient
updates), select (policy selection on validation scenarios), checkpoint, other (episode
bookkeeping). Batches trained on different cores overlap in time; the sum is CPU-seconds of
work, not the stage's wall time (`benchmarks/time_stages.sh` gives that).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

PARTS = ("demonstrations", "pretrain", "act", "simulate", "update", "select", "checkpoint", "other")


def batches(root: Path) -> list[dict]:
    """One profile per batch (its runs' manifests carry the same one), newest builds only."""
    seen: dict[tuple, dict] = {}
    for man in sorted((root / "agent").glob("*/manifest.json")):
        m = json.loads(man.read_text())
        prof = m.get("profile")
        if not prof:
            continue
        summary = json.loads((man.parent / "summary.json").read_text())
        ident = (m["created"], prof["wall"], prof["runs"])
        entry = seen.setdefault(ident, {"profile": prof, "runs": []})
        entry["runs"].append(f"{summary['algo']} {summary['seed']}")
    return list(seen.values())


def main() -> None:
    root = Path(sys.argv[1] if len(sys.argv) > 1 else "artifacts")
    found = batches(root)
    if not found:
        sys.exit(f"{root}: no agent artefact with a profile (trained before profiles were recorded?)")
    total = dict.fromkeys(PARTS, 0.0)
    wall = 0.0
    print(f"{'batch':<44s} {'wall s':>8s} " + " ".join(f"{p[:8]:>8s}" for p in PARTS))
    for b in sorted(found, key=lambda b: -b["profile"]["wall"]):
        p = b["profile"]
        name = f"{p['runs']} runs: " + ", ".join(sorted(b["runs"]))
        print(f"{name[:44]:<44s} {p['wall']:8.0f} " + " ".join(f"{100 * p.get(k, 0) / p['wall']:7.1f}%" for k in PARTS))
        wall += p["wall"]
        for k in PARTS:
            total[k] += p.get(k, 0.0)
    print(f"{'all batches (CPU-seconds of work)':<44s} {wall:8.0f} " + " ".join(f"{100 * total[k] / wall:7.1f}%" for k in PARTS))
    print(f"profile: policy selection takes {100 * total['select'] / wall:.1f} % of training's work, gradient updates "
          f"{100 * total['update'] / wall:.1f} %, the simulator {100 * total['simulate'] / wall:.1f} %")


if __name__ == "__main__":
    main()
