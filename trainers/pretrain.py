"""Behaviour-cloning warm start of a decentralised actor from a model-based teacher.

Beyond the paper, and a different design from learning from scratch: before RL, the actor
regresses the actions of a controller of :mod:`effcov.controllers` (``cfg.pretrain``).
The teacher runs on the physical state; the student sees only its own observation, so it
can copy the teacher only as far as the observation allows (the ``team`` observation carries
what the ``team`` controller with ``spread: 0`` uses: the under-covered PoIs nearest the team's
centroid; ``team_plan`` adds each agent's target in the spreading controller's plan, which
MAPPO's ``+experiment=cca_warm`` preset clones: ``teacher: team``).

States come from the teacher's own episodes with Gaussian noise added to the executed
actions (so the student also sees states slightly off the teacher's path); the labels are the
teacher's clean actions at those states. The loss is the mean squared error between the
student's deterministic action and the label, minimised by Adam on shuffled minibatches.
A run clones through the :class:`~trainers.callbacks.BehaviourCloning` callback of the train
loop (``+pretrain=team``).

Examples:
    >>> from effcov import EffectiveCoverageEnv
    >>> from trainers.models import make_actor
    >>> env = EffectiveCoverageEnv(n_envs=8, seed=0, observation="team", action_mode="waypoint",
    ...                            max_steps=20)
    >>> actor = make_actor(env, 32, 2, share_params=True)
    >>> stats = behaviour_clone(actor, env, "team", episodes=8, epochs=2, batch_size=64,
    ...                         lr=1e-3, noise=0.3)
    >>> stats["pretrain/loss"] < stats["pretrain/initial_loss"]
    True
"""

from __future__ import annotations

import math
from dataclasses import asdict

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type
from tqdm.auto import tqdm

from effcov import EffectiveCoverageEnv
from effcov.controllers import make_controller
from effcov.keys import ACTION_KEY, OBS_KEY, TEACHER_ACTION_KEY
from effcov.params import check_int


class LabelledActing(TensorDictModuleBase):
    """Writes the teacher's action as the label and executes it plus N(0, sigma^2) noise.

    Examples:
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0)
        >>> acting = LabelledActing(make_controller("greedy", env.params), 0.0, torch.Generator())
        >>> td = acting(env.reset())  # sigma 0: the label is executed as it is
        >>> torch.equal(td[ACTION_KEY], td[TEACHER_ACTION_KEY].clamp(-1.0, 1.0))
        True
    """

    in_keys = []
    out_keys = [ACTION_KEY, TEACHER_ACTION_KEY]

    def __init__(self, teacher: TensorDictModuleBase, sigma: float, generator: torch.Generator):
        super().__init__()
        self.teacher = teacher
        self.sigma = sigma
        self.generator = generator

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        label = self.teacher(tensordict).get(ACTION_KEY).clone()
        tensordict.set(TEACHER_ACTION_KEY, label)
        noise = torch.randn(
            label.shape, generator=self.generator, device=label.device, dtype=label.dtype
        )
        return tensordict.set(ACTION_KEY, (label + self.sigma * noise).clamp(-1.0, 1.0))


def behaviour_clone(
    actor: torch.nn.Module,
    env: EffectiveCoverageEnv,
    teacher: str,
    *,
    episodes: int,
    epochs: int,
    batch_size: int,
    lr: float,
    noise: float,
    seed: int = 0,
    progress: bool = False,
) -> dict[str, float]:
    """Fit ``actor`` (in deterministic mode) to the teacher controller ``teacher``.

    Args:
        actor: a module writing ``("agents", "action")`` from ``("agents", "observation")``.
        env: the training env; its parameters (and device) are used for fresh episodes.
        teacher (str): a controller of :func:`effcov.controllers.make_controller`, with its
            arguments if any (``"team"``, ``"team:spread=0"``).

    Keyword Args:
        episodes (int): teacher episodes collected (one batched rollout).
        epochs (int): passes over the collected transitions.
        batch_size (int): transitions per Adam step.
        lr (float): Adam's learning rate.
        noise (float): sigma of the noise added to executed actions.
        seed (int): seeds the episodes, the noise and the shuffling.
        progress (bool): show a progress bar over the transitions fitted, with ETA.

    Returns:
        ``{"pretrain/initial_loss", "pretrain/loss", "pretrain/transitions"}``.

    Examples:
        >>> # python -m trainers.mappo +experiment=cca_warm (+pretrain=team: before RL)
    """
    for name, value in (("episodes", episodes), ("epochs", epochs), ("batch_size", batch_size)):
        check_int(f"pretrain {name}", value, minimum=1)
    if not 0 < lr < math.inf:
        raise ValueError(f"pretrain lr={lr!r} must be a finite number > 0.")
    if not 0 <= noise < math.inf:
        raise ValueError(f"pretrain noise={noise!r} must be a finite number >= 0.")
    params = env.params
    try:
        expert = make_controller(teacher, params)
    except ValueError as error:
        raise ValueError(f"pretrain teacher={teacher!r}: {error}") from None
    data_env = EffectiveCoverageEnv(n_envs=episodes, seed=seed, device=env.device, **asdict(params))
    gen = torch.Generator(device=env.device).manual_seed(seed)
    optimizer = torch.optim.Adam(actor.parameters(), lr=lr)
    shuffle = torch.Generator().manual_seed(seed)

    def collect() -> TensorDictBase:
        with torch.no_grad():
            rollout = data_env.rollout(
                params.max_steps, LabelledActing(expert, noise, gen), break_when_any_done=False
            )
        return rollout.select(OBS_KEY, TEACHER_ACTION_KEY).reshape(-1)

    def mse(batch: TensorDictBase) -> torch.Tensor:
        out = actor(batch.select(OBS_KEY).clone()).get(ACTION_KEY)
        return (out - batch.get(TEACHER_ACTION_KEY)).square().sum(-1).mean()

    with set_exploration_type(ExplorationType.DETERMINISTIC):
        data = collect()
        with torch.no_grad():
            initial = float(mse(data[:65536]))
        bar = tqdm(
            total=epochs * len(data),
            desc="pretrain",
            unit="transition",
            unit_scale=True,
            disable=not progress,
        )
        for _ in range(epochs):
            order = torch.randperm(len(data), generator=shuffle).to(env.device)
            for idx in order.split(batch_size):
                loss = mse(data[idx])
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
            bar.update(len(data))
        bar.close()
        with torch.no_grad():  # on a sample of all the data
            sample = torch.randperm(len(data), generator=shuffle)[:65536].to(env.device)
            final = float(mse(data[sample]))
    return {
        "pretrain/initial_loss": initial,
        "pretrain/loss": final,
        "pretrain/transitions": float(len(data)),
    }
