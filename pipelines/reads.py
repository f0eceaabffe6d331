"""Which config keys each stage reads: ``stage_function`` marks a function as a stage's body, and
``TrackedConfig`` records ``(stage, dotted path)`` for every key read inside it, so
``tests/test_stages.py`` can fail on a read that the stage's declaration (``stages.py``) does
not cover."""

from __future__ import annotations

import contextvars
import functools
from collections.abc import Callable, Mapping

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

    def __init__(self, data: Mapping, log: set, prefix: str = ""):
        super().__init__(
            {k: TrackedConfig(v, log, f"{prefix}{k}.") if isinstance(v, Mapping) else v for k, v in data.items()}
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

    def __getattr__(self, name: str):  # read like the Settings it stands for: cfg.detect.folds
        if name.startswith("__") or not dict.__contains__(self, name):
            raise AttributeError(name)
        return self[name]

    def to_dict(self) -> dict:
        from .settings import plain

        return plain(self)

    def __deepcopy__(self, memo):  # a copy is an ordinary config (untracked)
        return self._untracked()

    def __reduce__(self):  # sent to a worker process: an ordinary config
        return (_rebuild, (self.to_dict(), self._prefix))

    def _untracked(self):
        from .settings import Settings

        return Settings.from_dict(self.to_dict()) if self._prefix == "" else self.to_dict()


def _rebuild(data: dict, prefix: str):
    from .settings import Settings

    return Settings.from_dict(data) if prefix == "" else data
