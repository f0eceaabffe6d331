"""The kill -9 campaign: the quick pipeline killed with SIGKILL at random moments, resumed each
time, must end with exactly the artefacts of an uninterrupted run.

1. An uninterrupted run of the quick chain (extract, sweep-configs, features, train-agent --algo
   all, evaluate) on an empty artefact root: the reference, and each command's duration.
2. On a second empty root, command by command (``--kills`` in all, shared out by duration):
   the commands before it run to completion (cache hits), then it is started in its own process
   group and the whole group (joblib workers included) gets SIGKILL at a random moment inside
   the work it still has to do (the reference duration, less what earlier kills of it let it
   finish), then again, until its kills are spent. A command that finishes before its moment
   passes its remaining kills to the next one. The stage builds in progress at each kill (their
   ``.tmp-*`` directories) are recorded. ``train-agent`` always runs with ``--resume``, so kills
   between its checkpoints exercise the resume path.
3. The chain is then run to completion and compared with the reference: the same artefacts
   (stage, key) and, file by file, the same SHA-256 (manifests are compared on their file lists,
   since they carry creation times); no ``.tmp-*`` left anywhere; every artefact passes the
   re-hashing check of ``drowsy cache verify``.

    .venv/bin/python benchmarks/kill_campaign.py [--kills 20] [--seed 0]

Takes about 15 min on 2 cores. The synthetic quick cohort is shared by both roots (its
generation is atomic and is not a cached stage).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

CHAIN = [
    ["extract"],
    ["sweep-configs"],
    ["features"],
    ["train-agent", "--algo", "all", "--resume"],
    ["evaluate"],
]
# how many of the kills go to each command (20 in all by default): the long ones get more
SHARE = {"extract": 3, "sweep-configs": 4, "features": 2, "train-agent": 5, "evaluate": 6}


def profile(results: Path) -> Path:
    """The quick profile with its cohort in the repository and the results beside the root."""
    import yaml

    cfg = yaml.safe_load((REPO / "configs" / "quick.yaml").read_text())
    cfg.setdefault("paths", {})
    cfg["paths"]["synth_dir"] = str(REPO / cfg["paths"]["synth_dir"])
    cfg["paths"]["results_dir"] = str(results)
    path = results.parent / f"{results.name}.yaml"
    path.write_text(yaml.safe_dump(cfg))
    return path


def drowsy(root: Path, results: Path, args: list[str]) -> list[str]:
    cfg = results.parent / f"{results.name}.yaml"
    return [sys.executable, "-m", "drowsycli.main", "--config", str(cfg), "--artifacts", str(root)] + args


def run(root: Path, results: Path, args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(drowsy(root, results, args), cwd=REPO, check=True, capture_output=True)
    return time.perf_counter() - t0


def in_progress(root: Path) -> list[str]:
    return sorted(f"{p.parent.name}/{p.name.split('-')[1][:8]}" for p in root.glob("*/.tmp-*"))


def kill_at(root: Path, results: Path, args: list[str], at_s: float) -> tuple[bool, list[str]]:
    """Run ``args`` and SIGKILL its whole process group after ``at_s`` s. Returns (killed, the
    stage builds in progress at that moment); a command that finishes first is not a kill."""
    proc = subprocess.Popen(
        drowsy(root, results, args),
        cwd=REPO,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        proc.wait(timeout=at_s)
        return False, []
    except subprocess.TimeoutExpired:
        building = in_progress(root)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        time.sleep(0.2)  # let the kernel reap the workers
        return True, building


def snapshot(root: Path) -> dict:
    out = {}
    for m in root.glob("*/*/manifest.json"):
        man = json.loads(m.read_text())
        out[(man["stage"], man["key"])] = {n: v["sha256"] for n, v in man["files"].items()}
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kills", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    scale = a.kills / sum(SHARE.values())

    from pipelines.cache import ArtifactStore

    with tempfile.TemporaryDirectory(prefix="drowsy-kill-") as tmp:
        tmp = Path(tmp)
        ref, res_ref = tmp / "reference", tmp / "results-reference"
        root, res = tmp / "campaign", tmp / "results-campaign"
        profile(res_ref)
        profile(res)
        durations = {}
        for args in CHAIN:
            durations[args[0]] = run(ref, res_ref, args)
        print("uninterrupted: " + ", ".join(f"{k} {v:.1f} s" for k, v in durations.items()))

        delivered, rows, carry = 0, [], 0
        for target in CHAIN:
            name = target[0]
            left = round(SHARE[name] * scale) + carry  # kills a command could not take move on
            remaining = durations[name]  # the command's work still to do, in reference seconds
            while left > 0:
                for args in CHAIN[: CHAIN.index(target)]:
                    run(root, res, args)  # what the target needs, to completion (cache hits)
                # start-up, then a moment inside the work still to do, spread over the kills left
                at = 1.0 + float(rng.uniform(0.2, 1.0) * remaining / left)
                killed, building = kill_at(root, res, target, at)
                if not killed:
                    print(f"   ({name} finished before {at:.1f} s: its {left} remaining kill(s) move on)")
                    break
                delivered += 1
                left -= 1
                remaining = max(remaining - 0.7 * (at - 1.0), 0.1 * durations[name])
                rows.append((name, at, building))
                print(f"kill {delivered:2d}: {name:13s} at {at:5.1f} s; building: {', '.join(building) or '-'}")
            carry = left

        for args in CHAIN:
            run(root, res, args)
        a_ref, a_run = snapshot(ref), snapshot(root)
        same_keys = set(a_ref) == set(a_run)
        differing = sorted(f"{s}/{k}" for (s, k) in set(a_ref) & set(a_run) if a_ref[(s, k)] != a_run[(s, k)])
        leftovers = sorted(str(p.relative_to(root)) for p in root.rglob(".tmp-*"))
        bad = [r for r in ArtifactStore(root).list(verify=True) if not r["valid"]]
        stages_hit = sorted({b.split("/")[0] for _, _, bl in rows for b in bl})
        print(f"stages caught mid-build: {', '.join(stages_hit)}")
        print(
            f"{delivered} SIGKILLs; artefacts {len(a_run)} (reference {len(a_ref)}); same keys: {same_keys}; "
            f"files differing: {differing or 'none'}; .tmp-* left: {leftovers or 'none'}; "
            f"failing verify: {[r['key'] for r in bad] or 'none'}"
        )
        ok = same_keys and not differing and not leftovers and not bad
        print("PASS" if ok else "FAIL")
        sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
