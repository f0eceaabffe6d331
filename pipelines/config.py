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
from typing import TYPE_CHECKING, Any

import yaml

from .errors import ConfigError

if TYPE_CHECKING:
    from .settings import Settings


def profile_dir() -> Path:
    """Where the shipped profiles are: inside the installed package (a wheel copies
    ``configs/`` to ``pipelines/profiles/`` at build time), else the checkout's ``configs/``."""
    here = Path(__file__).resolve().parent
    shipped = here / "profiles"
    return shipped if (shipped / "default.yaml").is_file() else here.parent / "configs"


CONFIG_DIR = profile_dir()
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"


def profiles() -> list[str]:
    """Names of the shipped profiles (``default``, ``quick``, ``paper``)."""
    return sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))


def resolve_profile(value: str | Path) -> Path:
    """``--config`` value -> file: a bare name (``quick``) is a shipped profile; anything with a
    suffix or a directory part is a path."""
    text = str(value)
    if text and "/" not in text and "\\" not in text and not text.endswith((".yaml", ".yml")):
        candidate = CONFIG_DIR / f"{text}.yaml"
        if candidate.is_file():
            return candidate
        if not Path(text).exists():
            raise ConfigError(
                f"--config {text}: no shipped profile of that name (shipped: {', '.join(profiles())}) and no such file"
            )
    return Path(text)


class _UniqueKeyLoader(yaml.SafeLoader):
    """PyYAML keeps the last of two equal keys; a repeated section would silently replace the
    first (a second ``detect:`` resetting ``max_epochs``). Rejected instead, with both lines."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False) -> dict:
    seen: dict = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"duplicate key '{key}' (line {key_node.start_mark.line + 1}; first at line {seen[key] + 1})",
                key_node.start_mark,
            )
        seen[key] = key_node.start_mark.line
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_yaml(path: Path) -> dict:
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file ({exc.strerror})") from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.constructor.ConstructorError as exc:
        if "duplicate key" in str(exc.problem):
            raise ConfigError(f"{path}: {exc.problem}") from None
        raise ConfigError(f"{path}: is not valid YAML ({exc.problem})") from None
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


def merge(base, override: dict, source: str, prefix: str = ""):
    """Merge ``override`` into a copy of ``base``, validating keys and types: a whole config gives
    a new ``Settings`` (settings are never changed in place), a plain mapping a plain mapping."""
    from .settings import Section, Settings, plain

    is_root = not prefix and (isinstance(base, Section) or _is_root(base))
    out = _merge(plain(base), plain(override), source, prefix)
    if is_root:
        return Settings.from_dict(out)
    if isinstance(base, Section):
        return type(base).from_dict(out)
    return out


def _is_root(base: Any) -> bool:
    """A whole config as a mapping (a tracked one, in tests)."""
    from .settings import Settings

    return isinstance(base, dict) and set(base) == set(Settings.__dataclass_fields__)


# Mappings whose keys are the user's to choose (algorithm names, scenario families): values, which a
# profile or an override replaces whole, as it does a list. Every other mapping is a section with
# fixed keys, merged key by key (an unknown key is refused).
OPEN_MAPPINGS = ("agent.algo_seeds", "agent.training_scenario")


def _merge(base: dict, override: dict, source: str, prefix: str = "") -> dict:
    out = copy.deepcopy(base)
    for key, value in override.items():
        path = f"{prefix}{key}"
        if key not in base:
            known = ", ".join(sorted(map(str, base))) or "none"
            raise ConfigError(f"{source}: unknown config key '{path}' (known keys here: {known})")
        default = base[key]
        if isinstance(default, dict) and default and path not in OPEN_MAPPINGS:
            if not isinstance(value, dict):
                raise ConfigError(f"{source}: config key '{path}' expects a mapping, got {_type_name(value)}")
            out[key] = _merge(default, value, source, prefix=f"{path}.")
            continue
        if not _compatible(default, value):
            raise ConfigError(
                f"{source}: config key '{path}' expects a {_type_name(default)}, got {_type_name(value)} ({value!r})"
            )
        if isinstance(default, float) and isinstance(value, int):
            value = float(value)
        out[key] = value
    return out


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> Settings:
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
    >>> cfg.extract.window_s
    120.0
    """
    from .settings import Settings

    defaults = _read_yaml(DEFAULT_CONFIG)
    cfg = defaults
    if path is not None:
        path = resolve_profile(path)
    if path is not None and Path(path).resolve() != DEFAULT_CONFIG.resolve():
        cfg = _merge(defaults, _read_yaml(Path(path)), str(path))
    if overrides:
        from .settings import plain

        cfg = _merge(cfg, plain(overrides), "command line")
    return Settings.from_dict(cfg)


def starter_profile() -> str:
    """A profile that changes nothing yet: the defaults' text with every setting commented out,
    so a user uncomments what they change (and its section line) and keeps the rest."""
    lines = [
        "# drowsy profile: merged over the shipped defaults (`drowsy config show` prints the result).",
        "# Uncomment a setting and its section line to change it; a key the defaults lack is rejected.",
        "",
    ]
    for line in DEFAULT_CONFIG.read_text().splitlines():
        if line.strip() and not line.lstrip().startswith("#"):
            lines.append(f"# {line}")
        elif line.strip():
            lines.append(f"#{line}")
        else:
            lines.append("")
    return "\n".join(lines) + "\n"


def digest(obj: Any) -> str:
    """Stable short hash of a JSON-able object (for cache keys and reports)."""
    from .settings import plain

    blob = json.dumps(plain(obj), sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def require(condition: bool, key: str, expected: str, value: Any) -> None:
    """Reject a semantically invalid setting, naming the key."""
    if not condition:
        raise ConfigError(f"config key '{key}' must be {expected}, got {value!r}")


# how many times each validator's body ran in this process (tests count it: once per config)
VALIDATIONS: dict[str, int] = {}
_VALID: set[str] = set()


def validates(fn):
    """A section validator that runs once per process for the same config and arguments: the load
    (``checks.validate_config``) checks every section, and the stages that call the same validator
    again before their work find it done. A failing check is not remembered: it fails every time."""
    import functools

    name = f"{fn.__module__}.{fn.__qualname__}"

    @functools.wraps(fn)
    def wrapper(cfg: Settings, *args):
        key = digest([name, cfg, list(args)])
        if key in _VALID:
            return None
        VALIDATIONS[name] = VALIDATIONS.get(name, 0) + 1
        fn(cfg, *args)
        _VALID.add(key)
        return None

    return wrapper
