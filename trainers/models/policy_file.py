"""Policy files: a trained actor with what rebuilds it (``policy.pt``), read as tensors and plain
data only (``torch.load(weights_only=True)``: no code runs)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import torch
from tensordict.nn import TensorDictSequential
from torch import nn

from effcov.files import atomic_path
from effcov.params import make_params
from trainers.models.actors import make_actor, make_stochastic_actor
from trainers.models.slot_choice import make_slot_choice


def save_policy(path: str | Path, actor: nn.Module, env_params: dict, model: dict) -> None:
    """Write a trained actor that :func:`load_policy` rebuilds (atomically); its weights are
    stored on the CPU (a file from a GPU run loads on any machine).

    Examples:
        >>> import tempfile
        >>> from effcov import EffectiveCoverageEnv
        >>> env, path = EffectiveCoverageEnv(n_envs=1, seed=0), Path(tempfile.mkdtemp()) / "p.pt"
        >>> save_policy(path, make_actor(env, 8, 1, True), vars(env.params), {"hidden_units": 8,
        ...             "depth": 1, "share_params": True})
        >>> sorted(torch.load(path, weights_only=True))
        ['env', 'model', 'state_dict']
    """
    weights = {name: value.cpu() for name, value in actor.state_dict().items()}
    with atomic_path(path) as tmp:
        torch.save({"env": env_params, "model": model, "state_dict": weights}, tmp)


BUILDERS = {
    "maddpg": make_actor,
    "mappo": make_stochastic_actor,
    "masac": make_stochastic_actor,
    "rollout_choice": make_slot_choice,
}
"""The actor builder of each policy family (``model["family"]`` in the file)."""

SIZED = ("n_agents", "n_pois", "n_nearest_pois")
"""The task sizes an MLP actor's weights are tied to."""

SIZED_BY_ARCHITECTURE = {"set": ("n_nearest_pois",), "gnn": ("n_nearest_pois",)}
"""The task sizes the size-free architectures are still tied to: set and graph actors run on any
N and M with their K nearest PoIs."""


def read_policy_file(path: str | Path, device="cpu") -> dict:
    """The payload of a ``policy.pt`` (``env``, ``model``, ``state_dict``), read as tensors and
    plain data only; a ValueError names the file when it is not one.

    Examples:
        >>> import tempfile
        >>> path = Path(tempfile.mkdtemp()) / "policy.pt"
        >>> torch.save({"weights": torch.zeros(2)}, path)
        >>> read_policy_file(path)
        Traceback (most recent call last):
        ...
        ValueError: ... is not a policy file of effcov: no env, model and state_dict.
    """
    try:
        payload = torch.load(path, map_location=device, weights_only=True)
    except FileNotFoundError:
        raise
    except Exception as error:  # not a torch file, or a pickle that needs code to unpickle
        advice = ("Weights only load failed", "Please file an issue", "Check the documentation")
        lines = [line.strip() for line in str(error).splitlines()]
        # what it holds, not torch's advice (to load it as code, or to file an issue)
        why = " ".join(line for line in lines if line and not line.startswith(advice))
        why = why.split(" Please use")[0].rstrip(".")
        if not zipfile.is_zipfile(path):  # torch's own words are an opcode or a magic number
            why = "not a file that torch.save writes"
        raise ValueError(
            f"{path} is not a policy file of effcov (a trainer's policy.pt, read as tensors and "
            f"plain data, never code){': ' + why if why else ''}."
        ) from None
    if not isinstance(payload, dict) or set(payload) != {"env", "model", "state_dict"}:
        raise ValueError(f"{path} is not a policy file of effcov: no env, model and state_dict.")
    env, model, weights = payload["env"], payload["model"], payload["state_dict"]
    if not (
        isinstance(env, dict)
        and isinstance(model, dict)
        and isinstance(weights, dict)
        and all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in weights.items())
    ):
        raise ValueError(
            f"{path} is not a policy file of effcov: env and model must be mappings and "
            "state_dict one of names to tensors."
        )
    family = model.get("family", "maddpg")
    if family not in BUILDERS:
        raise ValueError(f"{path}: unknown policy family {family!r}; known: {sorted(BUILDERS)}.")
    try:
        make_params(**env)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{path}: the env it was trained on is not a task: {error}") from None
    for name, value in weights.items():  # the action box's bounds are the env's, not weights
        if value.is_floating_point() and not name.endswith(_BOUNDS) and not value.isfinite().all():
            raise ValueError(f"{path}: weight {name} is not finite (the run diverged).")
    return payload


def load_policy(path: str | Path, env) -> TensorDictSequential:
    """Rebuild the actor saved by :func:`save_policy` for ``env`` (the same observation; the
    same N and M for MLP actors, any for set and graph actors); a ValueError names the file
    and what of ``env`` does not fit it.

    Examples:
        >>> import tempfile
        >>> from effcov import EffectiveCoverageEnv
        >>> env, path = EffectiveCoverageEnv(n_envs=2, seed=0), Path(tempfile.mkdtemp()) / "p.pt"
        >>> model = {"hidden_units": 8, "depth": 1, "share_params": True}
        >>> save_policy(path, make_actor(env, **model), vars(env.params), model)
        >>> load_policy(path, env)(env.reset())["agents", "action"].shape
        torch.Size([2, 4, 2])
    """
    payload = read_policy_file(path, env.device)
    model = dict(payload["model"])
    trained, now = _interface(payload["env"]), _interface(vars(env.params))
    changed = [k for k in ("observation", "action_mode") if k in trained and trained[k] != now[k]]
    architecture = model.get("architecture", "mlp")
    if model.get("family") != "rollout_choice":
        sized = SIZED_BY_ARCHITECTURE.get(architecture, SIZED)
        changed += [k for k in sized if k in trained and trained[k] != now.get(k)]
    if changed:
        diff = ", ".join(f"{k}={trained[k]!r} (the env has {now.get(k)!r})" for k in changed)
        raise ValueError(
            f"policy {path} was trained on {diff}: a {architecture} policy runs on its "
            "training observation and action (and, but for model=set or model=gnn, its N and M)."
        )
    model.pop("safety", None)  # the layer its run trained behind: not part of the actor
    build = BUILDERS[model.pop("family", "maddpg")]
    try:
        actor = build(env, **model)
    except (TypeError, ValueError, RuntimeError) as error:  # a model entry the builder refuses
        raise ValueError(f"policy {path}: its model {model} builds no actor: {error}") from None
    # the action box's bounds are the env's (rebuilt above for its N), not learned weights
    weights = {k: v for k, v in payload["state_dict"].items() if not k.endswith(_BOUNDS)}
    try:
        missing, unexpected = actor.load_state_dict(weights, strict=False)
    except RuntimeError as error:  # a weight of another shape
        raise ValueError(f"policy {path}: weights do not fit ({error}).") from None
    if unexpected or any(not k.endswith(_BOUNDS) for k in missing):
        raise ValueError(f"policy {path}: weights do not fit ({missing=}, {unexpected=}).")
    return actor


_BOUNDS = ("action_low", "action_high")


def _interface(params: dict) -> dict:
    """``params`` with a list-valued observation as a tuple (a file stores lists)."""
    out = dict(params)
    if isinstance(out.get("observation"), list | tuple):
        out["observation"] = tuple(out["observation"])
    return out


def policy_env_params(path: str | Path) -> dict:
    """The env parameters a saved policy was trained on.

    Examples:
        >>> import tempfile
        >>> from effcov import EffectiveCoverageEnv
        >>> env, path = EffectiveCoverageEnv(n_envs=1, seed=0), Path(tempfile.mkdtemp()) / "p.pt"
        >>> save_policy(path, make_actor(env, 8, 1, True), {"n_agents": 4, "max_steps": 50}, {})
        >>> policy_env_params(path)
        {'n_agents': 4, 'max_steps': 50}
    """
    return read_policy_file(path)["env"]
