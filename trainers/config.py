"""Typed Hydra schemas of the trainers (registered in Hydra's ConfigStore).

Every YAML under ``conf/`` is merged onto these dataclasses, so a misspelt key or a value of
the wrong type fails when the app starts, with Hydra's message naming the key. The env group
is :class:`effcov.params.TaskParams` itself: ``conf/env/*.yaml`` use the env's own names.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf, open_dict
from omegaconf.errors import ConfigKeyError

from effcov.env import check_device
from effcov.params import INFORMATIONS, TaskParams, is_seed, make_params, param_names
from trainers.algorithms import ALGORITHMS
from trainers.algorithms.base import integer_at_least

CONF_DIR = Path(__file__).resolve().parents[1] / "conf"
"""The project's Hydra config folder (``conf/``)."""


@dataclass
class PretrainConfig:
    """Behaviour-cloning warm start (trainers.pretrain, ``+pretrain=team``); conf/pretrain/team.yaml
    documents it.

    Examples:
        >>> team = OmegaConf.load(CONF_DIR / "pretrain" / "team.yaml")
        >>> _ = team.pop("defaults")  # Hydra's list: this schema first
        >>> cfg = OmegaConf.merge(OmegaConf.structured(PretrainConfig), team)
        >>> cfg.teacher, cfg.epochs
        ('team', 30)
    """

    teacher: str = MISSING
    episodes: int = MISSING
    epochs: int = MISSING
    batch_size: int = MISSING
    lr: float = MISSING
    noise: float = MISSING


@dataclass
class ModelConfig:
    """The networks' architecture (conf/model): one of :data:`trainers.models.ACTOR_NETS`,
    and the critic or value used in training (``flat`` or, with ``set``, ``set``);
    ``correction``, ``mask_covered`` and ``choice_logits`` are set by ``pointer_choice`` alone,
    ``rounds`` by ``gnn`` alone (``None``: the architecture has none).

    Examples:
        >>> mlp = OmegaConf.load(CONF_DIR / "model" / "mlp.yaml")
        >>> cfg = OmegaConf.merge(OmegaConf.structured(ModelConfig), mlp)
        >>> cfg.architecture, cfg.critic, cfg.rounds
        ('mlp', 'flat', None)
    """

    architecture: str = MISSING
    critic: str = MISSING
    correction: bool | None = None
    mask_covered: bool | None = None
    choice_logits: str | None = None
    rounds: int | None = None


@dataclass
class LoggerConfig:
    """Where metrics go: ``backend`` is ``csv``, ``wandb``, ``tensorboard`` or ``none``.

    Examples:
        >>> cfg = OmegaConf.structured(LoggerConfig)  # conf/logger/*.yaml choose the backend
        >>> cfg.backend, cfg.wandb_mode
        ('csv', 'offline')
    """

    backend: str = "csv"
    project: str = "effcov"
    run_name: str = "${experiment_name}"
    wandb_mode: str = "offline"


@dataclass
class EvalConfig:
    """Deterministic evaluation on a fixed set of seeded episodes.

    Examples:
        >>> common = OmegaConf.load(CONF_DIR / "common.yaml")  # its eval node fills it
        >>> OmegaConf.merge(OmegaConf.structured(EvalConfig), common.eval).episodes
        100
    """

    episodes: int = MISSING
    seed: int = MISSING
    every_frames: int = MISSING
    final_episodes: int = MISSING
    gif_episodes: int = MISSING


@dataclass
class CheckpointConfig:
    """Atomic checkpoints of everything a resumed run needs.

    Examples:
        >>> common = OmegaConf.load(CONF_DIR / "common.yaml")  # its checkpoint node fills it
        >>> OmegaConf.merge(OmegaConf.structured(CheckpointConfig), common.checkpoint).keep_last
        2
    """

    every_frames: int = MISSING
    keep_last: int = MISSING


@dataclass
class SafetyConfig:
    """The connectivity layer (``+safety=connectivity``): on every policy ``trainers.evaluate``
    runs; in a trainer, between the policy and the env in training and on the policy in every
    evaluation.

    Examples:
        >>> OmegaConf.structured(SafetyConfig).name  # conf/safety/connectivity.yaml
        'connectivity'
    """

    name: str = "connectivity"


@dataclass
class RunConfig:
    """What every training run has (conf/common.yaml and the env group).

    Examples:
        >>> cfg = OmegaConf.structured(RunConfig)
        >>> cfg.env.n_agents, cfg.logger.backend, OmegaConf.is_missing(cfg, "seed")
        (4, 'csv', True)
    """

    env: TaskParams = field(default_factory=TaskParams)
    logger: LoggerConfig = field(default_factory=LoggerConfig)
    eval: EvalConfig = field(default_factory=EvalConfig)
    checkpoint: CheckpointConfig = field(default_factory=CheckpointConfig)
    experiment_name: str = MISSING
    seed: int = MISSING
    device: str = MISSING
    threads: int = MISSING
    matmul_precision: str = MISSING
    resume: str | None = MISSING
    progress: bool = MISSING
    budget: str = MISSING


@dataclass
class TrainConfig(RunConfig):
    """The whole run of ``python -m trainers.maddpg`` and ``python -m trainers.mappo``; the
    ``algo`` node is typed by its own schema (``conf/algo/<algo>.yaml`` names it, one per
    entry of :data:`trainers.algorithms.ALGORITHMS`).

    Examples:
        >>> cfg = OmegaConf.structured(TrainConfig)  # conf/maddpg.yaml and conf/mappo.yaml fill it
        >>> cfg.safety, cfg.pretrain, OmegaConf.is_missing(cfg, "algo")
        (None, None, True)
    """

    algo: Any = MISSING
    model: ModelConfig = field(default_factory=ModelConfig)
    safety: SafetyConfig | None = None
    pretrain: PretrainConfig | None = None


@dataclass
class RolloutChoiceConfig:
    """Rollout policy iteration of the linear slot scorer (trainers.rollout_choice); see
    conf/rollout_choice.yaml.

    Examples:
        >>> algo = OmegaConf.load(CONF_DIR / "rollout_choice.yaml").algo
        >>> OmegaConf.merge(OmegaConf.structured(RolloutChoiceConfig), algo).states
        64
    """

    SMOKE: ClassVar[dict] = {"iterations": 1, "states": 4, "times": [0, 12]}

    iterations: int = MISSING
    states: int = MISSING
    times: list[int] = MISSING
    charge: float = MISSING


@dataclass
class RolloutTrainConfig(RunConfig):
    """The whole run of ``python -m trainers.rollout_choice`` (always behind the layer).

    Examples:
        >>> cfg = OmegaConf.structured(RolloutTrainConfig)  # conf/rollout_choice.yaml fills it
        >>> OmegaConf.is_missing(cfg.algo, "charge"), cfg.logger.backend
        (True, 'csv')
    """

    algo: RolloutChoiceConfig = field(default_factory=RolloutChoiceConfig)


@dataclass
class EvaluateConfig:
    """``python -m trainers.evaluate``: which policies, on which seeded episodes.

    Examples:
        >>> cfg = OmegaConf.structured(EvaluateConfig)  # conf/evaluate.yaml fills it
        >>> cfg.safety, OmegaConf.is_missing(cfg, "policy")
        (None, True)
    """

    env: TaskParams = field(default_factory=TaskParams)
    policy: str = MISSING
    compare: list[str] = MISSING
    episodes: int = MISSING
    seed: int = MISSING
    device: str = MISSING
    gif_episodes: int = MISSING
    information: str | None = MISSING
    threads: int = MISSING
    safety: SafetyConfig | None = None


MATMUL_PRECISIONS = ("highest", "high", "medium")
"""``matmul_precision``: torch's float32 matrix-product precisions
(``torch.set_float32_matmul_precision``)."""

LOGGER_BACKENDS = ("csv", "wandb", "tensorboard", "none")
"""``logger.backend``: where a run's scalars go (:func:`trainers.run_io.make_logger`)."""

WANDB_MODES = ("online", "offline", "disabled")
"""``logger.wandb_mode``: where a wandb logger's run goes."""

SAFETY_LAYERS = ("connectivity",)
"""``safety.name``: the layers a policy can run behind (``connectivity``:
:func:`effcov.controllers.with_connectivity`)."""

SEED = (is_seed, "an integer in [0, 2^63)")
"""A seed's allowed values: torch's generators take a 64-bit signed seed."""

NAME = (lambda v: isinstance(v, str) and v != "", "a non-empty name (it names a folder)")
"""A run's or logger's name."""

RUN_RULES = {
    "seed": SEED,
    "experiment_name": NAME,
    "logger.run_name": NAME,
    "threads": (integer_at_least(0)[0], "an integer >= 0 (0: torch's default)"),
    "matmul_precision": (lambda v: v in MATMUL_PRECISIONS, f"one of {MATMUL_PRECISIONS}"),
    "eval.episodes": integer_at_least(1),
    "eval.final_episodes": integer_at_least(1),
    "eval.every_frames": integer_at_least(1),
    "eval.gif_episodes": integer_at_least(0),
    "eval.seed": SEED,
    "checkpoint.every_frames": integer_at_least(1),
    "checkpoint.keep_last": integer_at_least(1),
    "logger.backend": (lambda v: v in LOGGER_BACKENDS, f"one of {LOGGER_BACKENDS}"),
    "logger.wandb_mode": (lambda v: v in WANDB_MODES, f"one of {WANDB_MODES}"),
    "safety.name": (lambda v: v in SAFETY_LAYERS, f"one of {SAFETY_LAYERS}"),
}
"""The run settings' allowed values (:func:`check_run`)."""

EVALUATE_RULES = {
    "episodes": RUN_RULES["eval.episodes"],
    "seed": RUN_RULES["seed"],
    "gif_episodes": RUN_RULES["eval.gif_episodes"],
    "information": (lambda v: v is None or v in INFORMATIONS, f"null or one of {INFORMATIONS}"),
    "threads": RUN_RULES["threads"],
    "safety.name": RUN_RULES["safety.name"],
}
"""The allowed values of ``python -m trainers.evaluate``'s settings."""

AT_MOST = {"eval.gif_episodes": "eval.episodes", "gif_episodes": "episodes"}
"""Settings bounded by another (:func:`check_run`): the episodes drawn to GIF, by the test's."""


def check_run(cfg: DictConfig, rules: dict = RUN_RULES) -> None:
    """Raise a ValueError naming the first setting of ``cfg`` that breaks its rule in ``rules``
    (``device`` too: :func:`effcov.env.check_device`).

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.create({"seed": -3, "threads": 0})
        >>> check_run(cfg)
        Traceback (most recent call last):
        ...
        ValueError: seed=-3 is not allowed: it must be an integer in [0, 2^63).
    """
    for key, (allowed, words) in rules.items():
        value = OmegaConf.select(cfg, key)
        if value is not None and not allowed(value):
            raise ValueError(f"{key}={value!r} is not allowed: it must be {words}.")
    for key, bound in AT_MOST.items():
        value, most = OmegaConf.select(cfg, key), OmegaConf.select(cfg, bound)
        if key in rules and value is not None and most is not None and value > most:
            raise ValueError(
                f"{key}={value} is not allowed: it must be at most {bound}={most}, "
                "the episodes it draws from."
            )
    if "device" in cfg:
        check_device(cfg.device)
    if "env" in cfg:
        check_env(cfg.env)


def check_env(env: DictConfig) -> None:
    """Raise the ValueError of :func:`effcov.params.make_params` for a bad ``env`` setting, each
    setting it names spelt as on the command line (``env.n_agents``).

    Examples:
        >>> check_env(OmegaConf.create({"n_agents": 0}))
        Traceback (most recent call last):
        ...
        ValueError: env.n_agents=0 must be an integer >= 1.
    """
    try:
        make_params(**OmegaConf.to_container(env, resolve=True))
    except ValueError as error:
        names = "|".join(sorted(param_names(), key=len, reverse=True))
        said = re.sub(rf"(?<![\w.])({names})=", r"env.\1=", str(error))
        raise ValueError(said) from None


def check_known_keys(cfg: DictConfig, schema: type) -> None:
    """Raise a ValueError naming a key of ``cfg`` that ``schema`` has no place for: a misspelt
    setting added with Hydra's ``+`` (``+algo.gama=0.9``), which composing lets through. The
    ``algo`` node is checked by its own schema (:func:`trainers.algorithms.algorithm_for`).

    Examples:
        >>> check_known_keys(OmegaConf.create({"seed": 0, "sede": 3}), TrainConfig)
        Traceback (most recent call last):
        ...
        ValueError: sede is not a setting (misspelt? --cfg job lists them).
    """
    try:
        OmegaConf.merge(OmegaConf.structured(schema), OmegaConf.to_container(cfg))
    except ConfigKeyError as error:
        raise ValueError(
            f"{error.full_key} is not a setting (misspelt? --cfg job lists them)."
        ) from None


BUDGETS = ("full", "smoke")
"""``budget``: ``full`` runs the settings as they are; ``smoke`` a few batches with a short test
(``conf/budget/smoke.yaml`` and the ``SMOKE`` settings of the algorithm's config class)."""


def with_budget(cfg: DictConfig, algo_config: type) -> DictConfig:
    """``cfg`` itself under ``budget=full``; under ``smoke`` with ``cfg.algo`` shrunk to
    ``algo_config.SMOKE`` (each algorithm says what a few batches of it are). A ValueError names
    an unknown budget.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> cfg = OmegaConf.create({"budget": "smoke", "algo": {"iterations": 4, "states": 64}})
        >>> with_budget(cfg, RolloutChoiceConfig).algo.iterations
        1
    """
    if cfg.budget not in BUDGETS:
        raise ValueError(f"budget={cfg.budget!r} is not one of {BUDGETS}.")
    if cfg.budget == "full":
        return cfg
    cfg = cfg.copy()
    with open_dict(cfg):
        cfg.algo = OmegaConf.merge(cfg.algo, algo_config.SMOKE)
    return cfg


def register_configs() -> None:
    """Register the schemas: the roots of the apps and one per config group (and algorithm).

    Examples:
        >>> register_configs()
        >>> repo = ConfigStore.instance().repo
        >>> "train_schema.yaml" in repo, sorted(repo["algo"])[:2]
        (True, ['maddpg_schema.yaml', 'mappo_schema.yaml'])
    """
    cs = ConfigStore.instance()
    cs.store(name="train_schema", node=TrainConfig)
    cs.store(name="rollout_choice_schema", node=RolloutTrainConfig)
    cs.store(name="evaluate_schema", node=EvaluateConfig)
    cs.store(group="env", name="schema", node=TaskParams)
    for name, entry in ALGORITHMS.items():
        cs.store(group="algo", name=f"{name}_schema", node=entry.config)
    cs.store(group="logger", name="schema", node=LoggerConfig)
    cs.store(group="safety", name="schema", node=SafetyConfig)
    cs.store(group="pretrain", name="schema", node=PretrainConfig)
