"""sim.scenario.braked_start_share: paper-suite scenarios in which the ego starts held at rest by
the brake (README "Making the agent learn" 23., the stand-still behind a car that drives away)."""

import numpy as np

from pipelines.config import load_config
from pipelines.seeds import scenario_ids
from pipelines.sim.core import ACTION_NAMES, FULL_THROTTLE, observation_of, observation_scale, start_batch
from pipelines.sim.scenarios import PAPER_KINDS, draw_scenario


def _share(p: float):
    return load_config(None, {"sim": {"scenario": {"braked_start_share": p}}})


def test_the_share_draws_on_its_own_stream_and_leaves_every_scenario_as_it_was():
    ids = scenario_ids("tuning", 0, 400)
    off, on = _share(0.0), _share(0.4)
    before = [draw_scenario(i, off) for i in ids]
    after = [draw_scenario(i, on) for i in ids]
    assert not any(sc.braked_start for sc in before)
    for a, b in zip(before, after):  # only the flag may differ: no draw of the scenario moved
        assert {**a.to_dict(), "braked_start": None} == {**b.to_dict(), "braked_start": None}
    paper = [sc.braked_start for sc in after if sc.kind in PAPER_KINDS]
    stress = [sc.braked_start for sc in after if sc.kind not in PAPER_KINDS]
    assert stress and not any(stress)  # the stress families follow at speed: never a braked start
    # about 40 % of ~200 paper-suite scenarios (binomial sd ~3.5 %)
    assert 0.3 < np.mean(paper) < 0.5
    assert [draw_scenario(i, on).braked_start for i in ids] == [sc.braked_start for sc in after]


def test_a_braked_start_is_observed_as_a_stop_leaves_the_car_and_holds_it_through_the_delay():
    ids = scenario_ids("tuning", 0, 60)
    names = observation_of(_share(0.0))
    col = {n: j for j, n in enumerate(names)}
    scale = observation_scale(names)
    for p, held in ((1.0, True), (0.0, False)):
        cfg = _share(p)
        sim = start_batch(cfg, ids, "drowsy", kinds=["start_from_rest"])
        obs = sim.observe() * scale  # in the simulator's units
        previous = ACTION_NAMES.index("brake 1.0" if held else "coast")
        assert np.allclose(obs[:, col["prev_action"]], previous)
        assert np.allclose(obs[:, col["brake_applied"]], 1.0 if held else 0.0)
        assert np.allclose(obs[:, col["command_10_ago"]], -1.0 if held else 0.0)
        # full throttle from the first decision: the drowsy delay executes the queue first, so a
        # braked start keeps the brake on and the car at rest for the whole delay
        applied, speed = [], []
        for _ in range(sim.delay):
            sim.step(np.full(len(ids), FULL_THROTTLE))
            applied.append(sim.brk.copy())
            speed.append(sim.ego_v.copy())
        if held:
            assert np.min(applied) > 0.99 and np.max(speed) < 1e-6
        else:
            assert np.max(applied) < 1e-9


def test_a_braked_start_drives_off_once_the_queue_has_run_out():
    ids = scenario_ids("tuning", 0, 60)
    sim = start_batch(_share(1.0), ids, "drowsy", kinds=["start_from_rest"])
    for _ in range(sim.delay + 40):
        sim.step(np.full(len(ids), FULL_THROTTLE))
    assert np.all(sim.brk < 0.01) and np.all(sim.ego_v > 1.0)
