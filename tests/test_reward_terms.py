"""Each reward term from a hand-built state (replaces the tautological "terms sum to the reward").

A state is written into a one-slot simulator (ego speed, gap, a constant lead speed, the
previous brake command, the previous excess gap, θ); one decision step is taken; each term is
checked against the paper's definition (and ours, for the terms beyond it) evaluated by hand on
the step's resulting gap and speed, with the config's weights. Every branch is reached: unsafe
/ safe / beyond the band, the drowsy band, smooth braking, start shaping, lagging, catch-up,
collision and completion.
"""

import numpy as np
import pytest

from pipelines.config import load_config
from pipelines.sim.core import ACTION_NAMES, BatchedSimulator, Episode
from pipelines.sim.scenarios import draw_scenario

# the band's two widths by hand: the default gives every driver the drowsy band
# (drowsy_band_always), so these states pin it to the driver's state (the switch: below)
CFG = load_config(None, {"sim": {"reward": {"drowsy_band_always": False}}})
RW = CFG["sim"]["reward"]
BRAKE_07, BRAKE_10, COAST, THROTTLE = (ACTION_NAMES.index(n) for n in ("brake 0.7", "brake 1.0", "coast", "full throttle"))


def step_from(v, gap, lead_v, action, prev_brake=0.0, prev_excess=0.0, drowsy=False, t=0, cfg=CFG):
    sim = BatchedSimulator(cfg, 1)
    n = sim.n_decisions
    theta = np.full(n, int(drowsy), dtype=np.int8)
    sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, float(lead_v)), theta, theta))
    length = cfg["sim"]["vehicle"]["length_m"]
    sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, v, gap + length
    sim.prev_brake_cmd[0], sim.prev_excess[0], sim.t[0] = prev_brake, prev_excess, t
    sim.history[0] = action  # no decision queued from before: the delay replays this one
    _, reward, term, trunc, info = sim.step(np.array([action]))
    terms = {k: float(v[0]) for k, v in info["reward_terms"].items()}
    return terms, float(info["gap"][0]), float(info["ego_speed"][0]), bool(term[0]), bool(trunc[0])


def band(v, drowsy=False):
    """The reward's d_min / d_max by hand: two-second rule, 5 m floor, 10 m buffer; the drowsy
    band adds drowsy_headway_s of headway while the actions are delayed."""
    lo = max(RW["d_min_floor_m"], (RW["headway_s"] + RW["drowsy_headway_s"] * drowsy) * v)
    return lo, lo + RW["buffer_m"]


def test_too_close_and_a_hard_brake_change():
    terms, g, v, _, _ = step_from(v=20.0, gap=30.0, lead_v=20.0, action=BRAKE_07)
    assert g < band(v)[0]  # 30 m at 20 m/s is inside the two-second rule's 40 m
    assert terms["unsafe_distance"] == -RW["unsafe_distance"] == -2.0
    assert terms["safe_distance"] == 0.0
    assert terms["pressure_change"] == pytest.approx(-0.7 * RW["pressure_change"])  # |0.7 - 0|
    assert terms["smooth_braking"] == 0.0  # a 0.7 jump is not smooth (threshold 0.3)
    assert terms["collision"] == terms["completion"] == terms["lagging"] == 0.0


def test_inside_the_band_pays_and_the_drowsy_band_moves_it():
    terms, g, v, _, _ = step_from(v=20.0, gap=45.0, lead_v=20.0, action=COAST)
    lo, hi = band(v)
    assert lo <= g <= hi and terms["safe_distance"] == RW["safe_distance"] == 2.0
    assert terms["unsafe_distance"] == terms["pressure_change"] == 0.0
    # the same gap while the actions are delayed: d_min = 2.5 s x 20 m/s = 50 m > 45 m
    drowsy, g, v, _, _ = step_from(v=20.0, gap=45.0, lead_v=20.0, action=COAST, drowsy=True)
    assert g < band(v, drowsy=True)[0]
    assert drowsy["unsafe_distance"] == -2.0 and drowsy["safe_distance"] == 0.0
    # the default (drowsy_band_always): an alert driver gets the drowsy band too
    default = load_config(None)
    assert default["sim"]["reward"]["drowsy_band_always"] is True
    alert, *_ = step_from(v=20.0, gap=45.0, lead_v=20.0, action=COAST, cfg=default)
    assert alert["unsafe_distance"] == -2.0 and alert["safe_distance"] == 0.0


def test_smooth_braking_while_closing():
    terms, g, v, _, _ = step_from(v=20.0, gap=45.0, lead_v=15.0, action=BRAKE_07, prev_brake=0.7)
    assert terms["pressure_change"] == 0.0  # the same command as before
    assert terms["smooth_braking"] == RW["smooth_braking"] == 0.5  # braking, |Δp| <= 0.3, closing
    opening, *_ = step_from(v=15.0, gap=45.0, lead_v=20.0, action=BRAKE_07, prev_brake=0.7)
    assert opening["smooth_braking"] == 0.0  # not closing on the lead: no reward for braking


def test_lagging_and_catch_up_behind_a_moving_lead():
    prev = 80.0 - band(20.0)[1]  # 30 m beyond d_max before the step
    terms, g, v, _, _ = step_from(v=20.0, gap=80.0, lead_v=20.0, action=THROTTLE, prev_excess=prev)
    lo, hi = band(v)
    assert g > hi + RW["lagging_margin_m"] and terms["lagging"] == -RW["lagging"] == -1.0
    assert terms["catch_up"] == pytest.approx(RW["catch_up"] * (prev - (g - hi)))
    assert terms["catch_up"] > 0  # throttle closed some of the excess gap
    braking, g2, v2, _, _ = step_from(v=20.0, gap=80.0, lead_v=20.0, action=BRAKE_10, prev_excess=prev)
    assert braking["catch_up"] < 0  # falling further behind costs what closing pays


def test_start_shaping_only_behind_a_moving_lead():
    go, *_ = step_from(v=0.0, gap=30.0, lead_v=5.0, action=THROTTLE)
    wait, *_ = step_from(v=0.0, gap=30.0, lead_v=5.0, action=COAST)
    assert go["start"] == RW["start_bonus"] and wait["start"] == -RW["idle_penalty"]
    stopped, *_ = step_from(v=0.0, gap=30.0, lead_v=0.0, action=COAST)
    assert stopped["start"] == 0.0  # never a push towards a stopped lead


def test_collision_and_completion():
    terms, g, _, term, trunc = step_from(v=20.0, gap=0.5, lead_v=0.0, action=COAST)
    assert term and not trunc and g <= 0 and terms["collision"] == -RW["collision"] == -500.0
    sim = BatchedSimulator(CFG, 1)
    terms, g, _, term, trunc = step_from(v=20.0, gap=45.0, lead_v=20.0, action=COAST, t=sim.n_decisions - 1)
    assert trunc and not term and terms["completion"] == RW["completion_bonus"] == 100.0


def test_approach_decel_makes_a_fast_approach_too_close_by_idms_dynamic_gap():
    """sim.reward.approach_decel_mps2 (IDM's v dv / 2 sqrt(ab)): 50 m behind a lead 6 m/s slower
    at 20 m/s is inside the static band (d_min 40 m, d_max 50 m) and pays safe_distance; with the
    term d_min grows by 20 x 6 / (2 x 2.24) = 26.8 m, so the same step is unsafe. The same gap at
    the lead's speed is not closing and keeps the static band; catch_up keeps it too."""
    ad = 2.24
    on = load_config(None, {"sim": {"reward": {"drowsy_band_always": False, "approach_decel_mps2": ad}}})
    off = load_config(None, {"sim": {"reward": {"drowsy_band_always": False, "approach_decel_mps2": 0.0}}})
    static, g, v, _, _ = step_from(v=20.0, gap=49.0, lead_v=14.0, action=COAST, cfg=off)
    lo, hi = band(v)
    assert lo <= g <= hi and static["safe_distance"] == 2.0 and static["unsafe_distance"] == 0.0
    fast, g, v, _, _ = step_from(v=20.0, gap=49.0, lead_v=14.0, action=COAST, cfg=on)
    assert g < lo + v * (v - 14.0) / (2 * ad)  # by hand: the dynamic d_min
    assert fast["unsafe_distance"] == -2.0 and fast["safe_distance"] == 0.0
    # no closing, no growth: the static band's verdict
    level, *_ = step_from(v=20.0, gap=45.0, lead_v=20.0, action=COAST, cfg=on)
    assert level["safe_distance"] == 2.0 and level["unsafe_distance"] == 0.0
    # catch_up is paid on the static d_max, the same with the term on or off
    far_off, *_ = step_from(v=20.0, gap=90.0, lead_v=14.0, action=COAST, prev_excess=41.0, cfg=off)
    far_on, *_ = step_from(v=20.0, gap=90.0, lead_v=14.0, action=COAST, prev_excess=41.0, cfg=on)
    assert far_on["catch_up"] == pytest.approx(far_off["catch_up"]) and far_on["catch_up"] != 0.0
