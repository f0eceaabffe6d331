"""The exported greedy policy: loading a policy artefact and acting with it.

Training (``agents/stage.py``) writes policies; evaluation, simulation and policy
selection read them through this module, so neither depends on the other.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from ..errors import DrowsyError
from ..settings import Settings
from ..sim.core import N_ACTIONS, THETA
from ..threads import torch_threads  # noqa: F401  (re-exported)
from .networks import QNetwork


class GreedyPolicy:
    """argmax_a Q(s, a); ``blind``: the θ ablation, which always observes θ = 0."""

    def __init__(self, net: torch.nn.Module, blind: bool = False):
        self.net, self.blind = net, blind
        # the hot path of every rollout: QNetwork's forward without per-layer module dispatch
        self._q: Callable[[torch.Tensor], torch.Tensor] = net.q_function() if isinstance(net, QNetwork) else net

    def __call__(self, obs):
        x = np.array(np.atleast_2d(obs), dtype=np.float32)
        if self.blind:
            x[:, THETA] = 0.0
        with torch.no_grad():
            return self._q(torch.from_numpy(x)).argmax(1).numpy()


def load_policy(art_or_dir, cfg: Settings | None = None) -> tuple[torch.nn.Module, dict]:
    """The exported policy (online Q-network) and its description; checks the spaces (against
    the observation ``cfg`` makes, when given: a policy trained on other columns is refused)."""
    from ..sim.core import observation_names, observation_of

    path = Path(getattr(art_or_dir, "path", art_or_dir))
    meta_file, weights = path / "policy.json", path / "policy.pt"
    if not meta_file.is_file() or not weights.is_file():
        raise DrowsyError(f"{path}: not a policy artefact (needs policy.json and policy.pt)")
    meta = json.loads(meta_file.read_text())
    names = meta.setdefault("observation", observation_names(0))  # artefacts before the column list
    want = observation_of(cfg) if cfg is not None else names
    if meta.get("n_obs") != len(want) or names != want or meta.get("n_actions") != N_ACTIONS:
        o = cfg.sim.observation if cfg is not None else None
        raise DrowsyError(
            f"{path}: checkpoint is for observations of size {meta.get('n_obs')} and "
            f"{meta.get('n_actions')} actions; the environment has "
            f"{len(want)} and {N_ACTIONS} (sim.observation.history: {o.history if o else 0}, "
            f"reaction_cue_s: {o.reaction_cue_s if o else 0:g}; retrain the policy for this observation)"
        )
    net = QNetwork(meta["n_obs"], meta["n_actions"], meta["shared_layers"], meta["stream_layers"], meta["dueling"])
    try:
        net.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
    except RuntimeError as exc:
        raise DrowsyError(
            f"{weights}: weights do not match the network in policy.json ({str(exc).splitlines()[0]})"
        ) from None
    net.eval()
    return net, meta


def greedy_from(art_or_dir, cfg: Settings | None = None) -> GreedyPolicy:
    net, meta = load_policy(art_or_dir, cfg)
    return GreedyPolicy(net, blind=bool(meta.get("blind", False)))
