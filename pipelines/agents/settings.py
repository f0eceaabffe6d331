"""The agent section's names and checks, importable without torch (so a bad setting or
argument fails in well under a second, before any stage runs)."""

from __future__ import annotations

from ..config import merge, require, validates
from ..errors import ConfigError
from ..settings import Settings

# (double, dueling, blind). dd-dqn-blind is the θ ablation: DD-DQN that always observes θ = 0.
ALGOS = {
    "dqn": (False, False, False),
    "double": (True, False, False),
    "dueling": (False, True, False),
    "dd-dqn": (True, True, False),
    "dd-dqn-blind": (True, True, True),
}


# sim.scenario keys that make the mix, not its ranges: agent.training_scenario may not change them
# (the held-out-family study changes the mix, and says so by name)
MIX_KEYS = ("kinds", "weights", "suites")


def training_config(cfg: Settings) -> Settings:
    """The config an agent trains in: ``sim.scenario`` with ``agent.training_scenario``'s ranges
    merged in (training, demonstrations and policy selection draw from it; the evaluation
    draws from ``sim.scenario`` itself). With no override, ``cfg`` itself."""
    ts = cfg.agent.training_scenario
    if not ts:
        return cfg
    return merge(cfg, {"sim": {"scenario": ts}}, "agent.training_scenario")


def _check_training_scenario(cfg: Settings) -> None:
    """``agent.training_scenario``: known range keys of ``sim.scenario`` with values its own checks
    accept; an error names the key under ``agent.training_scenario``."""
    from ..checks import _defaults, _within_domains
    from ..config import DEFAULT_CONFIG
    from ..settings import plain
    from ..sim.scenarios import validate as scenarios

    ts = cfg.agent.training_scenario
    require(isinstance(ts, dict), "agent.training_scenario", "a mapping of sim.scenario keys ({}: off)", ts)
    for k in ts:
        require(
            k not in MIX_KEYS,
            "agent.training_scenario",
            f"ranges of sim.scenario, not the mix ({', '.join(MIX_KEYS)})",
            k,
        )
    if not ts:
        return
    # sim.scenario itself first: a value the user wrote there is named there, not under the
    # override that merely inherits it (the evaluation draws from sim.scenario as it is)
    scenarios.__wrapped__(cfg)
    try:
        trained = training_config(cfg)
        _within_domains(plain(trained), _defaults(str(DEFAULT_CONFIG)))
        # the ranges' own checks, run on the training config: a check of this key, not another
        # validation of the sim section (which the load validates once)
        scenarios.__wrapped__(trained)
    except ConfigError as e:  # the same check, named where the user wrote the value
        raise ConfigError(str(e).replace("'sim.scenario.", "'agent.training_scenario.")) from None


@validates
def validate(cfg: Settings, algos: list[str]) -> None:
    for a in algos:
        require(a in ALGOS, "--algo", f"one of {', '.join(ALGOS)} or all", a)
    ag = cfg.agent
    for name, seeds in [("agent.seeds", ag.seeds)] + [(f"agent.algo_seeds.{k}", v) for k, v in ag.algo_seeds.items()]:
        require(
            isinstance(seeds, list)
            and len(seeds) > 0
            and all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in seeds)
            and len(set(seeds)) == len(seeds),
            name,
            "a non-empty list of distinct non-negative integers",
            seeds,
        )
    for k in ag.algo_seeds:
        require(k in ALGOS, "agent.algo_seeds", f"keys among {', '.join(ALGOS)}", k)
    require(ag.episodes >= 1, "agent.episodes", "at least 1", ag.episodes)
    require(ag.n_jobs >= 0, "agent.n_jobs", "0 (all cores) or a positive count", ag.n_jobs)
    require(
        isinstance(ag.seed_batch, int) and ag.seed_batch >= 0,
        "agent.seed_batch",
        "0 (balance the cores) or a positive count of runs per batch",
        ag.seed_batch,
    )
    require(ag.num_envs >= 1, "agent.num_envs", "at least 1", ag.num_envs)
    require(0 <= ag.gamma <= 1, "agent.gamma", "in [0, 1]", ag.gamma)
    require(ag.loss in ("mse", "huber"), "agent.loss", "mse or huber", ag.loss)
    require(
        isinstance(ag.n_step, int) and not isinstance(ag.n_step, bool) and 1 <= ag.n_step <= 200,
        "agent.n_step",
        "an integer in [1, 200] (1: the one-step target)",
        ag.n_step,
    )
    al = ag.advantage_learning
    require(
        isinstance(al, (int, float)) and not isinstance(al, bool) and 0 <= al < 1,
        "agent.advantage_learning",
        "a number in [0, 1) (0: off)",
        al,
    )
    require(ag.buffer_size >= ag.batch_size, "agent.buffer_size", "at least the batch size", ag.buffer_size)
    require(ag.drowsiness in ("scripted", "detector"), "agent.drowsiness", "scripted or detector", ag.drowsiness)
    require(
        isinstance(ag.select_final, int) and not isinstance(ag.select_final, bool) and 0 <= ag.select_final <= 100,
        "agent.select_final",
        "an integer in [0, 100] (snapshots kept for the final round; 0: off)",
        ag.select_final,
    )
    require(
        ag.select_final_scenarios >= 1 or not ag.select_final,
        "agent.select_final_scenarios",
        "at least 1 when agent.select_final is set",
        ag.select_final_scenarios,
    )
    td, fa = ag.theta_dropout, ag.theta_false_alarm
    for key, share in (("theta_dropout", td), ("theta_false_alarm", fa)):
        ok = isinstance(share, (int, float)) and not isinstance(share, bool) and 0 <= share <= 1
        require(ok, f"agent.{key}", "a probability in [0, 1]", share)
    require(
        td + fa <= 1,
        "agent.theta_false_alarm",
        f"at most 1 - agent.theta_dropout ({1 - td:g}): the two shares of episodes do not overlap",
        fa,
    )
    _check_training_scenario(cfg)
    require(ag.select_by in ("success", "worst_family"), "agent.select_by", "success or worst_family", ag.select_by)
    demo = ag.demonstrations
    from ..sim.controllers import BASELINES

    require(demo.expert in BASELINES, "agent.demonstrations.expert", " or ".join(BASELINES), demo.expert)
    if demo.expert == "idm-reactive":
        cue = cfg.sim.observation.reaction_cue_s
        require(
            isinstance(cue, (int, float)) and cue > 0,
            "agent.demonstrations.expert",
            "an expert the observation can feed (idm-reactive needs sim.observation.reaction_cue_s > 0)",
            demo.expert,
        )
    for key in ("episodes", "pretrain_updates"):
        v = demo[key]
        require(
            isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 10**6,
            f"agent.demonstrations.{key}",
            "an integer in [0, 1000000]",
            v,
        )
    bf = demo.batch_fraction
    require(
        isinstance(bf, (int, float)) and 0 <= bf < 1 and round(bf * ag.batch_size) >= (1 if demo.episodes else 0),
        "agent.demonstrations.batch_fraction",
        "in [0, 1), at least one transition of agent.batch_size when demonstrations are on",
        bf,
    )
    mg = demo.min_gap_m
    require(
        mg is None or (isinstance(mg, (int, float)) and not isinstance(mg, bool) and 0 < mg < 100),
        "agent.demonstrations.min_gap_m",
        "null (the baselines' min_gap_m) or metres in (0, 100)",
        mg,
    )
    for key in ("margin", "weight"):
        v = demo[key]
        require(isinstance(v, (int, float)) and 0 <= v < 1e6, f"agent.demonstrations.{key}", "a finite value >= 0", v)
    for key in ("select_every", "select_after"):
        require(ag[key] >= 0, f"agent.{key}", "non-negative (episodes)", ag[key])
    require(
        ag.select_scenarios >= 1 or not ag.select_every,
        "agent.select_scenarios",
        "at least 1 when agent.select_every is set",
        ag.select_scenarios,
    )
