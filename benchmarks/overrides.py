"""``--set KEY=VALUE`` for the benchmark scripts: dotted config keys, values read as YAML."""

from __future__ import annotations

import yaml


def parse_sets(items: list[str], sep: str = "=") -> dict:
    """``["agent.gamma=0.95", "sim.dt=0.1"]`` -> ``{"agent": {"gamma": 0.95}, "sim": {"dt": 0.1}}``."""
    overrides: dict = {}
    for item in items:
        key, _, value = item.partition(sep)
        *parents, leaf = key.split(".")
        node = overrides
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = yaml.safe_load(value)
    return overrides
