"""The detector as an alarm (pipelines/alarm.py): alarms, episodes, false alarms per alert
hour, and the circular-shift chance test, on timelines made by hand."""

import numpy as np
import pandas as pd
import pytest

from pipelines import alarm
from pipelines.config import load_config

RULE = load_config(None)["alarm"]


def test_an_alarm_needs_consecutive_flags_and_respects_the_refractory_period():
    t = np.arange(0, 1000, 10.0)
    theta = np.zeros(t.size, int)
    theta[[5]] = 1  # a lone flag: no alarm
    theta[20:40] = 1  # 200 s of flags: one alarm at the second, the next after the refractory period
    theta[60:62] = 1
    got = alarm.raise_alarms(t, theta, consecutive=2, refractory_s=120).tolist()
    assert got == [210.0, 330.0, 610.0]
    assert alarm.raise_alarms(t, theta, consecutive=1, refractory_s=0)[:2].tolist() == [50.0, 200.0]


def timeline(hours, episodes, flags):
    t = np.arange(120.0, hours * 3600, 12.0)
    d = np.zeros(t.size, int)
    for a, b in flags:
        d[(t >= a) & (t < b)] = 1
    return pd.DataFrame({"time_s": t, "decision": d}), episodes


def test_episodes_delays_and_false_alarms_are_counted_where_they_happen():
    eps = [(1000.0, 1200.0), (4000.0, 4150.0)]
    # flagged from 1068 s (the 12-s grid), alarm on the second flag: 80 s into the first episode; the
    # second episode missed; one alarm in alert driving
    tl, _ = timeline(2, eps, [(1060.0, 1100.0), (6000.0, 6050.0)])
    al = alarm.raise_alarms(tl.time_s.to_numpy(), tl.decision.to_numpy(), consecutive=2, refractory_s=120)
    s = alarm.score(tl.time_s.to_numpy(), al, eps, RULE)
    assert s["episodes"] == 2 and s["detected"] == 1 and s["delays"][0] == pytest.approx(80.0)
    assert s["false_alarms"] == 1
    # alert time: the recording minus 300 s either side of each episode
    expected = (tl.time_s.size - sum(((tl.time_s >= a - 300) & (tl.time_s <= b + 300)).sum() for a, b in eps)) * 12
    assert s["alert_h"] == pytest.approx(expected / 3600)


def test_a_detector_that_sees_the_episodes_beats_its_own_flags_shifted_in_time():
    rng = np.random.default_rng(0)
    good, blind = {}, {}
    for r in range(6):
        eps = [(float(a), float(a) + 180) for a in np.sort(rng.choice(np.arange(900, 6600, 600), 5, replace=False))]
        good[f"S{r:02d}_1"] = timeline(2, eps, [(a + 30, b) for a, b in eps])
        # the same number of flags, at random times
        starts = rng.uniform(600, 7000, 5)
        blind[f"S{r:02d}_1"] = timeline(2, eps, [(s, s + 150) for s in starts])
    rule = load_config(None, {"alarm": {"shuffles": 200, "bootstrap": 200}}).alarm
    g, b = alarm.evaluate(good, rule, 0), alarm.evaluate(blind, rule, 0)
    assert g["detected_fraction"] == 1.0 and g["false_alarms_per_h"] == 0.0
    assert g["median_delay_s"] == pytest.approx(48.0)  # first flag on the 12-s grid at onset + 36 s, the second 12 s on
    assert g["p_value_vs_shifted"] < 0.01 < b["p_value_vs_shifted"]
    lo, hi = g["detected_fraction_ci95"]
    assert lo <= g["detected_fraction"] <= hi
    assert "Drowsy episodes detected" in alarm.markdown(g, "a test")
