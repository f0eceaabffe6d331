"""The ``drowsy`` entry point: the app with every command registered, and the argument order
users type (global options after the subcommand) put where the parser expects it."""

from __future__ import annotations

import sys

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
    """The ``drowsy`` entry point."""
    app(args=hoist_globals(sys.argv[1:]), prog_name="drowsy")


if __name__ == "__main__":
    run()
