"""The algorithms the trainers run, one module each, by name (``algo.name``).

Each entry names the algorithm's learner (an :class:`~trainers.algorithms.base.Algorithm`, whose
``CONFIG`` is its config dataclass: the schema of ``conf/algo/<name>.yaml``) and the trainer
that runs it (``python -m trainers.<trainer>``). A new algorithm is a module here, a YAML file in
``conf/algo/`` and a line in :data:`ALGORITHMS`.

Examples:
    >>> sorted(ALGORITHMS)
    ['maddpg', 'mappo', 'masac', 'matd3']
    >>> ALGORITHMS["masac"].trainer
    'maddpg'
"""

from __future__ import annotations

from typing import NamedTuple

from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import ConfigKeyError

from trainers.algorithms.base import AlgoConfig, Algorithm, check_settings
from trainers.algorithms.maddpg import MADDPGLearner
from trainers.algorithms.mappo import MAPPOLearner
from trainers.algorithms.masac import MASACLearner
from trainers.algorithms.matd3 import MATD3Learner


class AlgorithmEntry(NamedTuple):
    """One registered algorithm: its learner and the trainer running it.

    Examples:
        >>> entry = ALGORITHMS["matd3"]
        >>> entry.learner.__name__, entry.trainer, entry.config.__name__
        ('MATD3Learner', 'maddpg', 'MATD3Config')
    """

    learner: type[Algorithm]
    trainer: str

    @property
    def config(self) -> type[AlgoConfig]:
        """The algorithm's config dataclass (:attr:`Algorithm.CONFIG`)."""
        return self.learner.CONFIG


ALGORITHMS: dict[str, AlgorithmEntry] = {
    "maddpg": AlgorithmEntry(MADDPGLearner, "maddpg"),
    "matd3": AlgorithmEntry(MATD3Learner, "maddpg"),
    "masac": AlgorithmEntry(MASACLearner, "maddpg"),
    "mappo": AlgorithmEntry(MAPPOLearner, "mappo"),
}


def algorithm_for(algo: DictConfig, trainer: str) -> AlgorithmEntry:
    """The entry of ``algo.name``, checked to be run by ``trainer``, with ``algo`` checked against
    its schema and its settings' rules; a ValueError names the trainer that runs it, the allowed
    names, or the setting out of range.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algorithm_for(OmegaConf.create({"name": "masac"}), "mappo")
        Traceback (most recent call last):
        ...
        ValueError: algo=masac is trained by python -m trainers.maddpg, not trainers.mappo.
    """
    if OmegaConf.select(algo, "name", default=None, throw_on_missing=False) is None:
        raise ValueError(
            f"the algo config names no algorithm (algo.name): choose algo= one of "
            f"{sorted(ALGORITHMS)} or a preset of them (shared, off_policy and the *_schema "
            "entries of the algo group are their parts)."
        )
    entry = ALGORITHMS.get(algo.name)
    if entry is None:
        raise ValueError(f"algo.name={algo.name!r} is not one of {sorted(ALGORITHMS)}.")
    if entry.trainer != trainer:
        raise ValueError(
            f"algo={algo.name} is trained by python -m trainers.{entry.trainer}, "
            f"not trainers.{trainer}."
        )
    try:  # a wrong type fails here, and a key added with Hydra's + that the schema lacks
        OmegaConf.merge(OmegaConf.structured(entry.config), OmegaConf.to_container(algo))
    except ConfigKeyError as error:  # at any depth (+algo.shaping.foo=1)
        raise ValueError(
            f"algo.{error.full_key} is not a setting of algo={algo.name} (misspelt? --cfg job "
            "lists them)."
        ) from None
    check_settings(algo, entry.config.RULES, entry.config.AT_MOST)  # so does a value out of range
    return entry
