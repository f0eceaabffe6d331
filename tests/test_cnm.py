from fractions import Fraction

import numpy as np
import pytest

from pipelines.cnm import CNM, by_name, enumerate_configs
from pipelines.config import load_config
from pipelines.errors import ConfigError

PAPER = ["C6400_N6_M72", "C10240_N2_M50", "C5120_N6_M60", "C6144_N7_M75", "C5120_N11_M80", "C7680_N6_M80",
         "C6400_N5_M65", "C6144_N6_M70", "C5120_N9_M75", "C9600_N13_M95", "C6144_N151_M99", "C12800_N21_M99",
         "C9600_N61_M99"]


@pytest.fixture(scope="module")
def configs():
    return {c.name: c for c in enumerate_configs(load_config(None))}


def test_enumeration_contains_every_configuration_the_paper_names(configs):
    assert len(configs) == 66
    assert set(PAPER) <= set(configs)
    for c in configs.values():
        assert 0 < c.M < 1 and (c.M * 100).denominator == 1
        assert c.M == Fraction(c.C * c.N - c.L, (c.N - 1) * c.C)
        assert c.C % 128 == 0 and 40 <= c.C // 128 <= 120 and 2 <= c.N <= 200


@pytest.mark.parametrize("name", PAPER)
def test_capsules_tile_the_window_exactly(configs, name):
    c = configs[name]
    s = c.starts()
    assert len(s) == c.N and s[0] == 0 and s[-1] + c.C == c.L == 15360
    exact = np.array([float(k * c.step) for k in range(c.N)])
    assert np.all(np.abs(s - exact) <= 0.5)  # round half up of the exact positions
    steps = np.diff(s)
    assert steps.max() - steps.min() <= 1
    assert Fraction(c.C) - c.step == c.M * c.C  # consecutive capsules overlap by exactly M


def test_rounding_rule_where_the_step_is_fractional(configs):
    c = configs["C6144_N151_M99"]  # step 61.44 samples
    assert c.step == Fraction(9216, 150)
    assert c.starts()[:4].tolist() == [0, 61, 123, 184]  # 61.44, 122.88, 184.32
    half = CNM(C=10, N=3, M=Fraction(9, 20), L=21)  # step 5.5: a tie rounds up
    assert half.starts().tolist() == [0, 6, 11]


def test_ranges_and_precision_come_from_config():
    cfg = load_config(None, {"cnm": {"capsule_s": [60, 80], "capsules": [2, 10]}})
    names = [c.name for c in enumerate_configs(cfg)]
    assert names and all(60 * 128 <= int(n.split("_")[0][1:]) <= 80 * 128 for n in names)
    one_decimal = enumerate_configs(load_config(None, {"cnm": {"decimals": 1}}))
    assert {c.name for c in one_decimal} < {c.name for c in enumerate_configs(load_config(None))} | {
        c.name for c in one_decimal}
    assert all((c.M * 10).denominator == 1 for c in one_decimal)
    with pytest.raises(ConfigError, match="cnm.capsules"):
        enumerate_configs(load_config(None, {"cnm": {"capsules": [1, 10]}}))


def test_unknown_name_lists_nearest():
    with pytest.raises(ConfigError, match=r"unknown CNM configuration 'C6400_N6_M73'; nearest valid: C6400_N6_M72"):
        by_name(["C6400_N6_M73"], load_config(None))


def test_list_prints_table_without_computing(tmp_path):
    from helpers import drowsy

    res = drowsy("--artifacts", tmp_path / "art", "sweep-configs", "--list", "--all")  # in this process
    assert res.returncode == 0, res.stderr
    assert "C6400_N6_M72" in res.stdout and "66 configuration(s)" in res.stdout
    assert "step" in res.stdout and not (tmp_path / "art").exists()
