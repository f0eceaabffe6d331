"""PyTorch sequence classifiers: a window's capsule sequence (N steps x F features) -> logit of P(drowsy).

* ``rnn`` / ``lstm`` / ``gru``: stacked recurrent layers (units, layers, dropout
  between layers), the last step's hidden state, dropout, one dense output unit.
* ``cnn_lstm``: 1-D convolutions over the capsule axis ("same" padding, ReLU)
  feeding an LSTM.
* ``ae_lstm``: an LSTM auto-encoder; its encoding (the encoder's last hidden
  state) feeds the classifier, and a decoder LSTM reconstructs the standardised
  sequence from it. Trained **jointly**: loss = BCE + ``ae_weight`` x MSE.

The L2 penalty of the paper (Keras ``kernel_regularizer``) applies to the final
dense layer only: ``l2 * sum(W**2)`` is added to the loss (``l2_penalty``).
"""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from .settings import MODELS, validate_hparams  # noqa: F401


class RecurrentClassifier(nn.Module):
    def __init__(self, cell: str, n_features: int, units: int, layers: int, dropout: float, **_):
        super().__init__()
        rnn_cls = {"rnn": nn.RNN, "lstm": nn.LSTM, "gru": nn.GRU}[cell]
        self.rnn = rnn_cls(
            n_features, units, num_layers=layers, batch_first=True, dropout=dropout if layers > 1 else 0.0
        )
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(units, 1)

    def forward(self, x):
        out, _ = self.rnn(x)
        return self.head(self.drop(out[:, -1])).squeeze(-1), None


class CNNLSTMClassifier(nn.Module):
    def __init__(self, n_features: int, units: int, layers: int, dropout: float, filters: int, kernel: int, **_):
        super().__init__()
        self.conv = nn.Sequential(
            nn.Conv1d(n_features, filters, kernel, padding="same"),
            nn.ReLU(),
            nn.Conv1d(filters, filters, kernel, padding="same"),
            nn.ReLU(),
        )
        self.rnn = nn.LSTM(filters, units, num_layers=layers, batch_first=True, dropout=dropout if layers > 1 else 0.0)
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(units, 1)

    def forward(self, x):
        z = self.conv(x.transpose(1, 2)).transpose(1, 2)
        out, _ = self.rnn(z)
        return self.head(self.drop(out[:, -1])).squeeze(-1), None


class AELSTMClassifier(nn.Module):
    def __init__(self, n_features: int, units: int, layers: int, dropout: float, **_):
        super().__init__()
        self.encoder = nn.LSTM(
            n_features, units, num_layers=layers, batch_first=True, dropout=dropout if layers > 1 else 0.0
        )
        self.decoder = nn.LSTM(units, units, batch_first=True)
        self.reconstruct = nn.Linear(units, n_features)
        self.drop = nn.Dropout(dropout)
        self.head = nn.Linear(units, 1)

    def forward(self, x):
        out, _ = self.encoder(x)
        code = out[:, -1]
        dec, _ = self.decoder(code.unsqueeze(1).expand(-1, x.shape[1], -1))
        return self.head(self.drop(code)).squeeze(-1), self.reconstruct(dec)


def build_model(name: str, n_features: int, hp: dict) -> nn.Module:
    args: dict[str, Any] = {
        "n_features": n_features,
        "units": int(hp["units"]),
        "layers": int(hp["layers"]),
        "dropout": float(hp["dropout"]),
    }
    if name in ("rnn", "lstm", "gru"):
        return RecurrentClassifier(name, **args)
    if name == "cnn_lstm":
        return CNNLSTMClassifier(filters=int(hp["filters"]), kernel=int(hp["kernel"]), **args)
    if name == "ae_lstm":
        return AELSTMClassifier(**args)
    raise ValueError(name)


def l2_penalty(model: nn.Module) -> torch.Tensor:
    head = model.head
    assert isinstance(head, nn.Linear), "every classifier ends in one dense unit"
    return (head.weight**2).sum()
