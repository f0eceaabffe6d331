"""Cache keys cannot miss a setting: every config key a stage reads is covered by its declaration,
and its code is part of its key. The checks over what a whole chain reads run on the end-to-end
chain's commands, recorded by ``tests/recorded_cli.py`` (``tests/test_end_to_end.py``)."""

from __future__ import annotations



import pipelines.cache as cache
from pipelines.cache import ArtifactStore
from pipelines.reads import TrackedConfig, stage_function
from pipelines.stages import STAGES, cache_params, fingerprint


def test_a_changed_file_is_hashed_again(tmp_path):
    f = tmp_path / "rec.edf"
    f.write_bytes(b"a" * 100)
    first = cache.content_sha256(f)
    assert cache.content_sha256(f) == first
    f.write_bytes(b"b" * 100)  # same size, new content and mtime
    assert cache.content_sha256(f) != first


def test_declared_values_change_the_key_and_ignored_ones_do_not():
    from pipelines.config import load_config

    a = load_config(None)
    store = ArtifactStore("/nonexistent-root")
    key = lambda c: store.key("evaluate", cache_params(c, "evaluate"), {})
    b = load_config(None, {"evaluate": {"delays_s": [0.0, 2.0]}})
    c = load_config(None, {"evaluate": {"frictions": {"wet": 0.5}}})
    d = load_config(None, {"evaluate": {"batch": 100}})
    e = load_config(None, {"evaluate": {"suite": "stress"}})  # an argument of the call, not of the artefact
    assert len({key(a), key(b), key(c), key(d)}) == 4 and key(e) == key(a)


def test_code_changes_change_the_key(monkeypatch, tmp_path):
    import pipelines.stages as st

    before = fingerprint("evaluate")
    fake = tmp_path / "pkg"
    for rel in STAGES["evaluate"].modules + ("stages.py", "cache.py", "config.py"):
        (fake / rel).parent.mkdir(parents=True, exist_ok=True)
        (fake / rel).write_bytes((st.PACKAGE / rel).read_bytes())
    monkeypatch.setattr(st, "PACKAGE", fake)
    fingerprint.cache_clear()
    assert fingerprint("evaluate") == before  # same source, same fingerprint
    (fake / "sim" / "core.py").write_text((fake / "sim" / "core.py").read_text() + "\n# changed\n")
    fingerprint.cache_clear()
    assert fingerprint("evaluate") != before
    fingerprint.cache_clear()


def test_reads_outside_stage_functions_are_not_attributed():
    log: set = set()
    cfg = TrackedConfig({"a": {"b": 1}}, log)
    _ = cfg["a"]["b"]

    @stage_function("extract")
    def body(c):
        return c["a"]["b"]

    assert body(cfg) == 1 and log == {("extract", "a"), ("extract", "a.b")}


def test_every_module_that_computes_is_some_stage_s_code():
    """A module missing from every declaration would change results without changing any key
    (``agents/settings.py`` holds the DQN variants' switches, for one). Only infrastructure
    that cannot change an artefact (or is in every key: stages, cache, config) is left out."""
    from pipelines.stages import PACKAGE

    declared = {m for s in STAGES.values() for m in s.modules}
    every = {p.relative_to(PACKAGE).as_posix() for p in PACKAGE.rglob("*.py")}
    infrastructure = {
        "__init__.py", "agents/__init__.py", "detect/__init__.py", "sim/__init__.py",
        "stages.py", "cache.py", "config.py",  # in every stage's fingerprint
        "checks.py", "errors.py", "progress.py", "plotting.py",  # checks, messages, the backend
        "download.py", "report.py", "simulate.py", "export.py",  # commands that publish no cached artefact
        "tensorboard.py",  # writes views of artefacts, publishes none
        "pipeline.py", "reads.py",  # which stages are built and which keys they read, not what they compute
        "agent_runs.py",  # which runs are trained in which batch (the same artefacts either way: tested)
        "inputs.py", "stream.py", "lsl.py",  # arguments; the live monitor's session and LSL (no cached artefact)
        "locks.py",  # the store's build locks and leftovers (how it publishes, not what)
        "settings/__init__.py", "settings/section.py", "settings/generate.py",  # the settings' machinery
        *(f"settings/sections/{p.name}" for p in (PACKAGE / "settings" / "sections").glob("*.py")),  # generated
    }
    assert every - declared == infrastructure
