"""drowsy export: standalone torch.export programs (and, with the export extra, ONNX) files that give
our PyTorch models' outputs on real inputs, written without a deprecation warning of our own."""

import json
import shutil
import warnings

import numpy as np
import pytest
import torch

from pipelines.detect.cv import window_data
from pipelines.detect.final import Detector
from pipelines.errors import DrowsyError
from pipelines.export import export_detector, export_policy, load_export, read_description


@pytest.fixture(scope="module")
def detector_inputs(trained):
    cfg, store, _, det_art = trained
    det = Detector(det_art)
    hrv = [a for a in store.list("hrv")
           if json.loads((a["path"] / "features.json").read_text())["cnm"] == det.meta["cnm"]["name"]][0]
    X = window_data(store.load("hrv", hrv["key"]), cfg)[0]
    X = X.copy()
    X[0, 1, 2] = np.nan  # a missing feature: imputed inside the export as in SequenceScaler
    return det, det_art, X


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    """A dueling Q-network in the policy artefact's format (parity does not need it trained)."""
    from pipelines.agents.dqn import QNetwork
    from pipelines.config import load_config
    from pipelines.sim.core import history_of, observation_names

    cfg = load_config(None)
    a, names = cfg["agent"], observation_names(history_of(cfg))  # the default observation's columns
    d = tmp_path_factory.mktemp("policy")
    torch.manual_seed(3)
    net = QNetwork(len(names), 6, a["shared_layers"], a["stream_layers"], True)
    torch.save(net.state_dict(), d / "policy.pt")
    (d / "policy.json").write_text(json.dumps({"algo": "dd-dqn", "double": True, "dueling": True, "blind": False,
                                               "shared_layers": a["shared_layers"],
                                               "stream_layers": a["stream_layers"], "n_obs": len(names),
                                               "observation": names, "n_actions": 6}))
    return d


def simulator_observations(n=400):
    """Observations the simulator produces (scaled, as the policy sees them) and in physical units."""
    import gymnasium

    import pipelines.sim  # noqa: F401
    from pipelines.config import load_config
    from pipelines.sim.core import history_of, observation_names, observation_scale

    scale = observation_scale(observation_names(history_of(load_config(None))))
    env = gymnasium.make("drowsy/LongitudinalBraking-v0")
    obs, _ = env.reset(seed=0)
    rows, rng = [], np.random.default_rng(0)
    while len(rows) < n:
        rows.append(obs)
        obs, _, term, trunc, _ = env.step(int(rng.integers(6)))
        if term or trunc:
            obs, _ = env.reset(seed=len(rows))
    scaled = np.asarray(rows, dtype=np.float32)
    return scaled, (scaled * scale).astype(np.float32)


def test_pt2_detector_matches_pytorch(detector_inputs, tmp_path):
    det, _, X = detector_inputs
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning from our export calls (deprecations included)
        path = export_detector(det, "pt2", tmp_path / "detector.pt2")
    meta = read_description(path)
    assert meta["input"]["features"] == det.meta["features"] and meta["threshold"] == det.meta["threshold"]
    assert meta["format"] == "pt2"
    extra = {"drowsy.json": ""}
    module = torch.export.load(str(path), extra_files=extra).module()  # what a user without drowsy runs
    assert json.loads(extra["drowsy.json"]) == meta
    got = module(torch.from_numpy(X)).numpy()
    assert got.shape == (len(X),)
    assert np.abs(got - det.predict(X)).max() < 1e-5
    # the batch axis is dynamic: one window, and a batch the trace never saw
    assert np.abs(module(torch.from_numpy(X[:1])).numpy() - det.predict(X[:1])).max() < 1e-5


@pytest.mark.parametrize("method", ["platt", "isotonic", "none"])
def test_every_calibration_map_is_exported(detector_inputs, tmp_path, method):
    from pipelines.detect.calibration import fit_calibration
    from pipelines.detect.training import predict_proba

    det, _, X = detector_inputs
    raw = predict_proba(det.net, det.scaler.transform(X))
    y = (np.random.default_rng(0).random(raw.size) < raw).astype(int)
    det.meta = dict(det.meta, calibration=fit_calibration(y, raw, method))
    module = load_export(export_detector(det, "pt2", tmp_path / "d.pt2"))
    assert np.abs(module(torch.from_numpy(X)).numpy() - det.predict(X)).max() < 1e-5


def test_pt2_policy_matches_pytorch_on_simulator_states(policy_dir, tmp_path):
    from pipelines.agents.policy import greedy_from, load_policy

    scaled, physical = simulator_observations()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        path = export_policy(policy_dir, "pt2", tmp_path / "policy.pt2")
    q, action = load_export(path)(torch.from_numpy(physical))
    net, _ = load_policy(policy_dir)
    with torch.no_grad():
        ref = net(torch.from_numpy(scaled)).numpy()
    assert np.abs(q.numpy() - ref).max() < 1e-5
    assert np.array_equal(action.numpy(), greedy_from(policy_dir)(scaled))
    columns = read_description(path)["input"]["columns"]
    assert columns[4] == "theta" and columns == json.loads((policy_dir / "policy.json").read_text())["observation"]


def test_onnx_exports_match_when_the_extra_is_installed(detector_inputs, policy_dir, tmp_path):
    ort = pytest.importorskip("onnxruntime", reason="the optional export extra (onnxruntime) is not installed")
    pytest.importorskip("onnxscript", reason="the optional export extra (onnxscript) is not installed")
    det, _, X = detector_inputs
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the exporter torch recommends (dynamo), no deprecated path
        sess = ort.InferenceSession(str(export_detector(det, "onnx", tmp_path / "d.onnx")))
    (got,) = sess.run(None, {"features": X})
    assert np.abs(got - det.predict(X)).max() < 1e-5
    (one,) = sess.run(None, {"features": X[:1]})
    assert np.abs(one - det.predict(X[:1])).max() < 1e-5
    scaled, physical = simulator_observations(200)
    sess = ort.InferenceSession(str(export_policy(policy_dir, "onnx", tmp_path / "p.onnx")))
    q, _ = sess.run(None, {"observation": physical})
    from pipelines.agents.policy import load_policy

    net, _ = load_policy(policy_dir)
    with torch.no_grad():
        assert np.abs(q - net(torch.from_numpy(scaled)).numpy()).max() < 1e-5


def test_export_bad_input(detector_inputs, tmp_path):
    det, det_art, _ = detector_inputs
    with pytest.raises(DrowsyError, match="--format tflite: expected one of pt2, onnx"):
        export_detector(det, "tflite", tmp_path / "x")
    with pytest.raises(DrowsyError, match="--format torchscript: .*deprecated.*use --format pt2"):
        export_detector(det, "torchscript", tmp_path / "x.pt")
    assert not list(tmp_path.glob("*x*"))
    path = export_detector(det, "pt2", tmp_path / "d.pt2")
    side = tmp_path / "d.pt2.json"
    side.write_text(json.dumps({**json.loads(side.read_text()), "format_version": 99}))
    with pytest.raises(DrowsyError, match="export format version 99"):
        read_description(path)
    from helpers import drowsy as run  # the CLI's entry point, in this process
    res = run("export", "policy", str(tmp_path / "p.pt2"))
    assert res.returncode == 2 and "name the agent artefact with --from" in res.stdout + res.stderr
    res = run("export", "detector", str(tmp_path / "d2.pt"), "--format", "torchscript", "--from", str(det_art.path))
    assert res.returncode == 2 and "use --format pt2" in res.stdout + res.stderr and "Traceback" not in res.stderr
    res = run("export", "detector", str(tmp_path / "d2.pt2"), "--from", str(det_art.path))
    assert res.returncode == 0 and (tmp_path / "d2.pt2").is_file(), res.stdout + res.stderr
    # an artefact from another release is refused with both versions named (on a copy: the
    # detector is shared by every test of the run)
    old = tmp_path / "old-release"
    shutil.copytree(det_art.path, old)
    m = json.loads((old / "manifest.json").read_text())
    m["versions"]["drowsy"] = "0.0.9"
    (old / "manifest.json").write_text(json.dumps(m))
    res = run("export", "detector", str(tmp_path / "d3.pt2"), "--from", str(old))
    assert res.returncode == 2 and "written by drowsy 0.0.9" in res.stdout + res.stderr
    assert not (tmp_path / "d3.pt2").exists()
