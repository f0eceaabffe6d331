"""The ``drowsy`` entry point: the app with every command registered, and the argument order
users type (global options after the subcommand) put where the parser expects it."""

from __future__ import annotations

import sys

import typer

from .app import app
from .commands import agents, cache, data, detect, detection, evaluate, extract, monitor  # noqa: F401 (registers them)

__all__ = ["app", "hoist_globals", "run"]

# `drowsy --help` lists the commands in the order of the pipeline, not of the modules
ORDER = [
    "synth", "download", "inspect", "extract", "sweep-configs", "train-detector", "detect", "monitor",
    "export", "features", "train-agent", "evaluate", "simulate", "report",
]  # fmt: skip
app.registered_commands.sort(key=lambda c: ORDER.index(c.name or c.callback.__name__))  # type: ignore[union-attr]

GLOBAL_OPTIONS = {
    "--config": 1,
    "--artifacts": 1,
    "--seed": 1,
    "--quiet": 0,
    "-q": 0,
    "--debug": 0,
    "--no-upstream": 0,
    "--no-size-limits": 0,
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


def run() -> None:
    """The ``drowsy`` entry point. A usage error (an option's value of the wrong type, an unknown
    command) is one line like every other bad input, not a framed panel."""
    from typer.exceptions import TyperException

    from .ui import console

    try:
        code = app(args=hoist_globals(sys.argv[1:]), prog_name="drowsy", standalone_mode=False)
    except typer.Abort:
        console.print("[red]aborted[/red]")
        sys.exit(1)
    except TyperException as exc:  # click's usage errors, as typer ships them
        message = getattr(exc, "format_message", None)
        if type(exc).__name__ == "NoArgsIsHelpError" or message is None:
            exc.show()  # type: ignore[attr-defined]  # the help a bare `drowsy` asks for
            sys.exit(getattr(exc, "exit_code", 2))
        ctx = getattr(exc, "ctx", None)
        path = ctx.command_path if ctx is not None else "drowsy"
        where = f"drowsy {path.split(' ', 1)[1]} --help" if " " in path else "drowsy --help"
        console.print(f"[red]error:[/red] {message()} (see {where})", highlight=False)
        sys.exit(getattr(exc, "exit_code", 2))
    sys.exit(code if isinstance(code, int) else 0)


if __name__ == "__main__":
    run()
