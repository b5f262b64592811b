"""The same seed gives the same numbers: fingerprints of tiny runs held to float32 rounding.

``tests/data/fingerprints.json`` holds, for fixed seeds, every metric of a tiny training run of
each algorithm (``summary.json`` less its timings, and every per-batch scalar of its CSV log),
the trained actor's actions on a fixed state, and controller rollouts on each observation
preset. A refactor that changes any number
by more than float32 rounding (relative 1e-5: CPU models differ in the last bits of their vector
arithmetic, so bit-for-bit equality holds on one machine only) fails here. After a change
that is meant to change numbers, record again with ``python -m tests.test_same_numbers`` and
say why in the commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch
from omegaconf import OmegaConf

from effcov import EffectiveCoverageEnv
from effcov.controllers import make_controller, with_connectivity
from effcov.evaluation import evaluate_policy, summarize
from tests.tiny_runs import CSV_LOGGER, QUIET_RUN, compose_cfg

RECORD = Path(__file__).with_name("data") / "fingerprints.json"
TIMINGS = ("_s", "_per_s")  # seconds, rates, the time split
"""Summary keys of timings, which no fingerprint holds."""
ROLLOUT_RUN = ["env.max_steps=30", "eval.episodes=4", "eval.final_episodes=4", "progress=false"]
OFF_POLICY_TINY = ["algo.updates_per_batch=2", "algo.batch_size=16", "algo.random_frames=40"]
TRAINERS = {
    "maddpg_cca": (
        "maddpg",
        [
            "+experiment=cca",
            "algo.updates_per_batch=2",
            "algo.batch_size=16",
            "algo.random_frames=40",
            "algo.actor_warmup_frames=40",
        ],
    ),
    "maddpg_nca": (
        "maddpg",
        ["+experiment=nca", "algo.updates_per_batch=2", "algo.batch_size=16", "algo.n_steps=3"],
    ),
    "matd3_cca": ("maddpg", ["+experiment=cca", "algo=matd3", *OFF_POLICY_TINY]),
    "masac_nca": ("maddpg", ["+experiment=nca", "algo=masac", *OFF_POLICY_TINY]),
    "mappo_cca": (
        "mappo",
        [
            "+experiment=cca",
            "algo.epochs=2",
            "algo.minibatch_size=20",
            "algo.critic_hidden_units=16",
        ],
    ),
    "rollout_choice": (
        "rollout_choice",
        ["env.n_pois=6", "algo.iterations=2", "algo.states=4", "algo.times=[0,4]"],
    ),
}
CONTROLLERS = {
    "team_on_team_plan": ("team", {"observation": "team_plan", "information": "global"}),
    "greedy_on_local": ("greedy", {"observation": "local"}),
    "effective_coverage_on_paper": ("effective_coverage", {}),
    "greedy+connectivity_on_team": ("greedy+connectivity", {"observation": "team"}),
}


REL, ABS = 1e-5, 1e-6
"""Tolerances of the comparison: float32 rounding, far below any change a refactor makes."""


def _leaves(x, path: str = "") -> dict:
    """The numbers of a nested fingerprint by path: ``{".summary.seed": 0, ...}``."""
    if isinstance(x, dict):
        return {k: v for key, item in x.items() for k, v in _leaves(item, f"{path}.{key}").items()}
    if isinstance(x, list):
        return {k: v for i, item in enumerate(x) for k, v in _leaves(item, f"{path}[{i}]").items()}
    return {path: x}


def _floats(x: torch.Tensor) -> list[float]:
    return [float(v) for v in x.detach().double().flatten()]


def _training_fingerprint(trainer: str, overrides: list[str], run_dir: Path) -> dict:
    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    from effcov.keys import ACTION_KEY
    from trainers.models import load_policy

    base = ROLLOUT_RUN if trainer == "rollout_choice" else QUIET_RUN
    cfg = compose_cfg(trainer, *base, *CSV_LOGGER, *overrides)
    summary = module.train(cfg, run_dir)
    env = EffectiveCoverageEnv(n_envs=3, seed=7, **OmegaConf.to_container(cfg.env))
    policy = load_policy(run_dir / "policy.pt", env)
    action = policy(env.reset())[ACTION_KEY]
    kept = {k: v for k, v in summary.items() if not k.endswith(TIMINGS)}
    kept.pop("time_to_quality")  # frames from the eval scalars below, and seconds
    return {"summary": kept, "actions": _floats(action), "scalars": _scalars(run_dir)}


def _scalars(run_dir: Path) -> dict:
    """Every per-batch scalar the CSV logger wrote, but timings: ``{"train/return": [...]}``."""
    out = {}
    for path in sorted(run_dir.glob("*/scalars/**/*.csv")):
        name = path.relative_to(path.parents[1]).with_suffix("").as_posix()
        if "time" in name:
            continue
        rows = [line.split(",") for line in path.read_text().splitlines() if line]
        out[name] = [[float(v) for v in row] for row in rows]
    return out


def _controller_fingerprint(spec: str, env_params: dict) -> dict:
    name, _, suffix = spec.partition("+")
    env_params = {"max_steps": 30, **env_params}
    env = EffectiveCoverageEnv(n_envs=1, seed=0, **env_params)
    policy = make_controller(name, env.params)
    if suffix:
        policy = with_connectivity(policy, env.params)
    metrics, rollout = evaluate_policy(policy, env_params, episodes=6, seed=3)
    return {
        "summary": summarize(metrics, seed=0),
        "observation_sum": float(rollout["agents", "observation"].double().sum()),
        "positions": _floats(rollout["next", "agents", "position"][:, -1]),
        "reward_sum": float(rollout["next", "agents", "reward"].double().sum()),
    }


def fingerprints(tmp: Path) -> dict:
    torch.manual_seed(0)
    out = {}
    for label, (trainer, overrides) in TRAINERS.items():
        out[label] = _training_fingerprint(trainer, overrides, tmp / label)
    for label, (spec, env_params) in CONTROLLERS.items():
        out[label] = _controller_fingerprint(spec, env_params)
    return json.loads(json.dumps(out))


@pytest.mark.parametrize("label", [*TRAINERS, *CONTROLLERS])
def test_fingerprint_is_unchanged(label, tmp_path):
    recorded = json.loads(RECORD.read_text())[label]
    torch.manual_seed(0)
    if label in TRAINERS:
        trainer, overrides = TRAINERS[label]
        now = _training_fingerprint(trainer, overrides, tmp_path / label)
    else:
        now = _controller_fingerprint(*CONTROLLERS[label])
    now, recorded = _leaves(json.loads(json.dumps(now))), _leaves(recorded)
    assert now.keys() == recorded.keys()
    assert _numbers(now) == pytest.approx(_numbers(recorded), rel=REL, abs=ABS)
    assert _others(now) == _others(recorded)  # names and flags exactly


def _numbers(leaves: dict) -> dict:
    return {k: v for k, v in leaves.items() if _is_number(v)}


def _others(leaves: dict) -> dict:
    return {k: v for k, v in leaves.items() if not _is_number(v)}


def _is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def test_fingerprint_comparison_sees_a_change():
    recorded = _leaves({"summary": {"coverage": 0.5, "frames": 80}, "actions": [0.1, -0.2]})
    names = _leaves({"summary": {"algorithm": "maddpg"}})
    assert _others(names) == {".summary.algorithm": "maddpg"} and not _numbers(names)
    rounded = dict(recorded, **{".actions[0]": 0.1 * (1 + 1e-7)})
    assert rounded == pytest.approx(recorded, rel=REL, abs=ABS)
    changed = dict(recorded, **{".actions[0]": 0.1001})
    assert changed != pytest.approx(recorded, rel=REL, abs=ABS)


if __name__ == "__main__":
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        data = fingerprints(Path(tmp))
    RECORD.parent.mkdir(exist_ok=True)
    RECORD.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"recorded {len(data)} fingerprints in {RECORD}", file=sys.stderr)
