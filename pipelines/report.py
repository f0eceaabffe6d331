"""``drowsy report``: the latest artefact of every stage in one Markdown file and one
self-contained HTML page (figures embedded as base64, no network needed to view)."""

from __future__ import annotations

import base64
import shutil
from pathlib import Path

from .cache import ArtifactStore
from .config import digest
from .settings import Settings
from .stages import STAGES


def summary_block(store: ArtifactStore, cfg: Settings) -> list[str]:
    """The numbers that matter, first: detection across drivers, and the braking agent against
    the delay-unaware baseline in the stress suite's drowsy condition."""
    import pandas as pd

    lines = ["## Summary", ""]
    lo = for_config(store, "loso", cfg)[0]
    if lo is not None:
        s = lo.summary
        r = s["roc_auc"]
        line = (
            f"- **Detection on unseen drivers** (nested leave-one-subject-out, {s['subjects']} subjects, personal "
            f"baseline {s.get('baseline', 'none')}): pooled ROC-AUC {s['pooled_roc_auc']:.3f}, pooled accuracy "
            f"{s.get('pooled_accuracy', float('nan')):.3f}, {s.get('drivers_all_flagged', '?')} driver(s) with every "
            f"window flagged; per-driver ROC-AUC {r['mean']:.3f} [{r['ci95'][0]:.3f}, {r['ci95'][1]:.3f}] "
            "(subject bootstrap 95 % CI)"
        )
        raw = s.get("without_baseline")
        if raw:
            line += f"; without the baseline (the paper's raw features) pooled ROC-AUC {raw['pooled_roc_auc']:.3f}"
        own = s.get("personal")
        if own:
            line += (
                f"; the label-free personal SPC pooled ROC-AUC {own['pooled_roc_auc']:.3f}, accuracy "
                f"{own['pooled_accuracy']:.3f}"
            )
        lines.append(line + ".")
    tl = for_config(store, "timelines", cfg)[0]
    if tl is not None and "alarm" in tl.summary:
        a = tl.summary["alarm"]
        lines.append(
            f"- **As an alarm** ({a['subjects']} unseen drivers): {a['detected_fraction']:.1%} of drowsy episodes "
            f"detected {a['detected_fraction_ci95']}, median delay {a['median_delay_s']:.0f} s "
            f"{a['median_delay_s_ci95']}, {a['false_alarms_per_h']:.2f} false alarms per hour of alert driving "
            f"{a['false_alarms_per_h_ci95']}; θ shifted in time detects {a['chance_detected_fraction']:.1%} "
            f"(one-sided p {a['p_value_vs_shifted']:.4f})."
        )
    ev = for_config(store, "evaluate", cfg)[0]
    if ev is not None and {"evaluation_seeds.csv", "evaluation_summary.csv"} <= set(ev.manifest["files"]):
        seeds = pd.read_csv(ev.file("evaluation_seeds.csv"))
        table = pd.read_csv(ev.file("evaluation_summary.csv"))

        def pick(t: pd.DataFrame, policy: str) -> pd.DataFrame:
            return t[(t.suite == "stress") & (t.condition == "drowsy") & (t.policy == policy)]

        for policy in ("dd-dqn", "dd-dqn-blind", "idm", "idm-aware"):
            learned, pooled = pick(seeds, policy), pick(table, policy)
            if not learned.empty:
                x = learned.iloc[0]
                lines.append(
                    f"- Stress suite, drowsy driver, **{policy}**: success {x.success_paper_mean:.1%} "
                    f"(mean of {int(x.seeds)} training seeds, t 95 % CI "
                    f"{x.success_paper_ci_low:.1%}-{x.success_paper_ci_high:.1%}; per seed {x.per_seed_success_paper})."
                )
            elif not pooled.empty:
                lines.append(
                    f"- Stress suite, drowsy driver, **{policy}**: success {pooled.iloc[0].success_paper:.1%}."
                )
        files = set(ev.manifest["files"])
        if {"evaluation_aggregates.csv", "evaluation_improvement.csv"} <= files:
            agg = pd.read_csv(ev.file("evaluation_aggregates.csv"))
            imp = pd.read_csv(ev.file("evaluation_improvement.csv"))
            iqm = agg[(agg.suite == "stress") & (agg.metric == "success_paper") & (agg.estimator == "iqm")]
            iqm = iqm.set_index("policy")
            better = imp[(imp.suite == "stress") & (imp.metric == "success_paper")].set_index("other")
            ref = str(imp.policy.iloc[0]) if not imp.empty else ""
            if ref in iqm.index:
                row = iqm.loc[[ref]].iloc[0]
                parts = [
                    f"P({ref} > {o}) {better.loc[o].probability_of_improvement:.2f} "
                    f"[{better.loc[o].low:.2f}, {better.loc[o].high:.2f}]"
                    for o in ("dd-dqn-blind", "idm-aware")
                    if o in better.index
                ]
                lines.append(
                    f"- Stress suite across training seeds (tasks: family x condition): **{ref}** IQM "
                    f"{row.value:.3f} [{row.low:.3f}, {row.high:.3f}] (stratified bootstrap 95 %)"
                    + ("; " + ", ".join(parts) if parts else "")
                    + "."
                )
        if "euroncap.csv" in files:
            ncap = pd.read_csv(ev.file("euroncap.csv"))
            scores = ncap[ncap.condition == "drowsy"].groupby("policy", sort=False).score.mean()
            lines.append(
                "- Euro NCAP car-to-car rear (a test suite), drowsy driver, score in the protocol's style: "
                + ", ".join(f"{p} {100 * v:.1f} %" for p, v in scores.items())
                + "."
            )
    return lines + [""] if len(lines) > 2 else []


def _headline(stage: str, s: dict) -> list[str]:
    if stage == "extract":
        out = [
            f"{s['recordings']} recordings, {s['windows']} windows ({s['dew']} DEW / {s['nsrw']} NSRW), "
            f"rejected: {s['rejected'] or 'none'}"
        ]
        if "rpeaks_detected" in s:
            d, c = s["rpeaks_detected"], s["rpeaks_corrected"]
            out.append(
                f"R-peaks vs ground truth (50 ms): detected Se {d['sensitivity']:.4f} PPV {d['ppv']:.4f}; "
                f"after artefact correction Se {c['sensitivity']:.4f} PPV {c['ppv']:.4f}"
            )
        return out
    if stage == "features":
        return [f"{s['cnm']}: top features " + ", ".join(s["top_features"][:8])]
    if stage == "benchmark":
        sel = s["selection"]
        return [f"Selected {sel['model'].upper()} + {sel['cnm']}: {sel['why']}"]
    if stage == "loso":

        def ci(k: str) -> str:
            return f"{s[k]['mean']:.3f} [{s[k]['ci95'][0]:.3f}, {s[k]['ci95'][1]:.3f}]"

        return [
            f"{s['subjects']} left-out subjects, mean [subject bootstrap 95 % CI]: ROC-AUC {ci('roc_auc')}, "
            f"F1 {ci('f1')}, accuracy {ci('accuracy')}, Brier {ci('brier')}; pooled ROC-AUC "
            f"{s['pooled_roc_auc']:.3f}",
            f"Optimism of the inner CV (inner best F1 - outer F1): {ci('optimism_f1')}",
        ]
    if stage == "timelines" and "alarm" in s:
        a = s["alarm"]
        return [
            f"{a['detected']} of {a['episodes']} drowsy episodes detected, median delay {a['median_delay_s']:.0f} s, "
            f"{a['false_alarms_per_h']:.2f} false alarms per alert hour (chance: {a['chance_detected_fraction']:.1%} "
            f"detected, p {a['p_value_vs_shifted']:.4f})"
        ]
    if stage == "detector":
        h = s["holdout"]
        return [
            f"{s['model'].upper()} + {s['cnm']} on {s['n_holdout']} hold-out windows ({s['protocol']} protocol): "
            f"accuracy {h['accuracy']:.3f}, F1 {h['f1']:.3f}, ROC-AUC {h['roc_auc']:.3f}, "
            f"confusion {s['confusion_matrix']}",
            f"Calibration ({s.get('calibration', 'none')}, fitted on its validation split): Brier "
            f"{h['brier']:.3f} calibrated vs {h.get('brier_uncalibrated', float('nan')):.3f} uncalibrated on the "
            "hold-out drivers it was not fitted on: "
            + (
                "calibration lowers it"
                if h["brier"] < h.get("brier_uncalibrated", float("nan"))
                else "calibration does not lower it here"
            ),
        ]
    if stage == "agent-comparison":
        return [f"{a}: " + ", ".join(f"{k} {v}" for k, v in m.items()) for a, m in s["algorithms"].items()] + [
            "Order by mean return over the last 50 episodes: " + ", ".join(s["order_by_mean_return_last50"])
        ]
    if stage == "evaluate":
        return [
            f"{s['scenarios']} scenarios per suite ({', '.join(s['suites'])}); drowsiness from {s['drowsiness']}; "
            f"the reaction delay follows {s['impairment']}; hard decelerations + emergency stops in the paper "
            f"suite: {s['paper_hard_fraction']:.1%}"
        ]
    return []


def for_config(store: ArtifactStore, stage: str, cfg: Settings):
    """The newest valid artefact of ``stage`` whose declared config values are the current
    config's (``pipelines/stages.py``), and how many artefacts of other configurations exist.
    Never another profile's artefact under this profile's name."""
    import json

    from .stages import cache_params

    want = cache_params(cfg, stage)["config"]
    best, others = None, 0
    for row in store.list(stage):
        if not row["valid"]:
            continue
        try:
            params = json.loads((row["path"] / "manifest.json").read_text())["params"]
        except (OSError, ValueError, KeyError):
            continue
        if json.loads(json.dumps(params.get("config"), default=str)) != json.loads(json.dumps(want, default=str)):
            others += 1
        elif best is None or row["created"] > best["created"]:
            best = row
    return (store.load(stage, best["key"]) if best else None), others


def _shown(path) -> str:
    """A path as a report may print it: relative to the working directory when inside it, else its
    name only (a committed report carries no absolute path of the machine that made it)."""
    p = Path(path)
    try:
        return str(p.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return p.name if p.is_absolute() else str(p)


def build_report(cfg: Settings, store: ArtifactStore, config_path=None) -> tuple[Path, Path, list[str]]:
    import markdown as md_lib

    out = Path(cfg.paths.results_dir)
    fig_dir = out / "report_figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    md = [
        "# drowsy report",
        "",
        f"Config: `{_shown(config_path or 'configs/default.yaml')}` (digest `{digest(cfg)}`), artefacts: "
        f"`{_shown(store.root)}`",
        "",
    ]
    if cfg.smoke:
        md += [
            "> **Smoke-test profile.** A tiny cohort and short training: these numbers show that the "
            "pipeline runs end to end; they are not results. Run the default profile (`make all`) for those.",
            "",
        ]
    md += summary_block(store, cfg)
    html_figs: dict[str, str] = {}
    missing = []
    # one section per declared stage that has one (pipelines/stages.py), in the declared order
    for stage, declared in STAGES.items():
        if not declared.in_report:
            continue
        title, command, tables, figures = declared.title, declared.command, declared.tables, declared.figures
        art, others = for_config(store, stage, cfg)
        md += [f"## {title}", ""]
        if art is None:
            why = (
                f"the {others} `{stage}` artefact(s) in the store were made with another configuration"
                if others
                else f"no `{stage}` artefact"
            )
            md += [f"**Missing** for this configuration: {why}. Run `{command}`.", ""]
            missing.append(stage)
            continue
        md += [
            f"Produced by `{art.manifest.get('command') or command}`; artefact `{stage}/{art.path.name}`; "
            "params digest "
            f"`{digest(art.manifest['params'])}`; "
            f"created {art.manifest['created']}.",
            "",
        ]
        md += [f"- {line}" for line in _headline(stage, art.summary)] + [""]
        for t in tables:
            if t in art.manifest["files"]:
                text = (art.path / t).read_text()
                md += [
                    line.replace("# ", "### ", 1)
                    if line.startswith("# ")
                    else (line.replace("## ", "#### ", 1) if line.startswith("## ") else line)
                    for line in text.splitlines()
                ] + [""]
        for f in figures:
            if f in art.manifest["files"]:
                shutil.copyfile(art.path / f, fig_dir / f)
                md += [f"![{f}](report_figures/{f})", ""]
                html_figs[f"report_figures/{f}"] = base64.b64encode((art.path / f).read_bytes()).decode()
    text = "\n".join(md) + "\n"
    md_path = out / "report.md"
    md_path.write_text(text)
    body = md_lib.markdown(text, extensions=["tables"])
    for src, data in html_figs.items():
        body = body.replace(f'src="{src}"', f'src="data:image/png;base64,{data}"')
    html = (
        "<!doctype html><html><head><meta charset='utf-8'><title>drowsy report</title><style>"
        "body{font-family:sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}"
        "table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px}"
        "img{max-width:100%}code{background:#f4f4f4}</style></head><body>" + body + "</body></html>\n"
    )
    html_path = out / "report.html"
    html_path.write_text(html)
    return md_path, html_path, missing
