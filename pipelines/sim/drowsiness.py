"""Drowsiness signals θ(t) for an episode: scripted, or a detector timeline.

A source gives, per decision step, the *detected* state (what the agent observes)
and the *true* state. Scripted sources (``off``, ``on``, ``markov``: a two-state
switch with per-second rates) have detected = true. A timeline source reads the
CSV written by ``drowsy detect`` (``time_s``, ``probability``, ``decision`` and,
when the recording's events are known, ``truth``) from an offset, holding each
window's decision until the next window ends.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from numba import njit

from ..errors import DataError
from ..settings.sections import SimDrowsinessSettings


def scripted(
    kind: str, n: int, rng: np.random.Generator, d: SimDrowsinessSettings, step_s: float
) -> tuple[np.ndarray, np.ndarray]:
    if kind == "off":
        theta = np.zeros(n, dtype=np.int8)
    elif kind == "on":
        theta = np.ones(n, dtype=np.int8)
    elif kind == "markov":
        state = int(rng.uniform() < d.start_drowsy)
        p_on, p_off = 1 - np.exp(-d.p_on * step_s), 1 - np.exp(-d.p_off * step_s)
        theta = _markov(rng.uniform(size=n), state, p_on, p_off)
    else:
        raise DataError(f"sim.drowsiness.scripted must be off, on or markov, got {kind!r}")
    return theta, theta.copy()


def load_timeline(path: str | Path) -> pd.DataFrame:
    path = Path(path)
    if not path.is_file():
        raise DataError(f"{path}: drowsiness timeline not found (write one with `drowsy detect`)")
    try:
        tl = pd.read_csv(path)
    except (pd.errors.EmptyDataError, pd.errors.ParserError):
        raise DataError(f"{path}: drowsiness timeline is empty or not a CSV") from None
    missing = {"time_s", "decision"} - set(tl.columns)
    if missing or tl.empty:
        raise DataError(f"{path}: drowsiness timeline needs columns time_s, decision and at least one row")
    return tl.sort_values("time_s").reset_index(drop=True)


def from_timeline(
    tl: pd.DataFrame, offset_s: float, n: int, step_s: float, *, wrap: bool = False, source: str = "timeline"
) -> tuple[np.ndarray, np.ndarray]:
    """Detected and true θ for ``n`` decision steps starting ``offset_s`` into the timeline."""
    times = tl.time_s.to_numpy(float)
    t = offset_s + np.arange(n) * step_s
    span = times[-1] - times[0]
    if t[-1] > times[-1] and not wrap:
        raise DataError(
            f"{source}: timeline covers {times[0]:.0f}-{times[-1]:.0f} s, too short for an episode "
            f"from {offset_s:.0f} s ({n * step_s:.0f} s); allow wrap-around to reuse it"
        )
    if wrap and span > 0:
        t = times[0] + np.mod(t - times[0], span)
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1)
    detected = tl.decision.to_numpy(np.int8)[idx]
    truth = tl.truth.to_numpy(np.int8)[idx] if "truth" in tl.columns else detected.copy()
    return detected, truth


@njit(cache=True)
def _markov(u: np.ndarray, state: int, p_on: float, p_off: float) -> np.ndarray:
    theta = np.empty(u.size, dtype=np.int8)
    for k in range(u.size):
        theta[k] = state
        if state == 1:
            state = 1 if u[k] >= p_off else 0
        else:
            state = 1 if u[k] < p_on else 0
    return theta
