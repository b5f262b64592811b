"""The on-policy trainer: ``python -m trainers.mappo +experiment=cca|nca``.

Runs MAPPO (``algo=mappo``, :mod:`trainers.algorithms.mappo`) in the train loop of
:mod:`trainers.loop`, with the same env groups, evaluation, checkpoints and files as
``trainers.maddpg``.
"""

from trainers.entry import trainer_entry

train, main = trainer_entry("mappo")

if __name__ == "__main__":
    main()
