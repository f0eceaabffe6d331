"""``drowsy``: one subcommand per pipeline stage. No science here: each command
parses its options, calls one function of ``pipelines`` and prints the result."""

from __future__ import annotations

import functools
import json
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import typer

from pipelines import __version__
from pipelines.errors import DrowsyError

from .ui import RichProgress, console, out

# typer shows a flag's type as <bool>, and users then type `--quiet true`: a flag shows none
FLAG = ""

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="From raw driver ECG to a drowsiness-aware braking agent.",
)
cache_app = typer.Typer(no_args_is_help=True, help="List or clear cached stage artefacts.")
app.add_typer(cache_app, name="cache")
config_app = typer.Typer(no_args_is_help=True, help="Show the merged config or write a starter profile.")
app.add_typer(config_app, name="config")


@dataclass
class State:
    config_path: Optional[Path]
    artifacts: Path
    seed: Optional[int]
    quiet: bool
    debug: bool
    no_upstream: bool = False
    results: Optional[Path] = None
    _cfg: Optional[dict] = None
    _store: Optional[object] = None

    def config(self, overrides: Optional[dict] = None) -> dict:
        from pipelines.checks import validate_config
        from pipelines.config import CONFIG_DIR, load_config, merge, resolve_profile
        from pipelines.errors import ConfigError

        # the profile as the user named it (a shipped profile by its repository path)
        source = "configs/default.yaml"
        if self.config_path:
            path = resolve_profile(self.config_path)
            source = f"configs/{path.name}" if path.parent.resolve() == CONFIG_DIR.resolve() else str(path)
        if self._cfg is None:
            over: dict = {"seed": self.seed} if self.seed is not None else {}
            if self.results is not None:
                writable_dir(self.results, "--results")  # before any work, not after it
                over["paths"] = {"results_dir": str(self.results)}
            try:
                self._cfg = validate_config(load_config(self.config_path, over or None))
            except ConfigError as exc:
                raise _named(exc, source + (" with the command line" if over else "")) from None
        if not overrides:
            return self._cfg
        try:
            return validate_config(merge(self._cfg, overrides, "command line"))
        except ConfigError as exc:
            raise _named(exc, f"{source} with the command line") from None

    @property
    def progress(self) -> RichProgress:
        return RichProgress(quiet=self.quiet)

    def store(self):
        """One store per command: its resolver remembers what this command verified or built."""
        from pipelines.cache import ArtifactStore

        if self._store is None:
            self._store = ArtifactStore(self.artifacts)
        return self._store

    def announce(self, command: str, own: set, targets: set, call: Callable) -> None:
        """Say what ``call`` will build before it starts (upstream stages with an estimate); with
        --no-upstream, refuse instead when an upstream stage is missing. Cached stages it
        resolves print their one status line here, and not again when the command runs."""
        from pipelines.pipeline import build_order, estimate_s, plan
        from pipelines.stages import STAGES

        _, missing = plan(self.store(), call)
        if missing is None:
            return
        order = build_order(missing.stage, targets)
        upstream = [s for s in order if s not in own]
        if not upstream:
            return  # only the command's own stages: that is what was asked for
        shown = [f"{s} ({missing.count} runs)" if s == missing.stage and missing.count > 1 else s for s in upstream]
        if self.no_upstream:
            first = "drowsy synth" if missing.stage == "synth" else STAGES[missing.stage].command
            raise DrowsyError(
                f"{command} --no-upstream: {shown[0]} is missing for this config (and what needs it: "
                f"{', '.join(shown[1:]) or 'nothing else'}); build it first (`{first}`) or drop --no-upstream"
            )
        est, unknown = estimate_s(self.store(), [s for s in order if s != "synth"], missing.count)
        if len(unknown) == len([s for s in order if s != "synth"]):
            when = "no earlier build here to estimate from"
        else:
            when = f"about {est / 60:.0f} min" if est >= 60 else f"about {est:.0f} s"
            when += " from the last builds in this artefact root" + (
                f" (none yet of {', '.join(unknown)})" if unknown else ""
            )
        console.print(
            f"{command}: {shown[0]} is missing upstream, so this first builds it and what follows it as "
            f"needed ({', '.join(shown[1:]) or 'nothing else'})"
            + (f", then {', '.join(s for s in order if s in own)}" if any(s in own for s in order) else "")
            + f"; {when}. --no-upstream refuses instead",
            highlight=False,
        )


def guarded(fn: Callable) -> Callable:
    """One clear line and a non-zero exit for bad input; a traceback only with --debug."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        ctx = kwargs.get("ctx")
        debug = bool(ctx is not None and ctx.obj and ctx.obj.debug)
        try:
            return fn(*args, **kwargs)
        except (typer.Exit, typer.Abort):
            raise
        except DrowsyError as exc:
            if debug:
                raise
            console.print(f"[red]error:[/red] {exc}", highlight=False)
            raise typer.Exit(2)
        except KeyboardInterrupt:
            console.print("[red]interrupted[/red]")
            raise typer.Exit(130)
        except (PermissionError, NotADirectoryError, FileExistsError, IsADirectoryError) as exc:
            if debug:
                raise
            # an output location the user named (or the default results/) cannot be written
            console.print(f"[red]error:[/red] cannot write {exc.filename}: {exc.strerror}", highlight=False)
            raise typer.Exit(2)
        except Exception as exc:  # a bug: still one line unless --debug
            if debug:
                raise
            console.print(
                f"[red]error:[/red] internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
                highlight=False,
            )
            raise typer.Exit(1)

    return wrapper


def _version(value: bool) -> None:
    if value:
        out.print(f"drowsy {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    ctx: typer.Context,
    config: Optional[Path] = typer.Option(
        None,
        "--config",
        help="A shipped profile by name (default, quick, paper) or a YAML file (default: the default profile).",
    ),
    artifacts: Path = typer.Option(
        Path("artifacts"), "--artifacts", envvar="DROWSY_ARTIFACTS", help="Artefact cache root."
    ),
    seed: Optional[int] = typer.Option(None, "--seed", help="Override the profile's seed."),
    quiet: bool = typer.Option(False, "--quiet", "-q", metavar=FLAG, help="No progress bars or messages."),
    debug: bool = typer.Option(False, "--debug", metavar=FLAG, help="Show tracebacks."),
    no_upstream: bool = typer.Option(
        False, "--no-upstream", metavar=FLAG, help="Fail, listing them, instead of building missing upstream stages."
    ),
    results: Optional[Path] = typer.Option(
        None,
        "--results",
        envvar="DROWSY_RESULTS",
        help="Where every command copies its tables and figures (default: paths.results_dir, 'results' "
        "relative to the current directory).",
    ),
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, metavar=FLAG, help="Print the version."
    ),
) -> None:
    ctx.obj = State(config, artifacts, seed, quiet, debug, no_upstream, results)
    import shlex

    import pipelines.cache

    # what the manifests record and the report credits: the command as typed (paths shown
    # relative to the working directory where they lie inside it, else by name)
    pipelines.cache.COMMAND = "drowsy " + " ".join(shlex.quote(_shown_arg(a)) for a in sys.argv[1:])


# ----------------------------------------------------------------------------- data
@app.command()
@guarded
def synth(
    ctx: typer.Context,
    dest: Optional[Path] = typer.Option(None, help="Output directory (default: paths.synth_dir)."),
    subjects: Optional[int] = typer.Option(None, help="Number of subjects."),
    trials: Optional[int] = typer.Option(None, help="Trials per subject."),
    minutes: Optional[float] = typer.Option(None, help="Minutes per trial."),
    seed: Optional[int] = typer.Option(None, help="Cohort seed (default: the global seed)."),
    force: bool = typer.Option(False, metavar=FLAG, help="Regenerate even if the cohort exists."),
) -> None:
    """Generate a synthetic cohort shaped exactly like DDDB (EDF + EDF+ annotations)."""
    from pipelines.synth import synthesize

    st: State = ctx.obj
    over = {k: v for k, v in {"subjects": subjects, "trials": trials, "minutes": minutes}.items() if v is not None}
    overrides: dict = {"synth": over} if over else {}
    if seed is not None:
        overrides["seed"] = seed
    cfg = st.config(overrides)
    target = dest or Path(cfg["paths"]["synth_dir"])
    meta = synthesize(target, cfg, st.progress, force=force)
    out.print(
        f"cohort: {len(meta['subjects'])} subjects x {meta['trials']} trials, "
        f"{meta['events']} drowsiness events in {target}"
    )


@app.command()
@guarded
def download(
    ctx: typer.Context,
    dest: Optional[Path] = typer.Option(None, help="Output directory (default: paths.dddb_dir)."),
) -> None:
    """Download the Drivers Drowsiness Database (Zenodo 8284057, Dryad fallback), verified and resumable."""
    from pipelines.download import download as fetch

    st: State = ctx.obj
    cfg = st.config()
    target = dest or Path(cfg["paths"]["dddb_dir"])
    rep = fetch(target, cfg, st.progress)
    out.print(
        f"{rep['source']}: {rep['files']} files: {len(rep['downloaded'])} downloaded, "
        f"{len(rep['skipped'])} already verified, {len(rep['quarantined'])} quarantined -> {target}"
    )
    if st.debug:
        for name, url in rep["final_urls"].items():
            out.print(f"  {name}: {url}")
    if rep["quarantined"]:
        raise DrowsyError(
            f"{len(rep['quarantined'])} file(s) failed their checksum and were quarantined in "
            f"{target / 'quarantine'}: {', '.join(rep['quarantined'])}"
        )


@app.command()
@guarded
def inspect(
    ctx: typer.Context,
    path: Path = typer.Argument(..., help="An EDF/EDF+ file or a WFDB record (.hea)."),
    ecg_channel: Optional[str] = typer.Option(None, "--ecg-channel", help="ECG channel label."),
    as_json: bool = typer.Option(False, "--json", metavar=FLAG, help="Machine-readable output."),
) -> None:
    """Print a recording's channels, rates, duration and events."""
    from pipelines.data import describe

    st: State = ctx.obj
    cfg = st.config()
    _check_recording(path)
    info = describe(
        path,
        sampling_rate=cfg["data"]["sampling_rate"],
        ecg_channel=ecg_channel or cfg["data"]["ecg_channel"],
        event_annotation=cfg["data"]["event_annotation"],
    )
    if as_json:
        out.print_json(json.dumps(info))
        return
    out.print(f"{info['path']}  subject {info['subject']}  trial {info['trial']}")
    out.print(
        f"duration {info['duration_s']:.1f} s; ECG at {info['ecg_rate_hz']:g} Hz "
        f"(analysed at {info['resampled_to_hz']:g} Hz)"
    )
    out.print("channels: " + ", ".join(f"{c['label']} ({c['rate_hz']:g} Hz)" for c in info["channels"]))
    ev = info["events_s"]
    out.print(
        f"events: {len(ev)}"
        + (": " + ", ".join(f"{e:.1f}" for e in ev[:12]) + (" ..." if len(ev) > 12 else "") if ev else "")
    )
    if info["dropped_events"]:
        out.print(f"dropped {info['dropped_events']} event(s) outside the recording")


# ----------------------------------------------------------------------------- stages
@app.command()
@guarded
def extract(
    ctx: typer.Context,
    data_dir: Optional[Path] = typer.Option(
        None, "--data-dir", help="Recordings (default: DDDB if downloaded, else synthetic)."
    ),
    ecg_channel: Optional[str] = typer.Option(None, "--ecg-channel", help="ECG channel label."),
    n_jobs: Optional[int] = typer.Option(None, "--n-jobs", help="Parallel workers (default: all cores)."),
    force: bool = typer.Option(False, metavar=FLAG, help="Recompute even on a cache hit."),
) -> None:
    """R-peaks, 2-minute drowsy-event windows (DEW) and balanced normal windows (NSRW)."""
    from pipelines.extract import extract as run_extract

    st: State = ctx.obj
    over: dict = {}
    if ecg_channel:
        over["data"] = {"ecg_channel": ecg_channel}
    if n_jobs is not None:
        over["extract"] = {"n_jobs": n_jobs}
    cfg = st.config(over)
    art = run_extract(cfg, st.store(), data_dir, force=force, progress=st.progress)
    s = art.summary
    line = f"extract: {s['windows']} windows ({s['dew']} DEW / {s['nsrw']} NSRW) from {s['recordings']} recordings"
    if s["rejected"]:
        line += "; rejected " + ", ".join(f"{k}={v}" for k, v in s["rejected"].items())
    out.print(line)
    if "rpeaks_detected" in s:
        d, c = s["rpeaks_detected"], s["rpeaks_corrected"]
        out.print(
            f"R-peaks vs ground truth: detected Se {100 * d['sensitivity']:.2f} % PPV {100 * d['ppv']:.2f} %; "
            f"after correction Se {100 * c['sensitivity']:.2f} % PPV {100 * c['ppv']:.2f} %"
        )
    out.print(f"artefact: {art.path}")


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
    from pipelines.pipeline import detector_stage, hrv_stage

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
    tb_dir = _tensorboard_dir(st, tensorboard)  # the extra is checked before the sweep
    if configs:
        by_name(cfg["cnm"]["configs"], cfg)  # unknown names fail before any work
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
    own = {"hrv", "cv", "search", "benchmark", "detector", "loso"}
    st.announce(
        "sweep-configs", own, {"hrv"} if hrv_only else own, lambda: _detection_chain(cfg, st, data_dir, hrv_only)
    )
    arts = hrv_stage(cfg, st.store(), data_dir, force=force, progress=st.progress)
    n_caps = sum(a.summary["shape"][0] * a.summary["shape"][1] for a in arts.values())
    out.print(f"hrv: {len(arts)} configuration(s), {n_caps:,} capsules -> {st.store().root / 'hrv'}")
    if hrv_only:
        return
    _report_detector(cfg, st, detector_stage(cfg, st.store(), data_dir, force=force, progress=st.progress), tb_dir)
    _report_loso(cfg, st, data_dir, force)


def _tensorboard_dir(st: State, option: Optional[Path]) -> Optional[Path]:
    """``--tensorboard DIR`` or ``paths.tensorboard_dir``; the extra is checked before any work."""
    target = option if option is not None else st.config()["paths"]["tensorboard_dir"]
    if target is None:
        return None
    from pipelines.tensorboard import check_available

    check_available()
    target = Path(target)
    if target.exists() and not target.is_dir():
        raise DrowsyError(f"--tensorboard {target}: exists and is not a directory")
    return target


def _detection_chain(cfg: dict, st: State, data_dir, hrv_only: bool = False) -> None:
    """What sweep-configs / train-detector resolve (for the announcement)."""
    from pipelines.pipeline import detector_stage, hrv_stage, loso_stage

    if hrv_only:
        hrv_stage(cfg, st.store(), data_dir, progress=st.progress)
        return
    detector_stage(cfg, st.store(), data_dir, progress=st.progress)
    if cfg["detect"]["outer"] == "loso":
        loso_stage(cfg, st.store(), data_dir, progress=st.progress)


def _report_loso(cfg: dict, st: State, data_dir, force: bool) -> None:
    """The nested leave-one-subject-out study (``detect.outer: loso``): run or reuse, one line."""
    if cfg["detect"]["outer"] != "loso":
        return
    from pipelines.pipeline import export_results, loso_stage

    lo = loso_stage(cfg, st.store(), data_dir, force=force, progress=st.progress)
    s = lo.summary
    results = export_results(cfg, [lo], ["loso.md", "loso_subjects.csv", "loso_selection.csv", "loso_subjects.png"])

    def ci(k: str) -> str:
        return f"{s[k]['mean']:.3f} [{s[k]['ci95'][0]:.3f}, {s[k]['ci95'][1]:.3f}]"

    out.print(
        f"nested leave-one-subject-out ({s['subjects']} subjects; mean, subject-bootstrap 95 % CI): "
        f"ROC-AUC {ci('roc_auc')}, F1 {ci('f1')}, accuracy {ci('accuracy')}, Brier {ci('brier')}; "
        f"inner-CV optimism (F1) {ci('optimism_f1')} -> {results}/loso.md",
        markup=False,
    )


def _report_detector(cfg: dict, st: State, det, tb_dir: Optional[Path] = None) -> None:
    from pipelines.pipeline import export_results
    from pipelines.report import for_config

    if tb_dir is not None:
        from pipelines.tensorboard import write_detector_run

        run = write_detector_run(tb_dir, f"detector-{det.key[:8]}", det.path)
        out.print(f"tensorboard: detector learning curve -> {run} (tensorboard --logdir {tb_dir})")

    bench = for_config(st.store(), "benchmark", cfg)[0]
    sel = bench.summary["selection"] if bench else {}
    results = export_results(
        cfg,
        [a for a in (bench, det) if a is not None],
        [
            "cv_table.csv",
            "cv_table.md",
            "best_configurations.md",
            "selection.json",
            "confusion_matrix.png",
            "roc_pr.png",
            "reliability.png",
        ],
    )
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
    from pipelines.pipeline import detector_stage

    st: State = ctx.obj
    cfg = st.config()
    tb_dir = _tensorboard_dir(st, tensorboard)
    st.announce(
        "train-detector", {"detector", "loso"}, {"detector", "loso"}, lambda: _detection_chain(cfg, st, data_dir)
    )
    det = detector_stage(cfg, st.store(), data_dir, force=force, progress=st.progress)
    _report_detector(cfg, st, det, tb_dir)
    _report_loso(cfg, st, data_dir, force)


@app.command()
@guarded
def detect(
    ctx: typer.Context,
    recording: Path = typer.Argument(..., help="An EDF/EDF+ recording or a WFDB record."),
    overlap: float = typer.Option(0.9, "--overlap", help="Window overlap M' of the sliding inference."),
    detector: Optional[Path] = typer.Option(None, "--detector", help="Detector artefact directory (default: latest)."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Where the timeline goes (default: results/)."),
    ecg_channel: Optional[str] = typer.Option(None, "--ecg-channel", help="ECG channel label."),
) -> None:
    """Drowsiness timeline θ(t) of a whole recording (CSV + PNG) with the final detector."""
    st: State = ctx.obj
    cfg = st.config({"data": {"ecg_channel": ecg_channel}} if ecg_channel else None)
    _check_recording(recording)  # before any upstream stage runs (and before torch is imported)
    if not 0 <= overlap < 1:
        from pipelines.errors import ConfigError

        raise ConfigError(f"--overlap {overlap}: expected a fraction in [0, 1)")
    writable_dir(out_dir or Path(cfg["paths"]["results_dir"]), "--out" if out_dir else "paths.results_dir")
    from pipelines.detect.final import Detector, detect_recording, plot_timeline
    from pipelines.pipeline import detector_stage

    if detector is not None:
        art = st.store().load_path(detector, "detector")
    else:
        from pipelines.report import for_config

        # the detector of the current config (never another profile's), trained if missing
        st.announce("detect", set(), {"detector"}, lambda: detector_stage(cfg, st.store(), progress=st.progress))
        art = for_config(st.store(), "detector", cfg)[0] or detector_stage(cfg, st.store(), progress=st.progress)
    det = Detector(art)
    timeline, rec = detect_recording(recording, det, cfg, overlap=overlap, progress=st.progress)
    target = out_dir or Path(cfg["paths"]["results_dir"])
    target.mkdir(parents=True, exist_ok=True)
    csv = target / f"{rec.stem}_timeline.csv"
    timeline.to_csv(csv, index=False)
    png = target / f"{rec.stem}_timeline.png"
    plot_timeline(
        timeline,
        rec.events_s,
        det.meta["threshold"],
        png,
        f"{rec.stem}: {det.meta['model'].upper()} + {det.meta['cnm']['name']}, overlap {overlap:g}",
    )
    out.print(
        f"detect: {len(timeline)} windows over {rec.duration_s / 60:.1f} min, "
        f"{timeline.decision.mean() * 100:.1f} % flagged drowsy -> {csv}, {png}"
    )


def _detector_for(st: State, cfg: dict, detector: Optional[Path], command: str):
    """The given detector artefact, else the current config's (trained if missing)."""
    from pipelines.detect.final import Detector
    from pipelines.pipeline import detector_stage
    from pipelines.report import for_config

    if detector is not None:
        return Detector(st.store().load_path(detector, "detector"))
    st.announce(command, set(), {"detector"}, lambda: detector_stage(cfg, st.store(), progress=st.progress))
    art = for_config(st.store(), "detector", cfg)[0] or detector_stage(cfg, st.store(), progress=st.progress)
    return Detector(art)


@app.command()
@guarded
def monitor(
    ctx: typer.Context,
    source: str = typer.Argument(..., help="An EDF/EDF+/BDF or WFDB recording to replay, or - for standard input."),
    detector: Optional[Path] = typer.Option(None, "--detector", help="Detector artefact directory (default: latest)."),
    speed: float = typer.Option(1.0, "--speed", help="Replay speed x real time (0: as fast as possible)."),
    rate: Optional[float] = typer.Option(
        None, "--rate", help="Sampling rate of standard input (default: the detector's)."
    ),
    fmt: str = typer.Option("text", "--format", help="Standard input: text (one value per line) or f32 (float32 LE)."),
    overlap: Optional[float] = typer.Option(
        None, "--overlap", help="Window overlap as in detect (default: one update per new capsule)."
    ),
    out_csv: Optional[Path] = typer.Option(None, "--out", help="CSV with one row per update."),
    ecg_channel: Optional[str] = typer.Option(None, "--ecg-channel", help="ECG channel label."),
) -> None:
    """Live drowsiness estimation: the final detector run causally over a replayed or live ECG."""
    import sys
    import time as _time

    from pipelines.errors import ConfigError, DataError

    st: State = ctx.obj
    cfg = st.config({"data": {"ecg_channel": ecg_channel}} if ecg_channel else None)
    import math

    if not (math.isfinite(speed) and 0 <= speed <= 10000):
        raise ConfigError(f"--speed {speed:g}: expected 0 (as fast as possible) or a factor up to 10000")
    if fmt not in ("text", "f32"):
        raise ConfigError(f"--format {fmt}: expected text or f32")
    if rate is not None and not (math.isfinite(rate) and 0 < rate <= 10000):
        raise ConfigError(f"--rate {rate:g}: expected a sampling rate in Hz, above 0 and at most 10000")
    if overlap is not None and not 0 <= overlap < 1:
        raise ConfigError(f"--overlap {overlap}: expected a fraction in [0, 1)")
    if source != "-":
        _check_recording(Path(source))
    if out_csv is not None:
        writable(out_csv, "--out")
    from pipelines import monitor as M

    det = _detector_for(st, cfg, detector, "monitor")
    fs = float(det.meta["sampling_rate"])
    L = int(round(det.meta["window_s"] * fs))
    stride = None if overlap is None else max(1, int(round(L * (1 - overlap))))
    mon = M.DrowsinessMonitor(det, cfg, stride=stride)
    resampler = rate_watch = None
    if source == "-":
        rate = rate or fs
        if abs(rate - fs) > 1e-9:
            resampler = M.StreamResampler(rate, fs)
        rate_watch = M.RateWatch(rate, cfg["monitor"]["rate_tolerance"])
        chunks = M.read_stdin(sys.stdin.buffer, fmt, cfg["monitor"]["stall_s"])
        label = f"standard input at {rate:g} Hz"
    else:
        from pipelines.data import read_recording

        rec = read_recording(
            source,
            sampling_rate=fs,
            ecg_channel=cfg["data"]["ecg_channel"],
            event_annotation=cfg["data"]["event_annotation"],
        )
        from pipelines.detect.final import check_baseline_fits

        check_baseline_fits(det.meta, rec.duration_s, str(source))
        from pipelines.data import check_ecg_channel

        check_ecg_channel(rec)
        chunks = M.replay(rec.ecg, fs, speed)
        label = f"{rec.path.name} ({rec.duration_s / 60:.1f} min) at " + ("full speed" if speed == 0 else f"{speed:g}x")
    if not st.quiet:
        console.print(
            f"monitor: {det.meta['model'].upper()} + {det.meta['cnm']['name']} on {label}; an update every "
            f"{mon.stride / fs:.1f} s once the first {L / fs:.0f} s window is complete",
            highlight=False,
        )
    handle = None
    if out_csv is not None:
        out_csv.parent.mkdir(parents=True, exist_ok=True)
        tmp_path = out_csv.with_name(f".{out_csv.name}.tmp")
        handle = tmp_path.open("w")
        handle.write(",".join(M.CSV_COLUMNS) + "\n")  # the header before any row: never a headless CSV
        handle.flush()
        tmp_path.replace(out_csv)  # the header is on disk under its name; rows are appended whole
    from rich.live import Live
    from rich.text import Text

    def line(u, flags) -> Text:
        t = Text()
        if u is not None:
            if u.quality == M.CALIBRATING or (u.theta is None and u.calibrating_s > 0):
                t.append(
                    f"t={u.time_s / 60:6.2f} min  calibrating on the driver's own baseline: first θ in "
                    f"{u.calibrating_s:.0f} s  signal={u.quality}",
                    style="cyan",
                )
                return t
            state = "unknown" if u.theta is None else ("DROWSY" if u.theta else "alert")
            style = "yellow" if u.theta is None else ("bold red" if u.theta else "green")
            t.append(f"t={u.time_s / 60:6.2f} min  θ=")
            t.append(f"{state:<7}", style=style)
            prob = "  -  " if u.theta is None else f"{u.probability:.3f}"
            hr = "  - " if u.hr_bpm != u.hr_bpm else f"{u.hr_bpm:5.1f}"
            t.append(f"  P={prob}  HR={hr} bpm  signal={u.quality}  {u.latency_s * 1e3:.1f} ms")
        if flags["stalled"]:
            t.append("  [no samples: stream stalled]", style="yellow")
        if flags["rate_hz"] is not None:
            t.append(f"  [arrival {flags['rate_hz']:.1f} Hz, declared {rate:g} Hz]", style="yellow")
        return t

    last: list = [None]
    t_start = _time.perf_counter()
    status: dict = {"complete": False, "reason": "interrupted"}
    import signal

    def on_term(signum, frame):  # SIGTERM unwinds like Ctrl-C: the terminal and the CSV are restored
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    try:
        import contextlib

        live = None if st.quiet else Live(Text("waiting for the first window ..."), console=console, auto_refresh=False)
        with live or contextlib.nullcontext():

            def on_update(u, flags) -> None:
                if u is not None:
                    last[0] = u
                if live is not None:
                    live.update(line(last[0], flags), refresh=True)

            summary = M.run(mon, chunks, out=handle, on_update=on_update, resampler=resampler, rate_watch=rate_watch)
        if summary["updates"] == 0:
            status["reason"] = "no complete window: the stream ended before one window"
        elif summary["decided"] == 0:
            status["reason"] = "no window with a usable signal (theta unknown throughout)"
        else:
            status = {"complete": True, "reason": "end of stream"}
    except Exception as exc:
        status["reason"] = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        if not st.quiet and not console.is_terminal:
            console.print()  # the last status line ends: a following message gets its own line
        if handle is not None and out_csv is not None:
            handle.close()
            # the CSV's status beside it: whether it holds a complete run, and why not
            import json

            side = out_csv.with_name(out_csv.name + ".status.json")
            side.write_text(json.dumps({**status, "rows": sum(1 for _ in out_csv.open()) - 1}, indent=2) + "\n")
    wall = _time.perf_counter() - t_start
    if not status["complete"]:
        raise DataError(f"monitor {source}: {status['reason']} ({summary['updates']} update(s))")
    if not st.quiet:
        out.print(
            f"monitor: {summary['updates']} update(s) in {wall:.1f} s, {summary['decided']} with θ known, "
            f"{summary['drowsy_fraction'] * 100:.1f} % of them drowsy; compute latency per update median "
            f"{summary['latency_ms_median']:.1f} ms, p99 {summary['latency_ms_p99']:.1f} ms (stride "
            f"{summary['stride_s']:.1f} s); {summary['capsules_computed']} capsule(s) computed for "
            f"{summary['capsules_used']} used" + (f" -> {out_csv}" if out_csv else ""),
            highlight=False,
        )


@app.command("export")
@guarded
def export(
    ctx: typer.Context,
    what: str = typer.Argument(..., help="detector or policy."),
    out_file: Path = typer.Argument(..., help="Output file (.pt for TorchScript, .onnx for ONNX)."),
    fmt: str = typer.Option("torchscript", "--format", help="torchscript or onnx (needs the export extra)."),
    source: Optional[Path] = typer.Option(
        None, "--from", help="Detector or agent artefact directory (detector default: the current config's)."
    ),
) -> None:
    """A standalone model file: the detector (scaler, features, threshold, calibration inside) or the
    greedy policy (observation scaling inside), described in OUT.json."""
    from pipelines.errors import ConfigError

    if what not in ("detector", "policy"):
        raise ConfigError(f"export {what}: expected detector or policy")
    from pipelines.export import _check_format, export_detector, export_policy

    _check_format(fmt)  # an unknown or uninstalled format fails before any artefact is read
    writable(out_file, "export")
    out_file.parent.mkdir(parents=True, exist_ok=True)
    st: State = ctx.obj
    if what == "detector":
        path = export_detector(_detector_for(st, st.config(), source, "export"), fmt, out_file)
    else:
        if source is None:
            raise DrowsyError("export policy: name the agent artefact with --from DIR (`drowsy cache list` lists them)")
        path = export_policy(st.store().load_path(source, "agent"), fmt, out_file)
    out.print(f"export: {what} as {fmt} -> {path} (described in {path.name}.json)")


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
    from pipelines.pipeline import features_stage

    st: State = ctx.obj
    cfg = st.config({"features": {"top_k": top_k}} if top_k is not None else None)
    st.announce(
        "features",
        {"features"},
        {"features"},
        lambda: features_stage(cfg, st.store(), cnm, data_dir, progress=st.progress),
    )
    art = features_stage(cfg, st.store(), cnm, data_dir, force=force, progress=st.progress)
    s = art.summary
    from pipelines.pipeline import export_results

    results = export_results(cfg, [art], ["ranking.md", "ranking.csv", "ranking.png"])
    out.print(f"features ({s['cnm']}): top {', '.join(n.replace('HRV_', '') for n in s['top_features'][:6])}")
    out.print(f"table: {results / 'ranking.md'}; figure: {results / 'ranking.png'}")


@app.command("train-agent")
@guarded
def train_agent(
    ctx: typer.Context,
    algo: str = typer.Option("dd-dqn", "--algo", help="dqn | double | dueling | dd-dqn | dd-dqn-blind | all."),
    episodes: Optional[int] = typer.Option(None, "--episodes", help="Episodes per run (default: agent.episodes)."),
    drowsiness: Optional[str] = typer.Option(None, "--drowsiness", help="detector | scripted."),
    seeds: Optional[str] = typer.Option(
        None, "--seeds", help="Comma-separated seeds (default: agent.seeds / agent.algo_seeds)."
    ),
    resume: bool = typer.Option(
        False, "--resume", metavar=FLAG, help="Continue an interrupted run from its checkpoint."
    ),
    force: bool = typer.Option(False, metavar=FLAG, help="Retrain (or resume despite a changed config)."),
    tensorboard: Optional[Path] = typer.Option(
        None, "--tensorboard", help="Also write the training curves as TensorBoard runs under DIR (tensorboard extra)."
    ),
) -> None:
    """Train DQN, Double-DQN, Dueling-DQN and/or DD-DQN on the simulator."""
    st: State = ctx.obj
    tb_dir = _tensorboard_dir(st, tensorboard)
    over: dict = {"agent": {}}
    if episodes is not None:
        over["agent"]["episodes"] = episodes
    if drowsiness is not None:
        over["agent"]["drowsiness"] = drowsiness
    cfg = st.config(over)
    algos = cfg["agent"]["algos"] if algo == "all" else [algo]
    if seeds is not None:
        parsed = _seed_list(seeds)
        cfg = st.config(
            # agent.algo_seeds names only the algorithms whose seeds differ from agent.seeds:
            # override those entries, and agent.seeds for every other algorithm
            dict(
                over,
                agent=dict(
                    over["agent"],
                    seeds=parsed,
                    algo_seeds={a: parsed for a in algos if a in cfg["agent"]["algo_seeds"]},
                ),
            )
        )
    from pipelines.agents.settings import validate
    from pipelines.pipeline import agents_stage, export_results, heldout_runs

    validate(cfg, algos)  # before torch and the upstream stages
    # with every algorithm, also the held-out-family agents evaluate's robustness study needs
    # (batched with the runs of their shape instead of trained alone later)
    extra = heldout_runs(cfg, algos) if algo == "all" else {}

    def run_training():
        return agents_stage(cfg, st.store(), algos, resume=resume, force=force, progress=st.progress, extra=extra)

    st.announce("train-agent", {"timelines", "agent", "agent-comparison"}, {"agent", "agent-comparison"}, run_training)
    runs, comp = run_training()
    out.print(
        "training episodes, by summary.json's names: final_return_mean10 / _min10 (the last 10 episodes' "
        "returns), collisions_last100"
    )
    for tag, art in runs.items():
        s = art.summary
        a, sd = (s["algo"], s["seed"]) if isinstance(tag, str) else tag
        which = f" {tag.split(':', 1)[1]} held out" if isinstance(tag, str) else ""
        out.print(
            f"{a} (seed {sd}{which}): episodes {s['episodes']}, final_return_mean10 {s['final_return_mean10']:.1f}, "
            f"final_return_min10 {s['final_return_min10']:.1f}, collisions_last100 {s['collisions_last100']}"
        )
        if tb_dir is not None:
            from pipelines.tensorboard import write_agent_run

            write_agent_run(tb_dir, f"agent-{a}-seed{sd}-{art.key[:8]}", art.path)
    if tb_dir is not None:
        out.print(f"tensorboard: {len(runs)} run(s) -> {tb_dir} (tensorboard --logdir {tb_dir})")
    if comp is not None:
        results = export_results(cfg, [comp], ["training_comparison.png", "training_curves.csv"])
        out.print(
            f"order by mean return (last 50 episodes): {', '.join(comp.summary['order_by_mean_return_last50'])}; "
            f"figure: {results / 'training_comparison.png'}"
        )


@app.command()
@guarded
def evaluate(
    ctx: typer.Context,
    scenarios: Optional[int] = typer.Option(None, "--scenarios", help="Scenarios (default: evaluate.scenarios)."),
    policies: Optional[str] = typer.Option(
        None,
        "--policies",
        help="Comma-separated: dd-dqn,dd-dqn-blind,dqn,double,dueling,idm,idm-aware,rule (default: evaluate.policies).",
    ),
    robustness: Optional[bool] = typer.Option(
        None, "--robustness/--no-robustness", help="Run the robustness studies (default: evaluate.robustness)."
    ),
    suite: Optional[str] = typer.Option(None, "--suite", help="paper | stress | all (default: evaluate.suite)."),
    drowsiness: Optional[str] = typer.Option(
        None, "--drowsiness", help="detector | scripted (θ = truth; default: evaluate.drowsiness)."
    ),
    force: bool = typer.Option(False, metavar=FLAG, help="Recompute even on a cache hit."),
) -> None:
    """Paired drowsy / alert evaluation: success (two definitions), safety metrics, figures."""

    st: State = ctx.obj
    over: dict = {}
    if robustness is not None:
        over["robustness"] = robustness
    if drowsiness is not None:
        over["drowsiness"] = drowsiness
    cfg = st.config({"evaluate": over} if over else None)
    names = [p.strip() for p in policies.split(",")] if policies else cfg["evaluate"]["policies"]
    n = cfg["evaluate"]["scenarios"] if scenarios is None else _count(scenarios, "--scenarios", "evaluate.scenarios")
    from pipelines.evaluate import check_policies
    from pipelines.evaluate import validate as validate_evaluation

    validate_evaluation(cfg, suite or cfg["evaluate"]["suite"], n)  # before torch and the upstream stages
    check_policies(cfg, names)
    from pipelines.pipeline import evaluate_stage, export_results

    def run_evaluation():
        return evaluate_stage(cfg, st.store(), names, n, suite=suite, force=force, progress=st.progress)

    st.announce("evaluate", {"evaluate"}, {"evaluate"}, run_evaluation)
    art = run_evaluation()
    files = [
        "evaluation.csv",
        "evaluation.md",
        "evaluation_summary.csv",
        "evaluation_paired.csv",
        "evaluation_families.csv",
        "evaluation_seeds.csv",
        "evaluation_ablation.csv",
        "vehicle_dynamics.png",
        "drowsiness_impact.png",
        "robustness.csv",
        "robustness_delay_s.png",
        "robustness_impairment_from.png",
        "robustness_road_mu.png",
        "heldout_families.csv",
    ]
    results = export_results(cfg, [art], files)
    for row in art.summary["table"]:
        out.print(
            f"{row['suite']:>6s} {row['policy']:>12s} {row['condition']:>6s}: "
            f"success {row['success_paper']:.3f} (paper def.), "
            f"{row['success_ours']:.3f} (ours) {row['success_ours_ci']}; below d_min "
            f"{row['time_below_dmin_total_s']:.1f} s total; return mean {row['return_mean']:.0f}"
        )
    out.print(f"tables and figures: {results}/evaluation.md")


@app.command()
@guarded
def simulate(
    ctx: typer.Context,
    policy: str = typer.Option(
        "idm", "--policy", help="idm | idm-aware | rule | constant | random | a policy artefact directory."
    ),
    scenarios: int = typer.Option(4, "--scenarios", help="How many scenarios."),
    drowsy: str = typer.Option("on", "--drowsy", help="on | off | detector."),
    out_dir: Optional[Path] = typer.Option(None, "--out", help="Where the PNGs go (default: results/simulate)."),
) -> None:
    """Roll out a policy in the simulator: one PNG per scenario and a summary."""
    from pipelines.errors import ConfigError
    from pipelines.simulate import simulate as run

    st: State = ctx.obj
    cfg = st.config()
    if not 1 <= scenarios <= 10000:
        raise ConfigError(
            f"--scenarios {scenarios}: expected at least 1 and at most 10000 (one figure is written per scenario)"
        )
    target = out_dir or Path(cfg["paths"]["results_dir"]) / "simulate"
    writable_dir(target, "--out")
    summary = run(cfg, st.store(), policy, scenarios, drowsy, target, progress=st.progress)
    out.print(
        f"simulate {policy} ({drowsy}): {summary['collisions']} collision(s) in {scenarios} scenarios, "
        f"{summary['time_below_dmin_s']:.1f} s below d_min; radar error d_rel bias {summary['radar_bias_m']:+.3f} m "
        f"RMS {summary['radar_rms_m']:.3f} m, v_rel RMS {summary['radar_rms_mps']:.3f} m/s -> {target}"
    )


@app.command()
@guarded
def report(ctx: typer.Context) -> None:
    """Collect the latest artefact of every stage into results/report.md and results/report.html."""
    from pipelines.report import build_report

    st: State = ctx.obj
    cfg = st.config()
    md, html, missing = build_report(cfg, st.store(), config_path=st.config_path)
    if missing:
        out.print("missing stages (listed in the report): " + ", ".join(missing))
    out.print(f"report: {md} and {html}")


# ----------------------------------------------------------------------------- cache
@config_app.command("show")
@guarded
def config_show(
    ctx: typer.Context,
    profile: Optional[str] = typer.Option(None, "--profile", help="Shipped profile or YAML file (default: --config)."),
) -> None:
    """Print the merged, validated config as YAML (a profile over the defaults)."""
    import yaml

    from pipelines.checks import validate_config
    from pipelines.config import load_config

    st: State = ctx.obj
    cfg = validate_config(load_config(profile)) if profile is not None else st.config()
    out.print(yaml.safe_dump(cfg, sort_keys=False).rstrip(), highlight=False, markup=False)


@config_app.command("init")
@guarded
def config_init(
    path: Path = typer.Argument(..., help="Where to write the starter profile (.yaml)."),
    force: bool = typer.Option(False, "--force", metavar=FLAG, help="Overwrite an existing file."),
) -> None:
    """Write an editable starter profile: every setting of the defaults, commented out."""
    from pipelines.config import starter_profile

    if path.exists() and not force:
        raise DrowsyError(f"{path}: already exists (pass --force to overwrite)")
    if path.suffix not in (".yaml", ".yml"):
        raise DrowsyError(f"{path}: a profile's name must end in .yaml or .yml")
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(starter_profile())
    tmp.replace(path)
    out.print(f"wrote {path}: uncomment what you change (with its section line), then --config {path}")


@cache_app.command("list")
@guarded
def cache_list(ctx: typer.Context) -> None:
    """Stage, key, size, created, params digest of every artefact (from the manifests; `cache verify` re-hashes)."""
    from rich.table import Table

    st: State = ctx.obj
    rows = st.store().list()
    table = Table("stage", "key", "size", "created", "params", "valid")
    for r in rows:
        table.add_row(
            r["stage"],
            r["key"],
            _size(r["size"]),
            r["created"],
            r["params_digest"],
            "yes" if r["valid"] else "[red]DAMAGED[/red]",
        )
    out.print(table, width=max(out.width, 140))
    out.print(f"{len(rows)} artefact(s) under {st.store().root}")
    cks = st.store().checkpoints()
    if cks:
        live = sum(c["live"] for c in cks)
        out.print(
            f"{len(cks)} checkpoint(s) of training runs, {_size(sum(c['size'] for c in cks))}"
            + (f", {live} of a run in progress" if live else "")
            + ": "
            + ", ".join(f"{c['stage']}/{c['key']}{' (live)' if c['live'] else ''}" for c in cks)
            + "; `cache clear STAGE` removes those of finished or dead runs"
        )


@cache_app.command("verify")
@guarded
def cache_verify(ctx: typer.Context, stage: Optional[str] = typer.Argument(None, help="Only this stage.")) -> None:
    """Re-hash every file of every artefact (or one stage's) against its manifest."""
    st: State = ctx.obj
    _known_stage(stage)
    rows = st.store().list(stage, verify=True)
    bad = [r for r in rows if not r["valid"]]
    for r in bad:
        out.print(f"[red]DAMAGED[/red] {r['stage']}/{r['key']}: {r['problem']}")
    out.print(f"{len(rows) - len(bad)} of {len(rows)} artefact(s) verified")
    if bad:
        raise typer.Exit(1)


@cache_app.command("clear")
@guarded
def cache_clear(
    ctx: typer.Context,
    stage: Optional[str] = typer.Argument(None, help="Only this stage."),
    yes: bool = typer.Option(False, "--yes", "-y", metavar=FLAG, help="Do not ask for confirmation."),
) -> None:
    """Delete cached artefacts and checkpoints (all, or one stage's); builds in progress are left alone."""
    st: State = ctx.obj
    store = st.store()
    rows = store.list(stage) if stage is None or stage in store.stages() else None
    if rows is not None and not yes:
        what = f"{len(rows)} artefact(s)" + (f" of stage {stage}" if stage else "") + f" in {store.root}"
        if not sys.stdin.isatty():
            from pipelines.errors import DrowsyError

            raise DrowsyError(f"cache clear would delete {what}; rerun with --yes (no terminal to ask)")
        typer.confirm(f"delete {what} and their checkpoints?", abort=True)
    n = store.clear(stage)
    out.print(f"removed {n} artefact(s)" + (f" of stage {stage}" if stage else ""))


def _known_stage(stage: Optional[str]) -> None:
    """A stage argument names a declared stage (``pipelines/stages.py``), or one clear error."""
    from pipelines.errors import ConfigError
    from pipelines.stages import STAGES

    if stage is not None and stage not in STAGES:
        raise ConfigError(f"stage {stage!r}: no such stage (stages: {', '.join(STAGES)})")


def _probe(directory: Path, path: Path, option: str) -> None:
    """Whether a file can be created in ``directory`` or, where it does not exist yet, in its
    nearest existing ancestor (nothing is created or left behind)."""
    import os
    import tempfile

    from pipelines.errors import DrowsyError

    probe = Path(directory)
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise DrowsyError(f"{option} {path}: cannot write there ({probe} is not a directory)")
    try:
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".drowsy-write-check-"):
            pass
    except OSError as exc:
        raise DrowsyError(f"{option} {path}: cannot write there ({exc.strerror or exc})") from None
    if probe != Path(directory) and not os.access(probe, os.W_OK | os.X_OK):
        raise DrowsyError(f"{option} {path}: cannot create its directory under {probe}")


def writable(path: Path, option: str) -> None:
    """An output file that can be written, checked before any work (nothing is created)."""
    from pipelines.errors import DrowsyError

    path = Path(path)
    if path.is_dir():
        raise DrowsyError(f"{option} {path}: is a directory; give the file to write")
    _probe(path.parent, path, option)


def writable_dir(path: Path, option: str) -> None:
    """An output directory that can be created and written, checked before any work."""
    _probe(Path(path), Path(path), option)


def _check_recording(path: Path) -> None:
    """An EDF/EDF+/BDF file, or a WFDB record (``.hea`` beside it), that exists and is readable."""
    from pipelines.errors import DataError

    if path.is_dir():
        raise DataError(
            f"{path}: is a directory; give one recording (an .edf/.bdf file or a WFDB record), "
            f"e.g. {path / '01M_1.edf'}"
        )
    if path.name.endswith("_annotations.edf"):
        rec = path.with_name(path.name.replace("_annotations.edf", ".edf"))
        raise DataError(
            f"{path}: is a DDDB annotation file (the button presses), not a recording; give {rec.name}, "
            "whose events are read from it"
        )
    base = path.with_suffix("") if path.suffix in (".hea", ".dat") else path
    candidates = [path] if path.suffix.lower() in (".edf", ".bdf") else [base.with_suffix(".hea")]
    if not any(c.is_file() for c in candidates):
        raise DataError(f"{path}: recording not found (expected an EDF/EDF+/BDF file or a WFDB record with its .hea)")
    for c in candidates:
        if c.is_file() and not os.access(c, os.R_OK):
            raise DataError(f"{c}: recording is not readable")


def _count(value: int, option: str, key: str) -> int:
    """A count option within the bound of the config key it stands for (pipelines.checks)."""
    from pipelines.checks import SIZE_BOUNDS
    from pipelines.errors import ConfigError

    bound, what = SIZE_BOUNDS[key]
    if not 1 <= value <= bound:
        raise ConfigError(f"{option} {value}: expected at least 1 and at most {bound:g} ({what}, as {key})")
    return value


def _named(exc: Exception, source: str) -> Exception:
    """A config error that says which file (and whether the command line) it came from."""
    text = str(exc)
    if text.startswith("config key"):
        return type(exc)(f"{source}: {text}")
    return exc


def _seed_list(text: str) -> list[int]:
    """``--seeds 0,1,2``: distinct non-negative integers, or one clear error."""
    from pipelines.errors import ConfigError

    parts = [p.strip() for p in text.split(",")]
    if not text.strip() or not all(p.isdigit() for p in parts):
        raise ConfigError(f"--seeds {text!r}: expected comma-separated non-negative integers, e.g. 0,1,2")
    seeds = [int(p) for p in parts]
    if max(seeds) >= 2**32:
        raise ConfigError(f"--seeds {text!r}: a seed must be below 2**32")
    if len(set(seeds)) != len(seeds):
        raise ConfigError(f"--seeds {text!r}: a seed is listed twice")
    return seeds


def _algos() -> dict:
    from pipelines.agents.settings import ALGOS

    return ALGOS


def _size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


GLOBAL_OPTIONS = {
    "--config": 1,
    "--artifacts": 1,
    "--seed": 1,
    "--quiet": 0,
    "-q": 0,
    "--debug": 0,
    "--no-upstream": 0,
    "--results": 1,
}


def hoist_globals(argv: list[str]) -> list[str]:
    """Global options given after the subcommand (``drowsy extract --config quick.yaml``) are
    moved before it, where the parser expects them; everything else keeps its order."""
    front, rest, i, seen_command = [], [], 0, False
    while i < len(argv):
        arg = argv[i]
        name = arg.split("=", 1)[0]
        if seen_command and name in GLOBAL_OPTIONS:
            take = 1 + (GLOBAL_OPTIONS[name] if "=" not in arg else 0)
            front += argv[i : i + take]
            i += take
            continue
        if not arg.startswith("-") and not seen_command:
            # the subcommand: the first word that is not a global option's value
            prev = argv[i - 1].split("=", 1)[0] if i else ""
            if not (prev in GLOBAL_OPTIONS and GLOBAL_OPTIONS[prev] and "=" not in argv[i - 1]):
                seen_command = True
        rest.append(arg)
        i += 1
    return front + rest


def _shown_arg(arg: str) -> str:
    if arg.startswith("/"):
        try:
            return str(Path(arg).relative_to(Path.cwd()))
        except ValueError:
            return Path(arg).name
    return arg


def run() -> None:
    """The ``drowsy`` entry point."""
    app(args=hoist_globals(sys.argv[1:]), prog_name="drowsy")


if __name__ == "__main__":
    run()
