"""Hostile input (issue #29's families): every nonsense value or unwritable output is one clear
line naming the option or the config key (and the file it came from), a non-zero exit, and no
work done; a valid command is never refused."""

import pytest
from typer.testing import CliRunner

from drowsycli.main import app


def run(tmp_path, *args, config=None):
    pre = ["--artifacts", str(tmp_path / "art")]
    if config is not None:
        path = tmp_path / "profile.yaml"
        path.write_text(config)
        pre += ["--config", str(path)]
    return CliRunner().invoke(app, pre + list(args))


def assert_refused(res, tmp_path, *needles):
    assert res.exit_code != 0, res.output
    assert "Traceback" not in res.output and "internal error" not in res.output
    lines = [x for x in res.output.strip().splitlines() if x.strip()]
    assert len(lines) == 1 and lines[0].startswith("error:"), res.output
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert not (tmp_path / "art").exists() or not any((tmp_path / "art").rglob("manifest.json"))


@pytest.mark.parametrize("yaml, needles", [
    ("detect: {threshold: .nan}\n", ["profile.yaml", "detect.threshold", "finite"]),
    ("download: {timeout_s: .inf}\n", ["download.timeout_s", "finite"]),
    ("sim: {episode_s: .inf}\n", ["sim.episode_s", "finite"]),
    ("sim: {episode_s: 1.0e+9}\n", ["sim.episode_s", "at most 3600"]),
    ("synth: {subjects: 1000000000}\n", ["synth.subjects", "at most 1000"]),
    ("agent: {episodes: 100000000000}\n", ["agent.episodes", "at most"]),
    ("data: {sampling_rate: 6400000}\n", ["data.sampling_rate", "at most 10000"]),
    ("detect: {folds: null}\n", ["detect.folds", "must not be null"]),
    ("seed: 100000000000000000000000000000000000000000\n", ["seed", "2**32"]),
    ("extract: {baseline_s: -1.0}\n", ["extract.baseline_s"]),
])
def test_a_nonsense_setting_is_refused_when_the_config_loads(tmp_path, yaml, needles):
    assert_refused(run(tmp_path, "extract", config=yaml), tmp_path, *needles)


@pytest.mark.parametrize("args, needles", [
    (["synth", "--minutes", "inf"], ["synth.minutes", "finite"]),
    (["synth", "--subjects", "1000000000"], ["synth.subjects", "at most 1000"]),
    (["evaluate", "--scenarios", "1000000000000"], ["--scenarios", "at most"]),
    (["simulate", "--scenarios", "1000000000000"], ["--scenarios", "at most 10000"]),
    (["train-agent", "--seeds", ""], ["--seeds", "non-negative integers"]),
    (["train-agent", "--seeds", "1" * 41], ["--seeds", "2**32"]),
    (["sweep-configs", "--configs", ""], ["--configs", "configuration names"]),
    (["monitor", "-", "--speed", "nan"], ["--speed nan"]),
    (["monitor", "-", "--rate", "inf"], ["--rate inf"]),
    (["monitor", "-", "--rate", "1e9"], ["--rate"]),
    (["cache", "verify", "bogusstage"], ["bogusstage", "no such stage"]),
])
def test_a_nonsense_option_is_refused_before_any_work(tmp_path, args, needles):
    assert_refused(run(tmp_path, *args), tmp_path, *needles)


@pytest.mark.parametrize("args", [
    ["--results", "/proc/drowsy/results", "extract"],
    ["monitor", "-", "--out", "/proc/drowsy/live.csv"],
    ["simulate", "--out", "/proc/drowsy/sim"],
    ["export", "policy", "/proc/drowsy/policy.pt"],
])
def test_an_unwritable_output_is_refused_before_any_work(tmp_path, args):
    assert_refused(run(tmp_path, *args), tmp_path, "cannot write there")


def test_a_damaged_policy_named_by_path_is_refused(tmp_path):
    """``simulate --policy DIR`` reads the artefact by path: its files are checked against the
    manifest's checksums first (64 flipped bytes in policy.pt used to drive the car)."""
    from pipelines.cache import ArtifactStore

    store = ArtifactStore(tmp_path / "art")

    def build(tmp):
        (tmp / "policy.pt").write_bytes(bytes(range(256)) * 8)
        (tmp / "policy.json").write_text("{}\n")
        return {}

    art = store.publish("agent", {"config": {}, "args": {"test": 1}}, {}, build)
    blob = bytearray(art.file("policy.pt").read_bytes())
    blob[200:264] = bytes(b ^ 0xFF for b in blob[200:264])
    art.file("policy.pt").write_bytes(bytes(blob))
    res = CliRunner().invoke(app, ["--artifacts", str(tmp_path / "other"), "simulate", "--policy", str(art.path),
                                   "--scenarios", "1", "--out", str(tmp_path / "sim")])
    assert res.exit_code != 0 and "policy.pt' does not match its checksum" in res.output, res.output
    assert "Traceback" not in res.output and not list((tmp_path / "sim").glob("*.png"))
