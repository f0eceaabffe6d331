"""Generated from configs/default.yaml by ``python -m pipelines.settings.generate``: do not edit."""

from __future__ import annotations

from dataclasses import dataclass

from ..section import Section


@dataclass(frozen=True)
class AgentDemonstrationsSettings(Section):
    """``agent.demonstrations`` (configs/default.yaml)."""

    expert: str
    episodes: int
    pretrain_updates: int
    batch_fraction: float
    margin: float
    weight: float
    min_gap_m: float | None


@dataclass(frozen=True)
class AgentSettings(Section):
    """``agent`` (configs/default.yaml)."""

    algos: list
    episodes: int
    seeds: list
    algo_seeds: dict
    num_envs: int
    n_jobs: int
    seed_batch: int
    gamma: float
    lr: float
    batch_size: int
    buffer_size: int
    learning_starts: int
    train_every: int
    gradient_steps: int
    target_sync: int
    loss: str
    n_step: int
    advantage_learning: float
    epsilon_start: float
    epsilon_end: float
    epsilon_decay_episodes: int
    guided_episodes: int
    guided_prob: float
    shared_layers: list
    stream_layers: list
    grad_clip: float
    demonstrations: AgentDemonstrationsSettings
    checkpoint_every: int
    select_every: int
    select_after: int
    select_scenarios: int
    select_by: str
    select_final: int
    select_final_scenarios: int
    drowsiness: str
    theta_dropout: float
    theta_false_alarm: float
    training_scenario: dict
    smoothing: int
