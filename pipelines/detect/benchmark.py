"""``drowsy sweep-configs``: phase 1 (``cv.py``: every CNM configuration x the five models, both
protocols), phase 2 (``search.py``: a hyperparameter search on the best configurations), then
the selection of the final (model, configuration) and the benchmark's tables (this module).

Phase 1 is cached per configuration (stage ``cv``), so an interrupted benchmark
resumes with the configurations it had not finished; phase 2 (stage ``search``)
and the tables (stage ``benchmark``) are cached on top. Work runs in parallel over
(configuration, model, protocol, fold) with joblib, one torch thread per worker.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from ..cache import Artifact, ArtifactStore
from ..config import digest
from ..progress import Progress, ensure
from ..reads import stage_function
from ..settings import Settings, plain
from ..stages import cache_params
from .cv import LABEL, model_hparams
from .protocol import PROTOCOLS
from .settings import MODELS, validate  # noqa: F401  (validate re-exported: the stage's checks)


def select(cfg: Settings, cv_arts: dict[str, Artifact], search_art: Artifact | None) -> dict:
    """The (model, configuration, hyperparameters) with the highest mean CV F1 under the protocol."""
    protocol = cfg.detect.protocol
    rows = []
    for name, art in cv_arts.items():
        n_caps = int(name.split("_N")[1].split("_")[0])
        for key, res in art.summary["results"].items():
            m, p = key.split("/")
            if p == protocol:
                rows.append(
                    {
                        "cnm": name,
                        "model": m,
                        "hparams": model_hparams(cfg, m, False),
                        "N": n_caps,
                        "source": "phase 1 (default settings)",
                        **res,
                    }
                )
    if search_art is not None:
        for b in search_art.summary["best"]:
            hp = {**cfg.detect.models[b["model"]], **{k: b[k] for k in cfg.detect.search.space}}
            rows.append(
                {
                    "cnm": b["cnm"],
                    "model": b["model"],
                    "hparams": hp,
                    "N": int(b["cnm"].split("_N")[1].split("_")[0]),
                    "source": "phase 2 (tuned)",
                    **{
                        k: v
                        for k, v in b.items()
                        if k.endswith("_mean") or k.endswith("_std") or k.startswith("holdout_")
                    },
                }
            )
    table = pd.DataFrame(rows)
    keys, ascending = ["f1_mean"], [False]
    for tb in cfg.detect.tie_break:
        col = {"accuracy": "accuracy_mean", "roc_auc": "roc_auc_mean", "brier": "brier_mean", "longer_sequence": "N"}[
            tb
        ]
        keys.append(col)
        ascending.append(tb == "brier")
    best = table.sort_values(keys + ["cnm", "model"], ascending=ascending + [True, True]).iloc[0]
    why = (
        f"highest mean CV F1 under the {protocol} protocol ({best.f1_mean:.3f} ± {best.f1_std:.3f}); "
        f"ties broken by {', '.join(cfg.detect.tie_break) or 'name'}; {best.source}"
    )
    hp = {k: (v.item() if hasattr(v, "item") else v) for k, v in dict(best.hparams).items()}
    return {
        "cnm": best.cnm,
        "model": best.model,
        "hparams": hp,
        "protocol": protocol,
        "why": why,
        "cv_f1_mean": float(best.f1_mean),
        "cv_accuracy_mean": float(best.accuracy_mean),
    }


def cv_table(cv_arts: dict[str, Artifact], models: list[str]) -> pd.DataFrame:
    rows = []
    for name, art in cv_arts.items():
        res = art.summary["results"]
        for p in PROTOCOLS:
            base = res[f"rnn/{p}"] if f"rnn/{p}" in res else res[f"{models[0]}/{p}"]
            row = {"cnm": name, "protocol": p, "RNN_accuracy": base["accuracy_mean"], "RNN_f1": base["f1_mean"]}
            for m in models:
                if m == "rnn":
                    continue
                row[f"{LABEL[m]}_d_accuracy"] = res[f"{m}/{p}"]["accuracy_mean"] - base["accuracy_mean"]
                row[f"{LABEL[m]}_d_f1"] = res[f"{m}/{p}"]["f1_mean"] - base["f1_mean"]
            personal = art.summary.get("personal", {}).get(p)
            if personal is not None:  # the label-free personal detector, same windows and folds
                row["Personal-SPC_d_accuracy"] = personal["accuracy_mean"] - base["accuracy_mean"]
                row["Personal-SPC_d_f1"] = personal["f1_mean"] - base["f1_mean"]
            rows.append(row)
    table = pd.DataFrame(rows)
    return table.sort_values(["protocol", "RNN_accuracy"], ascending=[True, False]).reset_index(drop=True)


def cv_markdown(table: pd.DataFrame) -> str:
    out = [
        "# Cross-validated accuracy and F1 per CNM configuration",
        "",
        "RNN: mean over folds; other models: difference from the RNN (positive = better).",
        "",
    ]
    if any(c.startswith("Personal-SPC") for c in table.columns):
        out[-1:] = [
            "Personal-SPC: the label-free personal detector (detect/personal.py): nothing is trained, so a fold's "
            "result is its result on that fold's test windows.",
            "",
        ]
    for p in PROTOCOLS:
        sub = table[table.protocol == p].drop(columns="protocol")
        title = {
            "paper": "Paper protocol (stratified windows; a subject may be in training and test)",
            "subject": "Subject-independent protocol (no subject in both training and test)",
        }[p]
        out += [f"## {title}", "", "| " + " | ".join(sub.columns) + " |", "|---" * len(sub.columns) + "|"]
        for _, r in sub.iterrows():
            cells = [r.cnm] + [f"{r[c]:+.3f}" if "_d_" in c else f"{r[c]:.3f}" for c in sub.columns[1:]]
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out)


def best_configurations_markdown(search_art: Artifact | None, selection: dict) -> str:
    out = ["# Best configurations after the hyperparameter search", ""]
    if search_art is None:
        out.append("No search was run (detect.search.top_k = 0 and no detect.search.configs).")
    else:
        s = search_art.summary
        out += [
            f"Search ({s['protocol']} protocol) over {len(s['top_configurations'])} configurations "
            f"({', '.join(s['top_configurations'])}), "
            f"{s['candidates']} candidate settings per model.",
            "",
            "| Model | Configuration | Units | Dropout | Layers | Learning rate | Batch size | Accuracy | F1 |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for b in s["best"]:
            out.append(
                f"| {LABEL[b['model']]} | {b['cnm']} | {b['units']} | {b['dropout']} | {b['layers']} | "
                f"{b['lr']} | {b['batch_size']} | {b['accuracy_mean']:.4f} | {b['f1_mean']:.4f} |"
            )
    out += ["", f"**Selected:** {LABEL[selection['model']]} + {selection['cnm']} — {selection['why']}.", ""]
    return "\n".join(out)


@stage_function("benchmark")
def benchmark(
    cfg: Settings,
    store: ArtifactStore,
    cv_arts: dict[str, Artifact],
    search_art: Artifact | None,
    *,
    force: bool = False,
    progress: Progress | None = None,
) -> Artifact:
    """The selection from phase 1 (``cv_arts``) and phase 2 (``search_art``, or None without a
    search); publishes the tables (stage ``benchmark``)."""
    validate(cfg)
    progress = ensure(progress)
    inputs = {f"cv:{n}": a.key for n, a in cv_arts.items()}
    if search_art is not None:
        inputs["search"] = search_art.key
    params = cache_params(cfg, "benchmark")

    def build(tmp: Path) -> dict:
        table = cv_table(cv_arts, cfg.detect.benchmark_models)
        table.round(6).to_csv(tmp / "cv_table.csv", index=False)
        (tmp / "cv_table.md").write_text(cv_markdown(table))
        selection = select(cfg, cv_arts, search_art)
        (tmp / "best_configurations.md").write_text(best_configurations_markdown(search_art, selection))
        (tmp / "selection.json").write_text(json.dumps(plain(selection), indent=2, sort_keys=True) + "\n")
        return {
            "selection": selection,
            "configurations": len(cv_arts),
            "digest": digest(table.round(6).values.tolist()),
        }

    return store.publish("benchmark", params, inputs, build, force=force, progress=progress)
