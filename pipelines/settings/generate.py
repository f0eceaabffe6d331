"""Write ``sections.py``: one frozen dataclass per mapping of ``configs/default.yaml``.

The YAML stays the single source of every default (and of the comments users read); this
script only turns its shape into types. ``tests/test_settings.py`` fails when the generated
file and the YAML disagree; rerun ``python -m pipelines.settings.generate`` after adding a key.
"""

from __future__ import annotations

import keyword
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
TARGET = HERE / "sections.py"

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


def render(defaults: dict) -> str:
    classes: list[str] = []

    def emit(path: str, mapping: dict) -> str:
        name = class_name(path)
        fields = []
        for key, value in mapping.items():
            sub = f"{path}.{key}" if path else key
            if is_section(value):
                fields.append(f"    {key}: {emit(sub, value)}")
            else:
                fields.append(f"    {key}: {type_of(sub, value)}")
        doc = f"``{path}``" if path else "the whole config"
        classes.append(
            f"@dataclass(frozen=True)\nclass {name}(Section):\n"
            + f'    """{doc} (configs/default.yaml)."""\n\n'
            + "\n".join(fields)
        )
        return name

    emit("", defaults)
    head = (
        '"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""\n\n'
        "from __future__ import annotations\n\n"
        "from dataclasses import dataclass\n\n"
        "from .section import Section\n"
    )
    return head + "\n\n" + "\n\n\n".join(classes) + "\n"


def main() -> None:
    from ..config import DEFAULT_CONFIG, _read_yaml

    TARGET.write_text(render(_read_yaml(DEFAULT_CONFIG)))
    print(f"wrote {TARGET}")


if __name__ == "__main__":
    main()
