import subprocess
import sys

import gymnasium
import numpy as np
import pandas as pd
import pytest
from sklearn.cluster import DBSCAN

from conftest import ROOT
from pipelines.config import load_config, merge
from pipelines.errors import ConfigError, DataError
from pipelines.sim import drowsiness
from pipelines.seeds import scenario_id
from pipelines.sim.controllers import IDMController
from pipelines.sim.core import BatchedSimulator, history_of, make_episode, observation_names
from pipelines.sim.dbscan import canonical, dbscan_labels
from pipelines.sim.env import LongitudinalBrakingEnv, VectorLongitudinalEnv
from pipelines.sim.radar import sense
from pipelines.sim.scenarios import Scenario, draw_scenario


def cfg_with(**sim):
    return load_config(None, {"sim": sim})


def test_stopping_distance_matches_friction_limit_plus_lag():
    cfg = cfg_with(radar={"mode": "ideal"}, drowsiness={"scripted": "off"})
    sim = BatchedSimulator(cfg, 1)
    sc = Scenario(0, "cruise", 400.0, 30.0, 0.5, 0.0, 99.0)
    sim.reset_slot(0, make_episode(sc, cfg))
    sim.ego_v[:] = 20.0
    start = sim.ego_x[0]
    while sim.ego_v[0] > 0:
        sim.step(np.array([0]))
    mu, g = cfg["sim"]["road"]["mu"], cfg["sim"]["road"]["gravity"]
    veh = cfg["sim"]["vehicle"]
    # first-order brake lag up to the friction cap c = mu m g / F_max: the deceleration lost while
    # the pressure builds is worth a delay tau * (1 + ln(1 - c) (1 - c) / c) at constant speed
    c = min(1.0, mu * veh["mass_kg"] * g / veh["max_brake_force_n"])
    tau = veh["brake_lag_s"]
    lag = tau * (1 + np.log(1 - c) * (1 - c) / c) if c < 1 else tau
    expected = 20.0 ** 2 / (2 * mu * g) + 20.0 * lag
    assert sim.ego_x[0] - start == pytest.approx(expected, rel=0.05)


def test_idm_behind_a_constant_speed_lead_never_collides():
    cfg = cfg_with(scenario={"kinds": ["cruise"], "weights": [1.0]})
    env = VectorLongitudinalEnv(16, cfg, seed=5)
    idm = IDMController(env.cfg)
    obs, _ = env.reset(seed=5)
    collisions, finished = 0, 0
    for _ in range(env.sim.n_decisions):
        obs, _, term, trunc, info = env.step(idm(obs))
        collisions += int(term.sum())
        finished += int((term | trunc).sum())
    assert finished == 16 and collisions == 0


def test_drowsy_executed_action_trails_the_chosen_one_by_exactly_delta_t():
    cfg = cfg_with(drowsiness={"scripted": "on", "delay_s": 0.5})
    env = LongitudinalBrakingEnv(cfg)
    env.reset(seed=1)
    delay = int(round(0.5 / cfg["sim"]["dt"]))
    chosen = np.random.default_rng(0).integers(0, 6, 60)
    executed = []
    for a in chosen:
        *_, info = env.step(int(a))
        executed.append(info["executed_action"])
        assert info["theta_detected"] == 1
    executed = np.array(executed)
    assert np.array_equal(executed[delay:], chosen[:-delay])
    assert np.all(executed[:delay] == 4)  # before any decision is old enough: coast
    alert = LongitudinalBrakingEnv(cfg_with(drowsiness={"scripted": "off"}))
    alert.reset(seed=1)
    assert [alert.step(int(a))[4]["executed_action"] for a in chosen[:10]] == chosen[:10].tolist()


def rollout(env, actions):
    out = []
    for a in actions:
        obs, r, term, trunc, info = env.step(a)
        out.append((np.asarray(obs).copy(), np.asarray(r).copy()))
    return out


def test_same_seed_same_trajectory_and_single_agrees_with_batched():
    actions = np.random.default_rng(2).integers(0, 6, (200, 3))
    cfg = load_config(None)
    a, b = VectorLongitudinalEnv(3, cfg, seed=9), VectorLongitudinalEnv(3, cfg, seed=9)
    a.reset(seed=9)
    b.reset(seed=9)
    for (oa, ra), (ob, rb) in zip(rollout(a, actions), rollout(b, actions)):
        assert np.array_equal(oa, ob) and np.array_equal(ra, rb)
    ideal = cfg_with(radar={"mode": "ideal"})
    vec = VectorLongitudinalEnv(3, ideal, seed=20)
    vec.reset(seed=20)
    batched = rollout(vec, actions[:150])
    for i in range(3):
        single = LongitudinalBrakingEnv(ideal)
        single.reset(seed=20 + i, options={"scenario_seed": scenario_id("train", 20, i)})
        for k, (obs, r) in enumerate(rollout(single, actions[:150, i])):
            if k > 0 and np.any(vec_done[i][:k]):
                break
            assert np.allclose(obs, batched[k][0][i]) and r == pytest.approx(float(batched[k][1][i]))


vec_done = {i: np.zeros(150, bool) for i in range(3)}  # episodes are 600 steps: no reset within 150


def test_registered_env_passes_check_env_in_a_fresh_interpreter():
    code = ("import gymnasium; from gymnasium.utils.env_checker import check_env; "
            "env = gymnasium.make('pipelines.sim:drowsy/LongitudinalBraking-v0'); "
            "check_env(env.unwrapped); print(env.observation_space.shape, env.action_space)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    width = len(observation_names(history_of(load_config(None))))  # the default observation's columns
    assert f"({width},) Discrete(6)" in res.stdout


def test_out_of_range_reading_lies_in_the_observation_box_for_a_long_range_radar():
    from pipelines.sim.core import OBS_SCALE
    from pipelines.sim.env import observation_space

    for reach in (100.0, 200.0, 300.0):
        cfg = load_config(None, {"sim": {"radar": {"range_m": reach, "mode": "ideal"}}})
        d, v, seen = sense(np.array([reach + 50.0]), np.array([15.0]), np.array([20.0]), None, cfg.sim.radar, 0.05)
        assert not seen[0] and d[0] == reach and v[0] == 0.0  # beyond range: the lead at the edge, no speed
        box = observation_space(cfg)
        assert box.high[2] >= d[0] / OBS_SCALE[2]
    assert observation_space(load_config(None, {"sim": {"radar": {"range_m": 300.0}}})).high[2] == 3.0


def test_dbscan_partitions_equal_sklearn_on_many_random_sets():
    rng = np.random.default_rng(0)
    for trial in range(300):
        n = int(rng.integers(1, 60))
        centres = rng.uniform(-5, 5, (int(rng.integers(1, 4)), 3))
        pts = centres[rng.integers(0, len(centres), n)] + rng.normal(0, rng.uniform(0.2, 1.5), (n, 3))
        eps, ms = float(rng.uniform(0.3, 1.5)), int(rng.integers(1, 6))
        ours = dbscan_labels(pts, np.ones(n, dtype=bool), eps, ms)
        ref = DBSCAN(eps=eps, min_samples=ms).fit(pts).labels_
        assert canonical(ours) == canonical(ref), trial
        assert np.array_equal(ours, ref)  # same algorithm, same visiting order: same label names too


def test_every_step_names_its_phase():
    # each reward term's value is checked from hand-built states in test_reward_terms.py
    env = VectorLongitudinalEnv(32, seed=3)
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(120):
        actions = rng.integers(0, 6, 32)
        obs, r, term, trunc, info = env.step(actions)
        expected = np.where(actions == 5, "acceleration", np.where(actions == 4, "following", "braking"))
        impaired = info["executed_action"] != info["chosen_action"]
        assert np.array_equal(info["phase"][~impaired], expected[~impaired])


def test_radar_estimate_error_is_within_target():
    cfg = load_config(None)
    rng = np.random.default_rng(0)
    gap = rng.uniform(5, 90, 4000)
    v_ego, v_lead = rng.uniform(0, 25, 4000), rng.uniform(0, 25, 4000)
    d, v, seen = sense(gap, v_ego, v_lead, rng, cfg["sim"]["radar"], cfg["sim"]["dt"])
    assert seen.mean() > 0.99
    err_d, err_v = d[seen] - gap[seen], v[seen] - (v_lead - v_ego)[seen]
    assert np.sqrt(np.mean(err_d ** 2)) <= 0.5 and np.sqrt(np.mean(err_v ** 2)) <= 0.3
    reach = cfg.sim.radar.range_m
    d0, v0, seen0 = sense(np.full(10, reach + 50.0), v_ego[:10], v_lead[:10], rng, cfg["sim"]["radar"], 0.05)
    assert not seen0.any() and np.all(d0 == reach) and np.all(v0 == 0.0)  # no lead in range: nothing ahead
    far = rng.uniform(100.0, reach, 500)  # a long-range radar reads a lead beyond 100 m as it is
    df, vf, seenf = sense(far, np.full(500, 20.0), np.full(500, 18.0), rng, cfg["sim"]["radar"], 0.05)
    assert seenf.mean() > 0.99 and np.sqrt(np.mean((df[seenf] - far[seenf]) ** 2)) <= 0.5
    assert np.sqrt(np.mean((vf[seenf] + 2.0) ** 2)) <= 0.3
    di, vi, _ = sense(gap[:5], v_ego[:5], v_lead[:5], rng, merge(cfg, {"sim": {"radar": {"mode": "ideal"}}}, "test").sim.radar, 0.05)
    assert np.array_equal(di, gap[:5])


@pytest.mark.parametrize("override, key", [
    ({"vehicle": {"mass_kg": 0.0}}, "sim.vehicle.mass_kg"),
    ({"road": {"mu": -0.1}}, "sim.road.mu"),
    ({"drowsiness": {"delay_s": 0.33}}, "sim.drowsiness.delay_s"),
    ({"reward": {"collision": -5.0}}, "sim.reward.collision"),
])
def test_physically_invalid_config_is_rejected(override, key):
    with pytest.raises(ConfigError, match=key):
        BatchedSimulator(cfg_with(**override), 1)


def test_timeline_source_and_its_errors(tmp_path):
    tl = pd.DataFrame({"time_s": [120.0, 132.0, 144.0, 156.0], "probability": [0.1, 0.9, 0.8, 0.2],
                       "decision": [0, 1, 1, 0]})
    path = tmp_path / "t.csv"
    tl.to_csv(path, index=False)
    det, true = drowsiness.from_timeline(drowsiness.load_timeline(path), 125.0, 20, 1.0, wrap=True)
    assert det[:7].tolist() == [0] * 7 and det[7:19].tolist() == [1] * 12
    with pytest.raises(DataError, match="too short for an episode"):
        drowsiness.from_timeline(drowsiness.load_timeline(path), 125.0, 60, 1.0)
    with pytest.raises(DataError, match="not found"):
        drowsiness.load_timeline(tmp_path / "missing.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(DataError, match="empty"):
        drowsiness.load_timeline(tmp_path / "empty.csv")


def test_scenarios_replay_from_their_seed():
    cfg = load_config(None)
    assert draw_scenario(42, cfg) == draw_scenario(42, cfg)
    kinds = {draw_scenario(s, cfg).kind for s in range(200)}
    assert kinds == set(cfg["sim"]["scenario"]["kinds"])


def test_stable_baselines3_trains_on_the_env_unchanged():
    sb3 = pytest.importorskip("stable_baselines3")
    env = gymnasium.make("pipelines.sim:drowsy/LongitudinalBraking-v0")
    model = sb3.DQN("MlpPolicy", env, learning_starts=100, buffer_size=2000, batch_size=32, seed=0, verbose=0)
    model.learn(total_timesteps=1300)  # more than one 60 s episode (600 decisions)
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(int(action))
    # what SB3 stored is our environment's own trajectory: replaying its actions on a fresh env
    # with the same seed gives the same observations, rewards and ends of episode
    buf = model.replay_buffer
    n = buf.pos if not buf.full else buf.buffer_size
    replay = gymnasium.make("pipelines.sim:drowsy/LongitudinalBraking-v0")
    obs, _ = replay.reset(seed=0)
    ends = 0
    for i in range(n):
        assert np.allclose(buf.observations[i, 0], obs, atol=1e-6), i
        a = int(buf.actions[i, 0, 0])
        obs, r, term, trunc, _ = replay.step(a)
        assert buf.rewards[i, 0] == pytest.approx(r, rel=1e-5, abs=1e-4), i
        # SB3 stores done = terminated or truncated and the truncations apart (it bootstraps on them)
        assert bool(buf.dones[i, 0]) == (term or trunc) and bool(buf.timeouts[i, 0]) == (trunc and not term), i
        assert np.allclose(buf.next_observations[i, 0], obs, atol=1e-6), i
        if term or trunc:
            ends += 1
            obs, _ = replay.reset()
    assert n >= 1299 and ends >= 1  # at least one episode ended inside the buffer


@pytest.mark.parametrize("drowsy_headway", [0.0, 0.5])
def test_catch_up_pays_the_metres_of_excess_gap_closed_and_zero_disables_it(drowsy_headway):
    cfg = cfg_with(reward={"catch_up": 2.0, "drowsy_headway_s": drowsy_headway})
    rw = cfg["sim"]["reward"]
    env = VectorLongitudinalEnv(16, cfg, seed=5)
    env.reset(seed=5)
    rng = np.random.default_rng(2)
    prev = None
    for _ in range(200):
        _, _, term, trunc, info = env.step(rng.integers(0, 6, 16))
        # the reward's band: the paper's d_max, widened by drowsy_headway_s x v while actions are delayed
        delayed = info["theta_true"].astype(bool) | rw["drowsy_band_always"]
        d_max = np.maximum(rw["d_min_floor_m"], (rw["headway_s"] + drowsy_headway * delayed) * info["ego_speed"])
        excess = np.maximum(info["gap"] - (d_max + rw["buffer_m"]), 0.0)
        assert np.allclose(info["d_max"], np.maximum(rw["d_min_floor_m"], rw["headway_s"] * info["ego_speed"])
                           + rw["buffer_m"])  # the reported (evaluation) band stays the paper's
        if prev is not None:
            same = ~(term | trunc) & ~done_before
            got = info["reward_terms"]["catch_up"][same]
            # catch_up_moving_only (default): nothing for closing on a stopped vehicle
            moving = (info["lead_speed"] > 0.5) | (not rw["catch_up_moving_only"])
            assert np.allclose(got, 2.0 * ((prev - excess) * moving)[same])
        prev, done_before = excess, term | trunc
    assert (info["reward_terms"]["catch_up"] != 0).any()
    off = VectorLongitudinalEnv(4, cfg_with(reward={"catch_up": 0.0}), seed=5)
    off.reset(seed=5)
    assert not off.step(np.full(4, 5))[4]["reward_terms"]["catch_up"].any()


def test_kernel_parameters_are_named_and_complete():
    """The compiled kernels read their parameters by name: every reward index is a ``sim.reward``
    key, the reward terms are the TERM rows, and the radar array is built in GEOM order."""
    from pipelines.config import load_config
    from pipelines.sim import radar
    from pipelines.sim.core import REWARD_TERMS, RW, TERM, VEH, BatchedSimulator

    cfg = load_config(None)
    assert {f.name for f in RW} <= set(cfg["sim"]["reward"])
    assert REWARD_TERMS == [t.name for t in TERM] and [int(t) for t in TERM] == list(range(len(TERM)))
    for enum in (RW, VEH, TERM, radar.GEOM):
        assert [int(f) for f in enum] == list(range(len(enum))), enum
    r = cfg["sim"]["radar"]
    geom = radar.geometry(r)
    assert geom[radar.GEOM.range_m] == r["range_m"]
    assert geom[radar.GEOM.half_hfov_rad] == pytest.approx(np.deg2rad(r["horizontal_fov_deg"]) / 2)
    sim = BatchedSimulator(cfg, 2, seed=0)
    assert sim._reward[RW.collision] == cfg["sim"]["reward"]["collision"]
    assert sim._vehicle[VEH.mass_kg] == cfg["sim"]["vehicle"]["mass_kg"]
