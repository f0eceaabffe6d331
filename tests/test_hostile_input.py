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


def test_no_size_limits_lifts_only_the_size_bounds_and_only_for_that_command(tmp_path):
    """A size above its bound is refused with the way out named; ``--no-size-limits`` accepts
    it (the domains still hold: an infinite value is still refused), and the next command
    without the flag is bounded again (the switch is per invocation, not per process)."""
    from pipelines.checks import size_bounds_lifted
    from pipelines.inputs import count

    big = "sim: {episode_s: 7200.0}\n"
    assert_refused(run(tmp_path, "config", "show", config=big), tmp_path, "sim.episode_s", "--no-size-limits")
    res = run(tmp_path, "--no-size-limits", "config", "show", config=big)
    assert res.exit_code == 0 and "7200" in res.output, res.output
    res = run(tmp_path, "--no-size-limits", "config", "show", config="sim: {episode_s: .inf}\n")
    assert res.exit_code != 0 and "finite" in res.output, res.output
    assert_refused(run(tmp_path, "config", "show", config=big), tmp_path, "at most 3600")
    assert not size_bounds_lifted()
    with pytest.raises(Exception, match="--no-size-limits lifts this bound"):
        count(2_000_000, "--scenarios", "evaluate.scenarios")
    with pytest.raises(Exception, match="at least 1"):
        count(0, "--scenarios", "evaluate.scenarios")
    from pipelines.checks import lift_size_bounds

    lift_size_bounds()
    try:
        assert count(2_000_000, "--scenarios", "evaluate.scenarios") == 2_000_000
    finally:
        lift_size_bounds(False)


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


@pytest.mark.parametrize("line, field, needle", [
    (0, (2, "abc"), "sampling frequency 'abc'"),
    (0, (2, "-128"), "sampling frequency '-128'"),
    (0, (2, "nan"), "sampling frequency 'nan'"),
    (0, (2, "inf"), "sampling frequency 'inf'"),
    (0, (2, "0.001"), "sampling frequency '0.001'"),
    (0, (3, "-5"), "number of samples '-5'"),
    (1, (2, "nan(1024)/mV"), "ADC gain 'nan(1024)/mV'"),
])
def test_a_damaged_wfdb_header_is_refused_not_read_as_250_hz(tmp_path, line, field, needle):
    import shutil

    from conftest import ROOT
    from pipelines.data import read_wfdb
    from pipelines.errors import DataError

    for f in (ROOT / "tests" / "data" / "mitdb").glob("100_5min.*"):
        shutil.copy(f, tmp_path / f.name)
    hea = tmp_path / "100_5min.hea"
    lines = [x for x in hea.read_text().splitlines() if not x.startswith("#")]
    parts = lines[line].split()
    parts[field[0]] = field[1]
    lines[line] = " ".join(parts)
    hea.write_text("\n".join(lines) + "\n")
    with pytest.raises(DataError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        read_wfdb(tmp_path / "100_5min", require_events=False)


def test_a_channel_that_is_not_an_ecg_is_one_line_naming_the_ones_that_are(tiny_cohort, tmp_path):
    from pipelines.data import check_ecg_channel, read_edf
    from pipelines.errors import DataError

    dest, _ = tiny_cohort
    path = sorted(dest.glob("*_1.edf"))[0]
    check_ecg_channel(read_edf(path))  # the ECG itself passes
    with pytest.raises(DataError, match=r"channel 'EEG Fp1' does not look like an ECG .* look like an ECG: ECG DIII"):
        check_ecg_channel(read_edf(path, ecg_channel="EEG Fp1"))


def test_no_upstream_never_deletes_and_a_damaged_artefact_is_moved_aside(tiny_cohort, tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.extract import extract

    dest, cfg = tiny_cohort
    store = ArtifactStore(tmp_path / "art")
    art = extract(cfg, store, dest)
    (art.path / "windows.csv").write_text("damaged\n")
    before = sorted(p.relative_to(tmp_path) for p in (tmp_path / "art").rglob("*"))
    res = CliRunner().invoke(app, ["--artifacts", str(tmp_path / "art"), "--no-upstream", "sweep-configs",
                                   "--data-dir", str(dest)])
    assert res.exit_code != 0 and "Traceback" not in res.output
    assert sorted(p.relative_to(tmp_path) for p in (tmp_path / "art").rglob("*")) == before  # nothing touched
    prog_store = ArtifactStore(tmp_path / "art")
    from pipelines.progress import SilentProgress

    prog = SilentProgress()
    assert prog_store.load("extract", art.key, prog) is None
    aside = list((tmp_path / "art" / "extract" / ".damaged").iterdir())
    assert len(aside) == 1 and (aside[0] / "windows.csv").read_text() == "damaged\n"
    assert any("moved aside to" in m and "windows.csv" in m for m in prog.messages)
    assert [r for r in prog_store.list("extract")] == []  # the store no longer lists it
