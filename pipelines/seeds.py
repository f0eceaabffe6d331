"""Every random stream of the project, named once, disjoint for any ``seed`` by construction.

A scenario is replayed from one integer id. Ids are built as
``(seed * 2**40 + index) * 8 + stream``: the low three bits name the stream, the rest
the (seed, index) pair, so two streams never share an id whatever the seed (a property
test checks it over many seeds). The evaluation stream is used only by
``drowsy evaluate``; training, policy selection, tuning scripts and ``drowsy simulate``
each have their own.
"""

from __future__ import annotations

STREAMS = {"train": 0, "validation": 1, "evaluation": 2, "simulate": 3, "tuning": 4, "demonstration": 5}
INDEX_LIMIT = 2**40


def scenario_id(stream: str, seed: int, index: int) -> int:
    """The id of scenario ``index`` of ``stream`` under the global ``seed``."""
    if seed < 0 or not 0 <= index < INDEX_LIMIT:
        raise ValueError(f"seed must be >= 0 and index in [0, 2**40), got seed={seed}, index={index}")
    return (seed * INDEX_LIMIT + index) * 8 + STREAMS[stream]


def scenario_ids(stream: str, seed: int, n: int, start: int = 0) -> list[int]:
    return [scenario_id(stream, seed, start + i) for i in range(n)]


def stream_of(sid: int) -> str:
    """Which stream a scenario id belongs to."""
    code = sid % 8
    return next(name for name, c in STREAMS.items() if c == code)
