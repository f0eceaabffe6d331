"""Lead-vehicle scenarios: a seed and a small spec, replayable exactly.

Kinds: ``start_from_rest`` (lead pulls away with a random throttle, then cruises),
``cruise`` (lead already at speed), ``gentle_decel`` / ``hard_decel`` (after pulling
away, the lead slows down at a random time), ``emergency_stop`` (it brakes to a
standstill) and ``stop_and_go`` (it stops, waits, pulls away again). The ego
always starts from rest behind a random gap: the agent has to start, follow and
brake, the paper's three phases.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class Scenario:
    seed: int
    kind: str
    initial_gap_m: float
    lead_speed_mps: float
    lead_throttle: float
    decel_mps2: float
    event_time_s: float

    def to_dict(self) -> dict:
        return asdict(self)


def draw_scenario(seed: int, cfg: dict, kinds: list[str] | None = None) -> Scenario:
    s = cfg["sim"]["scenario"]
    rng = np.random.default_rng([seed, 777])
    names = kinds or s["kinds"]
    weights = np.array([s["weights"][s["kinds"].index(k)] for k in names], dtype=float)
    kind = str(rng.choice(names, p=weights / weights.sum()))
    decel_range = {"gentle_decel": s["gentle_decel"], "hard_decel": s["hard_decel"],
                   "emergency_stop": s["emergency_decel"], "stop_and_go": s["hard_decel"]}.get(kind, [0.0, 0.0])
    return Scenario(seed=int(seed), kind=kind,
                    initial_gap_m=round(float(rng.uniform(*s["initial_gap_m"])), 3),
                    lead_speed_mps=round(float(rng.uniform(*s["lead_speed_mps"])), 3),
                    lead_throttle=round(float(rng.uniform(*s["lead_throttle"])), 3),
                    decel_mps2=round(float(rng.uniform(*decel_range)), 3),
                    event_time_s=round(float(rng.uniform(*s["event_time_s"])), 3))


KIND_CODES = {"start_from_rest": 0, "cruise": 1, "gentle_decel": 2, "hard_decel": 3, "emergency_stop": 4,
              "stop_and_go": 5}


def lead_speed_profile(sc: Scenario, cfg: dict, n_steps: int) -> np.ndarray:
    """Lead speed (m/s) at every simulation step (length ``n_steps + 1``)."""
    s, dt = cfg["sim"]["scenario"], cfg["sim"]["dt"]
    mu_g = cfg["sim"]["road"]["mu"] * cfg["sim"]["road"]["gravity"]
    return _profile(KIND_CODES[sc.kind], n_steps, dt, sc.lead_speed_mps, sc.lead_throttle * s["lead_max_accel"],
                    min(sc.decel_mps2, mu_g), sc.event_time_s)


@njit(cache=True)
def _profile(kind: int, n_steps: int, dt: float, target: float, accel: float, decel: float,
             event_time: float) -> np.ndarray:
    v = np.empty(n_steps + 1)
    v[0] = target if kind == 1 else 0.0
    stopped_at = -1.0
    for k in range(n_steps):
        t = k * dt
        cur = v[k]
        if (kind == 2 or kind == 3) and t >= event_time:
            floor = 0.35 * target if kind == 3 else 0.6 * target
            nxt = max(cur - decel * dt, min(floor, cur))
        elif (kind == 4 or kind == 5) and t >= event_time:
            if kind == 5 and stopped_at >= 0 and t >= stopped_at + 3.0:
                nxt = min(cur + accel * dt, target)
            else:
                nxt = max(cur - decel * dt, 0.0)
                if nxt == 0.0 and stopped_at < 0:
                    stopped_at = t
        elif cur < target:
            nxt = min(cur + accel * dt, target)
        else:
            nxt = cur
        v[k + 1] = nxt
    return v
