"""The Euro NCAP car-to-car rear suite (``evaluate/euroncap.py``) for the agents of an evaluation
made before the suite existed: the policies and the detector timelines that evaluation used,
read by path from its manifest (checksums verified), run through the same ``evaluate`` stage function with
``--suite euroncap`` (into a scratch store, so the artefact root's own keys are untouched).

    .venv/bin/python benchmarks/euroncap_of.py artifacts/evaluate/<key> [--out docs/example-report/euroncap.md]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from overrides import parse_sets  # noqa: E402

from pipelines.checks import validate_config  # noqa: E402
from pipelines.config import load_config  # noqa: E402


def merge_sets(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = merge_sets(out.get(k, {}), v) if isinstance(v, dict) else v
    return out


def main() -> None:
    from pipelines.cache import ArtifactStore
    from pipelines.evaluate import evaluate
    from pipelines.timelines import theta_provider

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("evaluation", type=Path, help="an evaluate artefact directory")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    ap.add_argument("--out", type=Path, default=None, help="write the markdown section here")
    args = ap.parse_args()
    manifest = args.evaluation / "manifest.json"
    if not manifest.is_file():
        sys.exit(f"{args.evaluation}: no manifest.json (expected an evaluate artefact directory)")
    m = json.loads(manifest.read_text())
    root = args.evaluation.parent.parent
    store = ArtifactStore(root)  # artefacts read by path, their checksums verified
    # the suite alone: the robustness studies belong to the evaluation being extended
    cfg = validate_config(load_config(None, merge_sets({"evaluate": {"robustness": False}}, parse_sets(args.set))))
    policies = list(m["params"]["args"]["policies"])
    runs: dict = {}
    for name, key in m["inputs"].items():
        algo, _, seed = name.partition("/")
        if algo != "heldout":
            runs.setdefault(algo, {})[int(seed)] = store.load_path(root / "agent" / key, "agent")
    source = m["params"]["args"]["drowsiness"]  # detector:<timelines key>:evaluate
    provider, provider_key = None, "scripted"
    if source.startswith("detector:"):
        _, key, part = source.split(":")
        timelines = store.load_path(root / "timelines" / key, "timelines")
        provider, provider_key = theta_provider(cfg, timelines, part), source
    with tempfile.TemporaryDirectory() as tmp:
        art = evaluate(cfg, ArtifactStore(tmp), policies, runs, 1, provider, provider_key, suite="euroncap")
        md = art.file("evaluation.md").read_text()
        text = md[md.index("## Euro NCAP") : md.index("## Across training seeds")]
        (Path(args.out).with_suffix(".csv") if args.out else Path(tmp) / "x.csv").write_bytes(
            art.file("euroncap.csv").read_bytes()
        )
    if args.out:
        args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
