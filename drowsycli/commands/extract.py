"""`drowsy extract`."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from ..app import FLAG, State, app, guarded
from ..ui import out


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
    st: State = ctx.obj
    over: dict = {}
    if ecg_channel:
        over["data"] = {"ecg_channel": ecg_channel}
    if n_jobs is not None:
        over["extract"] = {"n_jobs": n_jobs}
    cfg = st.config(over)
    art = st.resolver(data_dir)("extract", cfg, force=force)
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
