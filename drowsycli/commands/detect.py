"""`drowsy detect` and `drowsy export`: a recording through the detector; standalone model files."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from pipelines.errors import DrowsyError
from pipelines.inputs import recording_path, writable, writable_dir

from ..app import State, app, guarded
from ..ui import out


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
    recording_path(recording)  # before any upstream stage runs (and before torch is imported)
    if not 0 <= overlap < 1:
        from pipelines.errors import ConfigError

        raise ConfigError(f"--overlap {overlap}: expected a fraction in [0, 1)")
    writable_dir(out_dir or Path(cfg.paths.results_dir), "--out" if out_dir else "paths.results_dir")
    from pipelines.detect.final import detect_recording, plot_timeline

    det = st.detector(cfg, detector, "detect")
    timeline, rec = detect_recording(recording, det, cfg, overlap=overlap, progress=st.progress)
    target = out_dir or Path(cfg.paths.results_dir)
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


@app.command("export")
@guarded
def export(
    ctx: typer.Context,
    what: str = typer.Argument(..., help="detector or policy."),
    out_file: Path = typer.Argument(..., help="Output file (.pt2 for torch.export, .onnx for ONNX)."),
    fmt: str = typer.Option(
        "pt2", "--format", help="pt2 (torch.export) or onnx (needs the export extra); torchscript is refused."
    ),
    source: Optional[Path] = typer.Option(
        None, "--from", help="Detector or agent artefact directory (detector default: the current config's)."
    ),
) -> None:
    """A standalone model file: the detector (scaler, features, threshold, calibration inside) or the
    greedy policy (observation scaling inside), described in OUT.json."""
    from pipelines.errors import ConfigError

    if what not in ("detector", "policy"):
        raise ConfigError(f"export {what}: expected detector or policy")
    from pipelines.export import check_format, export_detector, export_policy

    check_format(fmt)  # an unknown or uninstalled format fails before any artefact is read
    writable(out_file, "export")
    out_file.parent.mkdir(parents=True, exist_ok=True)
    st: State = ctx.obj
    if what == "detector":
        path = export_detector(st.detector(st.config(), source, "export"), fmt, out_file)
    else:
        if source is None:
            raise DrowsyError("export policy: name the agent artefact with --from DIR (`drowsy cache list` lists them)")
        path = export_policy(st.store().load_path(source, "agent"), fmt, out_file)
    out.print(f"export: {what} as {fmt} -> {path} (described in {path.name}.json)")
