"""Shared test settings: deterministic hypothesis runs and a seeded global torch RNG."""

from __future__ import annotations

import pytest
import torch
from hypothesis import HealthCheck, settings

settings.register_profile(
    "effcov",
    derandomize=True,  # the same examples on every run
    deadline=None,
    max_examples=150,
    suppress_health_check=[HealthCheck.too_slow],
    print_blob=True,
)
settings.load_profile("effcov")


@pytest.fixture(autouse=True)
def _seed_global_torch_rng():
    """Specs' ``rand`` and ``check_env_specs`` draw from the global RNG: fix it per test."""
    torch.manual_seed(0)
    yield
