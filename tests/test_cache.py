import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT
from pipelines.cache import ArtifactStore
from pipelines.progress import SilentProgress


def build_arrays(n_calls: list, value: int = 1):
    def build(tmp: Path) -> dict:
        n_calls.append(1)
        np.save(tmp / "data.npy", np.arange(1000) * value)
        (tmp / "table.csv").write_text("a,b\n1,2\n")
        return {"value": value}

    return build


def test_hit_does_no_work_and_says_so(tmp_path):
    store, calls, prog = ArtifactStore(tmp_path), [], SilentProgress()
    a = store.publish("demo", {"x": 1}, {}, build_arrays(calls), progress=prog)
    again = store.publish("demo", {"x": 1}, {}, build_arrays(calls), progress=prog)  # same process: silent
    assert again.cached and not any("cache hit" in m for m in prog.messages)
    b = ArtifactStore(tmp_path).publish("demo", {"x": 1}, {}, build_arrays(calls), progress=prog)  # a new run
    assert len(calls) == 1 and b.cached and not a.cached
    assert any("cache hit" in m for m in prog.messages)
    assert b.summary == {"value": 1}
    manifest = json.loads((b.path / "manifest.json").read_text())
    for field in ("stage", "key", "params", "inputs", "created", "seconds", "versions", "files"):
        assert field in manifest
    assert set(manifest["versions"]) >= {"python", "numpy", "torch", "neurokit2"}
    store.publish("demo", {"x": 1}, {}, build_arrays(calls), force=True)
    assert len(calls) == 2


def test_changed_param_or_input_gives_new_key_and_keeps_old(tmp_path):
    store, calls = ArtifactStore(tmp_path), []
    a = store.publish("demo", {"x": 1}, {"in": "aaa"}, build_arrays(calls))
    b = store.publish("demo", {"x": 2}, {"in": "aaa"}, build_arrays(calls))
    c = store.publish("demo", {"x": 1}, {"in": "bbb"}, build_arrays(calls))
    assert len({a.key, b.key, c.key}) == 3 and a.path.exists()
    assert len(store.list("demo")) == 3
    assert store.clear("demo") == 3 and store.list() == []


@pytest.mark.parametrize("damage", ["truncate", "delete", "flip"])
def test_damaged_artifact_is_reported_and_recomputed(tmp_path, damage):
    store, calls, prog = ArtifactStore(tmp_path), [], SilentProgress()
    a = store.publish("demo", {}, {}, build_arrays(calls))
    target = a.path / "data.npy"
    if damage == "truncate":
        target.write_bytes(target.read_bytes()[:100])
    elif damage == "delete":
        target.unlink()
    else:
        blob = bytearray(target.read_bytes())
        blob[-1] ^= 0xFF
        target.write_bytes(bytes(blob))
    assert store.verify(a.path) is not None
    assert [r["valid"] for r in store.list(verify=True)] == [False]
    assert [r["valid"] for r in store.list()] == [damage == "flip"]  # listing reads manifests and sizes only
    b = store.publish("demo", {}, {}, build_arrays(calls), progress=prog)
    assert len(calls) == 2 and not b.cached
    assert any("damaged" in m for m in prog.messages)
    assert np.array_equal(b.array("data.npy"), np.arange(1000))


def test_failed_build_publishes_nothing(tmp_path):
    store = ArtifactStore(tmp_path)

    def boom(tmp):
        (tmp / "half.npy").write_bytes(b"partial")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        store.publish("demo", {}, {}, boom)
    assert store.list() == []
    assert not any((tmp_path / "demo").glob(".tmp-*"))


def test_arrays_never_unpickle(tmp_path):
    store = ArtifactStore(tmp_path)

    def build(tmp):
        np.save(tmp / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
        return {}

    art = store.publish("demo", {}, {}, build)
    with pytest.raises(ValueError):
        art.array("obj.npy")


WORKER = textwrap.dedent(
    """
    import sys, time, numpy as np
    sys.path.insert(0, {root!r})
    from pipelines.cache import ArtifactStore
    def build(tmp):
        with open({log!r}, "a") as fh:
            fh.write("build\\n")
        for i in range(6):
            np.save(tmp / f"part{{i}}.npy", np.arange(50000) * i)
            time.sleep({sleep})
        return {{"parts": 6}}
    art = ArtifactStore({root_art!r}).publish("slow", {{"p": 1}}, {{}}, build)
    print(art.path)
    """
)


def worker_script(tmp_path, sleep):
    script = tmp_path / "worker.py"
    script.write_text(WORKER.format(root=str(ROOT), log=str(tmp_path / "builds.log"),
                                    root_art=str(tmp_path / "art"), sleep=sleep))
    return script


def data_hashes(path: Path) -> dict:
    manifest = json.loads((path / "manifest.json").read_text())
    return {k: v["sha256"] for k, v in manifest["files"].items()}


def test_kill_9_mid_build_leaves_nothing_valid_and_rerun_is_identical(tmp_path):
    script = worker_script(tmp_path, sleep=0.3)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE)
    deadline = time.time() + 30
    while not (tmp_path / "builds.log").exists() and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    store = ArtifactStore(tmp_path / "art")
    assert store.list() == []  # nothing published, only a hidden temporary directory
    resumed = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    path = Path(resumed.stdout.strip())
    assert store.verify(path) is None
    assert not list((tmp_path / "art" / "slow").glob(".tmp-*"))  # the dead run's leftovers are swept
    reference = ArtifactStore(tmp_path / "ref")
    script2 = tmp_path / "worker2.py"
    script2.write_text(script.read_text().replace(str(tmp_path / "art"), str(tmp_path / "ref")))
    ref = Path(subprocess.run([sys.executable, str(script2)], capture_output=True, text=True,
                              check=True).stdout.strip())
    assert data_hashes(path) == data_hashes(ref)
    assert reference.verify(ref) is None


BARRIER_WORKER = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    sys.path.insert(0, {root!r})
    from pipelines.cache import ArtifactStore
    from pipelines.progress import SilentProgress
    name = sys.argv[1]
    class Said(SilentProgress):
        def message(self, text):
            with open({said!r}, "a") as fh:
                fh.write(name + ": " + text + "\\n")
    def build(tmp):
        with open({log!r}, "a") as fh:
            fh.write("build " + name + "\\n")
        while not Path({go!r}).exists():  # the barrier: hold the lock until the test says go
            time.sleep(0.01)
        (tmp / "a.txt").write_text("a")
        return {{}}
    art = ArtifactStore({art!r}).publish("slow", {{"p": 1}}, {{}}, build, progress=Said())
    print(art.path)
    """
)


def test_two_processes_same_stage_build_once(tmp_path):
    """Deterministic: A builds and holds the lock behind a barrier; B is started only once A is
    inside build(), and the barrier opens only once B has said it waits on the lock."""
    files = {k: str(tmp_path / f"{k}.txt") for k in ("said", "log", "go")}
    script = tmp_path / "barrier_worker.py"
    script.write_text(BARRIER_WORKER.format(root=str(ROOT), art=str(tmp_path / "art"), **files))

    def wait_for(path, text, timeout=60):
        deadline = time.monotonic() + timeout  # a guard against a hang, not a speed assertion
        while time.monotonic() < deadline:
            if Path(path).exists() and text in Path(path).read_text():
                return
            time.sleep(0.01)
        raise AssertionError(f"never saw {text!r} in {path}")

    a = subprocess.Popen([sys.executable, str(script), "A"], stdout=subprocess.PIPE, text=True)
    wait_for(files["log"], "build A")  # A holds the lock
    b = subprocess.Popen([sys.executable, str(script), "B"], stdout=subprocess.PIPE, text=True)
    wait_for(files["said"], "B: slow: waiting for pid")  # B is blocked on A's lock
    Path(files["go"]).write_text("")
    paths = [p.communicate(timeout=60)[0].strip() for p in (a, b)]
    assert a.returncode == b.returncode == 0 and paths[0] == paths[1]
    assert Path(files["log"]).read_text() == "build A\n"  # built once
    said = Path(files["said"]).read_text()
    assert "B: slow: cache hit" in said and "built by another process" in said
    assert ArtifactStore(tmp_path / "art").verify(Path(paths[0])) is None


def test_load_path_verifies_stage_and_integrity(tmp_path):
    from pipelines.errors import CacheError

    store, calls = ArtifactStore(tmp_path), []
    art = store.publish("demo", {}, {}, build_arrays(calls))
    assert store.load_path(art.path, "demo").key == art.key
    with pytest.raises(CacheError, match="expected 'detector'"):
        store.load_path(art.path, "detector")
    (art.path / "data.npy").write_bytes(b"x")
    with pytest.raises(CacheError, match="not a valid demo artefact"):
        store.load_path(art.path, "demo")


def test_clear_leaves_live_builds_and_refuses_unknown_stage(tmp_path):
    import os
    import subprocess

    from pipelines.errors import CacheError

    store = ArtifactStore(tmp_path)
    store.publish("demo", {}, {}, build_arrays([]))
    live = tmp_path / "demo" / f".tmp-abc-{os.getpid()}-1234"
    live.mkdir()
    proc = subprocess.Popen(["true"])
    proc.wait()
    dead = tmp_path / "demo" / f".tmp-abc-{proc.pid}-5678"
    dead.mkdir()
    (tmp_path / "demo" / ".checkpoints" / "k").mkdir(parents=True)
    assert store.clear("demo") == 1
    assert live.is_dir() and not dead.exists() and not (tmp_path / "demo" / ".checkpoints").exists()
    with pytest.raises(CacheError, match="no stage 'nosuch'"):
        store.clear("nosuch")
