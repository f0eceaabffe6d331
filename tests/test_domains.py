"""Every numeric setting has a declared domain (``pipelines/checks.py`` ``DOMAINS``), the shipped
profiles lie inside it, and a value outside it is refused by the check every command runs on its
config before any work (``validate_config``), naming the key."""

import pytest
import yaml

from conftest import ROOT
from pipelines.checks import DOMAINS, domain_of, in_domain, validate_config
from pipelines.config import load_config, merge
from pipelines.errors import ConfigError


def numeric_keys(node, prefix=""):
    """(path, value) of every number, or list of numbers / of number pairs, in a YAML tree."""
    for k, v in node.items():
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            yield from numeric_keys(v, f"{path}.")
        elif isinstance(v, bool) or v is None or isinstance(v, str):
            continue
        elif isinstance(v, (int, float)):
            yield path, v
        elif isinstance(v, list) and v and all(
            (isinstance(x, (int, float)) and not isinstance(x, bool)) or isinstance(x, list) for x in v
        ):
            yield path, v


DEFAULTS = dict(numeric_keys(yaml.safe_load((ROOT / "configs/default.yaml").read_text())))
BASE = load_config(None)

# a value outside each kind of domain, of the same type as the valid ones
OUTSIDE = {"count": -1, "positive_int": 0, "positive": 0.0, "nonneg": -0.5, "unit": 1.5, "open_unit": 1.0}


def outside(domain: str, valid):
    if domain == "finite_pair":
        return list(valid[:1])  # one number where two belong
    for suffix in ("_pairs", "_pair", "_list"):
        if domain.endswith(suffix):
            bad = OUTSIDE[domain[: -len(suffix)]]
            if suffix == "_pairs":
                return [[bad, bad]] + valid[1:]
            return [bad] + list(valid[1:])
    return OUTSIDE[domain]


def nested(path: str, value) -> dict:
    out: dict = {}
    node = out
    parts = path.split(".")
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value
    return out


def test_every_numeric_setting_declares_its_domain():
    assert len(DEFAULTS) > 250
    missing = [p for p in DEFAULTS if domain_of(p) is None]
    assert not missing, f"settings without a declared domain (add them to checks.DOMAINS): {missing}"
    # no pattern is dead: each matches some setting first
    used = {next(pat for pat, _ in DOMAINS if __import__("fnmatch").fnmatchcase(p, pat)) for p in DEFAULTS}
    assert {pat for pat, _ in DOMAINS} == used


@pytest.mark.parametrize("profile", ["default", "quick", "paper"])
def test_the_shipped_profiles_lie_inside_their_domains(profile):
    cfg = validate_config(load_config(profile))
    from pipelines.settings import plain

    for path, value in numeric_keys(plain(cfg)):
        if path in DEFAULTS:
            assert in_domain(value, domain_of(path)), (profile, path, value)


@pytest.mark.parametrize("path", [p for p in DEFAULTS if domain_of(p) != "finite"])
def test_a_value_outside_its_domain_is_refused_naming_the_key(path):
    bad = outside(domain_of(path), DEFAULTS[path])
    with pytest.raises(ConfigError, match=f"'{path.replace('.', '[.]')}'"):
        validate_config(merge(BASE, nested(path, bad), "test"))  # what every command does first


def test_domains_by_hand():
    assert domain_of("agent.lr") == "positive" and domain_of("evaluate.n_jobs") == "count"
    assert domain_of("detect.models.gru.dropout") == "unit" and domain_of("detect.models.gru.units") == "positive_int"
    assert in_domain([0.2, 0.3], "positive_pair") and not in_domain([0.2], "positive_pair")
    assert not in_domain([0.2, -0.3], "positive_pair") and in_domain([-30.0, 60.0], "finite_pair")
    assert in_domain([[18.0, 22.0], [9.0, 11.0]], "positive_pairs") and not in_domain([[18.0]], "positive_pairs")
    assert not in_domain(True, "count") and not in_domain(2.5, "count") and in_domain(0, "count")
    with pytest.raises(ConfigError, match="config key 'agent.lr' must be a number > 0, got -0.001"):
        validate_config(load_config(None, {"agent": {"lr": -0.001}}))
