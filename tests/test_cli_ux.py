"""What a user meets: announce-then-do, --no-upstream, --results, the command credited, a
message while waiting on another build, duplicate YAML keys (issue #18's observed cases)."""

import json
import subprocess
import sys
import threading
import time

import pytest

import helpers
from conftest import ROOT
from pipelines.cache import ArtifactStore
from pipelines.progress import SilentProgress


def drowsy(*args, cwd=ROOT, process=False):
    """The CLI in this process (``helpers.drowsy``), or a real one with ``process=True``."""
    return helpers.drowsy(*args, cwd=cwd, process=process)


def one_line_error(res, needle):
    text = res.stdout + res.stderr
    assert res.returncode == 2, text
    assert needle in text and "Traceback" not in text, text
    return text


def test_no_upstream_refuses_and_names_what_is_missing(tmp_path):
    """`evaluate --no-upstream` on an empty root: which stage is missing, the command that builds
    it, exit 2, and nothing written (the plan builds nothing)."""
    profile = tmp_path / "p.yaml"
    profile.write_text(f"paths:\n  synth_dir: {tmp_path / 'cohort'}\n  dddb_dir: {tmp_path / 'none'}\n")
    res = drowsy("--config", str(profile), "--artifacts", str(tmp_path / "art"), "--no-upstream", "evaluate")
    one_line_error(res, "evaluate --no-upstream: synth is missing for this config")
    assert "`drowsy synth`" in res.stdout + res.stderr
    assert not (tmp_path / "art").exists() and not (tmp_path / "cohort").exists()
    # the same for detect, with the option after the subcommand
    res = drowsy("--config", str(profile), "--artifacts", str(tmp_path / "art"), "detect",
                 str(ROOT / "tests/data/mitdb/100_5min.hea"), "--no-upstream")
    one_line_error(res, "detect --no-upstream: synth is missing")


def test_announce_names_the_upstream_stages_before_building(tiny_cohort, tmp_path):
    from pipelines.pipeline import build_order, plan
    from pipelines.features import sweep
    from pipelines.cnm import by_name
    from pipelines.extract import extract

    dest, cfg = tiny_cohort
    store = ArtifactStore(tmp_path / "art")
    result, missing = plan(store, lambda: extract(cfg, store, dest))
    assert result is None and missing.stage == "extract" and not (tmp_path / "art" / "extract").exists()
    ext = extract(cfg, store, dest)
    result, missing = plan(store, lambda: sweep(cfg, store, ext, by_name(["C6400_N6_M72"], cfg)))
    assert missing.stage == "hrv" and missing.count == 1  # stops before computing a capsule
    assert not (tmp_path / "art" / "hrv").exists()
    cached, missing = plan(store, lambda: extract(cfg, store, dest))  # all cached: the result itself
    assert missing is None and cached.key == ext.key and cached.cached
    assert build_order("agent", {"evaluate"}) == ["agent", "evaluate"]
    assert build_order("hrv", {"features"}) == ["hrv", "features"]
    # under real settings too: evaluate's agents and the agents' timelines depend on the request,
    # and the graph's view (no request) must keep them
    from pipelines.config import load_config

    default = load_config(None)
    assert build_order("agent", {"evaluate"}, default) == ["agent", "evaluate"]
    assert build_order("timelines", {"evaluate"}, default) == ["timelines", "agent", "evaluate"]


def test_evaluate_no_upstream_refuses_to_train_the_agents(tmp_path):
    """With θ scripted, evaluate's only upstream is the agents: --no-upstream must refuse them by
    name (it once found no upstream in the graph and trained every agent unasked)."""
    profile = tmp_path / "p.yaml"
    profile.write_text("agent:\n  drowsiness: scripted\nevaluate:\n  drowsiness: scripted\n")
    res = drowsy("--config", str(profile), "--artifacts", str(tmp_path / "art"), "--no-upstream", "evaluate")
    one_line_error(res, "evaluate --no-upstream: agent (")
    assert "`drowsy train-agent`" in res.stdout + res.stderr
    assert not any(p.suffix != ".lock" for p in (tmp_path / "art").rglob("*") if p.is_file())


def test_results_option_and_command_credit(tiny_cohort, tmp_path):
    dest, _ = tiny_cohort
    res = drowsy("--config", "quick", "--artifacts", str(tmp_path / "art"), "--results", str(tmp_path / "out"),
                 "extract", "--data-dir", str(dest), cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    (art,) = [p for p in (tmp_path / "art" / "extract").iterdir() if not p.name.startswith(".")]
    manifest = json.loads((art / "manifest.json").read_text())
    # the command as typed, with paths inside the working directory shown relative to it
    assert manifest["command"] == f"drowsy --config quick --artifacts art --results out extract --data-dir {dest.name}"
    res = drowsy("--config", "quick", "--artifacts", str(tmp_path / "art"), "report", "--results", str(tmp_path / "o2"))
    assert res.returncode == 0, res.stdout + res.stderr
    report = (tmp_path / "o2" / "report.md").read_text()
    assert "Produced by `drowsy --config quick --artifacts art --results out extract" in report
    assert str(tmp_path) not in report


def test_a_second_build_of_the_same_key_says_it_waits(tmp_path):
    """Deterministic: the test holds the build lock, so the publisher must wait; the message comes
    before it blocks, and the build it waited for is reused."""
    store = ArtifactStore(tmp_path)
    said, built = [], []

    class Recorder(SilentProgress):
        def message(self, text):
            said.append(text)

    key = store.key("extract", {"x": 1}, {})
    other = ArtifactStore(tmp_path)
    with other.lock("extract", key):
        t = threading.Thread(target=lambda: built.append(
            store.publish("extract", {"x": 1}, {}, lambda tmp: (tmp / "a.txt").write_text("a") and {},
                          progress=Recorder())))
        t.start()
        for _ in range(200):
            if said:
                break
            time.sleep(0.01)
        assert said and said[0].startswith("extract: waiting for pid ") and key in said[0]
        assert not built  # still blocked while the lock is held
    t.join(10)
    assert built and (built[0].path / "a.txt").read_text() == "a"
    assert any("waited" in s for s in said)


def test_duplicate_yaml_section_is_one_line_from_the_cli(tmp_path):
    p = tmp_path / "dup.yaml"
    p.write_text("detect:\n  max_epochs: 8\nseed: 1\ndetect:\n  patience: 3\n")
    one_line_error(drowsy("--config", str(p), "config", "show"), "duplicate key 'detect' (line 4; first at line 1)")


@pytest.mark.parametrize("args, needle", [
    (["export", "model", "x.pt"], "export model: expected detector or policy"),
    (["export", "detector", "x.pt", "--format", "tflite"], "--format tflite: expected one of"),
    (["monitor", "-", "--overlap", "1.5"], "--overlap 1.5"),
    (["config", "show", "--profile", "nosuch"], "no shipped profile"),
])
def test_new_commands_refuse_nonsense_in_one_line(args, needle, tmp_path):
    one_line_error(drowsy("--artifacts", str(tmp_path / "art"), *args, cwd=tmp_path), needle)
    assert not (tmp_path / "art").exists()


def test_cache_list_shows_checkpoints_and_clear_keeps_a_live_runs(tmp_path):
    store = ArtifactStore(tmp_path / "art")
    store.publish("agent", {"a": 1}, {}, lambda tmp: (tmp / "x.txt").write_text("x") and {})
    for key in ("deadbeef00000001", "deadbeef00000002"):
        ck = tmp_path / "art" / "agent" / ".checkpoints" / key
        ck.mkdir(parents=True)
        (ck / "checkpoint.pt").write_bytes(b"0" * 2048)
    other = ArtifactStore(tmp_path / "art")
    with other.lock("agent", "deadbeef00000002"):  # a training run in progress holds its build lock
        # (in another process, as a run in progress would be)
        res = drowsy("--artifacts", str(tmp_path / "art"), "cache", "list", process=True)
        assert res.returncode == 0 and "2 checkpoint(s) of training runs" in res.stdout
        assert "agent/deadbeef00000002 (live)" in res.stdout and "1 of a run in progress" in res.stdout
        res = drowsy("--artifacts", str(tmp_path / "art"), "cache", "clear", "agent", "--yes", process=True)
        assert res.returncode == 0, res.stdout + res.stderr
    left = sorted(p.name for p in (tmp_path / "art" / "agent" / ".checkpoints").iterdir())
    assert left == ["deadbeef00000002"]  # the dead run's checkpoint went, the live one stayed
    res = drowsy("--artifacts", str(tmp_path / "art"), "cache", "clear", "nosuch", "--yes")
    one_line_error(res, "cache clear: no stage 'nosuch'")


def test_flags_show_no_value_type_in_help():
    import os

    res = subprocess.run([sys.executable, "-m", "drowsycli.main", "--help"], capture_output=True, text=True,
                         cwd=ROOT, env={**os.environ, "COLUMNS": "150"})
    lines = {line.split()[1]: line for line in res.stdout.splitlines() if line.strip().startswith("│ --")}
    for flag in ("--quiet", "--debug", "--no-upstream", "--version"):
        assert "<bool>" not in lines[flag], lines[flag]  # a flag: nothing to type after it
    assert "<path>" in lines["--config"]  # options that take a value still say what
