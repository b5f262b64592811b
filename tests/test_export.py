"""The ONNX export: onnxruntime gives the torch policy's actions on 1,000 observations."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type

from effcov import EffectiveCoverageEnv
from effcov.keys import ACTION_KEY, OBS_KEY
from tests.tiny_runs import MADDPG_TINY, MAPPO_TINY, compose_cfg

ort = pytest.importorskip("onnxruntime")
pytest.importorskip("onnx")


@pytest.mark.parametrize("trainer,tiny", [("maddpg", MADDPG_TINY), ("mappo", MAPPO_TINY)])
def test_the_onnx_actor_acts_as_the_torch_policy(tmp_path, trainer, tiny):
    from trainers.export import export
    from trainers.models import load_policy

    module = __import__(f"trainers.{trainer}", fromlist=["train"])
    cfg = compose_cfg(trainer, "+experiment=cca", *tiny)
    module.train(cfg, tmp_path)
    out = export(tmp_path / "policy.pt")
    info = json.loads(out.with_name(out.name + ".json").read_text())
    env = EffectiveCoverageEnv(n_envs=250, seed=3, **dict(cfg.env))
    policy = load_policy(tmp_path / "policy.pt", env)
    rollout = env.rollout(4, break_when_any_done=False)  # random moves: varied observations
    obs = rollout[OBS_KEY].reshape(-1, env.n_agents, rollout[OBS_KEY].shape[-1])  # [1000, N, O]
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        td = rollout.reshape(-1).select(OBS_KEY).clone()
        expected = policy(td)[ACTION_KEY].numpy()  # [1000, N, 2]
    session = ort.InferenceSession(str(out))
    flat = obs.reshape(-1, obs.shape[-1]).numpy()
    (got,) = session.run(["action"], {"observation": flat})
    assert len(flat) >= 1000 and info["input"]["width"] == obs.shape[-1]
    np.testing.assert_allclose(got.reshape(expected.shape), expected, atol=1e-5, rtol=0)
    assert info["input"]["features"][0]["start"] == 0
    assert info["input"]["features"][-1]["stop"] == obs.shape[-1]


def test_what_does_not_export_says_so(tmp_path):
    from trainers.export import export

    with pytest.raises(ValueError, match="format='tflite' is not one of"):
        export(tmp_path / "policy.pt", "tflite")
    with pytest.raises(ValueError, match="policy=.*nowhere.pt': no such file"):
        export(tmp_path / "nowhere.pt")


def test_a_policy_trained_behind_the_layer_exports_with_a_warning(tmp_path, caplog):
    from trainers.export import export
    from trainers.models import make_actor, save_policy

    env = EffectiveCoverageEnv(n_envs=1, seed=0)
    model = {"hidden_units": 8, "depth": 1, "share_params": True}
    path = tmp_path / "policy.pt"
    save_policy(
        path, make_actor(env, **model), vars(env.params), {**model, "safety": "connectivity"}
    )
    with caplog.at_level("WARNING", logger="trainers.export"):
        out = export(path)
    assert out.is_file() and "behind the connectivity layer" in caplog.text
    assert json.loads(out.with_name(out.name + ".json").read_text())["model"]["safety"]
