"""Stage chaining: ``Resolver`` walks the declared graph (``stages.py``) from the stage a
command asks for, so ``drowsy <stage>`` always works on a fresh artefact root; below it, the
build functions of the ECG and detection stages, each over its resolved upstream."""

from __future__ import annotations

import json
from pathlib import Path

from .cache import Artifact, ArtifactStore
from .errors import ConfigError
from .progress import Progress
from .reads import stage_function
from .settings import Settings


class Resolver:
    """Resolves declared stages for one command: walks ``pipelines/stages.py``'s graph from a
    target; at each stage it runs the declared check (before anything upstream of it runs),
    resolves its upstream in declared order with what it asks of each, then calls its build
    function. A value resolved once is reused for the rest of the command (the same stage,
    config and request); ``force`` rebuilds the target alone, never its upstream."""

    def __init__(self, store: ArtifactStore, data_dir=None, progress: Progress | None = None):
        self.store, self.data_dir, self.progress = store, data_dir, progress
        self._values: dict = {}
        self._held: dict = {}  # objects whose id() is part of a memo key stay alive with it

    def __call__(self, stage: str, cfg: Settings, *, force: bool = False, **request):
        from .stages import STAGES, builder, function

        memo = (stage, self._freeze(cfg), self._freeze(request))
        if not force and memo in self._values:
            return self._values[memo]
        st = STAGES[stage]
        if st.check:  # before anything upstream of it runs
            function(st.check)(cfg, self.data_dir, **request)
        got: dict = {}
        for up in st.upstream_for(cfg, request):
            got[up] = self(up, cfg, **(function(st.asks)(up, cfg, request, got) if st.asks else {}))
        # the build is the stage's body: the settings it reads are checked against its declaration
        value = stage_function(stage)(builder(stage))(
            cfg, self.store, got, data_dir=self.data_dir, force=force, progress=self.progress, **request
        )
        self._values[memo] = value
        return value

    def plan(self, stage: str, cfg: Settings, **request):
        """What resolving ``stage`` would build first: None when everything is cached (their
        values are kept for the real run), else the ``MissingStage`` of the first artefact."""
        _, missing = plan(self.store, lambda: self(stage, cfg, **request))
        return missing

    def _freeze(self, value):
        if isinstance(value, (list, tuple)):
            return tuple(self._freeze(v) for v in value)
        if type(value) is dict:
            return tuple(sorted((k, self._freeze(v)) for k, v in value.items()))
        if isinstance(value, (str, int, float, bool, type(None))):
            return value
        self._held[id(value)] = value
        return ("object", id(value))


def resolve(
    stage: str,
    cfg: Settings,
    store: ArtifactStore,
    data_dir=None,
    *,
    force: bool = False,
    progress: Progress | None = None,
    **request,
):
    """Stage ``stage``'s value for ``cfg`` (and the request): from the cache, or built with
    whatever upstream it needs (``Resolver``, one walk)."""
    return Resolver(store, data_dir, progress)(stage, cfg, force=force, **request)


# -- the build functions the declarations name: (cfg, store, inputs, *, data_dir, force,
# progress, **request), ``inputs`` the resolved upstream by stage name ----------------------


def extract_stage(cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None):
    from .extract import extract

    return extract(cfg, store, data_dir, force=force, progress=progress)


def hrv_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None, configs=None
) -> dict[str, Artifact]:
    """HRV features of ``configs`` (names; every swept configuration by default)."""
    from .cnm import by_name
    from .features import sweep

    chosen = by_name(list(configs), cfg) if configs is not None else None
    return sweep(cfg, store, inputs["extract"], chosen, force=force, progress=progress)


def features_asks(up: str, cfg: Settings, request: dict, got: dict) -> dict:
    return {"configs": (request.get("cnm") or cfg.features.cnm,)}


def features_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None, cnm=None
) -> Artifact:
    from .ranking import rank

    return rank(cfg, store, inputs["hrv"][cnm or cfg.features.cnm], force=force, progress=progress)


def cv_stage(cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None):
    """Phase 1: every configuration x benchmark model x protocol x fold, one artefact per configuration."""
    from .detect.cv import phase1

    return phase1(cfg, store, inputs["hrv"], force=force, progress=progress)


def search_stage(cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None):
    """Phase 2, the hyperparameter search (None when ``detect.search`` asks for none)."""
    from .detect.search import phase2

    if not (cfg.detect.search.top_k > 0 or cfg.detect.search.configs):
        return None
    return phase2(cfg, store, inputs["hrv"], inputs["cv"], force=force, progress=progress)


def benchmark_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None
) -> Artifact:
    """The selection and its tables, from phase 1 and phase 2."""
    from .detect.benchmark import benchmark

    return benchmark(cfg, store, inputs["cv"], inputs["search"], force=force, progress=progress)


def detector_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None
) -> Artifact:
    """The final detector of the selected (model, configuration). Its HRV upstream is every swept
    configuration's, as the benchmark's is (the selection is always one of them), so the
    resolver hands over the HRV it already resolved for the benchmark."""
    from .detect.final import train_detector

    selection = inputs["benchmark"].summary["selection"]
    return train_detector(cfg, store, inputs["hrv"][selection["cnm"]], selection, force=force, progress=progress)


def loso_asks(up: str, cfg: Settings, request: dict, got: dict) -> dict:
    return {"configs": tuple(cfg.detect.loso.configs)}


def loso_stage(
    cfg: Settings, store: ArtifactStore, inputs: dict, *, data_dir=None, force=False, progress=None
) -> Artifact:
    """The nested leave-one-subject-out study over ``detect.loso``'s candidate configurations."""
    from .detect.loso import nested_loso

    return nested_loso(cfg, store, inputs["hrv"], force=force, progress=progress)


def detector_for(cfg: Settings, store: ArtifactStore, path: str | Path | None = None, *, progress=None):
    """The detector artefact at ``path``, else the current config's (never another profile's),
    trained with its upstream stages if missing."""
    from .detect.final import Detector
    from .report import for_config

    if path is not None:
        return Detector(store.load_path(path, "detector"))
    return Detector(for_config(store, "detector", cfg)[0] or resolve("detector", cfg, store, progress=progress))


def check_outer(cfg: Settings, data_dir=None, **request) -> None:
    """The declared check of the stages that may run the nested LOSO study."""
    check_cohort_for_outer(cfg, data_dir)


def check_cohort_for_outer(cfg: Settings, data_dir=None) -> None:
    """``detect.outer: loso`` needs at least 3 subjects: checked from the recordings' names (or,
    for the synthetic cohort not yet generated, ``synth.subjects``) before any work."""
    from .data import list_recordings

    if cfg.detect.outer != "loso":
        return
    explicit = data_dir or cfg.paths.data_dir
    dddb = Path(cfg.paths.dddb_dir)
    if explicit or (dddb.is_dir() and any(dddb.glob("*.edf"))):
        source = Path(explicit) if explicit else dddb
        n = len({p.stem.split("_")[0] for p in list_recordings(source)})
    else:
        source, n = Path(cfg.paths.synth_dir), cfg.synth.subjects
    if n < 3:
        raise ConfigError(
            f"detect.outer loso needs at least 3 subjects; {source} has {n} (set detect.outer: holdout, "
            "or use more subjects)"
        )


def plan(store: ArtifactStore, call):
    """Run ``call()`` with ``store`` resolving cached artefacts only: returns ``(result, None)``
    when everything it needs is cached, else ``(None, MissingStage)`` for the first artefact it
    would build. The cached artefacts it resolved are remembered by the store, so the real run
    after it neither re-hashes nor re-announces them."""
    from .cache import MissingStage

    store.plan_only = True
    try:
        return call(), None
    except MissingStage as missing:
        return None, missing
    finally:
        store.plan_only = False


def build_order(first: str, targets: set[str], cfg: Settings | None = None) -> list[str]:
    """The declared stages from ``first`` down to ``targets``: each is downstream of ``first``
    (or is it) and upstream of a target (or is one) under these settings, in declared order."""
    from .stages import STAGES

    up: dict[str, set[str]] = {}

    def upstream_closure(name: str) -> set[str]:
        if name not in up:
            parents = STAGES[name].upstream_for(cfg) if name in STAGES else ()
            up[name] = {name}.union(*(upstream_closure(u) for u in parents))
        return up[name]

    if first == "synth":
        return ["synth"] + [s for s in STAGES if any(s in upstream_closure(t) for t in targets)]
    needed = set().union(*(upstream_closure(t) for t in targets)) if targets else set()
    return [s for s in STAGES if s in needed and first in upstream_closure(s)]


def estimate_s(store: ArtifactStore, stages: list[str], count: int = 1) -> tuple[float, list[str]]:
    """Seconds the listed stages took when last built in this artefact root (their manifests;
    the first stage ``count`` times), and the stages never built here (no estimate for them)."""
    total, unknown = 0.0, []
    for i, stage in enumerate(stages):
        rows = [r for r in store.list(stage) if r["valid"]]
        if not rows:
            unknown.append(stage)
            continue
        seconds = json.loads((max(rows, key=lambda r: r["created"])["path"] / "manifest.json").read_text())["seconds"]
        total += float(seconds) * (count if i == 0 else 1)
    return total, unknown


def export_results(cfg: Settings, arts: list[Artifact], names: list[str]) -> Path:
    """Copy the human-facing files of stage artefacts into ``paths.results_dir``."""
    import shutil

    out = Path(cfg.paths.results_dir)
    out.mkdir(parents=True, exist_ok=True)
    for art in arts:
        for name in names:
            if name in art.manifest["files"]:
                tmp = out / f".{name}.tmp"
                shutil.copyfile(art.path / name, tmp)
                tmp.replace(out / name)
    return out
