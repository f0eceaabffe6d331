"""Typed settings: one frozen dataclass per section of ``configs/default.yaml``.

``config.load_config`` merges a profile over the defaults, checks every key's type, and returns
a ``Settings``: read by attribute (``cfg.detect.loso.configs``), typed for mypy, immutable (a
changed setting is a new object: ``config.merge``). The classes are generated from the YAML
(``python -m pipelines.settings.generate``), which stays the single source of defaults and of
the comments users read; a test fails when the two disagree.
"""

from __future__ import annotations

from .section import Section, plain
from .sections import Settings

__all__ = ["Section", "Settings", "plain"]
