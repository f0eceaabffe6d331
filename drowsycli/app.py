"""The ``drowsy`` application: the typer apps, the global options and their ``State``, and the
guard that turns bad input into one line and an exit status. The commands live in
``drowsycli/commands/``, one module each (or per small family); each parses its options, makes
one call into ``pipelines`` and prints the result."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import typer

from pipelines import __version__
from pipelines.errors import DrowsyError
from pipelines.settings import Settings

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
    _cfg: Optional[Settings] = None
    _store: Optional[object] = None
    _resolver: Optional[Any] = None

    def config(self, overrides: Optional[dict] = None) -> Settings:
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
                from pipelines.inputs import writable_dir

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

    def resolver(self, data_dir: Optional[Path] = None):
        """One resolver per command (``pipelines.pipeline.Resolver``): what its announcement
        resolved, the command's run reuses."""
        from pipelines.pipeline import Resolver

        if self._resolver is None or self._resolver.data_dir != data_dir:
            self._resolver = Resolver(self.store(), data_dir, self.progress)
        return self._resolver

    def detector(self, cfg: Settings, path: Optional[Path], command: str):
        """The detector at ``path``, else the current config's, announced and trained if missing."""
        from pipelines.pipeline import detector_for

        if path is None:
            resolver = self.resolver()
            self.announce(command, {"detector"}, lambda: resolver("detector", cfg), cfg)
        return detector_for(cfg, self.store(), path, progress=self.progress)

    def announce(self, command: str, targets: set, call: Callable, cfg: Settings) -> None:
        """Say what ``call`` will build before it starts (upstream stages with an estimate); with
        --no-upstream, refuse instead when an upstream stage is missing. Cached stages it
        resolves print their one status line here, and not again when the command runs. What
        the command owns, and the graph, come from the declarations (``pipelines/stages.py``)."""
        from pipelines.pipeline import build_order, estimate_s, plan
        from pipelines.stages import STAGES, owned_by

        own = owned_by(command)

        _, missing = plan(self.store(), call)
        if missing is None:
            return
        order = build_order(missing.stage, targets, cfg)
        upstream = [s for s in order if s not in own]
        if not upstream and missing.stage not in own:  # the graph must not hide a missing upstream
            upstream = [missing.stage]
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
    no_size_limits: bool = typer.Option(
        False,
        "--no-size-limits",
        metavar=FLAG,
        help="Accept sizes above the bounds that keep a run on one machine (pipelines/checks.py SIZE_BOUNDS), "
        "for a machine that can take them.",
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
    from pipelines.checks import lift_size_bounds

    lift_size_bounds(no_size_limits)  # set on every invocation: nothing carries over in one process
    import shlex

    import pipelines.cache

    # what the manifests record and the report credits: the command as typed (paths shown
    # relative to the working directory where they lie inside it, else by name)
    pipelines.cache.COMMAND = "drowsy " + " ".join(shlex.quote(_shown_arg(a)) for a in sys.argv[1:])


def _named(exc: Exception, source: str) -> Exception:
    """A config error that says which file (and whether the command line) it came from."""
    text = str(exc)
    if text.startswith("config key"):
        return type(exc)(f"{source}: {text}")
    return exc


def _shown_arg(arg: str) -> str:
    if arg.startswith("/"):
        try:
            return str(Path(arg).relative_to(Path.cwd()))
        except ValueError:
            return Path(arg).name
    return arg
