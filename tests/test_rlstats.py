"""The RL aggregates of Agarwal et al. (2021) against the definitions of their library rliable 1.2.0
(written out here from its ``metrics.py`` / ``library.py``, since rliable itself does not import
with our pins), and the stratified bootstrap's defining property: runs are resampled within a
task, tasks never."""

import numpy as np
import pandas as pd
import pytest
import scipy.stats

from pipelines import rlstats
from pipelines.config import load_config
from pipelines.errors import DrowsyError
from pipelines.evaluate.aggregates import aggregates, score_matrices, validate


def rates(rng, runs, tasks, n=40):
    """Success rates as an evaluation makes them: k successes of n episodes (ties are common)."""
    return rng.binomial(n, rng.uniform(0.8, 1.0, size=tasks), size=(runs, tasks)) / n


# rliable 1.2.0's definitions, verbatim in substance
def rliable_iqm(s):
    return scipy.stats.trim_mean(s, proportiontocut=0.25, axis=None)


def rliable_mean(s):
    return np.mean(np.mean(s, axis=0))


def rliable_median(s):
    return np.median(np.mean(s, axis=0))


def rliable_optimality_gap(s, gamma=1):
    return gamma - np.mean(np.minimum(s, gamma))


def rliable_probability_of_improvement(x, y):
    out = []
    for task in range(x.shape[1]):
        if np.array_equal(x[:, task], y[:, task]):
            out.append(0.5)
        else:
            u, _ = scipy.stats.mannwhitneyu(x[:, task], y[:, task], alternative="greater")
            out.append(u / (x.shape[0] * y.shape[0]))
    return np.mean(out)


@pytest.mark.parametrize("runs,tasks", [(5, 6), (3, 12), (1, 6), (10, 1)])
def test_point_estimates_follow_rliables_definitions(runs, tasks):
    rng = np.random.default_rng(runs * 100 + tasks)
    s = rates(rng, runs, tasks)
    assert rlstats.iqm(s) == pytest.approx(rliable_iqm(s))
    assert rlstats.mean(s) == pytest.approx(rliable_mean(s))
    assert rlstats.median(s) == pytest.approx(rliable_median(s))
    assert rlstats.optimality_gap(s) == pytest.approx(rliable_optimality_gap(s))
    for other_runs in (1, 3, runs):
        y = rates(rng, other_runs, tasks)
        assert rlstats.probability_of_improvement(s, y) == pytest.approx(rliable_probability_of_improvement(s, y))
    # the profile: the share of all runs x tasks strictly above τ
    taus = np.array([0.8, 0.9, 0.95, 1.0])
    assert np.allclose(rlstats.score_distribution(s, taus), [np.mean(s > t) for t in taus])


def test_improvement_by_hand():
    x = np.array([[1.0, 0.9], [0.8, 0.9]])
    y = np.array([[0.9, 0.9]])
    # task 0: 1.0 > 0.9 and 0.8 < 0.9 -> 1/2; task 1: two ties -> 1/2
    assert rlstats.probability_of_improvement(x, y) == 0.5
    assert rlstats.probability_of_improvement(x + 0.2, y) == 1.0
    assert rlstats.probability_of_improvement(y, x + 0.2) == 0.0


def test_the_bootstrap_resamples_runs_within_tasks_never_tasks():
    rng = np.random.default_rng(0)
    # every run agrees within a task, tasks differ: resampling runs changes nothing, so a
    # stratified interval has no width (a bootstrap over tasks or over all entries would)
    constant = np.tile([0.7, 0.9, 1.0], (5, 1))
    for fn in rlstats.AGGREGATES.values():
        point, lo, hi = rlstats.interval(constant, fn, 500, 0.95, rng)
        assert lo == hi == pytest.approx(point)
    source = rates(np.random.default_rng(0), 4, 3)
    boot = rlstats.stratified_resamples(source, 200, np.random.default_rng(1))
    for task in range(3):  # each task's column only ever holds that task's runs
        assert set(boot[:, :, task].ravel()) <= set(source[:, task])
    # varying runs give an interval that holds the point and has width
    s = rates(rng, 5, 6)
    point, lo, hi = rlstats.interval(s, rlstats.iqm, 2000, 0.95, np.random.default_rng(2))
    assert lo <= point <= hi and lo < hi


def test_interval_width_matches_the_sampling_spread_of_a_mean():
    # one task, many runs: the percentile interval of the mean approaches mean ± 1.96 sd / sqrt(n)
    rng = np.random.default_rng(4)
    s = rng.normal(0.5, 0.1, size=(400, 1))
    _, lo, hi = rlstats.interval(s, rlstats.mean, 4000, 0.95, np.random.default_rng(5))
    expected = 2 * 1.96 * s.std(ddof=1) / np.sqrt(len(s))
    assert hi - lo == pytest.approx(expected, rel=0.1)
    _, lo90, hi90 = rlstats.interval(s, rlstats.mean, 4000, 0.90, np.random.default_rng(5))
    assert hi90 - lo90 < hi - lo


def test_the_same_seed_gives_the_same_intervals():
    s = rates(np.random.default_rng(7), 5, 6)
    a = rlstats.interval(s, rlstats.iqm, 300, 0.95, np.random.default_rng(11))
    b = rlstats.interval(s, rlstats.iqm, 300, 0.95, np.random.default_rng(11))
    assert np.array_equal(np.array(a), np.array(b))


def episodes():
    """Per-episode rows as the evaluation writes them: two seeds of a learned policy, one rule."""
    rows = []
    plan = {  # (policy, seed): successes out of 4 per (kind, condition)
        ("dd-dqn", 0): {("cut_in", "drowsy"): 4, ("cut_in", "alert"): 4, ("stop", "drowsy"): 2, ("stop", "alert"): 4},
        ("dd-dqn", 1): {("cut_in", "drowsy"): 3, ("cut_in", "alert"): 4, ("stop", "drowsy"): 4, ("stop", "alert"): 4},
        ("idm", -1): {("cut_in", "drowsy"): 1, ("cut_in", "alert"): 4, ("stop", "drowsy"): 4, ("stop", "alert"): 4},
    }
    for (policy, seed), cells in plan.items():
        for (kind, cond), k in cells.items():
            for i in range(4):
                ok = i < k
                rows.append({"suite": "stress", "policy": policy, "agent_seed": seed, "kind": kind,
                             "condition": cond, "scenario_id": i, "success_paper": ok, "success_ours": ok})
    return pd.DataFrame(rows)


def test_score_matrices_and_tables_from_episodes():
    df = episodes()
    mats, tasks = score_matrices(df, "stress", "success_paper")
    assert tasks == ["cut_in/alert", "cut_in/drowsy", "stop/alert", "stop/drowsy"]
    assert np.array_equal(mats["dd-dqn"], [[1, 1, 1, 0.5], [1, 0.75, 1, 1]])
    assert np.array_equal(mats["idm"], [[1, 0.25, 1, 1]])
    cfg = load_config(None, {"evaluate": {"aggregates": {"reps": 500}}})
    agg = aggregates(df, cfg)
    e = agg.estimates.set_index(["policy", "metric", "estimator"])
    assert e.loc[("dd-dqn", "success_paper", "mean"), "value"] == pytest.approx((1 + 0.875 + 1 + 0.75) / 4)
    assert e.loc[("idm", "success_paper", "optimality_gap"), "value"] == pytest.approx(0.75 / 4)
    imp = agg.improvement.set_index(["metric", "other"]).loc[("success_paper", "idm")]
    # tasks: ties 0.5, cut_in drowsy 1.0 (1 and 0.75 > 0.25), ties 0.5, stop drowsy (0.5 < 1, 1 = 1) 0.25
    assert imp.probability_of_improvement == pytest.approx((0.5 + 1.0 + 0.5 + 0.25) / 4)
    prof = agg.profiles[(agg.profiles.policy == "idm") & (agg.profiles.metric == "success_paper")]
    assert prof.fraction.iloc[0] == pytest.approx(3 / 4) and (prof.low == prof.high).all()
    again = aggregates(df, cfg)
    pd.testing.assert_frame_equal(agg.estimates, again.estimates)


@pytest.mark.parametrize(
    "override,needle",
    [
        ({"metrics": ["return"]}, "evaluate.aggregates.metrics"),
        ({"reps": 10}, "evaluate.aggregates.reps"),
        ({"confidence": 1.5}, "evaluate.aggregates.confidence"),
        ({"profile_tau_min": 0.99, "profile_tau_max": 0.9}, "profile_tau_min / profile_tau_max"),
        ({"profile_points": 1}, "evaluate.aggregates.profile_points"),
        ({"reference": "nosuch"}, "evaluate.aggregates.reference"),
    ],
)
def test_bad_aggregate_settings_are_refused_by_name(override, needle):
    with pytest.raises(DrowsyError, match=needle.replace(".", r"\.")):
        validate(load_config(None, {"evaluate": {"aggregates": override}}))
