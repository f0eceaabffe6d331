"""The command line as a user meets it: one clear line and a non-zero exit for bad
input, no traceback unless --debug, and no artefact published."""

import shutil

import pytest

from conftest import ROOT
from helpers import assert_clean_failure, drowsy, sine_ecg, write_edf


def no_artifacts(art):
    return not (art / "extract").exists() or not [p for p in (art / "extract").iterdir() if not p.name.startswith(".")]


def test_version_and_help():
    res = drowsy("--version")
    assert res.returncode == 0 and res.stdout.strip() == "drowsy 0.1.0"
    res = drowsy("--help")
    assert res.returncode == 0
    for cmd in ("synth", "download", "inspect", "extract", "cache"):
        assert cmd in res.stdout


def test_extract_then_cache_hit_then_list_and_clear(tiny_cohort, tmp_path):
    dest, _ = tiny_cohort
    art = tmp_path / "art"
    base = ["--artifacts", art, "--config", ROOT / "configs" / "quick.yaml"]
    first = drowsy(*base, "extract", "--data-dir", dest, "--n-jobs", "2")
    assert first.returncode == 0, first.stderr
    assert "DEW" in first.stdout and "artefact:" in first.stdout and "built" in first.stderr
    second = drowsy(*base, "extract", "--data-dir", dest)
    assert second.returncode == 0 and "cache hit" in second.stderr and "built" not in second.stderr
    listing = drowsy(*base, "cache", "list")
    assert "extract" in listing.stdout and "1 artefact(s)" in listing.stdout
    refused = drowsy(*base, "cache", "clear", "extract")  # no terminal to confirm on: nothing deleted
    assert_clean_failure(refused, "--yes")
    assert not no_artifacts(art)
    cleared = drowsy(*base, "cache", "clear", "extract", "--yes")
    assert "removed 1 artefact(s)" in cleared.stdout
    assert no_artifacts(art)


def test_inspect_prints_channels_and_events(tiny_cohort):
    dest, _ = tiny_cohort
    res = drowsy("inspect", dest / "01F_1.edf")
    assert res.returncode == 0
    assert "ECG DIII (128 Hz)" in res.stdout and "events:" in res.stdout and "1800.0 s" in res.stdout


def test_corrupt_edf(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    (data / "01M_1.edf").write_bytes(b"\x00garbage" * 100)
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert_clean_failure(res, "01M_1.edf", "not a readable EDF")
    assert no_artifacts(tmp_path / "art")
    debug = drowsy("--debug", "--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert debug.returncode != 0 and "Traceback" in debug.stderr


def test_truncated_edf(tiny_cohort, tmp_path):
    dest, _ = tiny_cohort
    data = tmp_path / "data"
    data.mkdir()
    blob = (dest / "02F_1.edf").read_bytes()
    (data / "02F_1.edf").write_bytes(blob[: len(blob) // 2])
    shutil.copy(dest / "02F_1_annotations.edf", data)
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert_clean_failure(res, "02F_1.edf")
    assert no_artifacts(tmp_path / "art")


def test_no_ecg_channel_lists_labels_and_option(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    x = sine_ecg(128, 600)  # long enough for the calibration period (extract.baseline_s) and a window
    write_edf(data / "01M_1.edf", [x, x], ["EEG Fp1", "EOG LOC"], 128, events=[500.0])
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert_clean_failure(res, "no ECG channel", "EEG Fp1, EOG LOC", "--ecg-channel")
    assert no_artifacts(tmp_path / "art")


@pytest.mark.parametrize("damage", ["missing", "unreadable"])
def test_annotation_file_problems_name_the_file(tiny_cohort, tmp_path, damage):
    dest, _ = tiny_cohort
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(dest / "03F_1.edf", data)
    if damage == "unreadable":
        (data / "03F_1_annotations.edf").write_text("not edf")
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert_clean_failure(res, "03F_1_annotations.edf")
    assert no_artifacts(tmp_path / "art")


def test_events_outside_recording_are_dropped_warned_and_counted(tiny_cohort, tmp_path):
    import pyedflib

    dest, _ = tiny_cohort
    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(dest / "01F_1.edf", data)
    reader = pyedflib.EdfReader(str(dest / "01F_1_annotations.edf"))
    onsets = list(reader.readAnnotations()[0])
    reader.close()
    w = pyedflib.EdfWriter(str(data / "01F_1_annotations.edf"), 0, file_type=pyedflib.FILETYPE_EDFPLUS)
    for e in onsets + [5000.0, 7200.0]:
        w.writeAnnotation(float(e), -1, "button")
    w.close()
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", data)
    assert res.returncode == 0, res.stderr
    assert "2 event(s) outside the recording" in res.stderr
    import json
    summary = json.loads(next((tmp_path / "art" / "extract").glob("*/summary.json")).read_text())
    assert summary["dropped_events"] == 2


def test_empty_and_missing_data_dir(tmp_path):
    (tmp_path / "empty").mkdir()
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", tmp_path / "empty")
    assert_clean_failure(res, "empty", "holds no recordings")
    res = drowsy("--artifacts", tmp_path / "art", "extract", "--data-dir", tmp_path / "nope")
    assert_clean_failure(res, "nope", "does not exist")
    assert no_artifacts(tmp_path / "art")


@pytest.mark.parametrize("text, needle", [
    ("extract:\n  window_secs: 60\n", "unknown config key 'extract.window_secs'"),
    ("synth:\n  subjects: many\n", "'synth.subjects' expects a number"),
    ("extract:\n  dew_align: middle\n", "extract.dew_align"),
])
def test_bad_yaml_config_names_the_key(tmp_path, text, needle):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text)
    res = drowsy("--config", cfg, "--artifacts", tmp_path / "art", "extract", "--data-dir", tmp_path)
    assert_clean_failure(res, needle)
    assert no_artifacts(tmp_path / "art")


def test_download_offline_suggests_synth(tmp_path):
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    cfg = tmp_path / "offline.yaml"
    cfg.write_text(f"download:\n  zenodo_api: http://127.0.0.1:{port}/z\n  dryad_api: http://127.0.0.1:{port}/d\n")
    res = drowsy("--config", cfg, "download", "--dest", tmp_path / "dl")
    assert_clean_failure(res, "drowsy synth")


def test_global_options_are_accepted_after_the_subcommand(tmp_path):
    from drowsycli.main import hoist_globals

    assert hoist_globals(["extract", "--config", "q.yaml", "--n-jobs", "2", "-q"]) == [
        "--config", "q.yaml", "-q", "extract", "--n-jobs", "2"]
    assert hoist_globals(["--artifacts", "a", "cache", "list", "--seed=3"]) == ["--seed=3", "--artifacts", "a",
                                                                               "cache", "list"]
    assert hoist_globals(["--config", "extract", "extract"]) == ["--config", "extract", "extract"]
    res = drowsy("cache", "list", "--artifacts", tmp_path / "art", "--config", ROOT / "configs" / "quick.yaml")
    assert res.returncode == 0, res.stderr


def test_inspect_says_what_a_directory_or_an_annotation_file_is(tiny_cohort):
    dest, _ = tiny_cohort
    assert_clean_failure(drowsy("inspect", dest), "is a directory")
    assert_clean_failure(drowsy("inspect", dest / "01F_1_annotations.edf"), "annotation file", "01F_1.edf")


def test_an_unwritable_output_is_one_line_not_a_traceback(tiny_cohort, tmp_path):
    """``--out`` shadowed by a file: 'cannot write', exit 2, no traceback."""
    blocker = tmp_path / "blocker"
    blocker.write_text("a file where a directory should be")
    res = drowsy("--config", ROOT / "configs" / "quick.yaml", "--artifacts", tmp_path / "art",
                 "simulate", "--policy", "idm", "--scenarios", "1", "--out", blocker / "sub")
    assert_clean_failure(res, "cannot write", "blocker")


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["dqn", "double", "dueling", "dd-dqn", "dd-dqn-blind"])
def test_every_algorithm_trains_on_the_seeds_given(algo, tmp_path):
    """``--seeds`` applies to every algorithm, also those without an ``agent.algo_seeds`` entry
    (``--algo dqn --seeds 0`` was refused as an unknown key)."""
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "agent:\n  num_envs: 2\n  learning_starts: 50\n  select_after: 100\n"
        "  demonstrations: {episodes: 2, pretrain_updates: 2}\n"
    )
    from typer.testing import CliRunner

    from drowsycli.main import app

    res = CliRunner().invoke(app, ["--artifacts", str(tmp_path / "art"), "--config", str(cfg), "train-agent",
                                   "--drowsiness", "scripted", "--algo", algo, "--episodes", "1", "--seeds", "3"])
    assert res.exit_code == 0, res.output
    assert f"{algo} (seed 3): episodes 1" in res.output
