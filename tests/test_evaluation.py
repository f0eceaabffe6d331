"""The evaluation decides: stress families where the delay matters, true impairment with the
detector's θ, the blind ablation, disjoint seed streams, and the statistics of the report."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from drowsycli.main import app
from pipelines.config import load_config
from pipelines.sim.core import history_of, observation_names
from pipelines.errors import ConfigError
from pipelines.rollout import evaluation_seeds, phases, validation_seeds
from pipelines.seeds import STREAMS, scenario_id, scenario_ids, stream_of
from pipelines.sim.controllers import make_baseline
from pipelines.sim.core import BatchedSimulator, make_episode
from pipelines.sim.env import VectorLongitudinalEnv
from pipelines.sim.scenarios import Scenario, draw_scenario, validate
from pipelines.stats import mcnemar, t_interval

CFG = load_config(None)


def rollout(cfg: dict, policy, scenarios: list[Scenario], theta: np.ndarray):
    """Play explicit scenarios with θ (detected = true = ``theta``); (collided, min gap) per scenario."""
    sim = BatchedSimulator(cfg, len(scenarios), seed=1)
    for i, sc in enumerate(scenarios):
        th = np.full(sim.n_decisions, theta[i], np.int8)
        sim.reset_slot(i, make_episode(sc, cfg, (th, th)), sense=False)
    sim.sense(np.arange(len(scenarios)))
    if hasattr(policy, "bind"):
        policy.bind(sim)
    obs, alive = sim.observe(), np.ones(len(scenarios), bool)
    collided, min_gap = np.zeros(len(scenarios), bool), np.full(len(scenarios), np.inf)
    for _ in range(sim.n_decisions):
        obs, _, term, trunc, info = sim.step(policy(obs))
        min_gap = np.where(alive, np.minimum(min_gap, info["gap"]), min_gap)
        collided |= alive & term
        alive &= ~(term | trunc)
    return collided, min_gap


def stress(kind: str, v: float, headway: float, event: float, frac: float, slower: float = 0.0,
           mu: float = 0.9) -> Scenario:
    f = CFG["sim"]["scenario"][kind]
    return Scenario(seed=0, kind=kind, initial_gap_m=headway * v, lead_speed_mps=v, lead_throttle=0.0,
                    decel_mps2=0.0, event_time_s=event, ego_speed_mps=v, mu=mu,
                    speed_limit_mps=v + f["speed_limit_margin_mps"], new_lead_fraction=frac,
                    new_lead_slower_mps=v if kind != "cut_in" else slower)


# ----------------------------------------------------------------------------- families
def test_constructed_worst_cases_decide_by_the_delay():
    """Tight gap, early event, stopped vehicle right behind the lead: a drowsy driver behind a
    delay-unaware IDM crashes, an alert one does not, and idm-aware survives drowsy."""
    cases = [stress("highway_stop", 31.0, 1.6, 6.0, 1.0), stress("cut_in", 24.0, 1.6, 6.0, 0.27, slower=14.0),
             stress("low_friction_stop", 21.5, 1.6, 6.0, 1.0, mu=0.6)]
    idm, aware = make_baseline("idm", CFG), make_baseline("idm-aware", CFG)
    drowsy, alert = np.ones(3, int), np.zeros(3, int)
    assert rollout(CFG, idm, cases, drowsy)[0].all()
    assert not rollout(CFG, idm, cases, alert)[0].any()
    crashed, gap = rollout(CFG, aware, cases, drowsy)
    assert not crashed.any() and (gap > 0.5).all()


@settings(max_examples=30, deadline=None, derandomize=True)
@given(kind=st.sampled_from(["highway_stop", "cut_in", "low_friction_stop"]), u=st.lists(
    st.floats(0, 1), min_size=5, max_size=5))
def test_idm_aware_survives_every_drowsy_stress_scenario_of_the_ranges(kind, u):
    f = CFG["sim"]["scenario"][kind]
    lerp = lambda r, x: r[0] + x * (r[1] - r[0])
    if kind == "low_friction_stop":
        j = int(u[4] * len(f["mu"])) % len(f["mu"])
        mu, v = f["mu"][j], lerp(f["speed_mps"][j], u[0])
    else:
        mu, v = 0.9, lerp(f["speed_mps"], u[0])
    frac = lerp(f["gap_fraction"] if kind == "cut_in" else f["reveal_fraction"], u[3])
    sc = stress(kind, v, lerp(f["headway_s"], u[1]), lerp(f["event_time_s"], u[2]), frac,
                slower=lerp(f.get("slower_mps", [0, 0]), u[4]), mu=mu)
    crashed, _ = rollout(CFG, make_baseline("idm-aware", CFG), [sc], np.ones(1, int))
    assert not crashed[0], sc


def test_idm_cautious_is_idm_aware_seeing_theta_one_and_never_reads_theta():
    """On observations that say alert (θ = 0), idm-cautious acts as idm-aware does when told the
    driver is drowsy; what θ says never changes its action."""
    from pipelines.sim.core import OBS_SCALE, THETA

    rng = np.random.default_rng(0)
    obs = np.column_stack([rng.uniform(0, 1, 400), rng.integers(0, 6, 400) / OBS_SCALE[1], rng.uniform(0.02, 1, 400),
                           rng.uniform(-0.4, 0.4, 400), np.zeros(400)]).astype(np.float32)
    told = obs.copy()
    told[:, THETA] = 1.0 / OBS_SCALE[THETA]
    cautious, aware = make_baseline("idm-cautious", CFG), make_baseline("idm-aware", CFG)
    assert (cautious(obs) == aware(told)).all() and (cautious(obs) == cautious(told)).all()
    assert (aware(obs) != aware(told)).any()  # θ matters to idm-aware on these states


def test_new_lead_appears_at_its_fraction_of_the_gap_and_speed():
    ideal = load_config(None, {"sim": {"radar": {"mode": "ideal"}}})
    for sc in (stress("cut_in", 25.0, 2.0, 3.0, 0.4, slower=10.0), stress("highway_stop", 30.0, 2.0, 3.0, 1.1)):
        sim = BatchedSimulator(ideal, 1)
        sim.reset_slot(0, make_episode(sc, ideal, (np.zeros(600, np.int8),) * 2))
        gaps, speeds = [], []
        for _ in range(70):  # coast through the event at 3 s (60 decisions)
            _, _, _, _, info = sim.step(np.array([4]))
            gaps.append(info["gap"][0])
            speeds.append(info["lead_speed"][0])
        k = int(np.argmax(np.abs(np.diff(gaps)) > 2.0))
        assert k + 1 == 59  # gaps[59] is the gap after 60 steps, at 3.0 s: the event
        assert gaps[k + 1] == pytest.approx(sc.new_lead_fraction * gaps[k], abs=1.5)
        assert speeds[k + 1] == pytest.approx(sc.lead_speed_mps - sc.new_lead_slower_mps)
        assert sim.d_rel[0] == pytest.approx(gaps[-1], abs=1e-6)  # the radar sees the new lead


def test_stress_scenarios_start_at_speed_with_their_own_friction():
    kinds = CFG["sim"]["scenario"]["suites"]["stress"]
    seen = {draw_scenario(s, CFG, kinds).kind for s in range(60)}
    assert seen == set(kinds)
    for s in range(60):
        sc = draw_scenario(s, CFG, ["low_friction_stop"])
        assert sc.mu in CFG["sim"]["scenario"]["low_friction_stop"]["mu"] and sc.ego_speed_mps == sc.lead_speed_mps
        hw = sc.initial_gap_m / sc.lead_speed_mps
        assert 1.6 - 1e-3 <= hw <= 2.3 + 1e-3
    sim = BatchedSimulator(CFG, 1)
    sc = draw_scenario(3, CFG, ["low_friction_stop"])
    sim.reset_slot(0, make_episode(sc, CFG))
    assert sim.ego_v[0] == sc.ego_speed_mps and sim.mu_g[0] == pytest.approx(sc.mu * 9.81)
    for _ in range(40):  # full brake: the deceleration is the road's mu g, not the dry one
        v0 = sim.ego_v[0]
        sim.step(np.array([0]))
    assert (v0 - sim.ego_v[0]) / 0.05 == pytest.approx(sc.mu * 9.81, rel=0.05)


@pytest.mark.parametrize("override, key", [
    ({"cut_in": {"headway_s": [-1.0, 2.0]}}, "cut_in.headway_s"),
    ({"highway_stop": {"speed_mps": [30.0, 20.0]}}, "highway_stop.speed_mps"),
    ({"cut_in": {"slower_mps": [5.0, 40.0]}}, "cut_in.slower_mps"),
    ({"suites": {"stress": ["no_such_family"]}}, "suites.stress"),
    ({"low_friction_stop": {"speed_mps": [[18.0, 22.0]]}}, "low_friction_stop.speed_mps"),
])
def test_impossible_or_empty_families_are_refused(override, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate(load_config(None, {"sim": {"scenario": override}}))


# ----------------------------------------------------------------------------- impairment / θ
def test_true_impairment_delays_a_missed_detection_not_a_false_alarm():
    cfg = load_config(None, {"sim": {"drowsiness": {"impairment_from": "true"}, "radar": {"mode": "ideal"}}})
    sim = BatchedSimulator(cfg, 2)
    n = sim.n_decisions
    sc = draw_scenario(0, cfg, ["cruise"])
    missed = (np.zeros(n, np.int8), np.ones(n, np.int8))  # (detected, true): drowsy, detector says alert
    false_alarm = (np.ones(n, np.int8), np.zeros(n, np.int8))
    sim.reset_slot(0, make_episode(sc, cfg, missed))
    sim.reset_slot(1, make_episode(sc, cfg, false_alarm))
    chosen = np.random.default_rng(0).integers(0, 6, 40)
    executed = []
    for a in chosen:
        obs, _, _, _, info = sim.step(np.array([a, a]))
        executed.append(info["executed_action"].copy())
    executed = np.array(executed)
    d = sim.delay
    assert d == 10
    assert np.array_equal(executed[d:, 0], chosen[:-d])  # the missed detection still costs the delay
    assert np.array_equal(executed[:, 1], chosen)  # a false alarm does not delay
    assert obs[0, 4] == 0.0 and obs[1, 4] == 1.0  # the agent observes the detector's θ
    paper = load_config(None, {"sim": {"drowsiness": {"impairment_from": "detected"}}})
    sim = BatchedSimulator(paper, 1)
    sim.reset_slot(0, make_episode(sc, paper, missed))
    ex = [sim.step(np.array([a]))[4]["executed_action"][0] for a in chosen]
    assert np.array_equal(ex, chosen)  # the paper's setting: the delay follows the detector


def test_blind_ablation_observes_theta_zero():
    from pipelines.agents.dqn import QNetwork
    from pipelines.agents.policy import GreedyPolicy

    cfg = load_config(None, {"sim": {"drowsiness": {"scripted": "on"}}})
    env = VectorLongitudinalEnv(4, cfg, seed=0, blind=True)
    obs, _ = env.reset(seed=0)
    seen = [obs[:, 4]]
    for _ in range(30):
        obs, _, _, _, info = env.step(np.full(4, 5))
        seen.append(obs[:, 4])
        assert info["theta_true"].all()  # the driver is drowsy ...
    assert not np.any(seen)  # ... and the blind agent never sees it
    net = QNetwork(5, 6, [16], [8], dueling=True)
    x = np.random.default_rng(0).uniform(size=(200, 5)).astype(np.float32)
    on, off = x.copy(), x.copy()
    on[:, 4], off[:, 4] = 1.0, 0.0
    assert np.array_equal(GreedyPolicy(net, blind=True)(on), GreedyPolicy(net)(off))


# ----------------------------------------------------------------------------- seeds
@settings(max_examples=200, deadline=None, derandomize=True)
@given(seed_a=st.integers(0, 10 ** 6), seed_b=st.integers(0, 10 ** 6), i=st.integers(0, 10 ** 7),
       j=st.integers(0, 10 ** 7), a=st.sampled_from(sorted(STREAMS)), b=st.sampled_from(sorted(STREAMS)))
def test_scenario_ids_of_different_streams_or_seeds_never_collide(seed_a, seed_b, i, j, a, b):
    if (a, seed_a, i) != (b, seed_b, j):
        assert scenario_id(a, seed_a, i) != scenario_id(b, seed_b, j)
    assert stream_of(scenario_id(a, seed_a, i)) == a


@pytest.mark.parametrize("seed", [0, 1, 99, 100, 101, 12345])
def test_evaluation_seeds_disjoint_from_training_and_validation(seed):
    cfg = load_config(None, {"seed": seed})
    ev = set(evaluation_seeds(cfg, 2000))
    assert not ev & set(validation_seeds(cfg, 2000))
    env = VectorLongitudinalEnv(4, cfg, seed=seed)
    env.reset(seed=seed)
    trained = set(env.slot_seed.tolist())
    for _ in range(700):
        _, _, _, _, info = env.step(np.full(4, 5))
        trained |= set(env.slot_seed.tolist())
    assert len(trained) > 4 and not ev & trained
    assert not ev & set(scenario_ids("simulate", seed, 2000)) and not ev & set(scenario_ids("tuning", seed, 2000))


# ----------------------------------------------------------------------------- statistics
def test_paper_phases_from_relative_speed_and_gap():
    gap = np.array([30.0, 3.0, 25.0, 25.0, 50.0])
    ego = np.array([5.0, 10.0, 10.0, 10.2, 10.0])
    lead = np.array([10.0, 5.0, 10.0, 10.0, 10.0])
    ph = phases(gap, ego, lead, np.full(5, 20.0), np.full(5, 30.0), 0.5)
    assert ph.tolist() == ["acceleration", "braking", "following", "following", "other"]


def test_mcnemar_and_t_interval_by_hand():
    a = np.array([1] * 10 + [0] * 2 + [1] * 80, bool)
    b = np.array([0] * 10 + [1] * 2 + [1] * 80, bool)
    n01, n10, p = mcnemar(a, b)
    assert (n01, n10) == (10, 2)
    assert p == pytest.approx(2 * sum(__import__("math").comb(12, k) for k in range(3)) / 2 ** 12)
    m, lo, hi = t_interval([0.9, 1.0, 0.95])
    assert m == pytest.approx(0.95) and hi - m == pytest.approx(4.302653 * 0.05 / np.sqrt(3), rel=1e-5)
    assert np.isnan(t_interval([0.9])[1])
    # three seeds far apart: the t interval alone runs past a rate's [0, 1]; it is clipped there
    m, lo, hi = t_interval([0.01, 0.9, 0.99], (0.0, 1.0))
    assert m == pytest.approx(0.6333333) and (lo, hi) == (0.0, 1.0)
    assert t_interval([0.01, 0.9, 0.99])[1] < 0 < t_interval([0.01, 0.9, 0.99])[2] - 1


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("args, needle", [
    (["evaluate", "--suite", "nosuch"], "--suite"),
    (["evaluate", "--policies", "nosuch"], "unknown policy 'nosuch'"),
    (["evaluate", "--drowsiness", "psychic"], "evaluate.drowsiness"),
    (["train-agent", "--seeds", "0,1,1"], "listed twice"),
    (["train-agent", "--seeds", "0,x"], "non-negative integers"),
    (["evaluate", "--scenarios", "0"], "at least 1"),
    (["detect", "/nonexistent.edf"], "recording not found"),
    (["detect", "/nonexistent/rec"], "recording not found"),
])
def test_bad_evaluation_arguments_fail_before_any_work(tmp_path, args, needle):
    res = CliRunner().invoke(app, ["--artifacts", str(tmp_path / "art")] + args)
    assert res.exit_code != 0 and needle in res.output and "Traceback" not in res.output
    assert len(res.output.strip().splitlines()) == 1
    assert not (tmp_path / "art").exists() or not any((tmp_path / "art").rglob("manifest.json"))


@pytest.mark.slow
def test_the_process_count_and_the_packing_do_not_change_an_evaluation(tmp_path):
    """Two processes and simulator calls of up to 4000 scenarios, against one process and calls
    of at most 7 (so every group plays alone): the same key and the same bytes. The tables
    themselves are checked against their episodes on the end-to-end chain
    (``tests/test_end_to_end.py``)."""
    import torch

    from pipelines.agents.dqn import QNetwork
    from pipelines.cache import ArtifactStore
    from pipelines.evaluate import evaluate

    cfg = load_config(None, {"evaluate": {"robustness": True, "robustness_scenarios": 2, "delays_s": [0.5],
                                          "robustness_suites": ["stress"], "batch": 30, "hard_fraction_min": 0.0,
                                          "n_jobs": 2}, "sim": {"episode_s": 10.0}})
    runs = {}
    for seed in (0, 1):
        d = tmp_path / f"dd-dqn-{seed}"
        d.mkdir()
        torch.manual_seed(seed)
        names = observation_names(history_of(cfg))  # the columns this config observes
        net = QNetwork(len(names), 6, [8], [8], dueling=True)
        torch.save(net.state_dict(), d / "policy.pt")
        (d / "policy.json").write_text(__import__("json").dumps(
            {"algo": "dd-dqn", "n_obs": len(names), "observation": names, "n_actions": 6, "shared_layers": [8],
             "stream_layers": [8], "dueling": True, "blind": False}))
        runs.setdefault("dd-dqn", {})[seed] = dataclasses.make_dataclass("A", ["path", "key"])(d, f"k{seed}")
    art = evaluate(cfg, ArtifactStore(tmp_path / "store"), ["dd-dqn", "idm"], runs, 6, suite="stress")
    serial = load_config(None, {"evaluate": dict(cfg["evaluate"], n_jobs=1, rollout_slots=7), "sim": {"episode_s": 10.0}})
    again = evaluate(serial, ArtifactStore(tmp_path / "store"), ["dd-dqn", "idm"], runs, 6, suite="stress", force=True)
    assert again.key == art.key  # the process count and the packing are not part of the artefact ...
    for name in ("evaluation.csv", "robustness.csv", "evaluation_aggregates.csv"):  # ... and do not change it
        assert again.file(name).read_bytes() == art.file(name).read_bytes()


BAD_ARGS = [
    ["evaluate", "--policies", "nosuch"],
    ["evaluate", "--suite", "nosuch"],
    ["evaluate", "--scenarios", "0"],
    ["train-agent", "--algo", "nosuch"],
    ["simulate", "--scenarios", "-1"],
    ["simulate", "--policy", "nosuch"],
    ["detect", "/nonexistent.edf"],
    ["sweep-configs", "--configs", "nosuch"],
]


def test_bad_arguments_are_refused_before_the_heavy_libraries_load(tmp_path):
    """The checks that run before any work are import-light: a bad argument is answered without
    loading torch or scipy.signal (seconds of import alone) and leaves nothing behind. Every
    command runs in one fresh interpreter, one after the other, each judged by what that
    interpreter has imported once it returns: a refusal that imports a heavy library is named,
    and the ones after it are not blamed (they would see it already loaded).
    (The wall-clock figure lives in benchmarks/bad_args.py.)"""
    import json
    import subprocess
    import sys

    probe = (
        "import contextlib, io, json, sys\n"
        "from drowsycli.main import app\n"
        "for art, args in json.loads(sys.argv[1]):\n"
        "    err = io.StringIO()\n"
        "    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(err):\n"
        "        try:\n"
        "            app(['--artifacts', art] + args)\n"
        "            code = 0\n"
        "        except SystemExit as e:\n"
        "            code = e.code\n"
        "    heavy = [m for m in ('torch', 'scipy.signal') if m in sys.modules]\n"
        "    print('RESULT', json.dumps({'args': args, 'code': code, 'heavy': heavy, 'out': err.getvalue()}))\n"
        "    if heavy:\n"
        "        break\n"
    )
    runs = [(str(tmp_path / f"art{i}"), args) for i, args in enumerate(BAD_ARGS)]
    res = subprocess.run([sys.executable, "-c", probe, json.dumps(runs)], capture_output=True, text=True,
                         cwd=tmp_path, timeout=300)
    results = [json.loads(x[len("RESULT "):]) for x in res.stdout.splitlines() if x.startswith("RESULT ")]
    assert results, res.stdout + res.stderr
    for got in results:
        assert got["heavy"] == [], f"heavy imports before the check of {got['args']}: {got['heavy']}"
        assert got["code"] == 2, got
        assert "error:" in got["out"] and "Traceback" not in got["out"], got
    assert [got["args"] for got in results] == BAD_ARGS, res.stderr[-2000:]
    for art, _ in runs:
        assert not Path(art).exists()
    assert not (tmp_path / "results").exists()


def test_a_held_out_family_is_never_drawn_in_training_or_selection_and_is_reported(tmp_path):
    """heldout_config removes the family from the training mix (training and selection scenarios
    never draw it) but keeps it evaluable; the study compares both agents on that family only."""
    import json

    import pandas as pd
    import torch

    from pipelines.agents.dqn import QNetwork
    from pipelines.cache import ArtifactStore
    from pipelines.evaluate import evaluate
    from pipelines.agent_runs import heldout_config
    from pipelines.agents.selection import final_seeds
    from pipelines.rollout import validation_seeds
    from pipelines.seeds import scenario_ids
    from pipelines.sim.scenarios import draw_scenario

    cfg = load_config(None, {"evaluate": {"robustness": True, "robustness_scenarios": 6, "delays_s": [0.0],
                                          "robustness_suites": ["stress"], "batch": 8, "hard_fraction_min": 0.0,
                                          "n_jobs": 1}})
    held = heldout_config(cfg, "cut_in")
    train_kinds = {draw_scenario(s, held).kind for s in scenario_ids("train", 0, 400)}
    select_kinds = {draw_scenario(s, held).kind for s in validation_seeds(held, 200) + final_seeds(held)}
    assert "cut_in" not in train_kinds | select_kinds and "highway_stop" in train_kinds
    assert {draw_scenario(s, held, ["cut_in"]).kind for s in scenario_ids("train", 0, 20)} == {"cut_in"}
    runs, tagged = {}, {}
    for name, seed in (("full", 0), ("held", 1)):
        d = tmp_path / name
        d.mkdir()
        torch.manual_seed(seed)
        names = observation_names(history_of(cfg))
        torch.save(QNetwork(len(names), 6, [8], [8], dueling=True).state_dict(), d / "policy.pt")
        (d / "policy.json").write_text(json.dumps({"algo": "dd-dqn", "n_obs": len(names), "observation": names,
                                                   "n_actions": 6, "shared_layers": [8], "stream_layers": [8],
                                                   "dueling": True, "blind": False}))
        tagged[name] = dataclasses.make_dataclass("A", ["path", "key"])(d, f"k-{name}")
    runs["dd-dqn"] = {0: tagged["full"]}
    art = evaluate(cfg, ArtifactStore(tmp_path / "store"), ["dd-dqn", "idm"], runs, 8, suite="stress",
                   heldout_runs={"cut_in": tagged["held"]})  # the study needs one suite, not all three
    assert art.manifest["inputs"]["heldout/cut_in"] == "k-held"
    h = pd.read_csv(art.file("heldout_families.csv"))
    assert set(h.suite) == {"cut_in"} and len(h) == 4
    assert set(h.value) == {f"{a}, {c}" for a in ("trained with it", "held out in training") for c in ("drowsy", "alert")}
    assert "Held-out family" in art.file("evaluation.md").read_text()


def test_summarise_intervals_and_paired_tests_from_first_principles():
    """``summarise`` on a hand-made table: success rates, Wilson intervals from the quadratic they
    solve, and Wilcoxon signed-rank p-values by enumerating every sign assignment (exact, small
    n, no ties), each computed here without the code under test."""
    import itertools

    import pandas as pd

    from pipelines.evaluate import summarise

    rng = np.random.default_rng(4)
    n = 9
    base = {"suite": "stress", "policy": "p", "agent_seed": 0, "collision": False, "mean_following_distance_m": 20.0,
            "mean_brake": 0.2, "mean_throttle": 0.3, "acceleration_s": 5.0, "braking_s": 5.0, "following_s": 20.0,
            "min_ttc_s": 3.0, "rms_jerk": 1.0, "brake_changes": 2.0, "drowsy_detected_fraction": 0.5}
    drowsy_ret = rng.normal(0, 1, n).round(6)
    alert_ret = (drowsy_ret + rng.normal(0.7, 1, n)).round(6)
    success = {"drowsy": [1, 1, 0, 1, 0, 1, 1, 1, 0], "alert": [1] * 8 + [0]}
    rows = []
    for cond, ret in (("drowsy", drowsy_ret), ("alert", alert_ret)):
        for i in range(n):
            rows.append(dict(base, condition=cond, scenario_id=i, success_paper=success[cond][i],
                             success_ours=success[cond][i], time_below_dmin_s=float(i), **{"return": ret[i]}))
    table, paired = summarise(pd.DataFrame(rows))
    z = 1.959964
    for cond in ("drowsy", "alert"):
        r = table[table.condition == cond].iloc[0]
        k = sum(success[cond])
        assert r.success_paper == k / n
        p_hat = k / n  # Wilson: the p with (p_hat - p)^2 = z^2 p (1 - p) / n
        roots = sorted(np.roots([1 + z * z / n, -(2 * p_hat + z * z / n), p_hat * p_hat]).real)
        assert r.success_paper_ci == f"[{roots[0]:.3f}, {roots[1]:.3f}]"
    d = drowsy_ret - alert_ret
    ranks = pd.Series(np.abs(d)).rank().to_numpy()
    w_obs = ranks[d > 0].sum()
    stats = [sum(r for r, s in zip(ranks, signs) if s) for signs in itertools.product([0, 1], repeat=n)]
    mean = ranks.sum() / 2
    p_exact = np.mean([abs(s - mean) >= abs(w_obs - mean) - 1e-9 for s in stats])
    got = paired[paired.metric == "return"].wilcoxon_p.iloc[0]
    assert got == pytest.approx(p_exact, rel=1e-9)
    assert paired[paired.metric == "return"].drowsy_minus_alert_mean.iloc[0] == pytest.approx(d.mean(), abs=1e-4)
