"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class FeaturesSettings(Section):
    """``features`` (configs/default.yaml)."""

    cnm: str
    folds: int
    rf_trees: int
    permutation_repeats: int
    rfe_step: int
    top_k: int | None
