"""``drowsy evaluate``: paired drowsy / alert evaluation of braking policies on fresh scenarios.

Scenarios come from the evaluation stream (``pipelines/seeds.py``), which nothing else
uses. Each runs twice per policy and training seed: drowsy (a DEW segment of the
detector's timeline: the driver is truly drowsy, θ is what the detector said) and alert
(an NSRW segment), so the two conditions are matched pairs. With
``sim.drowsiness.impairment_from: true`` the executed action is delayed whenever the
driver is truly drowsy, whatever θ says; ``--drowsiness scripted`` sets θ to the truth
(no detector errors), the setting of the feasibility check.

The suites are reported (``--suite paper|stress|euroncap|all``), per family; ``euroncap`` is
the Euro NCAP car-to-car rear test matrix in the protocol's measures (``euroncap``). Success has two
definitions: the paper's (no collision within the episode) and ours, which also needs
the ego to keep up (distance travelled at least ``sim.keep_up_fraction`` of the lead's).
Learned agents are reported per training seed and across seeds (mean and 95 % t
interval) and, as Agarwal et al. (2021) ask, by IQM with stratified-bootstrap intervals,
probability of improvement and performance profiles (``aggregates``); the θ ablation
(``dd-dqn-blind``) is compared with DD-DQN and IDM by paired McNemar tests on success and
Wilcoxon tests on time below d_min.

The package: ``settings`` (the section's checks, suites, policies by name), ``runs`` (the one
parallel rollout runner), ``tables`` (the statistics), ``aggregates`` (across seeds, the
modern way), ``markdown``, ``figures``, ``studies`` (robustness and held-out families) and
``stage`` (``drowsy evaluate`` itself).
"""

from importlib import import_module

# where each public name lives: imported on first use (PEP 562), so that a config check, which
# needs only ``settings``, does not load the statistics, pandas and the simulator
_HOME = {
    "rollouts": "runs",
    "STAGE": "settings",
    "SUITES": "settings",
    "check_policies": "settings",
    "known_policies": "settings",
    "suites_for": "settings",
    "validate": "settings",
    "evaluate": "stage",
    "heldout_study": "studies",
    "robustness": "studies",
    "Tables": "tables",
    "ablation": "tables",
    "across_seeds": "tables",
    "per_family": "tables",
    "summarise": "tables",
}


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "STAGE",
    "SUITES",
    "Tables",
    "ablation",
    "across_seeds",
    "check_policies",
    "evaluate",
    "heldout_study",
    "known_policies",
    "per_family",
    "robustness",
    "rollouts",
    "summarise",
    "suites_for",
    "validate",
]


def __dir__() -> list[str]:
    return sorted(__all__)
