"""Properties over many generated cases (hypothesis): capsule tiling, window selection and the
timeline replay that drives the simulator's θ."""

from fractions import Fraction

import numpy as np
import pandas as pd
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines import windows as W
from pipelines.cnm import CNM
from pipelines.sim import drowsiness

L = 15360  # a 120 s window at 128 Hz

FAST = settings(max_examples=150, deadline=None)


@st.composite
def cnms(draw):
    C = draw(st.integers(min_value=256, max_value=L))
    N = draw(st.integers(min_value=2, max_value=12))
    return CNM(C, N, Fraction(C * N - L, (N - 1) * C), L)


@FAST
@given(cnms())
def test_capsules_tile_the_window(c):
    s = c.starts()
    assert s.size == c.N and s[0] == 0 and s[-1] + c.C == L  # first at the start, last at the end
    assert np.all((s >= 0) & (s + c.C <= L))  # every capsule inside the window
    d = np.diff(s)
    assert np.all(np.abs(d - float(c.step)) <= 1)  # evenly spaced up to rounding
    if c.step <= c.C:  # overlapping (or touching) capsules: together they cover every sample
        assert np.all(s[1:] <= s[:-1] + c.C)


events = st.lists(st.floats(min_value=0, max_value=7200, allow_nan=False), max_size=25)


@FAST
@given(events, st.floats(min_value=0, max_value=300), st.floats(min_value=0, max_value=200),
       st.sampled_from(["end", "start", "center"]), st.integers(0, 2**31 - 1))
def test_windows_are_disjoint_inside_and_keep_their_guards(ev, min_gap, guard, align, seed):
    ev = np.asarray(ev)
    duration, length = 7200.0, 120.0
    dews, _ = W.select_dews(ev, duration, length, align, min_gap)
    for w in dews:  # inside the recording, placed as aligned on its press
        assert 0 <= w.start_s and w.start_s + length <= duration + 1e-6
        assert abs(w.start_s - W.dew_start(w.event_s, length, align)) < 1e-6
    kept = sorted(w.event_s for w in dews)
    assert all(b - a >= min_gap for a, b in zip(kept, kept[1:]))
    forbidden = W.forbidden_intervals(ev, dews, length, guard)
    nsrw = np.sort(W.nsrw_slots(duration, length, forbidden, np.random.default_rng(seed)))
    assert np.all(np.diff(nsrw) >= length - 1e-6)  # normal windows never overlap one another
    for s in nsrw:
        assert 0 <= s and s + length <= duration + 1e-6
        for e in ev:  # the guard from every press: [e - L - guard, e + guard] stays free
            assert s + length <= e - length - guard + 1e-3 or s >= e + guard - 1e-3
        for w in dews:
            assert not W.overlaps(s, w.start_s, length)


@FAST
@given(st.lists(st.integers(0, 1), min_size=2, max_size=40), st.floats(0, 500), st.integers(1, 300),
       st.sampled_from([0.1, 0.5, 1.0]))
def test_timeline_replay_holds_each_decision_until_the_next_update(decisions, offset, n, step):
    times = 120.0 + 12.0 * np.arange(len(decisions))
    tl = pd.DataFrame({"time_s": times, "probability": np.asarray(decisions, float), "decision": decisions})
    det, true = drowsiness.from_timeline(tl, 120.0 + offset, n, step, wrap=True)
    assert det.shape == (n,) and np.array_equal(det, true)  # without a truth column θ_true is θ
    span = times[-1] - times[0]
    for k in range(0, n, max(1, n // 10)):
        t = 120.0 + offset + k * step
        t = times[0] + np.mod(t - times[0], span) if span > 0 else t
        latest = max(int(np.searchsorted(times, t, side="right")) - 1, 0)
        assert det[k] == decisions[latest]  # the last update at or before t
