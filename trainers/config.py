"""Typed Hydra schemas of the trainers (registered in Hydra's ConfigStore).

Every YAML under ``conf/`` is merged onto these dataclasses, so a misspelt key or a value of
the wrong type fails when the app starts, with Hydra's message naming the key. The env group
is :class:`effcov.params.TaskParams` itself: ``conf/env/*.yaml`` use the env's own names.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from hydra.core.config_store import ConfigStore

from effcov.params import TaskParams
from effcov.shaping import ShapingWeights


@dataclass
class PretrainConfig:
    """Behaviour-cloning warm start (trainers.pretrain): ``teacher`` is a controller spec of
    :func:`effcov.controllers.make_controller` (``team``, ``team:spread=0``) or null, which
    skips it (MADDPG's default; MAPPO's is ``team``, and NCA sets null)."""

    teacher: str | None = None
    episodes: int = 256
    epochs: int = 30
    batch_size: int = 2048
    lr: float = 3e-3
    noise: float = 0.3


@dataclass
class MADDPGConfig:
    """MADDPG (paper Sec. III-B, Algorithm 1) hyper-parameters; see conf/algo/maddpg.yaml."""

    loss: str = "ddpg"
    policy_noise: float = 0.2
    noise_clip: float = 0.5
    policy_delay: int = 1
    n_envs: int = 64
    total_frames: int = 1_536_000
    gamma: float = 0.95
    hidden_units: int = 64
    depth: int = 2
    share_actor: bool = True
    share_critic: bool = False
    critic_input: str = "state"
    offset_scale: float | None = None
    tau: float = 0.01
    lr_actor: float = 1e-3
    lr_critic: float = 1e-3
    batch_size: int = 1024
    updates_per_batch: int = 64
    buffer_size: int = 200_000
    actor_warmup_frames: int = 0
    max_grad_norm: float = 1.0
    preactivation_penalty: float = 1e-3
    noise_sigma_init: float = 0.1
    noise_sigma_end: float = 0.02
    noise_annealing_frames: int = 1_000_000
    random_frames: int = 0
    n_steps: int = 1
    drop_boundary_episodes: bool = False
    boundary_penalty: float = -20.0
    incomplete_penalty: float = 0.0
    reward_scale: float = 1.0
    shaping: ShapingWeights = field(default_factory=ShapingWeights)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)


@dataclass
class MAPPOConfig:
    """MAPPO (clipped PPO, decentralised actors, a centralised team value) hyper-parameters;
    see conf/algo/mappo.yaml."""

    n_envs: int = 512
    total_frames: int = 7_372_800
    gamma: float = 0.99
    gae_lambda: float = 0.95
    hidden_units: int = 128
    depth: int = 2
    critic_hidden_units: int = 128
    critic_input: str = "state"
    share_actor: bool = True
    lr: float = 3e-4
    lr_schedule: str = "constant"
    epochs: int = 4
    minibatch_size: int = 4096
    clip_epsilon: float = 0.2
    entropy_coeff: float = 0.01
    critic_coeff: float = 1.0
    critic_loss: str = "l2"
    reward_scale: float = 0.1
    normalize_advantage: bool = True
    max_grad_norm: float = 1.0
    init_scale: float = 0.15
    min_scale: float = 0.03
    boundary_penalty: float = -100.0
    incomplete_penalty: float = 0.0
    shaping: ShapingWeights = field(default_factory=ShapingWeights)
    pretrain: PretrainConfig = field(default_factory=PretrainConfig)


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

    episodes: int = 100
    seed: int = 12345
    every_frames: int = 384_000
    final_episodes: int = 100
    gif_episodes: int = 1


@dataclass
class CheckpointConfig:
    """Atomic checkpoints of everything a resumed run needs."""

    every_frames: int = 384_000
    keep_last: int = 2


@dataclass
class TrainConfig:
    """The whole run of ``python -m trainers.maddpg``."""

    env: TaskParams = field(default_factory=TaskParams)
    algo: MADDPGConfig = field(default_factory=MADDPGConfig)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    experiment_name: str = "maddpg"
    seed: int = 0
    device: str = "cpu"
    threads: int = 0
    resume: str | None = None
    progress: bool = True


@dataclass
class MAPPOTrainConfig(TrainConfig):
    """The whole run of ``python -m trainers.mappo``."""

    algo: MAPPOConfig = field(default_factory=MAPPOConfig)
    experiment_name: str = "mappo"


@dataclass
class SafetyConfig:
    """The connectivity layer added to every evaluated policy (``+safety=connectivity``)."""

    name: str = "connectivity"


@dataclass
class EvaluateConfig:
    """``python -m trainers.evaluate``: which policies, on which seeded episodes."""

    env: TaskParams = field(default_factory=TaskParams)
    policy: str = "greedy"
    compare: list[str] = field(default_factory=list)
    episodes: int = 100
    seed: int = 12345
    device: str = "cpu"
    gif_episodes: int = 2
    safety: SafetyConfig | None = None


def register_configs() -> None:
    """Register the schemas: the roots of both apps and one per config group."""
    cs = ConfigStore.instance()
    cs.store(name="maddpg_schema", node=TrainConfig)
    cs.store(name="mappo_schema", node=MAPPOTrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(group="env", name="schema", node=TaskParams)
    cs.store(group="algo", name="maddpg_schema", node=MADDPGConfig)
    cs.store(group="algo", name="mappo_schema", node=MAPPOConfig)
    cs.store(group="logger", name="schema", node=LoggerConfig)
    cs.store(group="safety", name="schema", node=SafetyConfig)
