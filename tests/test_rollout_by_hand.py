"""run_episodes' headline metrics on a case worked by hand.

No drag, no rolling resistance, no actuator lag: a coasting ego keeps its speed exactly. The
highway_stop family with every range collapsed to one value: ego and lead at v = 30 m/s, gap
2.2 s x v = 66 m; at t_e = 10 s the lead cuts out and reveals a stopped vehicle at the same 66 m.
A policy that always coasts therefore
* hits it at t_e + 66 / 30 = 12.2 s (decision 244 at 0.05 s per decision);
* is below d_min = 2 s x 30 m/s = 60 m from the moment the gap falls under 60 m, i.e.
  (66 - 60) / 30 = 0.2 s after the event, until the collision: 2.0 s;
* before the event it follows at 66 m (above d_min, inside d_max = 70 m).
"""

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.rollout import run_episodes
from pipelines.sim.core import ACTION_NAMES

COAST = ACTION_NAMES.index("coast")


def hand_case(**vehicle):
    v = {"drag_coefficient": 0.0, "rolling_resistance": 0.0, "throttle_lag_s": 0.0, "brake_lag_s": 0.0}
    v.update(vehicle)
    return load_config(None, {"sim": {
        "vehicle": v,
        "radar": {"mode": "ideal"},
        "scenario": {"highway_stop": {"speed_mps": [30.0, 30.0], "headway_s": [2.2, 2.2],
                                      "reveal_fraction": [1.0, 1.0], "event_time_s": [10.0, 10.0]}},
    }})


def coast(obs):
    return np.full(len(obs), COAST)


def test_coasting_into_a_revealed_stopped_car():
    cfg = hand_case()
    step = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    rows, traces = run_episodes(cfg, coast, [0, 1], "alert", None, kinds=["highway_stop"], keep_traces=1)
    for r in rows:
        assert r["collision"] and not r["success_paper"] and not r["success_ours"]
        # below d_min from 10.2 s to the collision at 12.2 s: 2.0 s, give or take one decision step
        assert r["time_below_dmin_s"] == pytest.approx(2.0, abs=step + 1e-9)
        assert r["mean_brake"] == 0.0 and r["mean_throttle"] == 0.0 and r["brake_changes"] == 0.0
        assert r["rms_jerk"] == pytest.approx(0.0, abs=1e-9)  # constant speed until the impact
        assert r["min_ttc_s"] == pytest.approx(0.0, abs=step * 2)  # closing at 30 m/s onto 0 m
    gap = traces["gap"][:, 0]
    steps_alive = int(np.sum(~np.isnan(gap)))
    assert steps_alive == pytest.approx(12.2 / step, abs=1)  # the collision ends the episode at 12.2 s
    before = gap[: int(10.0 / step) - 1]
    assert np.allclose(before, 66.0, atol=1e-6)  # following at exactly 2.2 s x 30 m/s
    assert np.allclose(traces["ego_speed"][:steps_alive, 0], 30.0)


def test_braking_hard_at_the_reveal_stops_short():
    """The same case with full braking from the event on: the stopping distance v^2 / (2 mu g)
    = 900 / 17.66 = 51 m < 66 m, so no collision, and the time below d_min is finite."""
    cfg = hand_case()
    step = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    event = int(10.0 / step)
    t = {"k": 0}

    def brake_at_event(obs):
        t["k"] += 1
        return np.full(len(obs), ACTION_NAMES.index("brake 1.0") if t["k"] > event else COAST)

    rows, traces = run_episodes(cfg, brake_at_event, [0], "alert", None, kinds=["highway_stop"], keep_traces=1)
    (r,) = rows
    assert not r["collision"] and r["success_paper"]
    stopped_gap = traces["gap"][-1, 0]
    mu_g = cfg["sim"]["road"]["mu"] * cfg["sim"]["road"]["gravity"]
    assert stopped_gap == pytest.approx(66.0 - 30.0**2 / (2 * mu_g) - 30.0 * step, abs=1.0)


def test_each_robustness_setting_reaches_the_simulator(tmp_path, monkeypatch):
    """The robustness studies on a tiny case: every delay, impairment source and friction of the
    config is what the simulator was built with (spied on the simulator, not on our own tables)."""
    from pipelines.evaluate import robustness
    from pipelines.progress import SilentProgress
    from pipelines.sim.core import BatchedSimulator

    cfg = load_config(None, {"evaluate": {"robustness_scenarios": 3, "robustness_suites": ["paper"],
                                          "delays_s": [0.0, 0.25, 1.0], "frictions": {"dry": 0.9, "wet": 0.9, "snow": 0.15},
                                          "n_jobs": 1}})
    seen = []
    real_reset = BatchedSimulator.reset_slot

    def spy(self, i, episode, sense=True):
        real_reset(self, i, episode, sense)
        seen.append((self.delay * self.dt * self.k, self.cfg["sim"]["drowsiness"]["impairment_from"],
                     round(self.mu_g[i] / self.cfg["sim"]["road"]["gravity"], 6)))

    monkeypatch.setattr(BatchedSimulator, "reset_slot", spy)
    table = robustness(cfg, {"coast": coast}, None, tmp_path, SilentProgress())
    # the studies run in order (delays, impairment sources, frictions), three scenarios each; the
    # studies that do not vary a setting keep the profile's (delay 0.5 s, impairment "true", mu 0.9)
    chunks = [set(seen[i : i + 3]) for i in range(0, len(seen), 3)]
    assert [next(iter(c)) if len(c) == 1 else c for c in chunks] == [
        (0.0, "true", 0.9), (0.25, "true", 0.9), (1.0, "true", 0.9),
        (0.5, "detected", 0.9), (0.5, "true", 0.9),
        (0.5, "true", 0.9), (0.5, "true", 0.9), (0.5, "true", 0.15),
    ]
    assert len(table) == 3 + 2 + 3
    coast_rows = table[table.study == "road_mu"].set_index("value")
    assert set(coast_rows.index) == {"dry", "wet", "snow"}


def test_theta_provider_replays_detector_segments_and_keeps_parts_apart(tmp_path):
    """Crafted timelines of four subjects: each subject's detector flags a subject-specific
    pattern, so which recording a θ came from is visible. Drowsy episodes are the 30 s that end at
    a press, alert ones lie >= 300 s from every press; train and evaluate never share a subject;
    a scenario id replays the same segment."""
    import json
    from types import SimpleNamespace

    import pandas as pd

    from pipelines.timelines import theta_provider

    cfg = load_config(None)
    files = {}
    for k, subj in enumerate(["01F", "02M", "03F", "04M"]):
        t = np.round(np.arange(120.0, 3600.0, 0.5), 3)
        press = 1800.0 + 100 * k
        # the detector says 1 exactly in the 30 s before the press, 0 elsewhere; "truth" likewise
        dec = ((t > press - 30.0) & (t <= press)).astype(int)
        pd.DataFrame({"time_s": t, "probability": dec * 0.9, "decision": dec, "truth": dec}).to_csv(
            tmp_path / f"{subj}_1.csv", index=False)
        (tmp_path / f"{subj}_1.events.json").write_text(json.dumps([press]))
        files[f"{subj}_1.csv"] = {}
        files[f"{subj}_1.events.json"] = {}
    art = SimpleNamespace(path=tmp_path, manifest={"files": files})
    train, held = theta_provider(cfg, art, "train"), theta_provider(cfg, art, "evaluate")
    assert set(train.recordings).isdisjoint(held.recordings) and train.split == "by subject"
    assert set(train.recordings) | set(held.recordings) == {"01F_1", "02M_1", "03F_1", "04M_1"}
    n = train.n
    for seed in range(20):
        det, true = train(seed, "drowsy")
        assert true.tolist() == [1] * n
        assert det[-5:].tolist() == [1] * 5  # the segment ends at a press: the detector's flag is there
        alert_det, alert_true = held(seed, "alert")
        assert alert_true.tolist() == [0] * n and not alert_det.any()  # far from every press
        assert np.array_equal(train(seed, "drowsy")[0], det)  # the scenario id replays its segment
    assert train.pool_sizes["drowsy"] == 2 and held.pool_sizes["drowsy"] == 2
