import socket
import sys

import numpy as np
import pandas as pd
import pytest

from pipelines.config import merge
from pipelines.cache import ArtifactStore
from pipelines.cnm import by_name
from pipelines.errors import DrowsyError
from pipelines.features import load_features, sweep
from pipelines.progress import SilentProgress
from pipelines.ranking import METHODS, rank

NAMES = ["C6400_N6_M72", "C10240_N2_M50", "C5120_N11_M80"]


@pytest.fixture(scope="module")
def base(tiny_extracted, tmp_path_factory):
    ext, _, cfg, _ = tiny_extracted
    root = tmp_path_factory.mktemp("sweep")
    configs = by_name(NAMES, cfg)
    ref = sweep(with_sweep(cfg, n_jobs=2), ArtifactStore(root / "loky"), ext, configs)  # two loky workers
    return cfg, ext, configs, ref, root


def with_sweep(cfg, **kw):
    return merge(cfg, {"sweep": kw}, "test")


def files_of(arts):
    return {name: {k: v["sha256"] for k, v in a.manifest["files"].items()} for name, a in arts.items()}


def test_output_tensor_and_metadata(base):
    cfg, ext, configs, ref, _ = base
    for c in configs:
        X, names, rows = load_features(ref[c.name])
        assert X.shape == (len(rows), c.N, len(cfg["hrv"]["features"])) and X.dtype == np.float32
        assert names == cfg["hrv"]["features"]
        assert set(rows.columns) >= {"window_id", "subject", "label", "n_nan"}
        s = ref[c.name].summary
        assert set(s["nan_per_feature"]) == set(names)
        assert s["windows_with_nan"] == int((rows.n_nan > 0).sum())


def test_threading_and_worker_count_give_identical_bits(base, tmp_path):
    cfg, ext, configs, ref, _ = base
    other = sweep(with_sweep(cfg, backend="threading", n_jobs=1, window_batch=5), ArtifactStore(tmp_path), ext,
                  configs)
    assert files_of(other) == files_of(ref)


def test_dask_local_cluster_is_bit_identical_to_loky(base, tmp_path):
    from dask.distributed import LocalCluster

    cfg, ext, configs, ref, _ = base
    with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", dashboard_address=None,
                      processes=True) as cluster:
        dask_cfg = with_sweep(cfg, backend="dask", scheduler=cluster.scheduler_address)
        arts = sweep(dask_cfg, ArtifactStore(tmp_path), ext, configs)
    assert files_of(arts) == files_of(ref)


class StopAfter(SilentProgress):
    """Interrupts the sweep (like Ctrl-C) after a number of capsules."""

    def __init__(self, capsules):
        super().__init__()
        self.left = capsules

    def task(self, description, total):
        from contextlib import contextmanager

        @contextmanager
        def ctx():
            def advance(n=1):
                self.left -= n
                if self.left <= 0:
                    raise KeyboardInterrupt

            yield advance

        return ctx()


def test_interrupted_sweep_resumes_with_the_rest(base, tmp_path):
    cfg, ext, configs, ref, _ = base
    store = ArtifactStore(tmp_path)
    small = with_sweep(cfg, n_jobs=1, backend="threading", window_batch=1000)
    from pipelines.extract import load_recording_peaks
    from pipelines.features import reference_grid

    recordings, _ = load_recording_peaks(ext)
    first = configs[0].N * ext.summary["windows"] + len(recordings) * reference_grid(recordings, cfg, configs[0]).size
    with pytest.raises(KeyboardInterrupt):
        sweep(small, store, ext, configs, progress=StopAfter(capsules=first + 1))
    assert len([r for r in store.list("hrv") if r["valid"]]) == 1  # the first finished, the rest did not
    prog = SilentProgress()
    resumed = sweep(small, store, ext, configs, progress=prog)
    assert any("1 configuration(s) cached, 2 to compute" in m for m in prog.messages)
    assert files_of(resumed) == files_of(ref)


def test_unreachable_scheduler_fails_fast(base, tmp_path, monkeypatch):
    cfg, ext, configs, _, _ = base
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    bad = with_sweep(cfg, backend="dask", scheduler=f"tcp://127.0.0.1:{port}", connect_timeout_s=2.0)
    import dask.distributed

    seen = []
    real = dask.distributed.Client
    monkeypatch.setattr(dask.distributed, "Client", lambda *a, **k: seen.append(k.get("timeout")) or real(*a, **k))
    # the configured timeout reaches the client (no stopwatch in a unit test) and is named in the error
    with pytest.raises(DrowsyError, match=f"--scheduler tcp://127.0.0.1:{port}: cannot reach .* within 2 s"):
        sweep(bad, ArtifactStore(tmp_path), ext, configs[:1])
    assert seen == ["2.0s"]


def test_dask_backend_without_the_extra_says_which_to_install(base, tmp_path, monkeypatch):
    cfg, ext, configs, _, _ = base
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(DrowsyError, match=r"pip install -e '\.\[distributed\]'"):
        sweep(with_sweep(cfg, backend="dask"), ArtifactStore(tmp_path), ext, configs[:1])


def test_windows_artifact_without_rpeaks_is_rejected(base, tmp_path):
    cfg, ext, configs, _, _ = base
    store = ArtifactStore(tmp_path)

    def build(tmp):
        (tmp / "windows.csv").write_text((ext.path / "windows.csv").read_text())
        np.save(tmp / "ecg.npy", np.zeros((1, 10), np.float32))
        return {}

    fake = store.publish("extract", {"fake": 1}, {}, build)
    with pytest.raises(DrowsyError, match="no file 'peaks.npy'"):
        sweep(cfg, store, fake, configs[:1])


def test_ranking_table_and_figure(base, tmp_path):
    cfg, ext, configs, ref, _ = base
    cfg_rank = merge(cfg, {"features": {"rf_trees": 30, "permutation_repeats": 2, "top_k": 5}}, "test")
    art = rank(cfg_rank, ArtifactStore(tmp_path), ref["C6400_N6_M72"])
    table = pd.read_csv(art.file("ranking.csv"), index_col=0)
    assert list(table.columns) == METHODS + ["mean"] and len(table) == len(cfg["hrv"]["features"])
    assert np.allclose(table[METHODS].max(), 1.0) and (table.values >= 0).all()
    assert table["mean"].is_monotonic_decreasing
    assert art.summary["selected"] == list(table.index[:5])
    assert art.file("ranking.png").stat().st_size > 10_000
    again = rank(cfg_rank, ArtifactStore(tmp_path / "b"), ref["C6400_N6_M72"])
    assert again.manifest["files"]["ranking.csv"] == art.manifest["files"]["ranking.csv"]
