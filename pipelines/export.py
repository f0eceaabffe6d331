"""Standalone models: the detector and the greedy policy as ``torch.export`` programs (``.pt2``) or ONNX files.

Each export is one self-contained network with its preprocessing inside, plus its description
(embedded in the file, and beside it as ``OUT.json``):

* **detector**: input ``features`` ``(batch, N capsules, F)`` float32, the raw HRV features of
  a window's capsules in the order of ``meta["features"]`` (NaN allowed: imputed with the
  training median as ``SequenceScaler`` does); inside: imputation, standardisation, the
  network, the sigmoid and the calibration map. Output ``probability`` ``(batch,)``; drowsy
  when ``>= meta["threshold"]``.
* **policy**: input ``observation`` ``(batch, 5)`` float32 in physical units (``ego_speed``
  m/s, ``prev_action`` index, ``d_rel`` m, ``v_rel`` m/s, ``theta`` 0/1); inside: the
  simulator's observation scaling and the Q-network. Outputs ``q_values`` ``(batch, 6)`` and
  ``action`` ``(batch,)`` (argmax; ``meta["actions"]`` names each one).

Both come from one ``torch.export`` trace (batch axis dynamic); ONNX is written by the exporter
torch recommends (``dynamo=True``) and needs the optional ``export`` extra (``pip install
'drowsy[export]'``: onnx, onnxscript, onnxruntime for the parity check). TorchScript is refused:
torch deprecates ``torch.jit``. Load a ``.pt2`` file with ``torch.export.load(path).module()``
(or ``load_export``).
"""

from __future__ import annotations

import json
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import torch
from torch import nn

from . import __version__
from .errors import DrowsyError
from .settings import plain

FORMATS = ("pt2", "onnx")
EXPORT_FORMAT_VERSION = 2  # 2: torch.export / dynamo ONNX, the format named in the description
EPS = 1e-6  # calibration.py clips probabilities to [EPS, 1 - EPS] before the logit


class DetectorModule(nn.Module):
    """Raw capsule features -> calibrated P(drowsy)."""

    median: torch.Tensor
    mean: torch.Tensor
    scale: torch.Tensor
    iso_x: torch.Tensor
    iso_y: torch.Tensor

    def __init__(self, net: nn.Module, scaler, calibration: dict | None):
        super().__init__()
        self.net = net
        self.register_buffer("median", torch.tensor(np.asarray(scaler.median), dtype=torch.float32))
        self.register_buffer("mean", torch.tensor(np.asarray(scaler.mean), dtype=torch.float32))
        self.register_buffer("scale", torch.tensor(np.asarray(scaler.scale), dtype=torch.float32))
        cal = calibration or {"method": "none"}
        self.method = {"none": 0, "platt": 1, "isotonic": 2}[cal["method"]]
        self.slope = float(cal.get("slope", 1.0))
        self.intercept = float(cal.get("intercept", 0.0))
        xs = cal.get("x", [0.0, 1.0])
        ys = cal.get("y", [0.0, 1.0])
        self.register_buffer("iso_x", torch.tensor(xs, dtype=torch.float64))
        self.register_buffer("iso_y", torch.tensor(ys, dtype=torch.float64))

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        x = torch.where(torch.isnan(features), self.median, features)
        x = (x - self.mean) / self.scale
        logit, _ = self.net(x)
        p = torch.sigmoid(logit).to(torch.float64)
        if self.method == 1:
            q = p.clamp(EPS, 1 - EPS)
            p = torch.sigmoid(self.slope * torch.log(q / (1 - q)) + self.intercept)
        elif self.method == 2:  # np.interp: clamp to the ends, linear in between
            xs, ys = self.iso_x, self.iso_y
            pc = p.clamp(xs[0], xs[-1])
            # searchsorted(xs, pc, right=True) written as a count: ONNX has no searchsorted
            i = (pc.unsqueeze(-1) >= xs).sum(-1).clamp(1, int(xs.numel()) - 1)
            x0, x1, y0, y1 = xs[i - 1], xs[i], ys[i - 1], ys[i]
            w = torch.where(x1 > x0, (pc - x0) / (x1 - x0), torch.zeros_like(pc))
            p = y0 + w * (y1 - y0)
        return p


class PolicyModule(nn.Module):
    """Physical observation -> (Q-values, greedy action)."""

    obs_scale: torch.Tensor
    mask: torch.Tensor

    def __init__(self, net: nn.Module, obs_scale: np.ndarray, blind: bool, theta_index: int):
        super().__init__()
        self.net = net
        self.register_buffer("obs_scale", torch.tensor(obs_scale, dtype=torch.float32))
        mask = torch.ones(len(obs_scale))
        if blind:  # the θ ablation always observes θ = 0
            mask[theta_index] = 0.0
        self.register_buffer("mask", mask)

    def forward(self, observation: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q = self.net(observation / self.obs_scale * self.mask)
        return q, q.argmax(dim=1)


def check_format(fmt: str) -> None:
    if fmt == "torchscript":
        # torch 2.13 warns on every torch.jit.trace/save/load call that TorchScript is deprecated
        raise DrowsyError(
            "--format torchscript: TorchScript (torch.jit) is deprecated by torch; use --format pt2 "
            "(torch.export, load with torch.export.load(PATH).module()) or --format onnx"
        )
    if fmt not in FORMATS:
        raise DrowsyError(f"--format {fmt}: expected one of {', '.join(FORMATS)}")
    if fmt == "onnx":
        try:
            import onnx  # noqa: F401
            import onnxscript  # noqa: F401
        except ImportError:
            raise DrowsyError(
                "--format onnx needs the optional 'export' extra (pip install 'drowsy[export]': onnx, onnxscript)"
            ) from None


@contextmanager
def _quiet_exporter():
    """torch.export and the ONNX exporter warn about their own internals (nn.RNN re-assigning its
    flat weights while traced, pytree and symbolic-shape APIs they still call, torchvision ops they
    cannot register): none of it concerns our modules, and none of it is our call."""
    import logging
    import warnings

    log = logging.getLogger("torch.onnx._internal.exporter._registration")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="The tensor attributes .*_flat_weights", category=UserWarning)
            warnings.filterwarnings("ignore", message=".*isinstance\\(treespec, LeafSpec\\)", category=FutureWarning)
            warnings.filterwarnings("ignore", message="_check_is_size will be removed", category=FutureWarning)
            yield
    finally:
        log.setLevel(level)


def _save(module: nn.Module, example: torch.Tensor, fmt: str, out: Path, meta: dict, names) -> Path:
    """Write ``out`` (and ``out.json``) atomically: a half-written model is never left under its name.
    Both formats come from one ``torch.export`` trace with the batch axis dynamic."""
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(f".{out.name}.tmp")
    blob = json.dumps(plain({**meta, "format": fmt}), indent=2, sort_keys=True)
    module.eval()
    for param in module.parameters():
        param.requires_grad_(False)  # an inference file: outputs usable without torch.no_grad
    batch = torch.export.Dim("batch", min=1)
    try:
        with _quiet_exporter():
            if fmt == "pt2":
                program = torch.export.export(module, (example,), dynamic_shapes=({0: batch},))
                torch.export.save(program, str(tmp), extra_files={"drowsy.json": blob})
            else:
                import onnx

                inputs, outputs = names
                torch.onnx.export(
                    module,
                    (example,),
                    str(tmp),
                    input_names=list(inputs),
                    output_names=list(outputs),
                    dynamic_shapes=({0: batch},),
                    dynamo=True,
                    verbose=False,
                )
                model = onnx.load(str(tmp))
                entry = model.metadata_props.add()
                entry.key, entry.value = "drowsy", blob
                onnx.save(model, str(tmp))
        side = out.with_name(out.name + ".json")
        side.write_text(blob + "\n")
        tmp.replace(out)
    finally:
        tmp.unlink(missing_ok=True)
    return out


def load_export(path: str | Path):
    """An exported ``.pt2`` file as a callable module (``torch.export.load(path).module()``), its
    description checked first (another kind of file or format version is refused by name)."""
    read_description(path)
    return torch.export.load(str(path)).module()


def export_detector(detector, fmt: str, out: str | Path) -> Path:
    """Export a loaded ``Detector`` (see the module docstring for the file's contract)."""
    check_format(fmt)
    meta = detector.meta
    module = DetectorModule(detector.net, detector.scaler, meta.get("calibration"))
    n, f = len(meta["cnm"]["capsule_starts"]), len(meta["features"])
    description = {
        "kind": "drowsy detector",
        "format_version": EXPORT_FORMAT_VERSION,
        "drowsy": __version__,
        "input": {"name": "features", "shape": ["batch", n, f], "features": meta["features"]},
        "output": {"name": "probability", "shape": ["batch"], "calibrated": meta.get("calibration", {})},
        "threshold": meta["threshold"],
        "model": meta["model"],
        "cnm": meta["cnm"],
        "sampling_rate": meta["sampling_rate"],
        "window_s": meta["window_s"],
        "hrv_options": meta["hrv_options"],
        "scaler": meta["scaler"],
    }
    example = torch.zeros(2, n, f)
    return _save(module, example, fmt, Path(out), description, (("features",), ("probability",)))


def export_policy(art_or_dir, fmt: str, out: str | Path) -> Path:
    """Export a policy artefact's greedy policy."""
    from .agents.policy import load_policy
    from .sim.core import ACTION_NAMES, APPLIED_NAMES, N_BASE_OBS, REACTION, THETA, observation_scale

    check_format(fmt)
    net, meta = load_policy(art_or_dir)
    names = meta["observation"]
    scale = observation_scale(names)
    module = PolicyModule(net, scale, bool(meta.get("blind", False)), THETA)
    units = ["m/s", "action index", "m", "m/s", "0 alert / 1 drowsy"]
    units += [
        "fraction (0-1)"
        if n in APPLIED_NAMES
        else "1: the pedals lagged the chosen action lately / 0"
        if n == REACTION
        else "throttle - brake (-1..1)"
        for n in names[N_BASE_OBS:]
    ]
    description = {
        "kind": "drowsy policy",
        "format_version": EXPORT_FORMAT_VERSION,
        "drowsy": __version__,
        "input": {
            "name": "observation",
            "shape": ["batch", len(names)],
            "columns": names,
            "units": units,
            "scale_inside": scale.tolist(),
        },
        "outputs": [
            {"name": "q_values", "shape": ["batch", len(ACTION_NAMES)]},
            {"name": "action", "shape": ["batch"]},
        ],
        "actions": ACTION_NAMES,
        "algo": meta.get("algo"),
        "blind": bool(meta.get("blind", False)),
    }
    example = torch.zeros(2, len(names))
    return _save(module, example, fmt, Path(out), description, (("observation",), ("q_values", "action")))


def read_description(path: str | Path) -> dict:
    """The description of an exported file, with a clear error for another kind or version."""
    path = Path(path)
    side = path.with_name(path.name + ".json")
    if not side.is_file():
        raise DrowsyError(f"{path}: no description beside it ({side.name}); not a drowsy export")
    meta = json.loads(side.read_text())
    if meta.get("format_version") != EXPORT_FORMAT_VERSION:
        raise DrowsyError(
            f"{path}: export format version {meta.get('format_version')} (this drowsy reads {EXPORT_FORMAT_VERSION})"
        )
    return meta
