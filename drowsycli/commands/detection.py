"""`drowsy sweep-configs`, `train-detector`, `features`: the detector's stages."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from pipelines.inputs import given, tensorboard_dir
from pipelines.settings import Settings
from pipelines.stages import owned_by, results_of

from ..app import FLAG, State, app, guarded
from ..ui import out


@app.command("sweep-configs")
@guarded
def sweep_configs(
    ctx: typer.Context,
    list_only: bool = typer.Option(False, "--list", metavar=FLAG, help="Print the CNM configurations and stop."),
    configs: Optional[str] = typer.Option(None, "--configs", help="Comma-separated names (default: cnm.configs)."),
    all_configs: bool = typer.Option(False, "--all", metavar=FLAG, help="Every candidate configuration."),
    n_jobs: Optional[int] = typer.Option(None, "--n-jobs", help="Parallel workers (default: all cores)."),
    backend: Optional[str] = typer.Option(None, "--backend", help="loky | threading | dask."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Dask scheduler, tcp://HOST:PORT."),
    data_dir: Optional[Path] = typer.Option(None, "--data-dir", help="Recordings (default: see extract)."),
    hrv_only: bool = typer.Option(False, "--hrv-only", metavar=FLAG, help="Stop after the HRV features (no models)."),
    force: bool = typer.Option(False, metavar=FLAG, help="Recompute even on a cache hit."),
    tensorboard: Optional[Path] = typer.Option(
        None, "--tensorboard", help="Also write the training curves as TensorBoard runs under DIR (tensorboard extra)."
    ),
) -> None:
    """CNM configurations -> HRV features for every capsule -> five models cross-validated -> final detector."""
    from pipelines.cnm import by_name
    from pipelines.features import sweep_table

    st: State = ctx.obj
    over: dict = {
        "sweep": {
            k: v for k, v in {"n_jobs": n_jobs, "backend": backend, "scheduler": scheduler}.items() if v is not None
        }
    }
    if scheduler and backend is None:
        over["sweep"]["backend"] = "dask"
    if configs is not None:
        names = [c.strip() for c in configs.split(",") if c.strip()]
        if not names:
            from pipelines.errors import ConfigError

            raise ConfigError(f"--configs {configs!r}: expected comma-separated configuration names (see --list)")
        over["cnm"] = {"configs": names}
    if all_configs:
        over["cnm"] = {"configs": None}
    cfg = st.config(over)
    tb_dir = tensorboard_dir(tensorboard, st.config().paths.tensorboard_dir)  # the extra is checked before the sweep
    if configs:
        by_name(cfg.cnm.configs or [], cfg)  # unknown names fail before any work
    if list_only:
        table = sweep_table(cfg)
        out.print(
            table.to_string(
                index=False, formatters={"C_s": "{:.0f}".format, "M": "{:.2f}".format, "step": "{:.2f}".format}
            )
        )
        out.print(f"{len(table)} configuration(s)")
        return
    if not hrv_only:
        from pipelines.pipeline import check_cohort_for_outer

        check_cohort_for_outer(cfg, data_dir)  # before the sweep, not after it
    own = owned_by("sweep-configs")
    resolve = st.resolver(data_dir)
    chain = lambda: _detection_chain(cfg, resolve, hrv_only)  # noqa: E731
    st.announce("sweep-configs", {"hrv"} if hrv_only else own, chain, cfg)
    arts = resolve("hrv", cfg, force=force)
    n_caps = sum(a.summary["shape"][0] * a.summary["shape"][1] for a in arts.values())
    out.print(f"hrv: {len(arts)} configuration(s), {n_caps:,} capsules -> {st.store().root / 'hrv'}")
    if hrv_only:
        return
    _report_detector(cfg, st, resolve("detector", cfg, force=force), tb_dir)
    _report_loso(cfg, resolve, force)


def _detection_chain(cfg: Settings, resolve, hrv_only: bool = False) -> None:
    """What sweep-configs / train-detector resolve (for the announcement)."""
    if hrv_only:
        resolve("hrv", cfg)
        return
    resolve("detector", cfg)
    if cfg.detect.outer == "loso":
        resolve("loso", cfg)


def _report_loso(cfg: Settings, resolve, force: bool) -> None:
    """The nested leave-one-subject-out study (``detect.outer: loso``): run or reuse, one line."""
    if cfg.detect.outer != "loso":
        return
    from pipelines.pipeline import export_results

    lo = resolve("loso", cfg, force=force)
    s = lo.summary
    results = export_results(cfg, [lo], results_of("loso"))

    def ci(k: str) -> str:
        return f"{s[k]['mean']:.3f} [{s[k]['ci95'][0]:.3f}, {s[k]['ci95'][1]:.3f}]"

    out.print(
        f"nested leave-one-subject-out ({s['subjects']} subjects; mean, subject-bootstrap 95 % CI): "
        f"ROC-AUC {ci('roc_auc')}, F1 {ci('f1')}, accuracy {ci('accuracy')}, Brier {ci('brier')}; "
        f"inner-CV optimism (F1) {ci('optimism_f1')} -> {results}/loso.md",
        markup=False,
    )


def _report_detector(cfg: Settings, st: State, det, tb_dir: Optional[Path] = None) -> None:
    from pipelines.pipeline import export_results
    from pipelines.report import for_config

    if tb_dir is not None:
        from pipelines.tensorboard import write_detector_run

        run = write_detector_run(tb_dir, f"detector-{det.key[:8]}", det.path)
        out.print(f"tensorboard: detector learning curve -> {run} (tensorboard --logdir {tb_dir})")

    bench = for_config(st.store(), "benchmark", cfg)[0]
    sel = bench.summary["selection"] if bench else {}
    results = export_results(cfg, [a for a in (bench, det) if a is not None], results_of("benchmark", "detector"))
    s = det.summary
    h = s["holdout"]
    if sel:
        out.print(f"selected: {sel['model'].upper()} + {sel['cnm']} ({sel['why']})")
    out.print(
        f"detector hold-out ({s['protocol']} protocol, {s['n_holdout']} windows): accuracy {h['accuracy']:.3f}, "
        f"F1 {h['f1']:.3f}, ROC-AUC {h['roc_auc']:.3f}; confusion {s['confusion_matrix']}"
    )
    out.print(f"tables and figures: {results}/; detector artefact: {det.path}")


@app.command("train-detector")
@guarded
def train_detector(
    ctx: typer.Context,
    data_dir: Optional[Path] = typer.Option(None, "--data-dir", help="Recordings (default: see extract)."),
    force: bool = typer.Option(False, metavar=FLAG, help="Retrain even on a cache hit."),
    tensorboard: Optional[Path] = typer.Option(
        None, "--tensorboard", help="Also write the training curves as TensorBoard runs under DIR (tensorboard extra)."
    ),
) -> None:
    """Train the selected (model, configuration) on all non-test windows and save the detector."""
    st: State = ctx.obj
    cfg = st.config()
    tb_dir = tensorboard_dir(tensorboard, st.config().paths.tensorboard_dir)
    resolve = st.resolver(data_dir)
    st.announce("train-detector", owned_by("train-detector"), lambda: _detection_chain(cfg, resolve), cfg)
    _report_detector(cfg, st, resolve("detector", cfg, force=force), tb_dir)
    _report_loso(cfg, resolve, force)


@app.command()
@guarded
def features(
    ctx: typer.Context,
    cnm: Optional[str] = typer.Option(None, "--cnm", help="Configuration to rank (default: features.cnm)."),
    top_k: Optional[int] = typer.Option(None, "--top-k", help="Select the k best features for the model stage."),
    data_dir: Optional[Path] = typer.Option(None, "--data-dir", help="Recordings (default: see extract)."),
    force: bool = typer.Option(False, metavar=FLAG, help="Recompute even on a cache hit."),
) -> None:
    """Rank HRV features (RFE, mutual information, random forest, permutation) with subject-grouped CV."""
    st: State = ctx.obj
    cnm = given(cnm, "--cnm", "a CNM configuration name (see sweep-configs --list)")
    cfg = st.config({"features": {"top_k": top_k}} if top_k is not None else None)
    resolve = st.resolver(data_dir)
    st.announce("features", {"features"}, lambda: resolve("features", cfg, cnm=cnm), cfg)
    art = resolve("features", cfg, cnm=cnm, force=force)
    s = art.summary
    from pipelines.pipeline import export_results

    results = export_results(cfg, [art], results_of("features"))
    out.print(f"features ({s['cnm']}): top {', '.join(n.replace('HRV_', '') for n in s['top_features'][:6])}")
    out.print(f"table: {results / 'ranking.md'}; figure: {results / 'ranking.png'}")
