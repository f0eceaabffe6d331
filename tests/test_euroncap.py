"""The Euro NCAP AEB Car-to-Car Rear suite: its grid is the config's, its scenarios start where the
protocol says, its measures are worked by hand, and it is never part of training."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from pipelines.checks import validate_config
from pipelines.config import load_config
from pipelines.errors import DrowsyError
from pipelines.evaluate.euroncap import euroncap_markdown, euroncap_size, euroncap_table, point_score
from pipelines.rollout import evaluation_seeds, run_episodes
from pipelines.sim.controllers import make_baseline
from pipelines.sim.core import COAST
from pipelines.sim.scenarios import draw_scenario, euroncap_points, lead_speed_profile, suite_kinds


def cfg_of(**euroncap):
    return validate_config(load_config(None, {"evaluate": {"euroncap": euroncap}} if euroncap else None))


def test_the_grid_is_the_configs_and_each_point_is_played_in_turn():
    cfg = cfg_of()
    e = cfg.evaluate.euroncap
    pts = euroncap_points(cfg)
    n = len(e.ccrs_speeds_kmh) + len(e.ccrm_speeds_kmh) + len(e.ccrb_gaps_m) * len(e.ccrb_decels_mps2)
    assert len(pts) == n == 30 and euroncap_size(cfg) == n * e.repeats
    seeds = evaluation_seeds(cfg, 2 * n)
    played = [draw_scenario(s, cfg, suite_kinds(cfg, "euroncap")) for s in seeds]
    assert [sc.kind for sc in played[:n]] == [p["kind"] for p in pts]
    assert [sc.ego_speed_mps for sc in played[:n]] == [sc.ego_speed_mps for sc in played[n:]]  # repetition 2
    # never drawn for training or a random suite
    assert not {sc.kind for sc in (draw_scenario(s, cfg) for s in seeds)} & {"ccrs", "ccrm", "ccrb"}
    with pytest.raises(DrowsyError, match="sim.scenario.kinds"):
        validate_config(load_config(None, {"sim": {"scenario": {"kinds": ["cruise", "ccrs"], "weights": [1, 1]}}}))


def test_scenarios_start_where_the_protocol_says():
    cfg = cfg_of()
    kinds = suite_kinds(cfg, "euroncap")
    by_kind = {}
    for s in evaluation_seeds(cfg, 30):
        sc = draw_scenario(s, cfg, kinds)
        by_kind.setdefault(sc.kind, []).append(sc)
    ccrs50 = next(sc for sc in by_kind["ccrs"] if abs(sc.ego_speed_mps - 50 / 3.6) < 1e-3)
    assert ccrs50.lead_speed_mps == 0 and ccrs50.initial_gap_m == pytest.approx(4.0 * 50 / 3.6, abs=1e-3)
    ccrm80 = next(sc for sc in by_kind["ccrm"] if abs(sc.ego_speed_mps - 80 / 3.6) < 1e-3)
    assert ccrm80.lead_speed_mps == pytest.approx(20 / 3.6, abs=1e-3)
    assert ccrm80.initial_gap_m == pytest.approx(4.0 * 60 / 3.6, abs=1e-3)
    b = next(sc for sc in by_kind["ccrb"] if sc.initial_gap_m == 12 and sc.decel_mps2 == 6)
    assert b.ego_speed_mps == b.lead_speed_mps == pytest.approx(50 / 3.6, abs=1e-3)
    v = lead_speed_profile(b, cfg, int(10 / cfg.sim.dt))
    t = np.arange(v.size) * cfg.sim.dt
    assert (v[t < 2.0 - 1e-9] == v[0]).all()  # steady until the target brakes at 2 s
    assert v[int(round(3.0 / cfg.sim.dt))] == pytest.approx(50 / 3.6 - 6.0 * 1.0, abs=0.1)
    assert v[-1] == 0 and (np.diff(v) <= 1e-12).all()
    for sc in by_kind["ccrs"] + by_kind["ccrm"]:
        assert (lead_speed_profile(sc, cfg, 200) == sc.lead_speed_mps).all()


def test_measures_by_hand():
    assert point_score(False, 0.0, 50.0) == 1.0
    assert point_score(True, 20.0, 50.0) == pytest.approx(0.6) and point_score(True, 60.0, 50.0) == 0.0
    cfg = cfg_of(repeats=2)
    seeds = evaluation_seeds(cfg, euroncap_size(cfg))
    from pipelines.sim.scenarios import euroncap_point

    rows = []
    for k, s in enumerate(seeds):
        p = euroncap_point(s, cfg)
        hit = p["kind"] == "ccrs" and p["vut_kmh"] == 80 and k < 30  # one of the two runs at 80 km/h
        rows.append({"suite": "euroncap", "policy": "x", "condition": "drowsy", "scenario_id": s,
                     "kind": p["kind"], "collision": hit, "impact_speed_mps": 40 / 3.6 if hit else 0.0})
    t = euroncap_table(pd.DataFrame(rows), cfg).set_index(["kind", "vut_kmh"])
    r = t.loc[("ccrs", 80.0)]
    assert r.runs == 2 and r.avoided == 0.5 and r.impact_kmh_mean == pytest.approx(40.0)
    assert r.score == pytest.approx((1 + 0.5) / 2)  # avoided, and 40 of 80 km/h taken off
    md = "\n".join(euroncap_markdown(t.reset_index(), cfg))
    assert "| x | drowsy | " in md and "50 (40)" in md
    ccrs = t.loc["ccrs"].score.mean()
    assert f"{100 * ccrs:.1f} %" in md


def test_a_policy_that_never_brakes_hits_every_stationary_target_near_its_test_speed():
    cfg = cfg_of(repeats=1)
    seeds = evaluation_seeds(cfg, euroncap_size(cfg))

    def coast(obs):
        return np.full(np.atleast_2d(obs).shape[0], COAST)

    rows, _ = run_episodes(cfg, coast, seeds, "alert", None, suite_kinds(cfg, "euroncap"))
    df = pd.DataFrame(rows).assign(policy="coast", suite="euroncap", agent_seed=-1)
    t = euroncap_table(df, cfg)
    ccrs = t[t.kind == "ccrs"]
    assert (ccrs.avoided == 0).all()
    # coasting for 4 s loses only what rolling resistance and drag take (under 4 km/h): the impact
    # speed is the closing speed at contact, just below the test speed
    assert ((ccrs.impact_kmh_mean < ccrs.vut_kmh) & (ccrs.impact_kmh_mean > ccrs.vut_kmh - 4.0)).all()
    assert np.allclose(ccrs.score, 1 - ccrs.impact_kmh_mean / ccrs.vut_kmh, atol=1e-3) and (ccrs.score < 0.25).all()
    # IDM, drowsy, brakes from the first metre: the protocol's 4 s start avoids every point
    rows, _ = run_episodes(cfg, make_baseline("idm", cfg), seeds, "drowsy", None, suite_kinds(cfg, "euroncap"))
    assert not any(r["collision"] for r in rows)


def test_bad_euroncap_settings_are_refused():
    with pytest.raises(DrowsyError, match="ccrm_speeds_kmh.*above ccrm_target_kmh"):
        cfg_of(ccrm_speeds_kmh=[15, 30])
    base = load_config(None)
    fastest = max(base.evaluate.euroncap.ccrs_speeds_kmh) / 3.6
    with pytest.raises(DrowsyError, match="inside the radar's range"):  # the fastest CCRs starts past the reach
        cfg_of(start_ttc_s=1.2 * base.sim.radar.range_m / fastest)
    cfg_of(start_ttc_s=0.9 * base.sim.radar.range_m / fastest)  # ... and just inside it is accepted
    with pytest.raises(DrowsyError, match="evaluate.euroncap.repeats"):
        cfg_of(repeats=0)


def test_the_stage_reports_the_suite(tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.evaluate import evaluate

    cfg = validate_config(load_config(None, {"evaluate": {"robustness": False, "batch": 64, "n_jobs": 1,
                                                           "euroncap": {"repeats": 1}}}))
    art = evaluate(cfg, ArtifactStore(tmp_path / "store"), ["idm"], {}, 4, suite="euroncap")
    ncap = pd.read_csv(art.file("euroncap.csv"))
    assert len(ncap) == 2 * 30 and set(ncap.kind) == {"ccrs", "ccrm", "ccrb"}
    df = pd.read_csv(art.file("evaluation.csv"))
    assert set(df.suite) == {"euroncap"} and len(df) == 2 * 30 and "impact_speed_mps" in df
    md = art.file("evaluation.md").read_text()
    assert "Euro NCAP AEB Car-to-Car Rear" in md and "no agent is trained or selected on it" in md
    assert dataclasses.is_dataclass(cfg)
