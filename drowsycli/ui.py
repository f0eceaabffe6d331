"""Rich-backed implementation of ``pipelines.progress.Progress``."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

console = Console(stderr=True, soft_wrap=True)
out = Console(soft_wrap=True)


def _no_advance(n: int = 1) -> None:
    return None


class RichProgress:
    def __init__(self, quiet: bool = False) -> None:
        self.quiet = quiet

    @contextmanager
    def task(self, description: str, total: int) -> Iterator[Callable[[int], None]]:
        if self.quiet or not console.is_terminal:  # bars are for people at a terminal, not logs
            yield _no_advance
            return
        columns = [
            SpinnerColumn(),
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("[cyan]{task.fields[rate]}"),
            TimeElapsedColumn(),
            TextColumn("eta"),
            TimeRemainingColumn(),
        ]
        with Progress(*columns, console=console, transient=False) as bar:
            tid = bar.add_task(description, total=total, rate="")

            def advance(n: int = 1) -> None:
                bar.advance(tid, n)
                speed = bar.tasks[0].speed
                bar.update(tid, rate=f"{speed:,.1f}/s" if speed else "")

            yield advance

    def message(self, text: str) -> None:
        if not self.quiet:
            console.print(text, markup=False, highlight=False)


def size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)
