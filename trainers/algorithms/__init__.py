"""The algorithms the trainers run, one module each, by name (``algo.name``).

Each entry names the algorithm's learner (an :class:`~trainers.algorithms.base.Algorithm`),
its config dataclass (the schema of ``conf/algo/<name>.yaml``) and the trainer that runs it
(``python -m trainers.<trainer>``). A new algorithm is a module here, a YAML file in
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

from trainers.algorithms.base import AlgoConfig, Algorithm
from trainers.algorithms.maddpg import MADDPGConfig, MADDPGLearner
from trainers.algorithms.mappo import MAPPOConfig, MAPPOLearner
from trainers.algorithms.masac import MASACConfig, MASACLearner
from trainers.algorithms.matd3 import MATD3Config, MATD3Learner


class AlgorithmEntry(NamedTuple):
    """One registered algorithm: its learner, its config schema and the trainer running it."""

    learner: type[Algorithm]
    config: type[AlgoConfig]
    trainer: str


ALGORITHMS: dict[str, AlgorithmEntry] = {
    "maddpg": AlgorithmEntry(MADDPGLearner, MADDPGConfig, "maddpg"),
    "matd3": AlgorithmEntry(MATD3Learner, MATD3Config, "maddpg"),
    "masac": AlgorithmEntry(MASACLearner, MASACConfig, "maddpg"),
    "mappo": AlgorithmEntry(MAPPOLearner, MAPPOConfig, "mappo"),
}


def algorithm_for(algo: DictConfig, trainer: str) -> AlgorithmEntry:
    """The entry of ``algo.name``, checked to be run by ``trainer`` and ``algo`` checked against
    its schema; a ValueError names the trainer that runs it, or the allowed names.

    Examples:
        >>> from omegaconf import OmegaConf
        >>> algorithm_for(OmegaConf.create({"name": "masac"}), "mappo")
        Traceback (most recent call last):
        ...
        ValueError: algo=masac is trained by python -m trainers.maddpg, not trainers.mappo.
    """
    entry = ALGORITHMS.get(algo.name)
    if entry is None:
        raise ValueError(f"algo.name={algo.name!r} is not one of {sorted(ALGORITHMS)}.")
    if entry.trainer != trainer:
        raise ValueError(
            f"algo={algo.name} is trained by python -m trainers.{entry.trainer}, "
            f"not trainers.{trainer}."
        )
    OmegaConf.merge(OmegaConf.structured(entry.config), algo)  # a wrong key or type fails here
    return entry
