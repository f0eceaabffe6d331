"""The whole pipeline through the CLI on a still smaller slice of the quick profile:
synth -> extract -> sweep-configs -> features -> train-agent --algo all -> evaluate ->
report, then a second pass that must be all cache hits."""

import json
import os
import subprocess
import sys

import pytest
import yaml

from conftest import ROOT
from helpers import drowsy


def recording(tmp_path):
    """The environment of a recorded command: its reads go to ``tmp_path / "reads"``."""
    return {**os.environ, "DROWSY_READS_DIR": str(tmp_path / "reads")}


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
    # one process per stage but training: on 2 cores beside another test worker, loky's worker
    # start-up (torch and NeuroKit2 imported again per worker) cost more than it bought: the
    # chain took 125 s of wall and 177 s of CPU with every stage on all cores, 109 s and 108 s
    # with all on one (idle 2-core machine, 2026-12-22). Training keeps its two workers (37 s
    # against 47 s), and with them the check below that no loky worker is restarted.
    for section in ("extract", "sweep", "detect", "evaluate"):
        profile.setdefault(section, {})["n_jobs"] = 1
    profile["agent"]["n_jobs"] = 2  # (named: the tests' "all cores" is one, tests/conftest.py)
    cfg = tmp_path / "e2e.yaml"
    cfg.write_text(yaml.safe_dump(profile))
    # every command through tests/recorded_cli.py: the CLI as users run it, recording what each
    # stage reads (the cache-key checks at the end of this file read those records)
    base = [sys.executable, str(ROOT / "tests" / "recorded_cli.py"), "--config", str(cfg),
            "--artifacts", str(tmp_path / "art")]
    steps = [["extract"], ["sweep-configs"], ["features"], ["train-agent", "--algo", "all"], ["evaluate"], ["report"]]
    for n, step in enumerate(steps):
        res = subprocess.run(base + step, capture_output=True, text=True, cwd=ROOT, timeout=600, env=recording(tmp_path))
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
        res = subprocess.run(base + step, capture_output=True, text=True, cwd=ROOT, timeout=600,
                             env=recording(tmp_path))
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
    quick-profile artefacts, through the CLI's entry point in this process; the chain itself
    ran the stage commands, each as a process. `download` needs the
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
        # in this process (helpers.drowsy): the chain above ran every stage command as a process
        res = drowsy(*base[2:], *args)
        assert res.returncode == 0 and "Traceback" not in res.stderr, (name, res.stdout[-1500:], res.stderr[-1500:])
    for made in ("monitor.csv", "detector.pt2", "policy.pt2", "mine.yaml"):
        assert (out / made).is_file(), made
    assert list((out / "simulate").glob("*.png"))


# ------------------------------------------------- the evaluation's tables, from its own episodes
@pytest.mark.slow
def test_the_evaluation_tables_agree_with_its_episodes(e2e):
    """Every table the evaluate stage writes is recomputed here from its per-episode rows: the
    suites and their sizes, families, seeds, the paired ablation, the robustness studies and the
    across-seeds estimators (runs = training seeds, tasks = (family, condition) cells)."""
    import pandas as pd

    from pipelines.sim.controllers import BASELINES

    tmp_path, _, _ = e2e
    results = tmp_path / "results"
    cfg = yaml.safe_load((tmp_path / "e2e.yaml").read_text())
    n, seeds = cfg["evaluate"]["scenarios"], cfg["agent"]["algo_seeds"]
    df = pd.read_csv(results / "evaluation.csv")
    assert set(df.suite) == {"paper", "stress", "euroncap"}
    for (suite, policy, condition), g in df.groupby(["suite", "policy", "condition"]):
        runs = 1 if policy in BASELINES else len(seeds.get(policy, cfg["agent"]["seeds"]))
        per_run = 30 if suite == "euroncap" else n  # the 30 Euro NCAP test points once each
        assert len(g) == per_run * runs, (suite, policy, condition, len(g))
    fam = pd.read_csv(results / "evaluation_families.csv")
    stress_idm = df[(df.suite == "stress") & (df.policy == "idm") & (df.condition == "drowsy")]
    for kind, g in stress_idm.groupby("kind"):
        row = fam[(fam.suite == "stress") & (fam.kind == kind) & (fam.policy == "idm") & (fam.condition == "drowsy")]
        assert row.success_paper.iloc[0] == pytest.approx(g.success_paper.mean(), abs=1e-4)
    table = pd.read_csv(results / "evaluation_seeds.csv")
    r = table[(table.suite == "paper") & (table.policy == "dd-dqn") & (table.condition == "alert")].iloc[0]
    per = df[(df.suite == "paper") & (df.policy == "dd-dqn") & (df.condition == "alert")].groupby(
        "agent_seed").success_paper.mean()
    assert r.seeds == len(seeds["dd-dqn"]) == 2 and r.success_paper_mean == pytest.approx(per.mean(), abs=1e-4)
    # the ablation pairs DD-DQN with its blind twin on every (scenario, seed) both played, drowsy
    abl = pd.read_csv(results / "evaluation_ablation.csv")
    assert {"dd-dqn-blind", "idm"} <= set(abl.reference)
    both = [s for s in seeds["dd-dqn"] if s in seeds["dd-dqn-blind"]]
    blind_all = abl[(abl.reference == "dd-dqn-blind") & (abl.family == "all")]
    assert blind_all.pairs.iloc[0] == len(both) * n
    drowsy = df[(df.suite == "stress") & (df.condition == "drowsy") & df.agent_seed.isin(both)]
    mine = drowsy[drowsy.policy == "dd-dqn"].set_index(["scenario_id", "agent_seed"]).success_paper
    twin = drowsy[drowsy.policy == "dd-dqn-blind"].set_index(["scenario_id", "agent_seed"]).success_paper
    assert blind_all.agent_only_success.iloc[0] == int(((mine == 1) & (twin.loc[mine.index] == 0)).sum())
    rob = pd.read_csv(results / "robustness.csv")
    assert set(rob.study) == {"delay_s", "impairment_from", "road_mu"} and set(rob.value.astype(str)) >= {"0.0", "0.5"}
    agg = pd.read_csv(results / "evaluation_aggregates.csv")
    cell = df[(df.suite == "stress") & (df.policy == "dd-dqn")].groupby(["kind", "condition", "agent_seed"])
    per_task = cell.success_paper.mean().groupby(["kind", "condition"]).mean()
    got = agg[(agg.suite == "stress") & (agg.policy == "dd-dqn") & (agg.metric == "success_paper")]
    got = got.set_index("estimator")
    assert got.runs.iloc[0] == 2 and got.tasks.iloc[0] == len(per_task)
    assert got.value["mean"] == pytest.approx(per_task.mean()) and got.low["mean"] <= got.value["mean"]
    assert got.value["optimality_gap"] == pytest.approx(1 - per_task.mean())
    assert (agg[agg.policy == "idm"].low == agg[agg.policy == "idm"].high).all()  # one run: no width
    imp = pd.read_csv(results / "evaluation_improvement.csv")
    assert {"dd-dqn-blind", "idm"} <= set(imp.other) and set(imp.policy) == {"dd-dqn"}
    assert imp.probability_of_improvement.between(0, 1).all() and (imp.low <= imp.high).all()
    assert (results / "performance_profile.png").stat().st_size > 0
    md = (results / "evaluation.md").read_text()
    assert "Suite `stress`" in md and "Does seeing θ help" in md and str(tmp_path) not in md
    assert "as Agarwal et al. (2021) ask" in md


# ------------------------------------------ cache keys: what the chain's stages read (test_stages)
def recorded(e2e) -> list[dict]:
    """Every recorded command of the chain (and of the tests after it): argv, reads, files hashed."""
    return [json.loads(p.read_text()) for p in sorted((e2e[0] / "reads").glob("*.json"))]


@pytest.mark.slow
def test_one_resolver_per_process_hashes_every_file_once(e2e):
    """Every stage re-resolves its upstream chain; the store's resolver answers repeats without
    re-hashing recordings or re-verifying artefacts, in every command of the chain."""
    runs = recorded(e2e)
    assert len(runs) >= 6
    recordings = max(len([p for p in r["hashed"] if p.endswith(".edf")]) for r in runs)
    assert recordings >= 8  # 4 subjects x 2 trials
    repeated = {" ".join(r["argv"][4:]): {p: k for p, k in r["hashed"].items() if k > 1} for r in runs}
    assert not {c: p for c, p in repeated.items() if p}, f"hashed more than once in one process: {repeated}"


@pytest.mark.slow
def test_every_key_a_stage_reads_is_in_its_cache_key(e2e):
    from pipelines.stages import covered

    reads = {tuple(x) for r in recorded(e2e) for x in r["reads"]}
    stages = {s for s, _ in reads}
    assert stages >= {"extract", "hrv", "features", "cv", "search", "benchmark", "detector", "loso", "timelines",
                      "agent", "evaluate"}
    missing = sorted(f"{s}: {p}" for s, p in reads if not covered(s, p))
    assert not missing, "read but not declared in pipelines/stages.py: " + ", ".join(missing)


@pytest.mark.slow
def test_the_coverage_check_catches_an_under_declared_stage(e2e, monkeypatch):
    import dataclasses

    import pipelines.stages as st
    from pipelines.stages import STAGES, covered

    evaluate_reads = {p for r in recorded(e2e) for s, p in r["reads"] if s == "evaluate"}
    assert any(p.startswith("evaluate.robustness") for p in evaluate_reads)
    shrunk = dataclasses.replace(STAGES["evaluate"], reads=("seed", "sim", "baselines"))
    monkeypatch.setitem(st.STAGES, "evaluate", shrunk)
    assert [p for p in evaluate_reads if not covered("evaluate", p)]  # the test above would now fail
