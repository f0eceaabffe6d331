"""The whole pipeline through the CLI on a still smaller slice of the quick profile:
synth -> extract -> sweep-configs -> features -> train-agent --algo all -> evaluate ->
report, then a second pass that must be all cache hits."""

import subprocess
import sys

import pytest
import yaml

from conftest import ROOT


@pytest.fixture(scope="module")
def e2e(tmp_path_factory):
    """The quick chain end to end on a small cohort, in a private artefact root."""
    tmp_path = tmp_path_factory.mktemp("e2e")
    profile = yaml.safe_load((ROOT / "configs" / "quick.yaml").read_text())
    profile["paths"] = {"synth_dir": str(tmp_path / "cohort"), "results_dir": str(tmp_path / "results"),
                        "dddb_dir": str(tmp_path / "no-dddb")}
    profile["synth"].update({"subjects": 4, "minutes": 30.0, "events_per_hour": [8.0, 10.0]})
    profile["cnm"] = {"configs": ["C6400_N6_M72", "C10240_N2_M50"]}
    # every model in the benchmark; the nested LOSO (run twice: with and without the driver's
    # baseline) on one configuration and model
    profile["detect"].update({"max_epochs": 4, "benchmark_models": ["rnn", "lstm", "gru", "cnn_lstm", "ae_lstm"],
                              "loso": {**profile["detect"]["loso"], "configs": ["C6400_N6_M72"], "models": ["rnn"]}})
    profile["agent"].update({"episodes": 12, "checkpoint_every": 6, "learning_starts": 500})
    # a rollout costs its steps, almost whatever its batch: 15-s episodes, the 30 Euro NCAP points
    # in one batch and the robustness sweeps on one suite keep every code path at half the cost
    profile["sim"] = {"episode_s": 15.0}
    # (and the detector's timelines from windows overlapping by half, not by 0.9: a fifth of the inference)
    # (updated, not replaced: the quick profile's other evaluation settings, the Euro NCAP points
    # once each among them, hold here too)
    profile["evaluate"].update({"scenarios": 12, "batch": 30, "robustness_scenarios": 4, "delays_s": [0.0, 0.5],
                                "robustness_suites": ["stress"], "detector_overlap": 0.5})
    cfg = tmp_path / "e2e.yaml"
    cfg.write_text(yaml.safe_dump(profile))
    base = [sys.executable, "-m", "drowsycli.main", "--config", str(cfg), "--artifacts", str(tmp_path / "art")]
    steps = [["extract"], ["sweep-configs"], ["features"], ["train-agent", "--algo", "all"], ["evaluate"], ["report"]]
    for n, step in enumerate(steps):
        res = subprocess.run(base + step, capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert res.returncode == 0, (step, res.stdout[-2000:], res.stderr[-2000:])
        (tmp_path / f"step{n}.err").write_text(res.stderr)
    return tmp_path, base, steps


@pytest.mark.slow
def test_quick_pipeline_end_to_end(e2e):
    tmp_path, base, steps = e2e
    results = tmp_path / "results"
    for name in ("cv_table.md", "best_configurations.md", "confusion_matrix.png", "training_comparison.png",
                 "evaluation.md", "evaluation.csv", "evaluation_families.csv", "evaluation_seeds.csv",
                 "evaluation_ablation.csv", "robustness_delay_s.png", "vehicle_dynamics.png", "drowsiness_impact.png",
                 "report.md", "report.html"):
        assert (results / name).is_file(), name
    for name in ("loso.md", "loso_subjects.csv", "reliability.png", "heldout_families.csv"):
        assert (results / name).is_file(), name
    report = (results / "report.md").read_text()
    assert "Missing" not in report and "Selected" in report and str(tmp_path) not in report
    assert "Smoke-test profile" in report  # quick.yaml says smoke: true
    summary = report.split("## Summary")[1].split("\n## ")[0]
    assert "Detection on unseen drivers" in summary and "dd-dqn" in summary and "idm" in summary
    assert "label-free personal SPC pooled ROC-AUC" in summary and "Personal-SPC" in (results / "cv_table.md").read_text()
    assert "across training seeds" in summary and "Euro NCAP car-to-car rear" in summary
    assert "Held-out family" in report and "Nested leave-one-subject-out" in report
    html = (results / "report.html").read_text()
    assert "data:image/png;base64," in html and "http" not in html.split("<body>")[1][:200]
    for n, step in enumerate(steps):  # quiet: no library warning among our lines (loky's worker restarts)
        err = (tmp_path / f"step{n}.err").read_text()
        assert "A worker stopped" not in err, (step, err[-1500:])
    for step in steps[1:-1]:  # second pass: nothing recomputed (sweep-configs resolves extract)
        res = subprocess.run(base + step, capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert res.returncode == 0 and " built " not in res.stderr, (step, res.stderr[-1500:])


def test_report_lists_missing_stages(tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.config import load_config
    from pipelines.report import build_report

    cfg = load_config(None, {"paths": {"results_dir": str(tmp_path / "r")}})
    md, html, missing = build_report(cfg, ArtifactStore(tmp_path / "empty"))
    assert set(missing) == {"extract", "features", "benchmark", "loso", "timelines", "detector", "agent-comparison",
                            "evaluate"}
    assert "Run `drowsy evaluate`" in md.read_text()


def test_evaluate_rejects_unknown_policy_and_thin_hard_mix(tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.config import load_config
    from pipelines.errors import DrowsyError
    from pipelines.evaluate import evaluate
    from pipelines.stats import wilson

    cfg = load_config(None)
    with pytest.raises(DrowsyError, match="unknown policy 'ppo'"):
        evaluate(cfg, ArtifactStore(tmp_path), ["ppo"], {}, 10)
    assert not (tmp_path / "evaluate").exists()
    thin = load_config(None, {"sim": {"scenario": {"weights": [1.0, 1.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]}}})
    with pytest.raises(DrowsyError, match="hard decelerations"):
        evaluate(thin, ArtifactStore(tmp_path), ["idm"], {}, 50)
    lo, hi = wilson(999, 1000)
    assert lo == pytest.approx(0.9944, abs=1e-3) and hi == pytest.approx(0.9998, abs=1e-3)


def test_report_never_shows_another_profiles_artefact(tmp_path):
    from pipelines.cache import ArtifactStore
    from pipelines.config import load_config
    from pipelines.report import build_report
    from pipelines.stages import cache_params

    default = load_config(None, {"paths": {"results_dir": str(tmp_path / "r")}})
    quick = load_config(ROOT / "configs" / "quick.yaml", {"paths": {"results_dir": str(tmp_path / "q")}})
    store = ArtifactStore(tmp_path / "art")
    summary = {"recordings": 1, "windows": 2, "dew": 1, "nsrw": 1, "rejected": {}}
    store.publish("extract", cache_params(quick, "extract"), {}, lambda tmp: summary)
    md, _, missing = build_report(default, store)
    assert "extract" in missing and "made with another configuration" in md.read_text()
    md, _, missing = build_report(quick, store)
    assert "extract" not in missing


@pytest.mark.slow
def test_report_in_a_real_browser(e2e, tmp_path):
    """Every figure decodes (natural width > 0), nothing is fetched from outside the file, no
    console errors. Needs Debian's chromium (`make browser-check` installs it)."""
    import browser

    if browser.CHROMIUM is None:
        pytest.skip("no chromium installed (make browser-check installs Debian's chromium and runs this)")
    html = e2e[0] / "results" / "report.html"
    seen = browser.probe(html, tmp_path)
    assert len(seen["images"]) >= 8, seen["images"]
    bad = [i for i in seen["images"] if i["width"] == 0]
    assert not bad, f"figures that did not load: {bad}"
    assert all(r.startswith(("data:", "file:")) for r in seen["resources"]), seen["resources"]
    assert not [r for r in seen["resources"] if r.startswith("file:")], "the report must not need files beside it"
    assert seen["errors"] == [], seen["errors"]


def tour_commands() -> set[str]:
    """The commands of the README's tour table (`drowsy cache list` / `cache verify [STAGE]` ->
    "cache list", "cache verify"; `drowsy export detector|policy OUT` -> "export detector", ...)."""
    import re

    readme = (ROOT / "README.md").read_text()
    tour = readme.split("## Tour of the commands")[1].split("\n## ")[0]
    found = set()
    rows = [re.split(r"(?<!\\)\|", line)[1] for line in tour.splitlines() if line.startswith("| `drowsy ")]
    for row in rows:  # the first cell (a `\|` inside it is not a cell border)
        for cmd in re.findall(r"`drowsy ([^`]+)`|/ `([^`]+)`", row):
            words = (cmd[0] or cmd[1]).replace("\\|", "|").split()
            words = words[1:] if words[0] == "drowsy" else words
            head = words[0]
            if len(words) > 1 and re.fullmatch(r"[a-z]+(\|[a-z]+)*", words[1]) and head in ("export", "config", "cache"):
                found |= {f"{head} {w}" for w in words[1].split("|")}
            else:
                found.add(head)
    return found


@pytest.mark.slow
def test_every_command_of_the_readme_tour_runs_on_the_quick_chain(e2e):
    """Each command the README's tour lists runs (exit 0, no traceback) on the e2e chain's
    quick-profile artefacts; the chain itself ran the stage commands. `download` needs the
    network: tests/test_download.py runs it against a local server."""
    tmp_path, base, _ = e2e
    rec = sorted((tmp_path / "cohort").glob("*_1.edf"))[0]
    policy = next(p.parent for p in sorted((tmp_path / "art" / "agent").glob("*/policy.pt")))
    out = tmp_path / "tour"
    runs = {
        "synth": ["synth"],
        "inspect": ["inspect", rec],
        "train-detector": ["train-detector"],
        "detect": ["detect", rec],
        # 600 s: past the calibration on the driver's own baseline, so θ is judged
        "monitor": ["monitor", rec, "--speed", "0", "--duration", "600", "--out", out / "monitor.csv"],
        "export detector": ["export", "detector", out / "detector.pt2"],
        "export policy": ["export", "policy", out / "policy.pt2", "--from", policy],
        "config show": ["config", "show"],
        "config init": ["config", "init", out / "mine.yaml"],
        "simulate": ["simulate", "--policy", "idm", "--scenarios", "1", "--out", out / "simulate"],
        "cache list": ["cache", "list"],
        "cache verify": ["cache", "verify"],
        "cache clear": ["cache", "clear", "features", "--yes"],  # last: the others read the cache
    }
    chain = {"extract", "sweep-configs", "features", "train-agent", "evaluate", "report"}
    listed = tour_commands()
    assert listed == set(runs) | chain | {"download"}, f"the tour and this test disagree: {sorted(listed)}"
    out.mkdir()
    for name, args in runs.items():
        res = subprocess.run(base + [str(a) for a in args], capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert res.returncode == 0 and "Traceback" not in res.stderr, (name, res.stdout[-1500:], res.stderr[-1500:])
    for made in ("monitor.csv", "detector.pt2", "policy.pt2", "mine.yaml"):
        assert (out / made).is_file(), made
    assert list((out / "simulate").glob("*.png"))
