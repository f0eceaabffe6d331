"""CNM capsule configurations: capsule size C (samples), count N, overlap M.

For a window of L samples, N capsules of C samples with consecutive overlap M
tile the window exactly when ``M = (C·N − L) / ((N − 1)·C)`` (paper Eq. overlap).
A configuration is a candidate when ``0 < M < 1`` and M has an exact value with
the configured number of decimals (two: the paper's ``C6400_N6_M72``). Exact
rational arithmetic (``fractions.Fraction``) decides, never floating point.

Capsule starts
--------------
The step between capsule starts is ``(L − C) / (N − 1)`` samples, which need not
be a whole number (``C6144_N151_M99``: 61.44). Capsule ``k`` starts at
``round_half_up(k · (L − C) / (N − 1))``: the first starts at 0, the last ends
exactly at L, and every start is within half a sample of its exact position, so
consecutive steps differ by at most one sample.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .config import require, validates
from .errors import ConfigError
from .settings import Settings

NAME = re.compile(r"^C(?P<C>\d+)_N(?P<N>\d+)_M(?P<M>\d+)$")


@dataclass(frozen=True, order=True)
class CNM:
    C: int  # capsule size, samples
    N: int  # capsules per window
    M: Fraction  # overlap between consecutive capsules, exact
    L: int  # window length, samples
    decimals: int = 2

    @property
    def name(self) -> str:
        return f"C{self.C}_N{self.N}_M{int(self.M * 10**self.decimals)}"

    @property
    def step(self) -> Fraction:
        """Exact distance between consecutive capsule starts, in samples."""
        return Fraction(self.L - self.C, self.N - 1)

    def starts(self) -> np.ndarray:
        """Capsule start samples (round half up of the exact positions)."""
        return np.array([int((k * self.step + Fraction(1, 2)).__floor__()) for k in range(self.N)], dtype=np.int64)

    def seconds(self, sampling_rate: float) -> float:
        return self.C / sampling_rate

    def row(self, sampling_rate: float) -> dict:
        return {
            "name": self.name,
            "C": self.C,
            "C_s": self.seconds(sampling_rate),
            "N": self.N,
            "M": float(self.M),
            "step": float(self.step),
        }


@validates
def validate(cfg: Settings) -> None:
    c = cfg.cnm
    lo, hi = c.capsule_s
    require(0 < lo <= hi, "cnm.capsule_s", "[low, high] seconds with 0 < low <= high", c.capsule_s)
    nlo, nhi = c.capsules
    require(2 <= nlo <= nhi, "cnm.capsules", "[low, high] with 2 <= low <= high", c.capsules)
    require(c.decimals >= 0, "cnm.decimals", "non-negative", c.decimals)


def enumerate_configs(cfg: Settings) -> list[CNM]:
    """Every candidate configuration, sorted by (C, N).

    Examples
    --------
    >>> from pipelines.config import load_config
    >>> names = [c.name for c in enumerate_configs(load_config(None))]
    >>> len(names), "C6400_N6_M72" in names
    (66, True)
    """
    validate(cfg)
    c = cfg.cnm
    fs = cfg.data.sampling_rate
    L = int(round(cfg.extract.window_s * fs))
    scale = 10**c.decimals
    out = []
    lo, hi = c.capsule_s
    for seconds in range(int(np.ceil(lo)), int(np.floor(hi)) + 1):
        C = int(seconds * fs)
        if C > L:
            continue
        for N in range(c.capsules[0], c.capsules[1] + 1):
            M = Fraction(C * N - L, (N - 1) * C)
            if 0 < M < 1 and (M * scale).denominator == 1:
                out.append(CNM(C, N, M, L, c.decimals))
    return sorted(out)


def by_name(names: list[str], cfg: Settings) -> list[CNM]:
    """Look configurations up by name; an unknown one lists the nearest valid names."""
    table = {c.name: c for c in enumerate_configs(cfg)}
    out = []
    for name in names:
        if name not in table:
            near = difflib.get_close_matches(name, list(table), n=3, cutoff=0.5)
            hint = f"; nearest valid: {', '.join(near)}" if near else ""
            raise ConfigError(f"unknown CNM configuration '{name}'{hint} (see `drowsy sweep-configs --list`)")
        out.append(table[name])
    return out


def selected(cfg: Settings) -> list[CNM]:
    """The configurations a sweep runs: ``cnm.configs`` (names) or, if null, all of them."""
    names = cfg.cnm.configs
    return enumerate_configs(cfg) if names is None else by_name(names, cfg)
