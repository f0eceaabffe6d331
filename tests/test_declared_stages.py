"""The stage declarations drive the pipeline: a stage added by one declaration (and nothing
else) is built through its declared upstream, keyed by what it reads, announced, shown in the
report and drawn in the stage graph."""

from __future__ import annotations

import json

import pytest

from pipelines import pipeline, stages
from pipelines.cache import ArtifactStore
from pipelines.config import merge
from pipelines.report import build_report
from pipelines.stages import STAGES, Stage, cache_params


def _toy_build(cfg, store, inputs, *, data_dir=None, force=False, progress=None):
    """A toy stage: the number of windows of the extract stage, as a table. Its upstream comes
    resolved (``inputs``): it names no other stage's function."""
    ext = inputs["extract"]
    per = json.loads((ext.path / "summary.json").read_text())["windows"]

    def build(tmp):
        (tmp / "toy.md").write_text(f"# Toy\n\n{per} windows, seed {cfg['seed']}\n")
        return {"windows": per}

    return store.publish("toy", cache_params(cfg, "toy"), {"extract": ext.key}, build, force=force)


TOY = Stage(
    "toy",
    "A toy stage added by one declaration",
    "drowsy toy",
    reads=("seed",),
    modules=("stages.py",),
    upstream=("extract",),
    tables=("toy.md",),
    owners=("toy",),
    build=_toy_build,
)


@pytest.fixture()
def with_toy(monkeypatch):
    """STAGES with the toy declaration appended: the one edit a new stage needs."""
    monkeypatch.setitem(STAGES, "toy", TOY)
    stages.fingerprint.cache_clear()
    stages.libraries.cache_clear()
    yield
    stages.fingerprint.cache_clear()
    stages.libraries.cache_clear()


def test_a_stage_added_by_one_declaration_runs_reports_and_is_drawn(with_toy, tiny_extracted, tmp_path):
    ext, store, cfg, cohort = tiny_extracted
    store = ArtifactStore(store.root)  # a fresh resolver over the same cache

    # what would be built is asked of the graph: the toy after its upstream
    assert pipeline.build_order("extract", {"toy"}, cfg) == ["extract", "toy"]
    _, missing = pipeline.plan(store, lambda: pipeline.resolve("toy", cfg, store, cohort))
    assert missing is not None and missing.stage == "toy"  # extract is cached, the toy is not

    art = pipeline.resolve("toy", cfg, store, cohort)
    assert art.summary["windows"] == ext.summary["windows"]
    assert art.manifest["inputs"] == {"extract": ext.key}
    # its key is what it declared it reads: another seed is another artefact, the same seed a hit
    again = pipeline.resolve("toy", cfg, ArtifactStore(store.root), cohort)
    assert again.key == art.key
    other = merge(cfg, {"seed": cfg.seed + 1}, "test")
    assert ArtifactStore(store.root).key("toy", cache_params(other, "toy"), {"extract": ext.key}) != art.key

    # the report has its section, with its title and table, from the declaration alone
    report_cfg = merge(cfg, {"paths": {"results_dir": str(tmp_path / "results")}}, "test")
    md, _, missing_stages = build_report(report_cfg, ArtifactStore(store.root))
    text = md.read_text()
    assert "## A toy stage added by one declaration" in text
    assert f"{ext.summary['windows']} windows" in text and "toy" not in missing_stages
    # the graph picture and the commands' ownership follow the declaration
    assert "extract --> toy" in stages.mermaid(cfg)
    assert stages.owned_by("toy") == {"toy"} and stages.results_of("toy") == ["toy.md"]


def test_upstream_follows_the_settings():
    from pipelines.config import load_config

    loso = load_config(None, {"detect": {"outer": "loso"}})
    holdout = load_config(None, {"detect": {"outer": "holdout"}})
    assert STAGES["timelines"].upstream_for(loso) == ("loso",)
    assert STAGES["timelines"].upstream_for(holdout) == ("detector",)
    assert "detector" not in pipeline.build_order("hrv", {"timelines"}, loso)
    assert "loso" not in pipeline.build_order("hrv", {"timelines"}, holdout)


def test_every_declared_build_function_exists_and_every_report_file_is_declared():
    for name, st in STAGES.items():  # every stage is built by the resolver, through its declaration
        assert callable(stages.builder(name)), name
        for spec in (st.needs, st.asks, st.check):
            assert spec is None or callable(stages.function(spec)), (name, spec)
    # the README's picture is the declarations' (regenerate with `python -m pipelines.stages`)
    from conftest import ROOT

    readme = (ROOT / "README.md").read_text()
    assert stages.mermaid() in readme


def test_each_section_is_validated_once_per_process():
    """The load checks every section; the stages' own checks of the same config find it done (the
    evaluation used to validate the sim sections three times), and a bad value still fails."""
    from pipelines import config
    from pipelines.agents.settings import validate as validate_agents
    from pipelines.checks import validate_config
    from pipelines.errors import ConfigError
    from pipelines.evaluate import validate as validate_evaluation

    cfg = config.load_config(None, {"seed": 987654})  # a config no other test validates
    before = dict(config.VALIDATIONS)
    validate_config(cfg)
    for _ in range(3):  # what `drowsy evaluate` and its upstream stages call before their work
        validate_evaluation(cfg, "all", 50)
        validate_agents(cfg, ["dd-dqn"])
    ran = {k: v - before.get(k, 0) for k, v in config.VALIDATIONS.items() if v != before.get(k, 0)}
    # the two that also check a command's arguments ran once for the load's and once for the command's
    with_arguments = {"pipelines.evaluate.settings.validate", "pipelines.agents.settings.validate"}
    assert {k: v for k, v in ran.items() if k in with_arguments} == dict.fromkeys(with_arguments, 2), ran
    sections = {k: v for k, v in ran.items() if k not in with_arguments}
    assert len(sections) >= 12 and set(sections.values()) == {1}, ran  # every other section: once
    assert "pipelines.sim.core.validate" in sections and "pipelines.sim.scenarios.validate" in sections
    bad = config.load_config(None, {"seed": 987654, "evaluate": {"batch": 0}})
    for _ in range(2):
        with pytest.raises(ConfigError, match="evaluate.batch"):
            validate_evaluation(bad, "all", 50)


def test_the_resolver_checks_first_resolves_once_and_forces_only_the_target(with_toy, tiny_extracted, monkeypatch):
    """One walk per command: a declared check refuses a bad request before anything upstream
    runs; a value resolved once is reused by the rest of the command (the announcement's plan
    included); ``force`` rebuilds the target and not its upstream."""
    import dataclasses

    from pipelines.errors import ConfigError

    ext, store, cfg, cohort = tiny_extracted
    built: list[str] = []

    def counted(name, build):
        def run(*a, **kw):
            built.append(name)
            return build(*a, **kw)

        return run

    def refuse_odd(cfg, data_dir=None, **request):
        if request.get("odd"):
            raise ConfigError("toy: odd requests are refused")

    monkeypatch.setitem(
        STAGES, "extract", dataclasses.replace(STAGES["extract"], build=counted("extract", stages.builder("extract")))
    )
    monkeypatch.setitem(
        STAGES,
        "toy",
        dataclasses.replace(
            TOY, build=counted("toy", lambda *a, odd=False, **kw: _toy_build(*a, **kw)), check=refuse_odd
        ),
    )

    import shutil

    shutil.rmtree(store.root / "toy", ignore_errors=True)  # another test of this file may have built it
    resolver = pipeline.Resolver(ArtifactStore(store.root), cohort)
    with pytest.raises(ConfigError, match="odd requests"):
        resolver("toy", cfg, odd=True)
    assert built == []  # refused before the extract stage was even looked up

    # the plan calls the build functions with the store refusing to build: the toy's refused
    assert resolver.plan("toy", cfg).stage == "toy" and built == ["extract", "toy"]
    first = resolver("toy", cfg)  # the extract value the plan resolved is kept
    assert resolver("toy", cfg) is first and built == ["extract", "toy", "toy"]
    forced = resolver("toy", cfg, force=True)
    assert built == ["extract", "toy", "toy", "toy"] and forced.key == first.key
    assert resolver.plan("toy", cfg) is None  # everything cached now
