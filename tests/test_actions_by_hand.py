"""The numbers that decide, checked where they are computed, on cases worked by hand.

* The action table: each of the paper's six actions, named, gives the deceleration its brake
  pressure (or throttle) implies on a car with no drag, no rolling resistance and no lag: brake
  p -> min(p x 14,000 N, mu m g) / 1,400 kg, full throttle at 30 m/s -> min(4,500 N, 110 kW /
  30 m/s) / 1,400 kg. Swapping two rows of the table (with their names left) fails here.
* Success "ours" needs keeping up: an ego that never moves behind a cruising lead has no
  collision (paper success) but fails ours; IDM behind the same lead keeps up. Dropping the
  keep-up clause from ``run_episodes`` fails here.
"""

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.rollout import run_episodes
from pipelines.sim.core import ACTION_NAMES, start_batch
from pipelines.sim.controllers import make_baseline


def flat_car(**sim):
    v = {"drag_coefficient": 0.0, "rolling_resistance": 0.0, "throttle_lag_s": 0.0, "brake_lag_s": 0.0}
    return load_config(None, {"sim": {
        "vehicle": v,
        "radar": {"mode": "ideal"},
        "scenario": {"highway_stop": {"speed_mps": [30.0, 30.0], "headway_s": [2.2, 2.2],
                                      "reveal_fraction": [1.0, 1.0], "event_time_s": [14.0, 14.0]}},
        **sim,
    }})


@pytest.mark.parametrize(
    "name, accel",
    [
        ("brake 1.0", -min(14000.0, 0.9 * 9.81 * 1400.0) / 1400.0),
        ("brake 0.7", -0.7 * 14000.0 / 1400.0),
        ("brake 0.4", -0.4 * 14000.0 / 1400.0),
        ("brake 0.2", -0.2 * 14000.0 / 1400.0),
        ("coast", 0.0),
        ("full throttle", min(4500.0, 110000.0 / 30.0) / 1400.0),
    ],
)
def test_each_named_action_gives_its_hand_worked_acceleration(name, accel):
    cfg = flat_car()
    sim = start_batch(cfg, [0], "alert", kinds=["highway_stop"])
    a = ACTION_NAMES.index(name)
    v0 = sim.ego_v[0]
    assert v0 == pytest.approx(30.0)
    sim.step(np.array([a]))
    # one decision step of dt = 0.05 s: the speed changes by accel x dt (throttle: the power cap
    # is taken at the step's starting speed, so within a few mm/s)
    assert (sim.ego_v[0] - v0) / sim.step_s == pytest.approx(accel, abs=0.02)


def test_brake_pressures_are_ordered_by_name():
    """The four brake actions decelerate in the order of their names, strictly."""
    cfg = flat_car()
    drops = []
    for name in ("brake 0.2", "brake 0.4", "brake 0.7", "brake 1.0"):
        sim = start_batch(cfg, [0], "alert", kinds=["highway_stop"])
        for _ in range(5):
            sim.step(np.array([ACTION_NAMES.index(name)]))
        drops.append(30.0 - sim.ego_v[0])
    assert np.all(np.diff(drops) > 0.1)


def test_standing_still_behind_a_cruising_lead_is_no_collision_but_no_success():
    cfg = flat_car()
    seeds = [0, 1, 2]

    def stand(obs):
        return np.full(len(obs), ACTION_NAMES.index("brake 1.0"))

    rows, _ = run_episodes(cfg, stand, seeds, "alert", None, kinds=["cruise"])
    for r in rows:
        assert r["lead_distance_m"] > 50.0 and r["ego_distance_m"] == pytest.approx(0.0, abs=1e-9)
        assert r["success_paper"] and not r["kept_up"] and not r["success_ours"]
    keeper, _ = run_episodes(cfg, make_baseline("idm", cfg), seeds, "alert", None, kinds=["cruise"])
    for r in keeper:
        assert r["ego_distance_m"] >= 0.8 * r["lead_distance_m"]
        assert r["success_paper"] and r["kept_up"] and r["success_ours"]
