"""YAML profiles: ``configs/default.yaml`` is both the defaults and the schema.

A profile (``quick.yaml``, ``paper.yaml`` or a user's file) only lists what it
changes. It is merged over ``default.yaml``; a key that ``default.yaml`` does not
have, or a value whose type differs from the default's, is rejected with the
key's dotted path. A default of ``null`` accepts any value (an optional setting).
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path
from typing import Any

import yaml

from .errors import ConfigError

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"


def _read_yaml(path: Path) -> dict:
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(f"{path}:{where} is not valid YAML") from None
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of settings at top level, got {type(data).__name__}")
    return data


def _type_name(value: Any) -> str:
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return "string"
    if isinstance(value, list):
        return "list"
    if isinstance(value, dict):
        return "mapping"
    return type(value).__name__


def _compatible(default: Any, value: Any) -> bool:
    if default is None or value is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(default, bool) and isinstance(value, bool)
    if isinstance(default, int):
        # An integer setting takes integers (3.0 is accepted as 3 is not: keep it strict).
        return isinstance(value, int)
    if isinstance(default, float):
        return isinstance(value, (int, float))
    return _type_name(default) == _type_name(value)


def merge(base: dict, override: dict, source: str, prefix: str = "") -> dict:
    """Merge ``override`` into a copy of ``base``, validating keys and types."""
    out = copy.deepcopy(base)
    for key, value in override.items():
        path = f"{prefix}{key}"
        if key not in base:
            known = ", ".join(sorted(map(str, base))) or "none"
            raise ConfigError(f"{source}: unknown config key '{path}' (known keys here: {known})")
        default = base[key]
        if isinstance(default, dict) and default:
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: config key '{path}' expects a mapping, got {_type_name(value)}")
            out[key] = merge(default, value, source, prefix=f"{path}.")
            continue
        if not _compatible(default, value):
            raise ConfigError(
                f"{source}: config key '{path}' expects a {_type_name(default)}, got {_type_name(value)} ({value!r})"
            )
        if isinstance(default, float) and isinstance(value, int):
            value = float(value)
        out[key] = value
    return out


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> dict:
    """Load a profile merged over ``default.yaml``.

    Parameters
    ----------
    path : str or Path, optional
        A YAML profile; ``None`` gives the defaults.
    overrides : dict, optional
        Nested settings applied last (e.g. ``{"seed": 3}`` from ``--seed``).

    Examples
    --------
    >>> cfg = load_config("configs/quick.yaml")
    >>> cfg["extract"]["window_s"]
    120.0
    """
    defaults = _read_yaml(DEFAULT_CONFIG)
    cfg = defaults
    if path is not None and Path(path).resolve() != DEFAULT_CONFIG.resolve():
        cfg = merge(defaults, _read_yaml(Path(path)), str(path))
    if overrides:
        cfg = merge(cfg, overrides, "command line")
    return cfg


def digest(obj: Any) -> str:
    """Stable short hash of a JSON-able object (for cache keys and reports)."""
    blob = json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def require(condition: bool, key: str, expected: str, value: Any) -> None:
    """Reject a semantically invalid setting, naming the key."""
    if not condition:
        raise ConfigError(f"config key '{key}' must be {expected}, got {value!r}")
