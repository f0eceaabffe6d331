"""`drowsy synth`, `download`, `inspect`: the recordings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from pipelines.errors import DrowsyError
from pipelines.inputs import recording_path

from ..app import FLAG, State, app, guarded
from ..ui import out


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
    target = dest or Path(cfg.paths.synth_dir)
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
    target = dest or Path(cfg.paths.dddb_dir)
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
    recording_path(path)
    info = describe(
        path,
        sampling_rate=cfg.data.sampling_rate,
        ecg_channel=ecg_channel or cfg.data.ecg_channel,
        event_annotation=cfg.data.event_annotation,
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
