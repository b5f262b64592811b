"""The off-policy trainer: ``python -m trainers.maddpg +experiment=cca|nca``.

Runs MADDPG (``algo=maddpg``, the default; the paper's Algorithm 1), MATD3 (``algo=matd3``)
and MASAC (``algo=masac``) of :mod:`trainers.algorithms` in the train loop of
:mod:`trainers.loop`: a TorchRL :class:`~torchrl.collectors.Collector` over the batched env,
replay, evaluation, TorchRL loggers and :class:`~torchrl.checkpoint.RunCheckpointer`
checkpoints.
"""

from trainers.entry import trainer_entry

train, main = trainer_entry("maddpg")

if __name__ == "__main__":
    main()
