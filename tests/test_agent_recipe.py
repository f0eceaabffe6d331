"""The agent recipe's components, each on a case worked by hand or against its definition:
the danger term and the gated smooth-braking bonus, catch-up only behind a moving lead, the
pending-action observation, DQfD's large-margin loss and its demonstrations, selection by the
worst family, and the one-line errors of every new setting."""

import numpy as np
import pytest
import torch

from pipelines.config import load_config, merge
from pipelines.errors import DrowsyError
from pipelines.sim.core import ACTIONS, ACTION_NAMES, BatchedSimulator, Episode, observation_names, observation_of
from pipelines.sim.scenarios import draw_scenario

BRAKE_02, BRAKE_10, COAST, THROTTLE = (ACTION_NAMES.index(n) for n in ("brake 0.2", "brake 1.0", "coast", "full throttle"))


def cfg_with(**reward):
    return load_config(None, {"sim": {"reward": reward, "radar": {"mode": "ideal"}}})


def step_from(cfg, v, gap, lead_v, action, prev_brake=0.0, prev_excess=0.0):
    sim = BatchedSimulator(cfg, 1)
    theta = np.zeros(sim.n_decisions, dtype=np.int8)
    sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, float(lead_v)), theta, theta))
    length = cfg["sim"]["vehicle"]["length_m"]
    sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, v, gap + length
    sim.prev_brake_cmd[0], sim.prev_excess[0] = prev_brake, prev_excess
    _, _, _, _, info = sim.step(np.array([action]))
    terms = {k: float(x[0]) for k, x in info["reward_terms"].items()}
    return terms, float(info["gap"][0]), float(info["ego_speed"][0])


def test_required_deceleration_term_by_hand():
    cfg = cfg_with(required_decel=3.0, required_decel_from=0.3)
    mu_g = cfg["sim"]["road"]["mu"] * cfg["sim"]["road"]["gravity"]
    # closing at 12 m/s on a 20 m gap: v_rel^2 / 2d = 144 / 40 = 3.6 m/s^2 = 0.41 mu g (before the step)
    terms, g, v = step_from(cfg, v=25.0, gap=20.0, lead_v=13.0, action=BRAKE_10)
    need = (v - 13.0) ** 2 / (2 * g) / mu_g
    assert need > 0.3
    assert terms["required_decel"] == pytest.approx(-3.0 * (need - 0.3), rel=1e-9)
    # opening gap, or the need below the threshold: nothing
    assert step_from(cfg, v=20.0, gap=20.0, lead_v=25.0, action=COAST)[0]["required_decel"] == 0.0
    assert step_from(cfg, v=20.0, gap=60.0, lead_v=18.0, action=COAST)[0]["required_decel"] == 0.0
    # capped at 2 (a collision-bound state does not dwarf the collision penalty itself)
    assert step_from(cfg, v=30.0, gap=2.0, lead_v=0.0, action=COAST)[0]["required_decel"] == pytest.approx(-6.0)
    # weight 0 (the paper's reward, configs/paper.yaml) switches it off
    off = cfg_with(required_decel=0.0)
    assert step_from(off, v=25.0, gap=20.0, lead_v=13.0, action=BRAKE_10)[0]["required_decel"] == 0.0


def test_jerk_term_is_the_squared_jerk_of_the_decision_steps_accelerations():
    cfg = cfg_with(jerk=0.5, jerk_scale_mps3=10.0)
    sim = BatchedSimulator(cfg, 1)
    theta = np.zeros(sim.n_decisions, dtype=np.int8)
    sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, 20.0), theta, theta))
    length = cfg["sim"]["vehicle"]["length_m"]
    sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, 20.0, 60.0 + length
    speeds, paid = [20.0], []
    for action in (COAST, THROTTLE, THROTTLE, BRAKE_10, COAST):
        _, _, _, _, info = sim.step(np.array([action]))
        speeds.append(float(info["ego_speed"][0]))
        paid.append(float(info["reward_terms"]["jerk"][0]))
    # by hand, as the evaluation measures it: accelerations of the decision steps, their differences
    step_s = cfg["sim"]["dt"] * cfg["sim"]["decision_every"]
    acc = np.diff(speeds) / step_s
    jerk = np.diff(acc) / step_s
    assert paid[0] == 0.0  # no previous acceleration on an episode's first step
    assert paid[1:] == pytest.approx(list(-0.5 * (jerk / 10.0) ** 2), rel=1e-9)
    assert min(paid[1:]) < -0.01  # throttle and the brake pedal both move it
    # throttle on and off is not a brake-pressure change: the paper's beta term does not see it
    _, _, _, _, info = sim.step(np.array([THROTTLE]))
    assert info["reward_terms"]["pressure_change"][0] == 0.0 and info["reward_terms"]["jerk"][0] < 0.0
    # weight 0 (the default, and the paper's reward) switches it off
    assert step_from(cfg_with(jerk=0.0), v=20.0, gap=60.0, lead_v=20.0, action=THROTTLE)[0]["jerk"] == 0.0


def test_jerk_is_not_charged_for_braking_that_danger_calls_for_when_gated():
    """After a cut-in (25 m/s closing on 13 m/s, 20 m apart) full braking is what the danger
    term asks for: gated (the default), the jerk of starting it is free; ungated it is charged."""

    def onset(cfg):
        sim = BatchedSimulator(cfg, 1)
        theta = np.zeros(sim.n_decisions, dtype=np.int8)
        sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, 13.0), theta, theta))
        sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, 25.0, 20.0 + cfg["sim"]["vehicle"]["length_m"]
        sim.step(np.array([COAST]))
        _, _, _, _, info = sim.step(np.array([BRAKE_10]))
        return info["reward_terms"]

    gated = onset(cfg_with(jerk=0.5, jerk_only_when_safe=True))
    assert gated["required_decel"][0] < 0.0  # the danger is there
    assert gated["jerk"][0] == 0.0
    assert onset(cfg_with(jerk=0.5, jerk_only_when_safe=False))["jerk"][0] < -0.01


def test_jerk_gate_hold_keeps_the_gate_shut_after_the_danger_clears():
    """A cut-in braked out and released: with jerk_gate_hold_s 0 the term is charged from the
    first step without danger; with a 0.5 s hold (10 decision steps at 20 Hz) not before the
    11th step after the last danger step, and then exactly as ungated (the same trajectory)."""

    def episode(**gate):
        cfg = cfg_with(jerk=0.5, **gate)
        sim = BatchedSimulator(cfg, 1)
        theta = np.zeros(sim.n_decisions, dtype=np.int8)
        sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, 13.0), theta, theta))
        sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, 25.0, 20.0 + cfg["sim"]["vehicle"]["length_m"]
        danger, jerk = [], []
        for action in [COAST] + [BRAKE_10] * 12 + [COAST] * 20:  # the closing resumes after ~23 coasting steps
            _, _, _, _, info = sim.step(np.array([action]))
            danger.append(info["reward_terms"]["required_decel"][0] < 0)
            jerk.append(float(info["reward_terms"]["jerk"][0]))
        return np.array(danger), np.array(jerk)

    danger, ungated = episode(jerk_only_when_safe=False)
    last = int(np.flatnonzero(danger)[-1])
    assert danger[:2].all() and not danger[last + 1 :].any()  # braking hard clears the danger
    _, at_once = episode(jerk_gate_hold_s=0.0)
    _, held = episode(jerk_gate_hold_s=0.5)
    steps = np.arange(len(danger))
    calm_at_once = ~danger
    calm_held = steps > last + 10
    assert (at_once[~calm_at_once] == 0).all() and at_once[calm_at_once] == pytest.approx(ungated[calm_at_once])
    assert (held[~calm_held] == 0).all() and held[calm_held] == pytest.approx(ungated[calm_held])
    # the hold spares charges that the gate alone lets through (the ramp and the release)
    assert at_once[~calm_held & calm_at_once].sum() < -0.01


@pytest.mark.parametrize("drowsy", [False, True])
def test_drowsy_band_always_is_the_drowsy_band_for_every_driver(drowsy):
    """The cautious band two ways: the two-second rule at 2.5 s, or the default 2.0 + 0.5 s with
    drowsy_band_always. Every reward term agrees step by step (random actions, alert or drowsy
    driver); the reported d_min stays the paper's 2.0 s in the second. Without the switch an
    alert driver's band is 2.0 s, and the terms differ."""

    def play(**reward):
        cfg = cfg_with(**reward)
        sim = BatchedSimulator(cfg, 1)
        theta = np.full(sim.n_decisions, int(drowsy), dtype=np.int8)
        sim.reset_slot(0, Episode(draw_scenario(5, cfg), np.full(sim.n_sim + 1, 22.0), theta, theta))
        # 2.25 s behind a lead at 22 m/s: inside the alert band, short of the drowsy one
        sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, 22.0, 49.5 + cfg["sim"]["vehicle"]["length_m"]
        rng = np.random.default_rng(4)
        terms, d_min = [], []
        for _ in range(60):
            _, _, _, _, info = sim.step(np.array([int(rng.integers(3, 6))]))
            terms.append([float(x[0]) for x in info["reward_terms"].values()])
            d_min.append((float(info["d_min"][0]), float(info["ego_speed"][0])))
        return np.array(terms), np.array(d_min)

    wide, d_wide = play(headway_s=2.5, drowsy_headway_s=0.0, drowsy_band_always=False)
    always, d_always = play(headway_s=2.0, drowsy_headway_s=0.5, drowsy_band_always=True)
    assert np.array_equal(wide, always) and np.abs(wide).sum() > 0
    floor = cfg_with()["sim"]["reward"]["d_min_floor_m"]
    assert d_always[:, 0] == pytest.approx(np.maximum(floor, 2.0 * d_always[:, 1]))  # the paper's d_min, reported
    if not drowsy:
        assert not np.array_equal(play(headway_s=2.0, drowsy_headway_s=0.5, drowsy_band_always=False)[0], always)


def test_throttle_change_is_the_papers_beta_for_the_throttle():
    """Each switch between full throttle and coast (or a brake) costs the weight once; holding
    either costs nothing; the brake's own pressure_change is unchanged; weight 0 is the paper."""
    cfg = cfg_with(throttle_change=1.5)
    sim = BatchedSimulator(cfg, 1)
    theta = np.zeros(sim.n_decisions, dtype=np.int8)
    sim.reset_slot(0, Episode(draw_scenario(0, cfg), np.full(sim.n_sim + 1, 20.0), theta, theta))
    sim.ego_x[0], sim.ego_v[0], sim.lead_x[0] = 0.0, 20.0, 60.0 + cfg["sim"]["vehicle"]["length_m"]
    paid, brake = [], []
    for action in (COAST, THROTTLE, THROTTLE, COAST, BRAKE_02, THROTTLE):
        _, _, _, _, info = sim.step(np.array([action]))
        paid.append(float(info["reward_terms"]["throttle_change"][0]))
        brake.append(float(info["reward_terms"]["pressure_change"][0]))
    assert paid == [0.0, -1.5, 0.0, -1.5, 0.0, -1.5]
    assert brake == [0.0, 0.0, 0.0, 0.0, -0.2, -0.2]  # beta x |delta p| (beta 1), the paper's term
    assert step_from(cfg_with(), v=20.0, gap=60.0, lead_v=20.0, action=THROTTLE)[0]["throttle_change"] == 0.0


def test_smooth_bonus_only_where_braking_gently_is_safe():
    dangerous = dict(v=25.0, gap=20.0, lead_v=13.0, action=BRAKE_02, prev_brake=0.2)
    harmless = dict(v=20.0, gap=60.0, lead_v=19.0, action=BRAKE_02, prev_brake=0.2)
    paid = cfg_with()["sim"]["reward"]["smooth_braking"]
    paper = cfg_with(smooth_only_when_safe=False)
    assert step_from(paper, **dangerous)[0]["smooth_braking"] == paid  # the paper pays it anyway
    gated = cfg_with(smooth_only_when_safe=True)
    assert step_from(gated, **dangerous)[0]["smooth_braking"] == 0.0
    assert step_from(gated, **harmless)[0]["smooth_braking"] == paid


def test_catch_up_pays_behind_a_moving_lead_only_when_switched():
    # 80 m behind, d_max = 2 s x 8 m/s + 10 = 26 m: the excess gap shrinks by the step's closing
    behind_stopped = dict(v=8.0, gap=80.0, lead_v=0.0, action=COAST, prev_excess=80.0 - 26.0)
    assert step_from(cfg_with(catch_up_moving_only=False), **behind_stopped)[0]["catch_up"] > 0.0
    assert step_from(cfg_with(catch_up_moving_only=True), **behind_stopped)[0]["catch_up"] == 0.0
    behind_moving = dict(v=8.0, gap=80.0, lead_v=5.0, action=COAST, prev_excess=80.0 - 26.0)
    assert step_from(cfg_with(catch_up_moving_only=True), **behind_moving)[0]["catch_up"] > 0.0


def test_catch_up_margin_moves_where_catch_up_starts_paying():
    """catch_up_margin_m: catch_up pays for the gap closed beyond d_max + the margin only. Closing
    at 5 m/s on a moving lead: 5 m beyond d_max it pays with no margin and nothing with 10 m; 40 m
    beyond it pays the same metres either way (README 23.: the far cruise)."""
    rw = cfg_with()["sim"]["reward"]
    v = 20.0
    d_max = max(rw["d_min_floor_m"], (rw["headway_s"] + rw["drowsy_headway_s"]) * v) + rw["buffer_m"]
    assert rw["drowsy_band_always"] and rw["catch_up_margin_m"] == 0.0  # the default: from d_max
    for beyond, margin_pays in ((5.0, False), (40.0, True)):
        paid = {}
        for margin in (0.0, 10.0):
            prev = max(beyond - margin, 0.0)
            terms, _, _ = step_from(cfg_with(catch_up=2.0, catch_up_margin_m=margin), v=v, gap=d_max + beyond,
                                    lead_v=15.0, action=COAST, prev_excess=prev)
            paid[margin] = terms["catch_up"]
        assert paid[0.0] > 0.0
        if margin_pays:
            assert paid[10.0] == pytest.approx(paid[0.0], rel=1e-9)
        else:
            assert paid[10.0] == 0.0


def test_observation_history_is_the_pending_actions_and_the_applied_actuators():
    cfg = load_config(None, {"sim": {"observation": {"history": 12}, "drowsiness": {"delay_s": 0.5}}})
    names = observation_names(12)
    assert names[:5] == ["ego_speed", "prev_action", "d_rel", "v_rel", "theta"] and len(names) == 19
    sim = BatchedSimulator(cfg, 1)
    theta = np.ones(sim.n_decisions, dtype=np.int8)  # drowsy throughout: the delay applies
    sim.reset_slot(0, Episode(draw_scenario(3, cfg), np.full(sim.n_sim + 1, 20.0), theta, theta))
    rng = np.random.default_rng(0)
    chosen, executed = [], []
    for _ in range(30):
        a = int(rng.integers(0, 6))
        obs, _, _, _, info = sim.step(np.array([a]))
        chosen.append(a)
        executed.append(int(info["executed_action"][0]))
        past = obs[0, 7:]
        want = [ACTIONS[c, 0] - ACTIONS[c, 1] for c in chosen[::-1][:12]]
        want += [ACTIONS[COAST, 0] - ACTIONS[COAST, 1]] * (12 - len(want))  # before the first choice
        assert np.allclose(past, want)
        assert obs[0, 5] == pytest.approx(sim.thr[0]) and obs[0, 6] == pytest.approx(sim.brk[0])
    # the delay is 10 decisions: what is executed now was chosen 10 decisions ago, i.e. the
    # observation's command_10_ago column of the step before names the next executed action
    assert executed[10:] == chosen[:-10]


def test_reaction_cue_is_the_pedals_lagging_the_choice():
    """reaction_lag is 1 on the steps where the executed action (the pedals the driver applied)
    is not the one chosen that step, and for reaction_cue_s after the last such step; an alert
    driver's pedals never lag, so it stays 0; 0 s (the default) adds no column."""
    cue_s = 1.0  # 20 decision steps at 20 Hz
    cfg = load_config(None, {"sim": {"observation": {"reaction_cue_s": cue_s}}})
    names = observation_names(cfg["sim"]["observation"]["history"], True)
    assert names[-1] == "reaction_lag" and len(names) == len(observation_names(10)) + 1

    def play(drowsy):
        sim = BatchedSimulator(cfg, 1)
        theta = np.full(sim.n_decisions, int(drowsy), dtype=np.int8)
        sim.reset_slot(0, Episode(draw_scenario(3, cfg), np.full(sim.n_sim + 1, 20.0), theta, theta))
        cue, lagged = [], []
        # a change of choice at step 0 (coast -> throttle) and at step 40 (throttle -> coast)
        for a in [THROTTLE] * 40 + [COAST] * 60:
            obs, _, _, _, info = sim.step(np.array([a]))
            cue.append(obs[0, -1])
            lagged.append(info["executed_action"][0] != info["chosen_action"][0])
        return np.array(cue), np.array(lagged)

    cue, lagged = play(drowsy=True)
    steps = np.flatnonzero(lagged)
    assert list(steps) == list(range(0, 10)) + list(range(40, 50))  # the 0.5 s delay after each change
    by_hand = np.array([any(0 <= t - s < 20 for s in steps) for t in range(100)], dtype=float)
    assert np.array_equal(cue, by_hand) and cue[68] == 1.0 and cue[69] == 0.0  # 49 + 19
    alert_cue, alert_lagged = play(drowsy=False)
    assert not alert_lagged.any() and not alert_cue.any()
    assert "reaction_lag" not in observation_of(load_config(None))


def test_idm_reactive_is_idm_aware_that_also_reads_the_reaction_cue():
    from pipelines.sim.controllers import make_baseline

    with pytest.raises(DrowsyError, match="sim.observation.reaction_cue_s"):
        make_baseline("idm-reactive", load_config(None))
    cfg = load_config(None, {"sim": {"observation": {"reaction_cue_s": 5.0}}})
    names = observation_of(cfg)
    rng = np.random.default_rng(2)
    obs = np.zeros((400, len(names)), dtype=np.float32)
    obs[:, 0], obs[:, 2], obs[:, 3] = rng.uniform(0.3, 1, 400), rng.uniform(0.05, 0.6, 400), rng.uniform(-0.3, 0.1, 400)
    cue = rng.integers(0, 2, 400).astype(bool)
    obs[:, -1] = cue
    aware, reactive = make_baseline("idm-aware", cfg), make_baseline("idm-reactive", cfg)
    drowsy_view = obs.copy()
    drowsy_view[:, 4] = 1.0
    want = np.where(cue, aware(drowsy_view), aware(obs))  # θ = 0 everywhere: only the cue differs
    assert np.array_equal(reactive(obs), want) and not np.array_equal(aware(obs), want)
    from pipelines.agents.settings import validate as validate_agent

    with pytest.raises(DrowsyError, match="agent.demonstrations.expert"):  # an expert the observation cannot feed
        validate_agent(load_config(None, {"agent": {"demonstrations": {"expert": "idm-reactive"}}}), ["dd-dqn"])
    validate_agent(merge(cfg, {"agent": {"demonstrations": {"expert": "idm-reactive"}}}, "test"), ["dd-dqn"])


def test_a_policy_is_refused_by_an_environment_with_other_columns(tmp_path):
    from pipelines.agents.policy import load_policy
    from pipelines.agents.stage import train_one
    from pipelines.cache import ArtifactStore

    cfg = load_config("configs/quick.yaml", {"agent": {"episodes": 2, "select_every": 0, "drowsiness": "scripted"},
                                             "sim": {"observation": {"history": 4}}})
    art = train_one(cfg, ArtifactStore(tmp_path), "dd-dqn", 0)
    net, meta = load_policy(art, cfg)
    assert meta["observation"] == observation_names(4) and meta["n_obs"] == 11
    with pytest.raises(DrowsyError, match="observations of size 11"):
        load_policy(art, load_config("configs/quick.yaml"))
    # the same width, other columns: the reaction cue in place of the oldest command is refused too
    other = load_config("configs/quick.yaml", {"sim": {"observation": {"history": 3, "reaction_cue_s": 2.0}}})
    with pytest.raises(DrowsyError, match="reaction_cue_s: 2"):
        load_policy(art, other)


def test_large_margin_loss_is_dqfds():
    """With only demonstrations, TD off (weight on the margin alone, gamma 0, zero rewards), the
    loss is the mean over the batch of max_a [Q(s, a) + m (a != a_E)] - Q(s, a_E)."""
    from pipelines.agents.dqn import DQNConfig, Learner, ReplayBuffer

    c = DQNConfig(shared_layers=[8], stream_layers=[8], batch_size=16, demo_episodes=1, demo_margin=0.8,
                  demo_weight=1.0, demo_batch_fraction=0.25, gamma=0.0, seed=3)
    learner = Learner([c])
    demo = ReplayBuffer(64, 5)
    rng = np.random.default_rng(1)
    obs = rng.normal(size=(64, 5)).astype(np.float32)
    acts = rng.integers(0, 6, 64)
    demo.add(obs, acts, np.zeros(64, np.float32), obs, np.ones(64, np.float32))
    learner.set_demonstrations([demo])
    # the batch this update will draw, drawn again from a copy of its generator
    g = np.random.default_rng([3, 5150])
    o, a, *_ = demo.sample(16, g)
    with torch.no_grad():
        q = learner.online(torch.from_numpy(o[None]))[0].numpy()
    margin = np.where(np.arange(6)[None, :] == a[:, None], 0.0, 0.8)
    want_margin = np.mean((q + margin).max(1) - q[np.arange(16), a])
    want_td = np.mean(
        np.where(np.abs(q[np.arange(16), a]) < 1, 0.5 * q[np.arange(16), a] ** 2, np.abs(q[np.arange(16), a]) - 0.5)
    )
    (loss,) = learner.update(demo_only=True)
    assert loss == pytest.approx(want_td + want_margin, rel=1e-5)


def test_pretraining_on_demonstrations_imitates_the_expert():
    """After DQfD's pre-training alone, the greedy network picks idm-aware's action on most of
    the expert's own states, and on states of fresh scenarios it never saw."""
    from pipelines.agents.dqn import DQNConfig, Learner
    from pipelines.agents.replay import collect_demonstrations
    from pipelines.agents.stage import demonstrations
    from pipelines.sim.controllers import make_baseline
    from pipelines.sim.env import VectorLongitudinalEnv

    cfg = load_config(None, {"agent": {"demonstrations": {"episodes": 24, "pretrain_updates": 600},
                                       "num_envs": 8, "batch_size": 64}})
    c = DQNConfig.from_config(cfg, "dd-dqn", 0)
    learner = Learner([c])
    demo = demonstrations(cfg, c)
    assert len(demo) >= 24 * 100
    learner.set_demonstrations([demo])
    learner.pretrain()
    with torch.no_grad():
        agree = (learner.online(torch.from_numpy(demo.obs[None, : len(demo)]))[0].argmax(1).numpy()
                 == demo.action[: len(demo)]).mean()
    assert agree > 0.85
    # fresh scenarios of another stream: the same expert, compared state by state
    env = VectorLongitudinalEnv(8, cfg, seed=99, stream="tuning")
    fresh = collect_demonstrations(env, make_baseline("idm-aware", cfg), 8)
    with torch.no_grad():
        pred = learner.online(torch.from_numpy(fresh.obs[None, : len(fresh)]))[0].argmax(1).numpy()
    assert (pred == fresh.action[: len(fresh)]).mean() > 0.8


def test_demonstrations_are_deterministic_and_of_their_own_stream():
    from pipelines.agents.dqn import DQNConfig
    from pipelines.agents.stage import demonstrations
    from pipelines.seeds import stream_of

    cfg = load_config(None, {"agent": {"demonstrations": {"episodes": 4}, "num_envs": 4}})
    c = DQNConfig.from_config(cfg, "dd-dqn", 2)
    a, b = demonstrations(cfg, c), demonstrations(cfg, c)
    assert len(a) == len(b) and np.array_equal(a.obs[: len(a)], b.obs[: len(b)])
    blind = demonstrations(cfg, DQNConfig.from_config(cfg, "dd-dqn-blind", 2))
    assert np.all(blind.obs[: len(blind), 4] == 0.0) and np.array_equal(blind.action, a.action)
    from pipelines.sim.env import VectorLongitudinalEnv

    env = VectorLongitudinalEnv(4, cfg, seed=2, stream="demonstration")
    env.reset(seed=2)
    assert {stream_of(int(s)) for s in env.slot_seed} == {"demonstration"}


def test_selection_by_worst_family_orders_snapshots_by_their_worst_family():
    from pipelines.agents.stage import selection_key

    worse_mix = {"val_success": 0.95, "val_return": 10.0, "val_worst_family": 0.90}
    better_mix = {"val_success": 0.97, "val_return": 12.0, "val_worst_family": 0.60}
    by_success = load_config(None, {"agent": {"select_by": "success"}})
    by_worst = load_config(None, {"agent": {"select_by": "worst_family"}})
    assert selection_key(by_success, better_mix) > selection_key(by_success, worse_mix)
    assert selection_key(by_worst, worse_mix) > selection_key(by_worst, better_mix)


def test_theta_dropout_hides_theta_from_the_agent_in_that_share_of_episodes_only():
    """θ dropout masks the θ column of whole training episodes, drawn from the scenario id, and
    nothing else: the simulator's detected and true θ (delay, reward) are those of the episode."""
    from pipelines.sim.core import THETA
    from pipelines.sim.env import VectorLongitudinalEnv

    cfg = load_config(None, {"sim": {"radar": {"mode": "ideal"}, "drowsiness": {"scripted": "on"}}})

    def run(p):
        env = VectorLongitudinalEnv(8, cfg, seed=3, theta_dropout=p)
        seen, said, hidden = [], [], []
        obs, _ = env.reset()
        for _ in range(3000):  # ~ five episodes per slot
            hidden.append(env.hidden.copy())
            seen.append(obs[:, THETA].copy())
            said.append(env.sim.theta()[0].astype(float))
            obs, _, _, _, _ = env.step(np.full(8, COAST))
        return np.array(seen), np.array(said), np.array(hidden), env._next_seed

    seen0, said0, hidden0, _ = run(0.0)
    assert not hidden0.any() and np.array_equal(seen0, said0) and said0.mean() > 0.9  # scripted on: θ = 1
    seen, said, hidden, started = run(0.5)
    assert np.array_equal(said, said0)  # the episodes themselves are unchanged
    assert np.all(seen[hidden] == 0.0) and np.array_equal(seen[~hidden], said[~hidden])
    share = hidden.mean()
    assert 0.25 < share < 0.75 and started > 30
    assert np.array_equal(run(0.5)[2], hidden)  # drawn from the scenario: the same episodes again
    assert run(1.0)[0].max() == 0.0



def test_theta_false_alarm_shows_theta_one_in_that_share_of_episodes_only_and_never_in_the_dropouts():
    """The false-alarm share sets the θ column of whole training episodes to 1, drawn from the
    scenario id like the dropout and disjoint from it; the driver's state, the delay and the
    reward are the episode's own (only the observation changes)."""
    from pipelines.sim.core import THETA
    from pipelines.sim.env import VectorLongitudinalEnv

    cfg = load_config(None, {"sim": {"radar": {"mode": "ideal"}, "drowsiness": {"scripted": "off"}}})

    def run(dropout, alarm):
        env = VectorLongitudinalEnv(8, cfg, seed=3, theta_dropout=dropout, theta_false_alarm=alarm)
        seen, said, true, hidden, alarmed, rewards = [], [], [], [], [], []
        obs, _ = env.reset()
        for _ in range(3000):  # ~ five episodes per slot
            hidden.append(env.hidden.copy())
            alarmed.append(env.alarmed.copy())
            seen.append(obs[:, THETA].copy())
            det, tru = env.sim.theta()
            said.append(det.astype(float))
            true.append(tru.astype(float))
            obs, r, _, _, _ = env.step(np.full(8, COAST))
            rewards.append(r)
        return [np.array(x) for x in (seen, said, true, hidden, alarmed, rewards)]

    seen0, said0, true0, _, alarmed0, rewards0 = run(0.0, 0.0)
    assert not alarmed0.any() and said0.max() == 0.0 and np.array_equal(seen0, said0)  # scripted off: θ = 0
    seen, said, true, hidden, alarmed, rewards = run(0.0, 0.5)
    assert np.array_equal(said, said0) and np.array_equal(true, true0)  # the episodes are unchanged ...
    assert np.array_equal(rewards, rewards0)  # ... and so is what they pay
    assert np.all(seen[alarmed] == 1.0) and np.all(seen[~alarmed] == 0.0)
    assert 0.25 < alarmed.mean() < 0.75
    assert np.array_equal(run(0.0, 0.5)[4], alarmed)  # drawn from the scenario: the same episodes again
    _, _, _, hidden2, alarmed2, _ = run(0.3, 0.3)
    assert not (hidden2 & alarmed2).any() and hidden2.any() and alarmed2.any()
    assert 0.4 < (hidden2 | alarmed2).mean() < 0.8
    assert run(0.0, 1.0)[0].min() == 1.0


def test_advantage_learning_lowers_the_target_of_every_action_but_the_greedy_one_by_alpha_times_its_gap():
    """Worked by hand on a target network with known Q-values: the TD target of the greedy action
    is unchanged, every other action's drops by α (max_b Q(s, b) - Q(s, a)); stacked seeds alike."""
    from pipelines.agents.dqn import advantage_gap

    q = torch.tensor([[1.0, 3.0, -2.0, 0.5, 3.0, 2.5]])  # one state; actions 1 and 4 tie at the max

    class Fixed(torch.nn.Module):
        def forward(self, obs):
            return q.expand(*obs.shape[:-1], 6)

    obs = torch.zeros(6, 5)
    act = torch.arange(6)
    gap = advantage_gap(obs, act, Fixed(), 0.5)
    assert torch.allclose(gap, torch.tensor([1.0, 0.0, 2.5, 1.25, 0.0, 0.25]))
    stacked = advantage_gap(torch.zeros(2, 6, 5), torch.stack([act, act.flip(0)]), Fixed(), 0.9)
    assert torch.allclose(stacked[0], 0.9 * torch.tensor([2.0, 0.0, 5.0, 2.5, 0.0, 0.5]))
    assert torch.allclose(stacked[1], stacked[0].flip(0))
    assert torch.equal(advantage_gap(obs, act, Fixed(), 0.0), torch.zeros(6))


def test_n_step_returns_sum_a_slots_own_rewards_and_stop_at_its_episode_end_worked_by_hand():
    """Two slots per vector step, so a slot's next transition lies two rows on. Slot 0 terminates
    at its third step, slot 1 is truncated at its second and starts again; n = 3, γ = 0.5."""
    from pipelines.agents.replay import ReplayBuffer

    buf = ReplayBuffer(100, 1)
    term, trunc = [[0, 0], [0, 0], [1, 0], [0, 0]], [[0, 0], [0, 1], [0, 0], [0, 0]]
    for t in range(4):  # obs: 10 t + slot; reward: slot 0 pays 1, 2, 4, 8; slot 1 pays 100 t
        obs = np.array([[10.0 * t], [10.0 * t + 1]], np.float32)
        done, end = np.array(term[t], np.float32), np.array(term[t]) | np.array(trunc[t])
        buf.add(obs, np.array([t, t]), np.array([2.0**t, 100.0 * t]), obs + 5, done, end.astype(bool))

    class Rows:  # a generator that draws the rows asked for
        def __init__(self, rows):
            self.rows = np.array(rows)

        def integers(self, lo, hi, n):
            assert (lo, hi, n) == (0, 8, len(self.rows))
            return self.rows

    obs, act, reward, nxt, done, discount = buf.sample(6, Rows([0, 2, 4, 6, 1, 5]), n_step=3, gamma=0.5)
    # slot 0 from step 0: 1 + 0.5 * 2 + 0.25 * 4, ended (terminated) at step 2: no bootstrap
    # slot 0 from step 1: 2 + 0.5 * 4; from step 2: 4 alone; step 3 (a new episode, the newest row): 8
    assert np.allclose(reward, [3.0, 4.0, 4.0, 8.0, 0.0 + 0.5 * 100, 200 + 0.5 * 300])
    assert np.allclose(done, [1, 1, 1, 0, 0, 0])
    assert np.allclose(discount, [0.125, 0.25, 0.5, 0.5, 0.25, 0.25])
    # the bootstrap state: the last included step's next observation (slot 1's truncated final one)
    assert np.allclose(nxt[:, 0], [25, 25, 25, 35, 16, 36])
    assert np.array_equal(act, [0, 1, 2, 3, 0, 2]) and np.allclose(obs[:, 0], [0, 10, 20, 30, 1, 21])
    one = buf.sample(6, Rows([0, 2, 4, 6, 1, 5]))  # n = 1: the stored transitions, unchanged
    assert len(one) == 5 and np.allclose(one[2], [1, 2, 4, 8, 0, 200])
    assert np.allclose(one[3][:, 0], [5, 15, 25, 35, 6, 26])
    restored = ReplayBuffer(100, 1)
    restored.load_state_dict(buf.state_dict())  # a checkpoint resumes the same returns
    again = restored.sample(6, Rows([0, 2, 4, 6, 1, 5]), n_step=3, gamma=0.5)
    assert all(np.array_equal(a, b) for a, b in zip(again, (obs, act, reward, nxt, done, discount)))


def test_n_step_returns_follow_the_ring_when_the_buffer_has_wrapped():
    """Full and wrapped: the oldest row is at ``pos``; a return never runs past the newest row."""
    from pipelines.agents.replay import ReplayBuffer

    buf = ReplayBuffer(6, 1)  # three vector steps of two slots; five steps written
    for t in range(5):
        obs = np.array([[t], [t]], np.float32)
        buf.add(obs, np.array([0, 0]), np.array([1.0, 1.0]), obs + 1, np.zeros(2, np.float32))

    class Rows:
        def integers(self, lo, hi, n):
            return np.array([4, 0, 2])  # steps 2 (oldest), 3 and 4 (newest)

    _, _, reward, nxt, _, discount = buf.sample(3, Rows(), n_step=4, gamma=1.0)
    assert np.allclose(reward, [3, 2, 1]) and np.allclose(discount, 1.0) and np.allclose(nxt[:, 0], 5)


def test_n_step_training_learns_with_the_per_transition_discount():
    """A short run with n = 3 trains, and its targets differ from the one-step run's."""
    from pipelines.agents.dqn import DQNConfig, Learner

    def first_losses(n_step):
        small = {"shared_layers": [8], "stream_layers": [8]}
        c = DQNConfig(n_step=n_step, learning_starts=1, batch_size=32, buffer_size=1000, **small)
        lr = Learner([c])
        rng = np.random.default_rng(0)
        for _ in range(20):
            o = rng.normal(size=(4, 5)).astype(np.float32)
            lr.buffers[0].add(o, rng.integers(0, 6, 4), rng.normal(size=4), o, np.zeros(4, np.float32))
        return lr.update()

    one, three = first_losses(1), first_losses(3)
    assert np.isfinite(three).all() and not np.allclose(one, three)


def test_a_resumed_run_keeps_the_theta_masks_of_the_episodes_in_flight():
    """A checkpoint restores the environment from its slots' scenario ids; the θ dropout and
    false-alarm masks of the episodes still running are derived from them, as when they began."""
    from pipelines.agents.stage import _env_state, _set_env_state
    from pipelines.sim.env import VectorLongitudinalEnv

    cfg = load_config(None, {"sim": {"radar": {"mode": "ideal"}}})
    env = VectorLongitudinalEnv(16, cfg, seed=5, theta_dropout=0.4, theta_false_alarm=0.4)
    env.reset()
    for _ in range(700):  # past the first episodes: the slots hold later scenarios
        env.step(np.full(16, COAST))
    assert env.hidden.any() and env.alarmed.any() and env._next_seed > 16
    resumed = VectorLongitudinalEnv(16, cfg, seed=5, theta_dropout=0.4, theta_false_alarm=0.4)
    _set_env_state(resumed, _env_state(env))
    assert np.array_equal(resumed.hidden, env.hidden) and np.array_equal(resumed.alarmed, env.alarmed)

@pytest.mark.parametrize(
    "override, key",
    [
        ({"sim": {"observation": {"history": -1}}}, "sim.observation.history"),
        ({"sim": {"observation": {"history": 2.5}}}, "sim.observation.history"),
        ({"sim": {"reward": {"required_decel": -1.0}}}, "sim.reward.required_decel"),
        ({"sim": {"reward": {"jerk": -0.1}}}, "sim.reward.jerk"),
        ({"sim": {"reward": {"jerk_scale_mps3": 0.0}}}, "sim.reward.jerk_scale_mps3"),
        ({"sim": {"reward": {"jerk_only_when_safe": 1}}}, "sim.reward.jerk_only_when_safe"),
        ({"sim": {"reward": {"throttle_change": -1.0}}}, "sim.reward.throttle_change"),
        ({"sim": {"reward": {"jerk_gate_hold_s": -0.5}}}, "sim.reward.jerk_gate_hold_s"),
        ({"sim": {"observation": {"reaction_cue_s": -1.0}}}, "sim.observation.reaction_cue_s"),
        ({"sim": {"reward": {"drowsy_band_always": "no"}}}, "sim.reward.drowsy_band_always"),
        ({"sim": {"observation": {"reaction_cue_s": True}}}, "sim.observation.reaction_cue_s"),
        ({"sim": {"reward": {"jerk_gate_hold_s": float("inf")}}}, "sim.reward.jerk_gate_hold_s"),
        ({"sim": {"reward": {"approach_decel_mps2": -2.0}}}, "sim.reward.approach_decel_mps2"),
        ({"sim": {"reward": {"approach_decel_mps2": float("inf")}}}, "sim.reward.approach_decel_mps2"),
        ({"sim": {"reward": {"jerk_scale_mps3": float("inf")}}}, "sim.reward.jerk_scale_mps3"),
        ({"sim": {"reward": {"required_decel_from": 1.5}}}, "sim.reward.required_decel_from"),
        ({"sim": {"reward": {"required_decel_from": float("nan")}}}, "sim.reward.required_decel_from"),
        ({"sim": {"reward": {"smooth_only_when_safe": "yes"}}}, "sim.reward.smooth_only_when_safe"),
        ({"sim": {"reward": {"catch_up_moving_only": 1}}}, "sim.reward.catch_up_moving_only"),
        ({"sim": {"reward": {"catch_up_margin_m": "far"}}}, "sim.reward.catch_up_margin_m"),
        ({"agent": {"demonstrations": {"expert": "human"}}}, "agent.demonstrations.expert"),
        ({"agent": {"demonstrations": {"episodes": -3}}}, "agent.demonstrations.episodes"),
        ({"agent": {"demonstrations": {"episodes": 10, "batch_fraction": 1.0}}}, "agent.demonstrations.batch_fraction"),
        ({"agent": {"demonstrations": {"margin": float("inf")}}}, "agent.demonstrations.margin"),
        ({"agent": {"select_by": "luck"}}, "agent.select_by"),
        ({"agent": {"theta_dropout": 1.5}}, "agent.theta_dropout"),
        ({"agent": {"select_final": -1}}, "agent.select_final"),
        ({"agent": {"select_final": 2, "select_final_scenarios": 0}}, "agent.select_final_scenarios"),
        ({"agent": {"theta_dropout": float("nan")}}, "agent.theta_dropout"),
        ({"agent": {"theta_false_alarm": -0.1}}, "agent.theta_false_alarm"),
        ({"agent": {"advantage_learning": 1.0}}, "agent.advantage_learning"),
        ({"agent": {"n_step": 0}}, "agent.n_step"),
        ({"agent": {"n_step": 500}}, "agent.n_step"),
        ({"agent": {"advantage_learning": -0.5}}, "agent.advantage_learning"),
        ({"agent": {"theta_false_alarm": "often"}}, "agent.theta_false_alarm"),
        ({"agent": {"theta_dropout": 0.6, "theta_false_alarm": 0.5}}, "agent.theta_false_alarm"),
        ({"sim": {"scenario": {"braked_start_share": 1.5}}}, "sim.scenario.braked_start_share"),
        ({"sim": {"scenario": {"braked_start_share": float("nan")}}}, "sim.scenario.braked_start_share"),
        ({"sim": {"scenario": {"braked_start_share": True}}}, "sim.scenario.braked_start_share"),
        ({"agent": {"training_scenario": {"braked_start_share": -0.2}}}, "agent.training_scenario.braked_start_share"),
    ],
)
def test_each_new_setting_is_checked_with_its_key(override, key):
    from pipelines.agents.settings import validate as validate_agent
    from pipelines.sim.core import validate as validate_sim

    with pytest.raises(DrowsyError, match=key.replace(".", r"\.")):
        cfg = load_config(None, override)  # a wrong type is refused as it loads, a wrong value here
        validate_sim(cfg)
        validate_agent(cfg, ["dd-dqn"])
