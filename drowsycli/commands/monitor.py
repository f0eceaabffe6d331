"""`drowsy monitor`: the detector run causally over a replayed or live ECG."""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Optional

import typer

from pipelines.inputs import recording_path, writable

from ..app import State, app, guarded
from ..ui import console, out


@app.command()
@guarded
def monitor(
    ctx: typer.Context,
    source: Optional[str] = typer.Argument(
        None, help="An EDF/EDF+/BDF or WFDB recording to replay, or - for standard input (or use --lsl)."
    ),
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
    lsl: Optional[str] = typer.Option(
        None, "--lsl", help="Read a Lab Streaming Layer ECG stream: name=NAME, type=TYPE or source_id=ID."
    ),
    publish: Optional[str] = typer.Option(
        None, "--publish", help="Publish θ, P and the quality flag as an LSL stream of this name."
    ),
    duration: Optional[float] = typer.Option(None, "--duration", help="Stop after this many seconds of stream."),
) -> None:
    """Live drowsiness estimation: the final detector run causally over a replayed or live ECG."""
    from rich.live import Live
    from rich.text import Text

    from pipelines.errors import ConfigError
    from pipelines.monitor import CALIBRATING
    from pipelines.stream import MonitorSession, check_options

    st: State = ctx.obj
    overrides: dict = {}
    if ecg_channel:
        overrides["data"] = {"ecg_channel": ecg_channel}
    if publish is not None:
        overrides["monitor"] = {"publish": publish}
    cfg = st.config(overrides or None)
    check_options(speed=speed, fmt=fmt, rate=rate, overlap=overlap, duration=duration)
    if (source is None) == (lsl is None):
        raise ConfigError("monitor: give a recording, - (standard input) or --lsl QUERY, exactly one of them")
    if lsl is not None:
        from pipelines.lsl import parse_query, require_pylsl

        if rate is not None:
            raise ConfigError("--rate: an LSL stream declares its own rate (its nominal rate is used)")
        parse_query(lsl)
        require_pylsl("--lsl")
    if cfg.monitor.publish:
        from pipelines.lsl import require_pylsl

        require_pylsl("--publish")
    if source is not None and source != "-":
        recording_path(Path(source))
    if out_csv is not None:
        writable(out_csv, "--out")
    det = st.detector(cfg, detector, "monitor")
    session = MonitorSession(
        det,
        cfg,
        source,
        speed=speed,
        rate=rate,
        fmt=fmt,
        overlap=overlap,
        out_csv=out_csv,
        lsl=lsl,
        publish=cfg.monitor.publish,
        duration_s=duration,
    )
    fs = session.fs
    if not st.quiet:
        console.print(
            f"monitor: {det.meta['model'].upper()} + {det.meta['cnm']['name']} on {session.label}; an update every "
            f"{session.monitor.stride / fs:.1f} s once the first {session.window / fs:.0f} s window is complete",
            highlight=False,
        )

    def line(u, flags) -> Text:
        t = Text()
        if u is not None:
            if u.quality == CALIBRATING or (u.theta is None and u.calibrating_s > 0):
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
            t.append(f"  [arrival {flags['rate_hz']:.1f} Hz, declared {session.rate:g} Hz]", style="yellow")
        return t

    last: list = [None]
    live = None if st.quiet else Live(Text("waiting for the first window ..."), console=console, auto_refresh=False)

    said: dict = {"stalled": False, "rate_hz": False}

    def on_update(u, flags) -> None:
        if u is not None:
            last[0] = u
        if live is not None:
            live.update(line(last[0], flags), refresh=True)
        if not st.quiet and not console.is_terminal:
            # no terminal to redraw a status line on: say each change of the stream's state once
            if flags["stalled"] != said["stalled"]:
                said["stalled"] = flags["stalled"]
                stall = session.cfg.monitor.stall_s
                console.print(
                    f"monitor: no samples for {stall:g} s: stream stalled"
                    if flags["stalled"]
                    else "monitor: samples again",
                    highlight=False,
                )
            if (flags["rate_hz"] is not None) != said["rate_hz"]:
                said["rate_hz"] = flags["rate_hz"] is not None
                if said["rate_hz"]:
                    console.print(
                        f"monitor: samples arrive at {flags['rate_hz']:.1f} Hz, declared {session.rate:g} Hz",
                        highlight=False,
                    )

    try:
        with live or contextlib.nullcontext():
            summary = session.run(on_update)
    finally:
        if not st.quiet and not console.is_terminal:
            console.print()  # the last status line ends: a following message gets its own line
    if not st.quiet:
        out.print(
            f"monitor: {summary['updates']} update(s) in {summary['wall_s']:.1f} s, {summary['decided']} with θ known, "
            f"{summary['drowsy_fraction'] * 100:.1f} % of them drowsy; compute latency per update median "
            f"{summary['latency_ms_median']:.1f} ms, p99 {summary['latency_ms_p99']:.1f} ms (stride "
            f"{summary['stride_s']:.1f} s); {summary['capsules_computed']} capsule(s) computed for "
            f"{summary['capsules_used']} used" + (f" -> {out_csv}" if out_csv else ""),
            highlight=False,
        )
