"""The Q-networks: one seed's ``QNetwork`` (shared trunk; advantage stream and, dueling, a value
stream) and ``StackedQNetwork``, S networks of one shape as one module (a leading seed axis,
batched matrix products) so that seeds train as one computation (``dqn.Learner``)."""

from __future__ import annotations

from collections.abc import Callable

import torch
import torch.nn.functional as F
from torch import nn


def mlp(sizes: list[int]) -> nn.Sequential:
    layers = []
    for a, b in zip(sizes[:-1], sizes[1:]):
        layers += [nn.Linear(a, b), nn.ReLU()]
    return nn.Sequential(*layers)


class QNetwork(nn.Module):
    """Shared 128-256-128 trunk; a 128-64 advantage stream (and, dueling, a 128-64 value stream)."""

    def __init__(self, n_obs: int, n_actions: int, shared: list[int], stream: list[int], dueling: bool):
        super().__init__()
        self.dueling = dueling
        self.shape = (n_obs, n_actions, list(shared), list(stream), dueling)
        self.trunk = mlp([n_obs] + list(shared))
        self.advantage = nn.Sequential(mlp([shared[-1]] + list(stream)), nn.Linear(stream[-1], n_actions))
        if dueling:
            self.value = nn.Sequential(mlp([shared[-1]] + list(stream)), nn.Linear(stream[-1], 1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = self.trunk(obs)
        adv = self.advantage(z)
        if not self.dueling:
            return adv
        return self.value(z) + adv - adv.mean(dim=1, keepdim=True)  # paper Eq. dueling aggregation

    def q_function(self) -> Callable[[torch.Tensor], torch.Tensor]:
        """``forward`` as a plain function of the observations: the same operations on the same
        parameters (so the same floats, tested), without ``nn.Module``'s dispatch per layer,
        which costs more than the products themselves at a policy's batch sizes."""

        def steps(seq: nn.Module) -> list:  # Linear -> its (weight, bias), ReLU -> None, in forward order
            return [
                (m.weight, m.bias) if isinstance(m, nn.Linear) else None
                for m in seq.modules()
                if isinstance(m, (nn.Linear, nn.ReLU))
            ]

        trunk, advantage = steps(self.trunk), steps(self.advantage)
        value = steps(self.value) if self.dueling else []

        def run(path, x):
            for step in path:
                x = torch.relu(x) if step is None else F.linear(x, *step)
            return x

        def q(obs: torch.Tensor) -> torch.Tensor:
            z = run(trunk, obs)
            adv = run(advantage, z)
            if not value:
                return adv
            return run(value, z) + adv - adv.mean(dim=1, keepdim=True)

        return q


class StackedLinear(nn.Module):
    """S ``nn.Linear`` layers of one shape as one ``(S, out, in)`` weight: ``(S, n, in) -> (S, n, out)``.

    Each seed's slice is computed exactly as in a stack of one (checked, forward and backward,
    by tests/test_seed_batch.py), so the seeds batched together do not change one another's
    results.
    """

    def __init__(self, layers: list[nn.Linear]):
        super().__init__()
        self.weight = nn.Parameter(torch.stack([m.weight.detach() for m in layers]).clone())
        self.bias = nn.Parameter(torch.stack([m.bias.detach() for m in layers]).clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.weight.shape[1] == 1:
            # a single output (the value head): one seed alone would take BLAS's matrix-vector
            # path, a stack the matrix-matrix one, which rounds differently; one small
            # product per seed keeps every seed on the path it takes alone
            return torch.stack([torch.addmm(b, xs, w.t()) for xs, w, b in zip(x, self.weight, self.bias)])
        return torch.baddbmm(self.bias.unsqueeze(1), x, self.weight.transpose(1, 2))


def _stack(modules: list[nn.Module]) -> nn.Module:
    first = modules[0]
    if isinstance(first, nn.Linear):
        return StackedLinear(modules)  # type: ignore[arg-type]
    if isinstance(first, nn.ReLU):
        return nn.ReLU()
    if isinstance(first, nn.Sequential):
        return nn.Sequential(*[_stack([m[i] for m in modules]) for i in range(len(first))])  # type: ignore[index]
    raise TypeError(f"cannot stack {type(first).__name__}")


def _layers(seq: nn.Module) -> list[tuple[StackedLinear, bool]]:
    out: list[list] = []
    for m in seq.modules():
        if isinstance(m, StackedLinear):
            out.append([m, False])
        elif isinstance(m, nn.ReLU):
            out[-1][1] = True
    return [(m, relu) for m, relu in out]


def _run(path: list[tuple[StackedLinear, bool]], x: torch.Tensor) -> torch.Tensor:
    for layer, relu in path:
        x = layer.forward(x)
        if relu:
            x = torch.relu_(x)  # in place on a fresh product: no backward reads what it overwrites
    return x


class StackedQNetwork(nn.Module):
    """S ``QNetwork``s of one shape as one module: observations ``(S, n, n_obs)`` to Q-values
    ``(S, n, n_actions)``. Its state dict has ``QNetwork``'s names with a leading seed axis,
    so ``network(s)`` is seed s's own ``QNetwork`` (the exported policy)."""

    def __init__(self, nets: list[QNetwork]):
        super().__init__()
        self.dueling = nets[0].dueling
        self.trunk = _stack([n.trunk for n in nets])
        self.advantage = _stack([n.advantage for n in nets])
        if self.dueling:
            self.value = _stack([n.value for n in nets])
        self.shape = nets[0].shape  # QNetwork's arguments, for network(s)

        # the layers in call order, with whether a ReLU follows: called directly, since
        # nn.Module's call machinery costs ~1/6 of a training step at these sizes
        self._paths = [_layers(self.trunk), _layers(self.advantage)] + ([_layers(self.value)] if self.dueling else [])

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        z = _run(self._paths[0], obs)
        adv = _run(self._paths[1], z)
        if not self.dueling:
            return adv
        return _run(self._paths[2], z) + adv - adv.mean(dim=-1, keepdim=True)

    def seed_state(self, s: int) -> dict[str, torch.Tensor]:
        """Seed ``s``'s weights under ``QNetwork``'s names (copies)."""
        return {k: v[s].detach().clone() for k, v in self.state_dict().items()}

    def network(self, s: int) -> QNetwork:
        net = QNetwork(*self.shape)
        net.load_state_dict(self.seed_state(s))
        return net.eval()
