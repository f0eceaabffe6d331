"""Which config keys each stage reads: ``stage_function`` marks a function as a stage's body, and
``TrackedConfig`` records ``(stage, dotted path)`` for every key read inside it, so
``tests/test_stages.py`` can fail on a read that the stage's declaration (``stages.py``) does
not cover."""

from __future__ import annotations

import contextvars
import functools
from collections.abc import Callable

_CURRENT: contextvars.ContextVar[str | None] = contextvars.ContextVar("drowsy_stage", default=None)


def stage_function(stage: str) -> Callable:
    """Mark a function as the body of ``stage``: config reads inside it are attributed to it."""

    def wrap(fn: Callable) -> Callable:
        @functools.wraps(fn)
        def inner(*a, **kw):
            token = _CURRENT.set(stage)
            try:
                return fn(*a, **kw)
            finally:
                _CURRENT.reset(token)

        return inner

    return wrap


class TrackedConfig(dict):
    """A config that records ``(stage, dotted path)`` for every key read inside a stage function."""

    def __init__(self, data: dict, log: set, prefix: str = ""):
        super().__init__(
            {k: TrackedConfig(v, log, f"{prefix}{k}.") if isinstance(v, dict) else v for k, v in data.items()}
        )
        self._log, self._prefix = log, prefix

    def _note(self, key) -> None:
        stage = _CURRENT.get()
        if stage is not None:
            self._log.add((stage, f"{self._prefix}{key}"))

    def __getitem__(self, key):
        self._note(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self._note(key)
        return super().get(key, default)

    def __deepcopy__(self, memo):  # a merged copy is an ordinary config
        import copy

        return {k: copy.deepcopy(dict.__getitem__(self, k), memo) for k in self.keys()}

    def __reduce__(self):  # sent to a worker process: an ordinary config
        import copy

        return (dict, (copy.deepcopy(self),))
