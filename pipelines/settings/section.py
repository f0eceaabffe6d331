"""The base of every settings class: a frozen dataclass read by attribute (``cfg.detect.folds``),
which also answers the mapping protocol with the YAML's own keys (``cfg["detect"]["folds"]``,
``items()``), so the code that walks the YAML's shape (validation messages, digests, ``drowsy
config show``) sees what the user wrote."""

from __future__ import annotations

import copy
import dataclasses
import sys
from collections.abc import Iterator, Mapping
from typing import Any, TypeVar

S = TypeVar("S", bound="Section")


class Section(Mapping):
    """One YAML mapping, typed (``sections.py`` is generated from ``configs/default.yaml``)."""

    __slots__ = ()

    @classmethod
    def from_dict(cls: type[S], data: Mapping, prefix: str = "") -> S:
        """The section from its mapping (keys and the types of non-null defaults are checked by
        ``config.merge``); nested mappings become their own sections, and a value is checked
        against its declared type here, which covers the settings whose default is null."""
        scope = vars(sys.modules[cls.__module__])
        values = {}
        for f in dataclasses.fields(cls):  # type: ignore[arg-type]
            value = data[f.name]
            sub = scope.get(str(f.type))
            if isinstance(sub, type) and issubclass(sub, Section):
                value = sub.from_dict(value, f"{prefix}{f.name}.")
            else:
                _check_type(f"{prefix}{f.name}", str(f.type), value)
                value = copy.deepcopy(_plain(value))
            values[f.name] = value
        return cls(**values)

    def to_dict(self) -> dict:
        """The nested plain mapping (what the YAML holds)."""
        return {k: _plain(v) for k, v in self.items()}

    # the mapping protocol, with the YAML's keys
    def keys(self) -> list[str]:  # type: ignore[override]
        return [f.name for f in dataclasses.fields(self)]  # type: ignore[arg-type]

    def items(self) -> list[tuple[str, Any]]:  # type: ignore[override]
        return [(k, getattr(self, k)) for k in self.keys()]

    def values(self) -> list[Any]:  # type: ignore[override]
        return [getattr(self, k) for k in self.keys()]

    def __getitem__(self, key: str) -> Any:
        if not isinstance(key, str) or key not in self.keys():
            raise KeyError(key)
        return getattr(self, key)

    def get(self, key: str, default: Any = None) -> Any:
        return getattr(self, key) if key in self.keys() else default

    def __contains__(self, key: object) -> bool:
        return key in self.keys()

    def __iter__(self) -> Iterator[str]:
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.keys())


_TYPES = {
    "int": "an integer",
    "float": "a number",
    "str": "a string",
    "bool": "a boolean",
    "list": "a list",
    "dict": "a mapping",
}


def _check_type(path: str, declared: str, value: Any) -> None:
    """``value`` fits the declared type (``"int"``, ``"str | None"``, ...), or one ConfigError."""
    from ..errors import ConfigError

    names = [t.strip() for t in declared.split("|")]
    if value is None:
        return  # where null is allowed is checks._no_stray_nulls's (it names the default)
    base = names[0]
    ok = {
        "int": isinstance(value, int) and not isinstance(value, bool),
        "float": isinstance(value, (int, float)) and not isinstance(value, bool),
        "str": isinstance(value, str),
        "bool": isinstance(value, bool),
        "list": isinstance(value, list),
        "dict": isinstance(value, Mapping),
    }.get(base, True)
    if not ok:
        kind = _TYPES.get(base, base) + (" or null" if "None" in names else "")
        raise ConfigError(f"config key '{path}' expects {kind}, got {type(value).__name__} ({value!r})")


def _plain(value: Any) -> Any:
    if isinstance(value, Section):
        return value.to_dict()
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in (dict.items(value) if isinstance(value, dict) else value.items())}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def plain(value: Any) -> Any:
    """A config (or any part of it) as plain dicts and lists, for JSON and YAML."""
    return _plain(value)
