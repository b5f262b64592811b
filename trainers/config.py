"""Typed Hydra schemas of the trainers (registered in Hydra's ConfigStore).

Every YAML under ``conf/`` is merged onto these dataclasses, so a misspelt key or a value of
the wrong type fails when the app starts, with Hydra's message naming the key. The env group
is :class:`effcov.params.TaskParams` itself: ``conf/env/*.yaml`` use the env's own names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from effcov.params import TaskParams
from effcov.shaping import ShapingWeights


@dataclass
class PretrainConfig:
    """Behaviour-cloning warm start (trainers.pretrain); conf/algo/shared.yaml documents it."""

    teacher: str | None = MISSING
    episodes: int = MISSING
    epochs: int = MISSING
    batch_size: int = MISSING
    lr: float = MISSING
    noise: float = MISSING
    dagger_rounds: int = MISSING


@dataclass
class RangeCurriculumConfig:
    """The training env's R eased early in training (trainers.curriculum); conf/algo/shared.yaml
    documents it."""

    start: float = MISSING
    share: float = MISSING


@dataclass
class SelfImitationConfig:
    """MAPPO's self-imitation of its past transitions whose return beat the value;
    conf/algo/mappo.yaml documents it."""

    weight: float = MISSING
    value_weight: float = MISSING
    buffer_size: int = MISSING
    steps: int = MISSING


@dataclass
class AlgoConfig:
    """What every algorithm has. The values live in YAML, each written once:
    conf/algo/shared.yaml for those all algorithms share, conf/algo/<algo>.yaml for the rest."""

    n_envs: int = MISSING
    total_frames: int = MISSING
    gamma: float = MISSING
    hidden_units: int = MISSING
    depth: int = MISSING
    share_actor: bool = MISSING
    critic_input: str = MISSING
    max_grad_norm: float = MISSING
    reward_scale: float = MISSING
    boundary_penalty: float = MISSING
    incomplete_penalty: float = MISSING
    incomplete_penalty_start: float = MISSING
    overshoot_penalty: float = MISSING
    repair_penalty: float = MISSING
    unreachable_penalty: float = MISSING
    coverage_credit: float = MISSING
    coverage_credit_zero_sum: bool = MISSING
    connectivity_ramp: float = MISSING
    range_curriculum: RangeCurriculumConfig = field(default_factory=RangeCurriculumConfig)
    shaping: ShapingWeights = field(default_factory=ShapingWeights)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)


@dataclass
class MADDPGConfig(AlgoConfig):
    """MADDPG, MATD3 and MASAC (paper Sec. III-B, Algorithm 1); see conf/algo/maddpg.yaml
    (and conf/algo/masac.yaml for the keys only ``loss: sac`` reads)."""

    loss: str = MISSING
    policy_noise: float = MISSING
    noise_clip: float = MISSING
    alpha_init: float = MISSING
    lr_alpha: float = MISSING
    target_entropy: float | int | str = MISSING  # "auto" or a number
    init_scale: float = MISSING
    min_scale: float = MISSING
    policy_delay: int = MISSING
    share_critic: bool = MISSING
    offset_scale: float | None = MISSING
    tau: float = MISSING
    lr_actor: float = MISSING
    lr_critic: float = MISSING
    batch_size: int = MISSING
    updates_per_batch: int = MISSING
    buffer_size: int = MISSING
    actor_warmup_frames: int = MISSING
    preactivation_penalty: float = MISSING
    noise_type: str = MISSING
    noise_theta: float = MISSING
    noise_sigma_init: float = MISSING
    noise_sigma_end: float = MISSING
    noise_annealing_frames: int = MISSING
    random_frames: int = MISSING
    n_steps: int = MISSING
    drop_boundary_episodes: bool = MISSING


@dataclass
class MAPPOConfig(AlgoConfig):
    """MAPPO (clipped PPO, decentralised actors, a centralised team value); see
    conf/algo/mappo.yaml."""

    gae_lambda: float = MISSING
    value: str = MISSING
    critic_hidden_units: int = MISSING
    lr: float = MISSING
    lr_schedule: str = MISSING
    entropy_schedule: str = MISSING
    epochs: int = MISSING
    minibatch_size: int = MISSING
    clip_epsilon: float = MISSING
    entropy_coeff: float = MISSING
    critic_coeff: float = MISSING
    critic_loss: str = MISSING
    normalize_advantage: bool = MISSING
    init_scale: float = MISSING
    min_scale: float = MISSING
    scale_schedule: str = MISSING
    ratio: str = MISSING
    noise_correlation: float = MISSING
    actor_warmup_frames: int = MISSING
    self_imitation: SelfImitationConfig = field(default_factory=SelfImitationConfig)


@dataclass
class ModelConfig:
    """The networks' architecture (conf/model): one of :data:`trainers.models.ARCHITECTURES`,
    and the critic or value used in training (``flat`` or, with ``set``, ``set``);
    ``correction``, ``mask_covered`` and ``choice_logits`` are set by ``pointer_choice`` alone
    (``None``: the architecture has none)."""

    architecture: str = MISSING
    critic: str = MISSING
    correction: bool | None = None
    mask_covered: bool | None = None
    choice_logits: str | None = None


@dataclass
class LoggerConfig:
    """Where metrics go: ``backend`` is ``csv``, ``wandb`` or ``none``."""

    backend: str = "csv"
    project: str = "effcov"
    run_name: str = "${experiment_name}"
    wandb_mode: str = "offline"
    video: bool = True


@dataclass
class EvalConfig:
    """Deterministic evaluation on a fixed set of seeded episodes."""

    episodes: int = MISSING
    seed: int = MISSING
    every_frames: int = MISSING
    final_episodes: int = MISSING
    gif_episodes: int = MISSING


@dataclass
class CheckpointConfig:
    """Atomic checkpoints of everything a resumed run needs."""

    every_frames: int = MISSING
    keep_last: int = MISSING


@dataclass
class SafetyConfig:
    """The connectivity layer (``+safety=connectivity``): on every policy ``trainers.evaluate``
    runs; in a trainer, between the policy and the env in training and on the policy in every
    evaluation."""

    name: str = "connectivity"


@dataclass
class RunConfig:
    """What every training run has (conf/common.yaml and the env group)."""

    env: TaskParams = field(default_factory=TaskParams)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    experiment_name: str = MISSING
    seed: int = MISSING
    device: str = MISSING
    threads: int = MISSING
    resume: str | None = MISSING
    progress: bool = MISSING


@dataclass
class TrainConfig(RunConfig):
    """The whole run of ``python -m trainers.maddpg``."""

    algo: MADDPGConfig = field(default_factory=MADDPGConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    safety: SafetyConfig | None = None


@dataclass
class MAPPOTrainConfig(TrainConfig):
    """The whole run of ``python -m trainers.mappo``."""

    algo: MAPPOConfig = field(default_factory=MAPPOConfig)


@dataclass
class RolloutChoiceConfig:
    """Rollout policy iteration of the linear slot scorer (trainers.rollout_choice); see
    conf/rollout_choice.yaml."""

    iterations: int = MISSING
    states: int = MISSING
    times: list[int] = MISSING
    charge: float = MISSING


@dataclass
class RolloutTrainConfig(RunConfig):
    """The whole run of ``python -m trainers.rollout_choice`` (always behind the layer)."""

    algo: RolloutChoiceConfig = field(default_factory=RolloutChoiceConfig)


@dataclass
class EvaluateConfig:
    """``python -m trainers.evaluate``: which policies, on which seeded episodes."""

    env: TaskParams = field(default_factory=TaskParams)
    policy: str = MISSING
    compare: list[str] = MISSING
    episodes: int = MISSING
    seed: int = MISSING
    device: str = MISSING
    gif_episodes: int = MISSING
    safety: SafetyConfig | None = None


def register_configs() -> None:
    """Register the schemas: the roots of both apps and one per config group."""
    cs = ConfigStore.instance()
    cs.store(name="maddpg_schema", node=TrainConfig)
    cs.store(name="mappo_schema", node=MAPPOTrainConfig)
    cs.store(name="rollout_choice_schema", node=RolloutTrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(group="env", name="schema", node=TaskParams)
    cs.store(group="algo", name="maddpg_schema", node=MADDPGConfig)
    cs.store(group="algo", name="mappo_schema", node=MAPPOConfig)
    cs.store(group="logger", name="schema", node=LoggerConfig)
    cs.store(group="safety", name="schema", node=SafetyConfig)
