"""`drowsy config show|init` and `drowsy cache list|verify|clear`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from pipelines.errors import DrowsyError
from pipelines.inputs import known_stage, writable

from ..app import FLAG, State, cache_app, config_app, guarded
from ..ui import out, size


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
    from pipelines.settings import plain

    st: State = ctx.obj
    cfg = validate_config(load_config(profile)) if profile is not None else st.config()
    out.print(yaml.safe_dump(plain(cfg), sort_keys=False).rstrip(), highlight=False, markup=False)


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
    writable(path, "config init")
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
            size(r["size"]),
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
            f"{len(cks)} checkpoint(s) of training runs, {size(sum(c['size'] for c in cks))}"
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
    known_stage(stage)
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
