"""Rollout policy iteration of the linear slot scorer behind the connectivity layer.

``python -m trainers.rollout_choice`` learns the choice the ``cca_safe_choice`` preset samples
(which PoI of its work list each agent heads for,
:class:`~trainers.models.slot_choice.LinearSlotChoice`) from the learner's return read by exact
rollouts instead of sampled choices. Each iteration:

1. runs the current scorer on ``algo.states`` episodes and keeps their states at ``algo.times``;
2. from each kept state, for each agent and each open slot of its list, rolls the episode out
   with that agent committed to the slot's PoI (until the PoI leaves its list) and everything
   else on the current scorer: the value ``Q(s, i, k)`` of the learner's return, the eq. (6)
   reward less ``algo.charge`` per step before every PoI is covered (the env and the policy are
   deterministic, so one rollout is the value);
3. fits the next weights by least squares of ``Q`` on the slot's features, both centred over the
   open slots of each (state, agent): the greedy policy of the fitted ``Q`` (approximate policy
   iteration with rollouts; Bertsekas & Tsitsiklis, *Neuro-Dynamic Programming*, 1996);
4. keeps the fit if its learner's return beats the current weights' on ``algo.states`` other
   episodes (the same layouts for both), else the current weights: a linear fit of noisy values
   can point the wrong way, and the check keeps each iteration from undoing the last.

It needs what a policy gradient does not: the simulator restarted from saved states (the env's
step reads its whole state from the tensordict). The run writes what the other trainers write
(``summary.json``, ``policy.pt``, scalars, ``checkpoints/``); frames count every simulated
env-step, the branched rollouts included, and updates count fits.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import step_mdp

from effcov import EffectiveCoverageEnv
from effcov.controllers import with_connectivity
from effcov.keys import ACTION_KEY, AGENT_POSITION_KEY, OBS_KEY, REWARD_KEY
from effcov.params import make_params
from trainers.config import (
    CONF_DIR,
    RolloutChoiceConfig,
    RolloutTrainConfig,
    check_known_keys,
    check_run,
    register_configs,
    with_budget,
)
from trainers.entry import one_line_errors
from trainers.loop import evaluate_run, finish_run, set_torch
from trainers.models.slot_choice import SLOT_FEATURES, LinearSlotChoice
from trainers.resume import resumed_config
from trainers.run_io import RunState, make_logger, progress_bar, restored_checkpointer

log = logging.getLogger(__name__)
register_configs()

SEED_STRIDE = 1_000_003
"""Run ``seed``'s iteration ``u`` branches from episodes seeded ``seed * SEED_STRIDE + 2 u``
and checks its fit on those seeded one more (no two runs or iterations share layouts)."""
MODEL = {"family": "rollout_choice"}
"""What ``policy.pt`` records of the policy (:func:`trainers.models.load_policy` rebuilds it)."""


class CommittedChoice(TensorDictModuleBase):
    """``scorer``'s policy, except that agents with :attr:`committed` ``[B, N]`` head for the
    slot whose PoI is at :attr:`target` ``[B, N, 2]`` while that PoI is in their list (they are
    released when it leaves it).

    Examples:
        >>> from effcov.params import make_params
        >>> from trainers.models.slot_choice import NEEDED_FEATURES
        >>> task = {"observation": list(NEEDED_FEATURES), "n_nearest_pois": 3}
        >>> policy = CommittedChoice(LinearSlotChoice(make_params(**task)))
        >>> env = EffectiveCoverageEnv(n_envs=2, seed=0, **task)
        >>> policy(env.reset())["agents", "action"].shape
        torch.Size([2, 4, 2])
    """

    def __init__(self, scorer: LinearSlotChoice) -> None:
        super().__init__()
        self.scorer = scorer
        self.in_keys, self.out_keys = [OBS_KEY, AGENT_POSITION_KEY], scorer.out_keys
        self.target: torch.Tensor | None = None
        self.committed: torch.Tensor | None = None

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        offset, features, level = self.scorer.slot_view(tensordict.get(OBS_KEY))
        slot = self.scorer.best(features, level)
        if self.committed is not None:
            poi = tensordict.get(AGENT_POSITION_KEY).unsqueeze(-2) + offset
            here = (poi - self.target.unsqueeze(-2)).norm(dim=-1) < 1e-3
            here &= (level > 0) & self.committed.unsqueeze(-1)
            self.committed = here.any(-1)
            slot = torch.where(self.committed, here.to(torch.uint8).argmax(-1), slot)
        return tensordict.set(ACTION_KEY, self.scorer.heading(offset, slot))


@torch.no_grad()
def learner_return(
    policy, task: dict, state: TensorDictBase, steps: int, charge: float, keep: bool = False
) -> tuple[torch.Tensor, list[TensorDictBase]]:
    """Step ``policy`` from ``state`` ``[B]`` (a tensordict of the env of ``task``) for ``steps``
    steps.

    Returns the learner's return per row from ``state`` on (the eq. (6) reward less ``charge``
    per step before every PoI is covered) and, with ``keep``, the state before each step.

    Examples:
        >>> from trainers.models.slot_choice import NEEDED_FEATURES
        >>> task = {"observation": list(NEEDED_FEATURES), "max_steps": 5}
        >>> policy = LinearSlotChoice(make_params(**task))
        >>> state = EffectiveCoverageEnv(n_envs=3, seed=0, **task).reset()
        >>> total, states = learner_return(policy, task, state, 5, charge=2.0, keep=True)
        >>> total.shape, len(states)
        (torch.Size([3]), 5)
    """
    env = EffectiveCoverageEnv(n_envs=state.batch_size[0], seed=0, device=state.device, **task)
    total = torch.zeros(state.batch_size[0], device=env.device)
    complete = torch.zeros_like(total, dtype=torch.bool)
    states, td = [], state
    for _ in range(steps):
        if keep:
            states.append(td)
        td = env.step(policy(td))
        nxt = td.get("next")
        complete |= nxt.get("coverage_rate").reshape(-1) >= 1.0
        total += nxt.get(REWARD_KEY)[:, 0, 0] - charge * (~complete).float()
        td = step_mdp(td)
    return total, states


def fit_weights(
    features: torch.Tensor, q: torch.Tensor, ok: torch.Tensor
) -> tuple[torch.Tensor | None, float]:
    """Least squares of ``q`` ``[G, K]`` on ``features`` ``[G, K, F]`` over the slots ``ok``
    ``[G, K]`` marks, both centred within each group ``G`` (a constant per group, the value of
    the state, drops out): the weights ``[F]`` (``None`` with fewer informative samples than
    features, as when every group has one open slot) and the fit's R^2.

    Examples:
        >>> x = torch.tensor([[[0.0, 1.0], [1.0, 0.0], [2.0, 2.0]]])
        >>> q = x @ torch.tensor([3.0, -1.0]) + 5.0
        >>> w, r2 = fit_weights(x, q, torch.ones(1, 3, dtype=torch.bool))
        >>> w, round(r2, 6)
        (tensor([ 3., -1.]), 1.0)
    """
    count = ok.sum(-1, keepdim=True).clamp(min=1)
    x = (features - (features * ok[..., None]).sum(-2, keepdim=True) / count[..., None])[ok]
    y = (q - (q * ok).sum(-1, keepdim=True) / count)[ok]
    if informative_samples(ok) < features.shape[-1]:
        return None, 0.0
    weights = torch.linalg.lstsq(x.double(), y.double()[:, None]).solution.squeeze(-1)
    residual = y.double() - x.double() @ weights
    r2 = 1.0 - float(residual.square().sum() / y.double().square().sum().clamp(min=1e-12))
    return weights.float(), r2


def informative_samples(ok: torch.Tensor) -> int:
    """How many values ``ok`` ``[G, K]`` gives a centred fit: each group's open slots less
    one (a group of one open slot centres to zero).

    Examples:
        >>> informative_samples(torch.tensor([[True, True, False], [True, False, False]]))
        1
    """
    return int((ok.sum(-1) - 1).clamp(min=0).sum())


def iterate(committed: CommittedChoice, task: dict, algo: DictConfig, seed: int) -> dict:
    """One policy-iteration step of ``committed.scorer`` behind the layer on ``task``: the fit
    of the rollout values on the states of episodes seeded by ``seed``, kept if its learner's
    return beats the current weights' on the episodes seeded by ``seed + 1`` (the same layouts
    for both); the weights it leaves and what it measured (``accepted``, the two ``returns``,
    ``frames``, the fit's ``r2``, ``samples`` and seconds ``fit_s``).

    Examples:
        >>> # each of the algo.iterations steps of python -m trainers.rollout_choice (train)
    """
    scorer, policy = committed.scorer, with_connectivity(committed, task)
    T, device = scorer.params.max_steps, scorer.weights.device
    env = EffectiveCoverageEnv(n_envs=algo.states, seed=seed, device=device, **task)
    _, states = learner_return(policy, task, env.reset(), T, algo.charge, keep=True)
    frames = algo.states * T
    xs, qs, oks = [], [], []
    for t in algo.times:
        state = states[t]
        offset, features, level = scorer.slot_view(state.get(OBS_KEY))  # [S, N, K, ...]
        ok = level == 2
        row, agent, slot = ok.nonzero(as_tuple=True)
        q = torch.zeros(ok.shape, device=ok.device)
        if len(row):
            branch = torch.arange(len(row), device=ok.device)
            target = torch.zeros(len(row), scorer.params.n_agents, 2, device=ok.device)
            chosen = torch.zeros(target.shape[:2], dtype=torch.bool, device=ok.device)
            position = state.get(AGENT_POSITION_KEY)[row, agent]
            target[branch, agent] = position + offset[row, agent, slot]
            chosen[branch, agent] = True
            committed.target, committed.committed = target, chosen
            q[row, agent, slot], _ = learner_return(policy, task, state[row], T - t, algo.charge)
            committed.target = committed.committed = None
            frames += len(row) * (T - t)
        xs.append(features.flatten(0, 1))
        qs.append(q.flatten(0, 1))
        oks.append(ok.flatten(0, 1))
    ok = torch.cat(oks)
    tick = time.perf_counter()
    fitted, r2 = fit_weights(torch.cat(xs), torch.cat(qs), ok)
    fit_s = time.perf_counter() - tick
    current = scorer.weights.clone()

    def checked(weights: torch.Tensor) -> float:
        scorer.weights.copy_(weights)
        env = EffectiveCoverageEnv(n_envs=algo.states, seed=seed + 1, device=device, **task)
        return float(learner_return(policy, task, env.reset(), T, algo.charge)[0].mean())

    current_return = checked(current)
    fit_return = current_return if fitted is None else checked(fitted)
    frames += (1 if fitted is None else 2) * algo.states * T
    accepted = fitted is not None and fit_return > current_return
    scorer.weights.copy_(current)
    return {
        "weights": fitted if accepted else current,
        "accepted": accepted,
        "returns": (current_return, fit_return),
        "frames": frames,
        "r2": r2,
        "samples": informative_samples(ok),
        "fit_s": fit_s,
    }


def check_config(cfg: DictConfig) -> None:
    """A clear error for a setting the trainer cannot run.

    Examples:
        >>> check_config(OmegaConf.create({"algo": {"iterations": 0}, "env": {"max_steps": 10}}))
        Traceback (most recent call last):
        ...
        ValueError: algo.iterations=0: allowed integers >= 1.
    """
    algo, T = cfg.algo, cfg.env.max_steps
    if algo.iterations < 1:
        raise ValueError(f"algo.iterations={algo.iterations}: allowed integers >= 1.")
    if algo.states < 1:
        raise ValueError(f"algo.states={algo.states}: allowed integers >= 1.")
    if not algo.times or any(not 0 <= t < T for t in algo.times):
        raise ValueError(f"algo.times={list(algo.times)}: allowed steps 0..{T - 1} (at least one).")
    if not 0 <= algo.charge < math.inf:
        raise ValueError(f"algo.charge={algo.charge}: allowed finite numbers >= 0 (a price).")
    if cfg.env.poi_speed != 0:
        raise ValueError(
            f"env.poi_speed={cfg.env.poi_speed}: allowed 0 (a committed agent follows a PoI's "
            "position, so the PoIs must stay put)."
        )
    if cfg.env.terminate_on_full_coverage:
        raise ValueError(
            "env.terminate_on_full_coverage=true: allowed false (the rollouts value whole "
            "episodes of max_steps steps)."
        )


def train(cfg: DictConfig, run_dir: Path) -> dict:
    """Run rollout policy iteration as ``cfg`` says, writing everything under ``run_dir``;
    returns the summary (also written to ``run_dir/summary.json``).

    Examples:
        >>> # python -m trainers.rollout_choice budget=smoke (main calls train)
    """
    check_known_keys(cfg, RolloutTrainConfig)
    check_config(cfg)  # the settings as given, before budget=smoke shrinks them
    cfg = with_budget(cfg, RolloutChoiceConfig)
    check_run(cfg)
    check_config(cfg)
    env_params = OmegaConf.to_container(cfg.env, resolve=True)
    scorer = LinearSlotChoice(make_params(**env_params)).to(cfg.device)  # checks the observation
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    set_torch(cfg)
    committed = CommittedChoice(scorer)
    tested = with_connectivity(scorer, env_params)
    state = RunState()
    checkpointer = restored_checkpointer(cfg, run_dir, scorer=scorer, run_state=state)
    logger = make_logger(cfg, run_dir)
    algo = cfg.algo
    bar = progress_bar(cfg, algo.iterations, state.updates, unit="iteration")
    start = time.perf_counter() - state.wall_time_s
    next_eval = (state.frames // cfg.eval.every_frames + 1) * cfg.eval.every_frames
    while state.updates < algo.iterations:
        tick = time.perf_counter()
        step = iterate(committed, env_params, algo, seed=cfg.seed * SEED_STRIDE + 2 * state.updates)
        scorer.weights.copy_(step["weights"])
        state.update_time_s += step["fit_s"]
        state.collect_time_s += time.perf_counter() - tick - step["fit_s"]
        state.frames += step["frames"]
        state.episodes += algo.states
        state.updates += 1
        state.wall_time_s = time.perf_counter() - start
        weights = zip(SLOT_FEATURES, step["weights"].tolist(), strict=True)
        logs = {f"train/weight_{name}": w for name, w in weights}
        logs.update({"train/fit_r2": step["r2"], "train/fit_samples": step["samples"]})
        # what the learner maximises: eq. (6)'s return less the charge (not train/return's)
        logs["train/accepted"] = float(step["accepted"])
        logs["train/learner_return"], logs["train/fit_learner_return"] = step["returns"]
        logs.update({"train/updates": state.updates, "train/episodes": state.episodes})
        logs["time/wall_s"] = state.wall_time_s
        if state.frames >= next_eval or state.updates == algo.iterations:
            next_eval = (state.frames // cfg.eval.every_frames + 1) * cfg.eval.every_frames
            logs.update(evaluate_run(tested, env_params, cfg, run_dir, logger, state.frames))
            state.reached(logs, time.perf_counter() - start)
            bar.set_postfix({"eval_min_steps": f"{logs['eval/min_steps']:.2f}"})
        if logger is not None:
            for key, value in logs.items():
                logger.log_scalar(key, value, step=state.frames)
        bar.update(1)
        checkpointer.save(state.frames, force=state.updates == algo.iterations)
    bar.close()
    return finish_run(
        scorer, MODEL, tested, env_params, cfg, run_dir, state, logger, "connectivity"
    )


@hydra.main(version_base="1.3", config_path=str(CONF_DIR), config_name="rollout_choice")
@one_line_errors
def main(cfg: DictConfig) -> dict:
    """Hydra entry point; ``resume=<checkpoint>`` continues a run with its saved config.

    Examples:
        >>> # python -m trainers.rollout_choice algo.iterations=4 seed=1
    """
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    return train(resumed_config(cfg, RolloutTrainConfig, run_dir), run_dir)


if __name__ == "__main__":
    main()
