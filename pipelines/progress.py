"""A minimal progress protocol so library code never depends on a UI toolkit.

Stages accept ``progress: Progress | None``; the CLI passes one backed by rich,
tests pass nothing (a silent no-op).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import AbstractContextManager, contextmanager
from typing import Protocol


class Progress(Protocol):
    def task(self, description: str, total: int) -> AbstractContextManager[Callable[[int], None]]:
        """Context manager yielding ``advance(n)`` for a task of ``total`` items."""

    def message(self, text: str) -> None:
        """A one-line message (cache hit, warning, where the artefact is)."""


def _no_advance(n: int = 1) -> None:
    return None


class SilentProgress:
    """The default: records messages, shows nothing."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    @contextmanager
    def task(self, description: str, total: int) -> Iterator[Callable[[int], None]]:
        yield _no_advance

    def message(self, text: str) -> None:
        self.messages.append(text)


def ensure(progress: Progress | None) -> Progress:
    return progress if progress is not None else SilentProgress()
