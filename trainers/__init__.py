"""Hydra entry points composing effcov with TorchRL: training, evaluation, reports."""
