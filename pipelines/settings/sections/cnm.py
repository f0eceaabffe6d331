"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class CnmSettings(Section):
    """``cnm`` (configs/default.yaml)."""

    capsule_s: list
    capsules: list
    decimals: int
    configs: list | None
