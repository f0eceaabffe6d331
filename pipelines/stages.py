"""The declared stages: what each reads, what it is made of, what it writes.

Every stage names the config paths it reads (``reads``: they enter its cache key with
their resolved values), the paths it reads that cannot change its artefact (``ignores``:
parallelism, which artefacts to build), its upstream stages, the modules whose source
is its code (their fingerprint enters the key, so an upgrade that changes them
rebuilds), its output files and its report section. ``cache_params`` is the one place a
key's config part is computed; ``tests/test_stages.py`` runs every stage on a config that
records each key read and fails if a stage read a path its declaration does not cover.
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .settings import Settings

PACKAGE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Stage:
    """One declared stage. ``upstream``: every stage it may need, in resolution order;
    ``needs(cfg, request)`` narrows it to what these settings and request need (the timelines read
    the LOSO study's detectors or the final detector, by ``detect.outer``); ``asks(upstream, cfg,
    request, got)``: the request it makes of one upstream stage, given those resolved so far (the
    features stage asks the HRV stage for its one configuration); ``check(cfg,
    data_dir, **request)`` refuses a bad request before anything upstream runs. ``owners``: the
    commands that build it as their own work (others announce it as upstream); ``command``: the
    one to name when it is missing. ``tables`` and ``figures`` make its report section (under
    ``title``); with ``exports``, the files commands copy to the results directory. ``build``
    (``"module:function"`` under ``pipelines``, or the function) makes its value,
    ``(cfg, store, inputs, *, data_dir, force, progress, **request)``, ``inputs`` its resolved
    upstream by name; ``pipeline.Resolver`` walks the graph and calls it."""

    name: str
    title: str
    command: str
    reads: tuple[str, ...]
    modules: tuple[str, ...]
    upstream: tuple[str, ...] = ()
    ignores: tuple[str, ...] = ()
    tables: tuple[str, ...] = ()
    figures: tuple[str, ...] = ()
    exports: tuple[str, ...] = ()
    in_report: bool = True
    libraries: tuple[str, ...] = field(default=("numpy", "scipy", "pandas"))
    owners: tuple[str, ...] = ()
    build: str | Callable = ""
    needs: str | Callable | None = None
    asks: str | Callable | None = None
    check: str | Callable | None = None

    def upstream_for(self, cfg: Settings | None, request: dict | None = None) -> tuple[str, ...]:
        """The stages these settings (and this request) make it read (all of ``upstream``
        without settings)."""
        if cfg is None or self.needs is None:
            return self.upstream
        return function(self.needs)(cfg, request or {})

    @property
    def results(self) -> tuple[str, ...]:
        """The files a command copies to the results directory."""
        return self.tables + self.figures + self.exports


def _timelines_needs(cfg: Settings, request: dict) -> tuple[str, ...]:
    return ("loso",) if cfg.detect.outer == "loso" else ("detector",)


SIM = (
    "sim/core.py",
    "sim/kernel.py",
    "sim/scenarios.py",
    "sim/radar.py",
    "sim/dbscan.py",
    "sim/drowsiness.py",
    "sim/env.py",
    "sim/controllers.py",
)
ECG = ("data.py", "synth.py", "windows.py")
DETECT = (
    "detect/benchmark.py",
    "detect/cv.py",
    "detect/search.py",
    "detect/models.py",
    "detect/training.py",
    "detect/protocol.py",
    "detect/settings.py",
    "threads.py",
    "baseline.py",
)
# what no detection artefact depends on: how many processes, which device, and the settings that
# belong to another detection stage (the final detector's calibration, the LOSO study's outer loop)
DETECT_RUN = (
    "detect.n_jobs",
    "detect.device",
    "detect.backend",
    "detect.scheduler",
    "detect.connect_timeout_s",
)
DETECT_OTHER = ("detect.calibration", "detect.loso", "detect.outer", "detect.personal")
LEARN = ("numpy", "scikit-learn", "torch")
# the learner and the policies it exports (what the agents train with and the evaluation loads)
AGENTS = tuple(f"agents/{m}.py" for m in ("dqn", "networks", "replay", "policy", "settings"))
EVALUATE = tuple(
    f"evaluate/{m}.py"
    for m in (
        "__init__",
        "settings",
        "runs",
        "tables",
        "aggregates",
        "euroncap",
        "markdown",
        "figures",
        "studies",
        "stage",
    )
)
BASELINE = ("data.sampling_rate", "extract.baseline_s", "hrv.baseline_step_s")  # detect.baseline's reference
STAGES: dict[str, Stage] = {
    s.name: s
    for s in [
        Stage(
            "extract",
            "Data and windows",
            "drowsy extract",
            reads=("seed", "data", "extract", "synth"),
            ignores=("extract.n_jobs", "synth.n_jobs", "paths"),
            modules=ECG + ("extract.py",),
            owners=("extract",),
            build="pipeline:extract_stage",
            libraries=("numpy", "scipy", "pandas", "neurokit2", "pyedflib", "wfdb"),
        ),
        Stage(
            "hrv",
            "HRV per capsule",
            "drowsy sweep-configs",
            reads=("data.sampling_rate", "extract.window_s", "hrv"),
            upstream=("extract",),
            ignores=("sweep", "cnm"),
            modules=("cnm.py", "hrv.py", "spectra.py", "features.py", "baseline.py"),
            in_report=False,
            owners=("sweep-configs",),
            build="pipeline:hrv_stage",
            libraries=("numpy", "scipy", "neurokit2", "numba"),
        ),
        Stage(
            "features",
            "HRV feature ranking",
            "drowsy features",
            reads=("seed", "features"),
            upstream=("hrv",),
            asks="pipeline:features_asks",
            ignores=("features.cnm",),
            modules=("ranking.py",),
            tables=("ranking.md",),
            figures=("ranking.png",),
            exports=("ranking.csv",),
            owners=("features",),
            build="pipeline:features_stage",
            libraries=("numpy", "pandas", "scikit-learn"),
        ),
        Stage(
            "cv",
            "Cross-validation per configuration",
            "drowsy sweep-configs",
            # data.sampling_rate, extract.baseline_s, hrv.baseline_step_s: the personal baseline
            reads=BASELINE + ("seed", "detect", "features"),
            upstream=("hrv",),
            ignores=(
                ("features.cnm", "detect.search", "detect.protocol", "detect.tie_break", "detect.tune_threshold")
                + DETECT_RUN
                + ("detect.calibration", "detect.loso", "detect.outer")  # detect.personal: its CV rows
            ),
            modules=DETECT + ("detect/personal.py",),
            in_report=False,
            libraries=LEARN,
            owners=("sweep-configs",),
            build="pipeline:cv_stage",
        ),
        Stage(
            "search",
            "Hyperparameter search",
            "drowsy sweep-configs",
            reads=BASELINE + ("seed", "detect", "features"),
            upstream=("hrv", "cv"),
            ignores=("features.cnm", "detect.tie_break", "detect.tune_threshold") + DETECT_RUN + DETECT_OTHER,
            modules=DETECT,
            in_report=False,
            libraries=LEARN,
            owners=("sweep-configs",),
            build="pipeline:search_stage",
        ),
        Stage(
            "benchmark",
            "Detector benchmark (CNM configurations x models, both protocols)",
            "drowsy sweep-configs",
            reads=("seed", "detect"),
            upstream=("cv", "search"),
            ignores=DETECT_RUN + DETECT_OTHER,
            modules=("detect/benchmark.py",),
            tables=("cv_table.md", "best_configurations.md"),
            exports=("cv_table.csv", "selection.json"),
            owners=("sweep-configs",),
            build="pipeline:benchmark_stage",
            check="pipeline:check_outer",
        ),
        Stage(
            "loso",
            "Detection across drivers: nested leave-one-subject-out (the headline)",
            "drowsy sweep-configs",
            reads=("seed", "detect", "data", "extract.window_s", "extract.baseline_s", "hrv", "features"),
            upstream=("hrv",),
            ignores=(
                "features.cnm",
                "detect.search",
                "detect.protocol",
                "detect.benchmark_models",
                "detect.tie_break",
                "detect.folds",
                "detect.test_size",
            )
            + DETECT_RUN,
            modules=DETECT + ("detect/loso.py", "detect/final.py", "detect/calibration.py", "detect/personal.py"),
            tables=("loso.md",),
            figures=("loso_subjects.png",),
            exports=("loso_subjects.csv", "loso_selection.csv"),
            libraries=LEARN,
            owners=("sweep-configs", "train-detector"),
            build="pipeline:loso_stage",
            asks="pipeline:loso_asks",
            check="pipeline:check_outer",
        ),
        Stage(
            "detector",
            "Selected detector (hold-out set, calibrated)",
            "drowsy train-detector",
            reads=("seed", "detect", "data", "extract.window_s", "extract.baseline_s", "hrv", "features"),
            upstream=("benchmark", "hrv"),  # every swept configuration's HRV: the benchmark's, reused
            ignores=("features.cnm", "detect.search", "detect.loso", "detect.outer", "detect.personal") + DETECT_RUN,
            modules=(
                "detect/final.py",
                "detect/models.py",
                "detect/training.py",
                "detect/protocol.py",
                "detect/calibration.py",
                "detect/settings.py",
                "threads.py",
                "baseline.py",
            ),
            figures=("confusion_matrix.png", "roc_pr.png", "reliability.png"),
            libraries=LEARN,
            owners=("sweep-configs", "train-detector"),
            build="pipeline:detector_stage",
        ),
        Stage(
            "timelines",
            "Detection as an alarm on drivers it never saw (the agents' drowsiness timelines)",
            "drowsy train-agent",
            reads=("seed", "evaluate.detector_overlap", "data", "extract", "hrv", "detect.outer", "monitor", "alarm"),
            upstream=("detector", "loso"),
            # the loso artefact's key covers which configurations it ran (detect.loso, cnm); the
            # live stream's rate, stall and LSL settings do not touch a recording read from disk
            ignores=(
                "paths",
                "extract.n_jobs",
                "synth.subjects",
                "detect.loso",
                "cnm",
                "monitor.rate_tolerance",
                "monitor.stall_s",
                "monitor.publish",  # Lab Streaming Layer in and out: live sessions only
                "monitor.lsl_timeout_s",
                "monitor.lsl_buffer_s",
                "monitor.lsl_gap_s",
                "monitor.lsl_linger_s",
            ),
            modules=(
                "timelines.py",
                "detect/final.py",
                "detect/calibration.py",
                "monitor.py",
                "baseline.py",
                "alarm.py",
            ),
            tables=("alarm.md",),
            owners=("train-agent",),
            build="timelines:timelines_stage",
            needs=_timelines_needs,
            check="pipeline:check_outer",
        ),
        # seed: the validation scenarios of policy selection; the phase tolerance: selection's rollouts
        Stage(
            "agent",
            "Agent training run",
            "drowsy train-agent",
            # baselines: the demonstrations' expert (agent.demonstrations)
            reads=("seed", "agent", "sim", "baselines", "evaluate.phase_speed_tolerance_mps"),
            upstream=("timelines",),
            ignores=(
                "agent.n_jobs",
                "agent.seed_batch",
                "agent.algos",
                "agent.seeds",
                "agent.algo_seeds",
                "agent.smoothing",
                "agent.drowsiness",
            ),
            modules=AGENTS + ("agents/selection.py", "agents/stage.py", "rollout.py", "seeds.py", "threads.py") + SIM,
            in_report=False,
            libraries=("numpy", "torch", "numba"),
            owners=("train-agent",),
            build="agent_runs:agents_stage",
            needs="agent_runs:agents_needs",
            check="agent_runs:agents_check",
        ),
        Stage(
            "agent-comparison",
            "Agent training comparison",
            "drowsy train-agent --algo all",
            reads=("agent.smoothing",),
            upstream=("agent",),
            modules=("agents/comparison.py", "stats.py"),
            figures=("training_comparison.png",),
            exports=("training_curves.csv",),
            owners=("train-agent",),
            build="agent_runs:comparison_stage",
            asks="agent_runs:comparison_asks",
        ),
        Stage(
            "evaluate",
            "Evaluation (paired drowsy / alert scenarios, paper and stress suites)",
            "drowsy evaluate",
            reads=("seed", "sim", "baselines", "evaluate"),
            upstream=("agent", "timelines"),
            ignores=(
                "evaluate.policies",
                "evaluate.suite",
                "evaluate.scenarios",
                "evaluate.drowsiness",
                "evaluate.n_jobs",
                "evaluate.rollout_slots",
            ),
            modules=EVALUATE + AGENTS + ("rlstats.py", "rollout.py", "seeds.py", "stats.py", "threads.py") + SIM,
            tables=("evaluation.md",),
            figures=(
                "vehicle_dynamics.png",
                "drowsiness_impact.png",
                "robustness_delay_s.png",
                "robustness_impairment_from.png",
                "robustness_road_mu.png",
                "performance_profile.png",
            ),
            exports=(
                "evaluation.csv",
                "evaluation_summary.csv",
                "evaluation_paired.csv",
                "evaluation_families.csv",
                "evaluation_seeds.csv",
                "evaluation_ablation.csv",
                "euroncap.csv",
                "evaluation_aggregates.csv",
                "evaluation_improvement.csv",
                "performance_profiles.csv",
                "robustness.csv",
                "heldout_families.csv",
            ),
            libraries=("numpy", "scipy", "pandas", "torch", "numba"),
            owners=("evaluate",),
            build="agent_runs:evaluate_stage",
            needs="agent_runs:evaluate_needs",
            asks="agent_runs:evaluate_asks",
            check="agent_runs:evaluate_check",
        ),
    ]
}


def owned_by(command: str) -> set[str]:
    """The stages whose building is the work ``drowsy COMMAND`` was asked for."""
    return {name for name, st in STAGES.items() if command in st.owners}


def results_of(*stages: str) -> list[str]:
    """The files the named stages copy to the results directory, in declared order."""
    return [f for name in stages for f in STAGES[name].results]


def function(spec: str | Callable) -> Callable:
    """A declared function: ``"module:function"`` under ``pipelines``, imported on first use."""
    import importlib

    if callable(spec):
        return spec
    module, _, name = spec.partition(":")
    return getattr(importlib.import_module(f"pipelines.{module}"), name)


def builder(stage: str) -> Callable:
    """The function that builds ``stage``'s value from its resolved upstream (its ``build``)."""
    build = STAGES[stage].build
    if not build:
        raise ValueError(f"stage {stage!r} declares no build function")
    return function(build)


def mermaid(cfg: Settings | None = None) -> str:
    """The stage graph as a Mermaid flowchart, from the declarations (README's picture)."""
    lines = ["flowchart LR"]
    for name, st in STAGES.items():
        lines.append(
            f'    {name.replace("-", "_")}["{name}<br/><small>drowsy {st.owners[0] if st.owners else "-"}</small>"]'
        )
    for name, st in STAGES.items():
        for up in st.upstream_for(cfg):
            lines.append(f"    {up.replace('-', '_')} --> {name.replace('-', '_')}")
    return "\n".join(lines) + "\n"


def _get(cfg: Settings, path: str) -> Any:
    node: Any = cfg
    for part in path.split("."):
        node = dict.__getitem__(node, part) if isinstance(node, dict) else getattr(node, part)
    return node


def cache_params(cfg: Settings, stage: str, **args) -> dict:
    """A stage's key parameters: the resolved values of every declared config path (minus the
    ignored ones) and the call's own arguments."""
    st = STAGES[stage]
    return {"config": {path: _strip(_get(cfg, path), path, st.ignores) for path in st.reads}, "args": args}


def _strip(value: Any, path: str, ignores: tuple[str, ...]) -> Any:
    from .settings import Section

    if isinstance(value, Section):
        value = value.to_dict()
    if not isinstance(value, dict):
        return value
    return {k: _strip(v, f"{path}.{k}", ignores) for k, v in dict.items(value) if f"{path}.{k}" not in ignores}


@functools.cache
def fingerprint(stage: str) -> str:
    """The stage's code: a hash of its modules' source (and of the registry itself)."""
    h = hashlib.sha256()
    for rel in sorted(STAGES[stage].modules + ("stages.py", "cache.py", "config.py")):
        h.update(rel.encode())
        h.update((PACKAGE / rel).read_bytes())
    return h.hexdigest()[:16]


def _versions(names, absent: str) -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in names:
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = absent
    return out


def library_versions() -> dict[str, str]:
    """The interpreter's, the package's and the main libraries' versions (every manifest's)."""
    import platform

    from . import __version__

    main = _versions(("numpy", "torch", "neurokit2", "scikit-learn"), "not installed")
    return {"python": platform.python_version(), "drowsy": __version__, **main}


@functools.cache
def libraries(stage: str) -> dict[str, str]:
    return _versions(STAGES[stage].libraries, "absent")


def covered(stage: str, path: str) -> bool:
    st = STAGES[stage]
    for prefix in st.reads + st.ignores:
        if path == prefix or path.startswith(prefix + "."):
            return True
    # reading a section object counts as covered when everything under it is declared
    return any(p.startswith(path + ".") for p in st.reads + st.ignores)


if __name__ == "__main__":  # `python -m pipelines.stages`: the stage graph for the README
    print(mermaid(), end="")
