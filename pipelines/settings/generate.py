"""Write ``sections/``: one frozen dataclass per mapping of ``configs/default.yaml``, a module per
top-level section and the root ``Settings`` in the package's ``__init__``.

The YAML stays the single source of every default (and of the comments users read); this
script only turns its shape into types. ``tests/test_settings.py`` fails when the generated
file and the YAML disagree; rerun ``python -m pipelines.settings.generate`` after adding a key.
"""

from __future__ import annotations

import keyword
from pathlib import Path
from typing import Any

from ..config import OPEN_MAPPINGS

HERE = Path(__file__).resolve().parent
TARGET = HERE / "sections"

# defaults of null: the type a value takes when set (checked by the section's validator)
NULLABLE_TYPES = {
    "paths.data_dir": "str | None",
    "paths.tensorboard_dir": "str | None",
    "data.ecg_channel": "str | None",
    "data.event_annotation": "str | None",
    "sweep.scheduler": "str | None",
    "features.top_k": "int | None",
    "detect.features": "list | None",
    "detect.scheduler": "str | None",
    "monitor.publish": "str | None",
}


def is_section(value: Any) -> bool:
    """A mapping with fixed, identifier keys is a section (a class); anything else is a value."""
    return (
        isinstance(value, dict)
        and bool(value)
        and all(isinstance(k, str) and k.isidentifier() and not keyword.iskeyword(k) for k in value)
    )


def class_name(path: str) -> str:
    return "".join(part.title().replace("_", "") for part in path.split(".")) + "Settings" if path else "Settings"


def type_of(path: str, value: Any) -> str:
    if value is None:
        return NULLABLE_TYPES[path]
    if isinstance(value, bool):
        t = "bool"
    elif isinstance(value, int):
        t = "int"
    elif isinstance(value, float):
        t = "float"
    elif isinstance(value, str):
        t = "str"
    elif isinstance(value, list):
        t = "list"
    elif isinstance(value, dict):
        t = "dict"
    else:
        raise TypeError(f"{path}: no settings type for {type(value).__name__}")
    from ..checks import NULLABLE  # a value by default, null with a documented meaning

    return f"{t} | None" if path in NULLABLE else t


HEAD = '"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""\n\n'


def _import(module: str, names: list[str]) -> str:
    """One import line, or ruff's parenthesised form when it does not fit in 120 columns."""
    line = f"from .{module} import {', '.join(names)}\n"
    if len(line) <= 121:
        return line
    return f"from .{module} import (\n" + "".join(f"    {n},\n" for n in names) + ")\n"


def render(defaults: dict) -> dict[str, str]:
    """``{file name: text}`` of the ``sections`` package."""
    files: dict[str, str] = {}
    names: dict[str, list[str]] = {}  # module -> its classes

    def emit(path: str, mapping: dict, classes: list[str], module: str) -> str:
        name = class_name(path)
        fields = []
        for key, value in mapping.items():
            sub = f"{path}.{key}" if path else key
            if is_section(value) and sub not in OPEN_MAPPINGS:
                fields.append(f"    {key}: {emit(sub, value, classes, module)}")
            else:
                fields.append(f"    {key}: {type_of(sub, value)}")
        classes.append(
            f"@dataclass(frozen=True)\nclass {name}(Section):\n"
            + f'    """``{path}`` (configs/default.yaml)."""\n\n'
            + "\n".join(fields)
        )
        names.setdefault(module, []).append(name)
        return name

    root_fields = []
    for key, value in defaults.items():
        if is_section(value):
            classes: list[str] = []
            root_fields.append(f"    {key}: {emit(key, value, classes, key)}")
            files[f"{key}.py"] = (
                HEAD + "from __future__ import annotations\n\nfrom dataclasses import dataclass\n\n"
                "from ..section import Section\n\n\n" + "\n\n\n".join(classes) + "\n"
            )
        else:
            root_fields.append(f"    {key}: {type_of(key, value)}")
    imports = "".join(_import(m, sorted(ns)) for m, ns in sorted(names.items()))
    every = sorted([n for ns in names.values() for n in ns] + ["Settings"])
    files["__init__.py"] = (
        HEAD
        + "from __future__ import annotations\n\nfrom dataclasses import dataclass\n\n"
        + "from ..section import Section\n"
        + imports
        + "\n__all__ = [\n"
        + "".join(f'    "{n}",\n' for n in every)
        + "]\n\n\n@dataclass(frozen=True)\nclass Settings(Section):\n"
        + '    """The whole config (configs/default.yaml)."""\n\n'
        + "\n".join(root_fields)
        + "\n"
    )
    return files


def main() -> None:
    from ..config import DEFAULT_CONFIG, _read_yaml

    files = render(_read_yaml(DEFAULT_CONFIG))
    TARGET.mkdir(exist_ok=True)
    for old in TARGET.glob("*.py"):
        if old.name not in files:
            old.unlink()
    for name, text in files.items():
        (TARGET / name).write_text(text)
    print(f"wrote {len(files)} files under {TARGET}")


if __name__ == "__main__":
    main()
