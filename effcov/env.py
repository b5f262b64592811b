"""The paper's effective-coverage task as a batched TorchRL environment.

One :class:`EffectiveCoverageEnv` runs ``n_envs`` independent episodes in tensor ops. The
state lives in the tensordict (the env is stateless between calls, like TorchRL's
``PendulumEnv``): ``("agents", "position")`` [B, N, 2], ``("pois", "position")`` [B, M, 2],
``("pois", "coverage")`` [B, M] (E_j) and ``step_count`` [B, 1].

A step reads like the paper, in this order: move (single integrator, Sec. III-B.2), sense and
accumulate coverage after the move (eq. 1, 3), count covered PoIs (eq. 4), build the range
graph and its algebraic connectivity (eq. 5), reward (eq. 6), then the episode's end
(truncated at T, terminated when an agent leaves the virtual boundary).

Internally the hot path computes in a coordinate-major, batch-last layout ([2, N, B]):
broadcasting over a long contiguous last dimension is about ten times faster on CPU than over
[B, N, M] with tiny inner dimensions. Tensors handed out are views of that layout with the
documented shapes.
"""

from __future__ import annotations

import contextlib
import math

import torch
from tensordict import TensorDict, TensorDictBase
from torchrl import timeit
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from effcov import geometry, information
from effcov.actions import action_to_displacement
from effcov.keys import (
    ACTION_KEY,
    AGENT_POSITION_KEY,
    COVERAGE_KEY,
    HEARD_KEY,
    KNOWLEDGE_KEY,
    POI_POSITION_KEY,
    RENDEZVOUS_KEY,
    STATE_KEY,
)
from effcov.observations import observation_size, observe, state_size
from effcov.params import TaskParams, check_seed, make_params


def check_device(device: torch.device | str) -> torch.device:
    """``device`` as a ``torch.device`` if this machine has it; a ValueError naming ``device``
    and what is allowed otherwise (``cpu``, or ``cuda`` / ``cuda:<index>`` of a GPU torch sees).

    Examples:
        >>> check_device("cpu")
        device(type='cpu')
        >>> check_device("gpu")
        Traceback (most recent call last):
        ...
        ValueError: device='gpu' is not a device: allowed are 'cpu' and 'cuda' or 'cuda:<index>'.
    """
    allowed = "allowed are 'cpu' and 'cuda' or 'cuda:<index>'"
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(f"device={device!r} is not a device: {allowed}.") from None
    if dev.type == "cpu":
        return dev
    if dev.type != "cuda":
        raise ValueError(f"device={device!r} is not supported: {allowed}.")
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if (dev.index or 0) >= count:
        raise ValueError(
            f"device={device!r} is not on this machine: torch sees {count} CUDA device(s) "
            f"(torch {torch.__version__})."
        )
    return dev


class EffectiveCoverageEnv(EnvBase):
    """N agents cover M PoIs to a desired level while keeping their range graph connected.

    Args:
        n_envs (int): number of environments in the batch. Defaults to 1.

    Keyword Args:
        seed (int, optional): seed of the env's ``torch.Generator`` (same seed, same episodes).
        device (torch.device or str, optional): where every tensor lives. Defaults to ``"cpu"``.
        compile_dynamics (bool, optional): run the step's arithmetic through
            ``torch.compile`` with static shapes (at 1024 envs on one CPU thread 1.8x faster
            with 4 agents, 3.3x with 16; the first step then takes up to ~30 s to compile).
            Not TorchRL's ``compile=``, which compiles the whole ``step_and_maybe_reset``.
            Defaults to ``False``.
        **parameters: any field of :class:`effcov.params.TaskParams` (the paper's values are
            the defaults), validated at construction (``ValueError`` names the parameter).

    Actions outside [-1, 1] are clipped; a NaN or infinite action raises ``ValueError``
    naming the env and agent. Keys under ``next`` also hold ``connected`` [B, 1], ``lambda2``
    [B, 1] (float32 of the exact float64 value; for N > 6 only with ``report_lambda2``),
    ``boundary_hit`` [B, 1] and ``coverage_rate`` [B, 1] (M*/M after the move).

    ``reset`` with a tensordict holding ``("agents", "position")`` and/or
    ``("pois", "position")`` starts from that layout (for the envs in ``_reset`` if given);
    automatic resets inside rollouts and collectors never see these keys. A tensordict that
    carries a running episode (``step_count``, as after ``step_mdp``) is the state being
    reset, not a layout: as TorchRL's contract says, its positions are ignored (new episodes
    are drawn) unless ``reset(td, set_state=True)``.

    Examples:
        >>> from torchrl.envs.utils import check_env_specs
        >>> env = EffectiveCoverageEnv(n_envs=8, seed=0)
        >>> check_env_specs(env)
        >>> td = env.rollout(5)
        >>> td["next", "agents", "reward"].shape
        torch.Size([8, 5, 4, 1])
    """

    _supports_set_state = True

    def __init__(
        self,
        n_envs: int = 1,
        *,
        seed: int | None = None,
        device: torch.device | str = "cpu",
        compile_dynamics: bool = False,
        **parameters,
    ) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, int) or n_envs < 1:
            raise ValueError(f"n_envs={n_envs!r} must be an integer >= 1.")
        if seed is not None:
            check_seed("seed", seed)
        self.params: TaskParams = make_params(**parameters)
        super().__init__(device=check_device(device), batch_size=torch.Size([n_envs]))
        p = self.params
        self.n_envs = n_envs
        self.n_agents = p.n_agents
        self.n_pois = p.n_pois
        self._desired_col = torch.tensor(p.desired_coverage_list, device=self.device).unsqueeze(
            -1
        )  # E*, [M, 1] (batch-last)
        self._keeps_knowledge = p.keeps_knowledge
        self._remembers = p.remembers_positions
        self._keeps_rendezvous = p.keeps_rendezvous
        half = p.boundary_size / 2
        centre = p.workspace_size / 2
        self._bounds = (centre - half, centre + half)
        self._pairs = geometry.pair_indices(p.n_agents, self.device)
        self._shift_pairs = geometry.shift_pairs(p.n_agents, self.device)
        self._use_table = 2 <= p.n_agents <= geometry.LOOKUP_MAX_AGENTS
        self._report_lambda2 = p.n_agents <= geometry.LOOKUP_MAX_AGENTS or p.report_lambda2
        if self._use_table:
            self._lambda2_table = geometry.lambda2_table(p.n_agents, self.device).float()
            self._edge_weights = (
                2.0 ** torch.arange(self._pairs.shape[1], device=self.device)
            ).unsqueeze(0)  # [1, P]
        k = p.coverage_substeps
        self._substep_fractions = (
            torch.arange(1, k + 1, device=self.device, dtype=torch.float32) / k
        ).view(1, k, 1, 1)
        self._fixed_pois = None
        if p.poi_layout == "fixed":
            gen = torch.Generator().manual_seed(p.poi_seed)
            self._fixed_pois = (torch.rand(p.n_pois, 2, generator=gen) * p.workspace_size).to(
                self.device
            )
        self._scratch: tuple[torch.Tensor, torch.Tensor] | None = None
        self._advance = self._advance_eager
        if compile_dynamics:
            self._advance = torch.compile(self._advance_eager, dynamic=False)  # shapes are fixed
        self._make_specs()
        self._generator = torch.Generator(device=self.device)
        self.set_seed(
            seed if seed is not None else int(torch.empty((), dtype=torch.int64).random_())
        )

    # ------------------------------------------------------------------ specs
    def _make_specs(self) -> None:
        b, n, m = self.n_envs, self.n_agents, self.n_pois
        bs = (b,)
        flag = lambda: Categorical(2, (b, 1), dtype=torch.bool, device=self.device)  # noqa: E731
        self.observation_spec = Composite(
            agents=Composite(
                observation=Unbounded((b, n, observation_size(self.params)), device=self.device),
                position=Unbounded((b, n, 2), device=self.device),
                shape=(b, n),
            ),
            pois=Composite(
                position=Unbounded((b, m, 2), device=self.device),
                coverage=Unbounded((b, m), device=self.device),
                shape=(b, m),
            ),
            state=Unbounded((b, state_size(self.params)), device=self.device),
            step_count=Bounded(
                0, self.params.max_steps, (b, 1), dtype=torch.int64, device=self.device
            ),
            connected=flag(),
            boundary_hit=flag(),
            coverage_rate=Bounded(0.0, 1.0, (b, 1), device=self.device),
            shape=bs,
        )
        if self._keeps_knowledge:
            self.observation_spec["agents", "knowledge"] = Unbounded(
                (b, n, n, m), device=self.device
            )
        if self._remembers:
            self.observation_spec["agents", "heard"] = Unbounded((b, n, n, 3), device=self.device)
        if self._keeps_rendezvous:
            self.observation_spec[RENDEZVOUS_KEY] = Unbounded((b, 2), device=self.device)
        if self.params.poi_speed > 0:
            self.observation_spec["pois", "velocity"] = Unbounded((b, m, 2), device=self.device)
        if self._report_lambda2:
            self.observation_spec["lambda2"] = Unbounded((b, 1), device=self.device)
        self.action_spec = Composite(
            agents=Composite(
                action=Bounded(-1.0, 1.0, (b, n, 2), device=self.device), shape=(b, n)
            ),
            shape=bs,
        )
        self.reward_spec = Composite(
            agents=Composite(reward=Unbounded((b, n, 1), device=self.device), shape=(b, n)),
            shape=bs,
        )
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=bs)

    # ------------------------------------------------------------------ seeding
    def _set_seed(self, seed: int) -> None:
        check_seed("seed", seed)
        self._generator.manual_seed(int(seed))

    @property
    def generator(self) -> torch.Generator:
        """The env's random generator (its ``get_state``/``set_state`` go in checkpoints)."""
        return self._generator

    def _rand(self, *shape: int) -> torch.Tensor:
        return torch.rand(*shape, generator=self._generator, device=self.device)

    # ------------------------------------------------------------------ reset
    def _sample_agents(self) -> torch.Tensor:
        b, n, w = self.n_envs, self.n_agents, self.params.workspace_size
        if self.params.agent_init == "uniform":
            return self._rand(b, n, 2) * w
        # A random tree: agent i lands uniformly in the R-disk of a random earlier agent,
        # projected onto W (a projection onto a convex set cannot stretch an edge), so the
        # group starts connected. The loop runs over agents, once per reset.
        pos = torch.empty(b, n, 2, device=self.device)
        pos[:, 0] = self._rand(b, 2) * w
        u = self._rand(b, n, 3)
        for i in range(1, n):
            parent = (u[:, i, 0] * i).long().clamp_max(i - 1)
            radius = self.params.comm_range * u[:, i, 1].sqrt()
            angle = 2 * math.pi * u[:, i, 2]
            offset = torch.stack([radius * angle.cos(), radius * angle.sin()], -1)
            anchor = pos[torch.arange(b, device=self.device), parent]
            pos[:, i] = (anchor + offset).clamp(0.0, w)
        return pos

    def _sample_pois(self) -> torch.Tensor:
        if self._fixed_pois is not None:
            return _batch_last(self._fixed_pois.expand(self.n_envs, -1, -1)).permute(2, 1, 0)
        return self._rand(2, self.n_pois, self.n_envs).permute(2, 1, 0) * self.params.workspace_size

    def _sample_poi_velocity(self) -> torch.Tensor:
        """Each PoI's velocity [B, M, 2]: ``poi_speed`` in a uniform random direction."""
        angle = self._rand(self.n_envs, self.n_pois) * (2 * math.pi)
        return torch.stack([angle.cos(), angle.sin()], -1) * self.params.poi_speed

    def _reset(self, tensordict: TensorDictBase | None = None, set_state: bool = False, **kwargs):
        # a running episode's state (it has step_count) is honoured only with set_state=True
        given = None
        if tensordict is not None and (set_state or "step_count" not in tensordict.keys()):
            given = tensordict
        agents = given.get(AGENT_POSITION_KEY, None) if given is not None else None
        pois = given.get(POI_POSITION_KEY, None) if given is not None else None
        if set_state and agents is None and pois is None:
            raise ValueError(
                "reset(set_state=True) needs ('agents', 'position') and/or ('pois', 'position')."
            )
        agents = self._sample_agents() if agents is None else self._check_layout(agents, "agents")
        pois = self._sample_pois() if pois is None else self._check_layout(pois, "pois")
        velocity = None
        if self.params.poi_speed > 0:
            given_velocity = given.get(("pois", "velocity"), None) if given is not None else None
            velocity = (
                self._sample_poi_velocity()
                if given_velocity is None
                else self._check_layout(given_velocity, "pois", "velocity")
            )
        knowledge = None
        if self._keeps_knowledge:
            knowledge = torch.zeros(
                self.n_envs, self.n_agents, self.n_agents, self.n_pois, device=self.device
            )
        heard = None
        if self._remembers:  # every start position is known (docs/design.md)
            heard = torch.cat([agents, torch.zeros_like(agents[..., :1])], -1)
            heard = heard.unsqueeze(1).expand(-1, self.n_agents, -1, -1).contiguous()
        rendezvous = agents.mean(1) if self._keeps_rendezvous else None  # the start centroid
        out = self._observe_reset(
            _reset_rows(tensordict), agents, pois, knowledge, heard, rendezvous
        )
        zeros = torch.zeros(self.n_envs, 1, dtype=torch.bool, device=self.device)
        out.update(
            step_count=torch.zeros(self.n_envs, 1, dtype=torch.int64, device=self.device),
            boundary_hit=zeros,
            done=zeros.clone(),
            terminated=zeros.clone(),
            truncated=zeros.clone(),
        )
        if velocity is not None:
            out["poi_velocity"] = velocity
        return self._pack(out)

    def _observe_reset(
        self,
        rows: torch.Tensor | None,
        agents: torch.Tensor,
        pois: torch.Tensor,
        knowledge: torch.Tensor | None,
        heard: torch.Tensor | None,
        rendezvous: torch.Tensor | None,
    ) -> dict[str, torch.Tensor]:
        """:meth:`_observe` of fresh episodes, agents [B, N, 2] and PoIs [B, M, 2] with no
        coverage yet; with ``rows`` (the envs a partial reset restarts) only those rows are
        computed and the others are zeros: TorchRL keeps the running episodes' own values there.
        Every env's layout is drawn either way, so the random stream does not depend on which
        envs restart."""
        if rows is not None:
            agents, pois = agents[rows], pois[rows]
            knowledge = None if knowledge is None else knowledge[rows]
            heard = None if heard is None else heard[rows]
            rendezvous = None if rendezvous is None else rendezvous[rows]
        out = self._observe(
            _batch_last(agents),
            _batch_last(pois),
            torch.zeros(self.n_pois, agents.shape[0], device=self.device),
            knowledge,
            heard,
            rendezvous,
        )
        if rows is None:
            return out
        full = {}
        for key, value in out.items():
            full[key] = value.new_zeros((self.n_envs, *value.shape[1:]))
            full[key][rows] = value
        return full

    def _check_layout(
        self, value: torch.Tensor, group: str, entry: str = "position"
    ) -> torch.Tensor:
        """A given reset entry ``(group, entry)`` [B, N or M, 2], checked, as float32 on the
        env's device (a copy)."""
        count = self.n_agents if group == "agents" else self.n_pois
        expected = (self.n_envs, count, 2)
        if tuple(value.shape) != expected:
            raise ValueError(
                f"reset layout ({group!r}, {entry!r}) has shape {tuple(value.shape)}, "
                f"expected {expected}."
            )
        if not torch.isfinite(value).all():
            raise ValueError(f"reset layout ({group!r}, {entry!r}) holds NaN or inf.")
        return value.to(self.device, torch.float32).clone()

    # ------------------------------------------------------------------ step
    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        with timeit("env/step"):  # a run's time split (trainers/timing.py)
            return self._step_untimed(tensordict)

    def _step_untimed(self, tensordict: TensorDictBase) -> TensorDictBase:
        action = tensordict.get(ACTION_KEY)
        self._check_action(action)
        moving = self.params.poi_speed > 0
        velocity = _batch_last(tensordict.get(("pois", "velocity"))) if moving else None
        knowledge = tensordict.get(KNOWLEDGE_KEY) if self._keeps_knowledge else None
        heard = tensordict.get(HEARD_KEY) if self._remembers else None
        rendezvous = tensordict.get(RENDEZVOUS_KEY) if self._keeps_rendezvous else None
        out = self._advance(
            _batch_last(tensordict.get(AGENT_POSITION_KEY)),
            _batch_last(action),
            _batch_last(tensordict.get(POI_POSITION_KEY)),
            tensordict.get(COVERAGE_KEY).t(),
            tensordict.get("step_count"),
            velocity,
            knowledge,
            heard,
            rendezvous,
        )
        return self._pack(out)

    def _advance_eager(
        self,
        xy: torch.Tensor,
        action: torch.Tensor,
        pois: torch.Tensor,
        coverage: torch.Tensor,
        step_count: torch.Tensor,
        velocity: torch.Tensor | None = None,
        knowledge: torch.Tensor | None = None,
        heard: torch.Tensor | None = None,
        rendezvous: torch.Tensor | None = None,
    ) -> dict[str, torch.Tensor]:
        """One step on batch-last tensors: agents [2, N, B], action [2, N, B], PoIs [2, M, B],
        coverage [M, B], step_count [B, 1] (and the PoIs' velocity [2, M, B] if they move, the
        agents' knowledge [B, N, N, M] under ``component`` or ``memory`` information, their
        last-heard positions [B, N, N, 3] under ``memory``, the team's rendezvous point [B, 2]
        with ``team_rendezvous``). Returns the output tensors by key."""
        p = self.params
        if velocity is not None:  # the PoIs move first; the agents sense them where they went
            pois, velocity = _reflect(pois + velocity * p.dt, velocity, p.workspace_size)
        new_xy = xy + action_to_displacement(action, p, dim=0)
        increment, own = self._coverage_increment(xy, new_xy, pois, knowledge is not None)
        coverage = coverage + increment
        if knowledge is not None:
            knowledge = information.add_own(knowledge, own.permute(2, 0, 1))
        step_count = step_count + 1
        if heard is not None:
            heard = information.hear_own(heard, new_xy.permute(2, 1, 0), step_count)
        out = self._observe(new_xy, pois, coverage, knowledge, heard, rendezvous, timed=True)
        if velocity is not None:
            out["poi_velocity"] = velocity.permute(2, 1, 0)
        lo, hi = self._bounds
        boundary_hit = ((new_xy.amin((0, 1)) < lo) | (new_xy.amax((0, 1)) > hi)).unsqueeze(-1)
        reward = out["coverage_rate"] * (p.coverage_reward * self.n_pois)
        if p.connectivity_penalty != 0:
            reward = torch.where(out["connected"], reward, reward + p.connectivity_penalty)
        terminated = boundary_hit
        if p.terminate_on_full_coverage:
            terminated = terminated | (out["coverage_rate"] >= 1.0)
        truncated = step_count >= p.max_steps
        out.update(
            step_count=step_count,
            boundary_hit=boundary_hit,
            reward=reward.unsqueeze(-1).expand(self.n_envs, self.n_agents, 1),
            terminated=terminated,
            truncated=truncated,
            done=terminated | truncated,
        )
        return out

    def _check_action(self, action: torch.Tensor) -> None:
        if torch.isfinite(action.sum()):  # one reduction; NaN and inf propagate to the sum
            return
        bad = (~torch.isfinite(action)).any(-1).nonzero()
        if len(bad):
            env, agent = bad[0].tolist()
            raise ValueError(
                f"non-finite action {action[env, agent].tolist()} for env {env}, agent {agent}."
            )

    def _coverage_increment(
        self, xy: torch.Tensor, new_xy: torch.Tensor, pois: torch.Tensor, per_agent: bool
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """dt * sum_i P(x_i, p_j) after the move (or at K substeps): [M, B]; with
        ``per_agent`` also each agent's own term dt P(x_i, p_j) [N, M, B] (else None).

        Eager, the [K N, M, B] temporaries live in two scratch buffers reused every step: fresh
        megabyte-sized allocations cost more than the arithmetic (page faults on CPU). Under
        ``torch.compile`` they are fresh: the arithmetic fuses into one loop, where writing the
        buffers would store every temporary.
        """
        p = self.params
        k = p.coverage_substeps
        if k == 1:
            pts = new_xy  # [2, N, B]
        else:
            pts = (xy.unsqueeze(1) + self._substep_fractions * (new_xy - xy).unsqueeze(1)).flatten(
                1, 2
            )  # [2, K N, B]
        if torch.compiler.is_compiling():
            l2 = dy = None  # fresh temporaries
        else:
            shape = (pts.shape[1], self.n_pois, pts.shape[2])
            if self._scratch is None or self._scratch[0].shape != shape:
                self._scratch = (pts.new_empty(shape), pts.new_empty(shape))
            l2, dy = self._scratch
        l2 = torch.sub(pts[0].unsqueeze(1), pois[0].unsqueeze(0), out=l2)
        dy = torch.sub(pts[1].unsqueeze(1), pois[1].unsqueeze(0), out=dy)
        l2.mul_(l2).addcmul_(dy, dy)  # squared distance l
        quality = geometry.sensing_quality_(l2, p.sensing_radius, p.peak_sensing)
        own = None
        if per_agent:
            own = quality.view(k, self.n_agents, self.n_pois, -1).sum(0).mul_(p.dt / k)
        return quality.sum(0).mul_(p.dt / k), own

    def _connectivity(self, xy: torch.Tensor) -> tuple[torch.Tensor | None, torch.Tensor]:
        """lambda2 [B, 1] (float32; None where not reported) and connected [B, 1] of agents
        laid out [2, N, B]. Above the lookup table's size, without ``report_lambda2``, the
        flag comes from a graph search (:func:`effcov.geometry.edges_connected`)."""
        n, b = self.n_agents, xy.shape[-1]
        if n == 1:
            lam = torch.zeros(b, 1, device=self.device)
            return lam, torch.ones(b, 1, dtype=torch.bool, device=self.device)
        if self._use_table:
            d = xy.index_select(1, self._pairs[0]).sub_(xy.index_select(1, self._pairs[1]))
            sq = d[0].square_().add_(d[1].square_())  # [P, B]
            edges = sq.le_(self.params.comm_range**2)  # 0/1 in place: a bool compare is slower
            code = torch.mm(self._edge_weights, edges).squeeze(0).long()  # [B]
            lam = self._lambda2_table[code].unsqueeze(-1)
        elif not self._report_lambda2:
            edges = geometry.range_edges(xy, self.params.comm_range)
            return None, geometry.edges_connected(edges, self._shift_pairs, n).unsqueeze(-1)
        else:
            adj = geometry.adjacency(xy.permute(2, 1, 0), self.params.comm_range)
            lam = geometry.lambda2_eig(adj).float().unsqueeze(-1)
        return lam, geometry.is_connected(lam, n)

    def _observe(
        self,
        xy: torch.Tensor,
        pois: torch.Tensor,
        coverage: torch.Tensor,
        knowledge: torch.Tensor | None = None,
        heard: torch.Tensor | None = None,
        rendezvous: torch.Tensor | None = None,
        timed: bool = False,
    ) -> dict[str, torch.Tensor]:
        """What the agents and the critic see of agents [2, N, B], PoIs [2, M, B] and
        coverage [M, B] (and, under ``component`` or ``memory`` information, the agents'
        knowledge [B, N, N, M] and, under ``memory``, their last-heard positions
        [B, N, N, 3], before this step's exchange; with ``team_rendezvous``, the team's
        rendezvous point [B, 2] before this step): the tensors of reset's and step's output, by
        key. With ``timed`` (a step's) the exchange over links and the observation features are
        timed as ``env/exchange`` and ``env/observation`` (a run's time split)."""
        n_covered = (coverage >= self._desired_col).sum(0, dtype=torch.float32)  # [B]
        lam, connected = self._connectivity(xy)
        agent_pos = xy.permute(2, 1, 0)  # [B, N, 2] views of the batch-last tensors
        if rendezvous is not None:  # a connected team meets at its centroid
            rendezvous = torch.where(connected, agent_pos.mean(1), rendezvous)
        poi_pos = pois.permute(2, 1, 0)
        members = known_pos = None
        if knowledge is None:
            remaining = (self._desired_col - coverage).clamp_min(0.0)  # max(E*_j - E_j, 0)
            deficit = (remaining / self._desired_col).t()  # [B, M]
            remaining = remaining.t()
        else:  # each agent's own belief [B, N, M], after its component's exchange
            with _timed("env/exchange", timed):
                members, knowledge, believed, heard = information.exchange(
                    agent_pos,
                    connected.squeeze(-1),
                    self.params.comm_range,
                    knowledge,
                    coverage.t(),
                    heard,
                )
            desired = self._desired_col.squeeze(-1)
            remaining = (desired - believed).clamp_min(0.0)
            deficit = remaining / desired
        if heard is not None:  # the whole team, where each agent last heard of it
            known_pos = heard[..., :2]
            members = torch.ones_like(members)
        b = xy.shape[-1]
        state = [xy.transpose(0, 1).reshape(-1, b), coverage]
        if self.params.state == "positions_coverage_pois":
            state.append(pois.transpose(0, 1).reshape(-1, b))
        with _timed("env/observation", timed):
            shared = None if knowledge is None else connected.squeeze(-1)  # one view a team
            views = (agent_pos, poi_pos, deficit, remaining, members, known_pos, rendezvous)
            observation = observe(self.params, *views, shared=shared)
        return {
            "position": agent_pos,
            "observation": observation,
            **({} if knowledge is None else {"knowledge": knowledge}),
            **({} if heard is None else {"heard": heard}),
            **({} if rendezvous is None else {RENDEZVOUS_KEY: rendezvous}),
            "poi_position": poi_pos,
            "coverage": coverage.t(),
            STATE_KEY: torch.cat(state, 0).t(),  # (x_0, y_0, x_1, ...), E_j, (PoIs)
            **({} if lam is None else {"lambda2": lam}),
            "connected": connected,
            "coverage_rate": (n_covered / self.n_pois).unsqueeze(-1),
        }

    def _pack(self, out: dict[str, torch.Tensor]) -> TensorDict:
        """The output tensordict of reset and step from :meth:`_observe`'s tensors and more."""
        b, n, m = self.n_envs, self.n_agents, self.n_pois
        agents = {"position": out.pop("position"), "observation": out.pop("observation")}
        for key in ("knowledge", "heard"):
            if key in out:
                agents[key] = out.pop(key)
        if "reward" in out:
            agents["reward"] = out.pop("reward")
        pois = {"position": out.pop("poi_position"), "coverage": out.pop("coverage")}
        if "poi_velocity" in out:
            pois["velocity"] = out.pop("poi_velocity")
        out["agents"] = TensorDict._new_unsafe(
            agents, batch_size=torch.Size((b, n)), device=self.device
        )
        out["pois"] = TensorDict._new_unsafe(
            pois, batch_size=torch.Size((b, m)), device=self.device
        )
        return TensorDict._new_unsafe(out, batch_size=torch.Size((b,)), device=self.device)


def _reflect(
    position: torch.Tensor, velocity: torch.Tensor, size: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Positions folded back into [0, size] (one reflection: a step is shorter than ``size``)
    and the velocity components reversed where they reflected."""
    low, high = position < 0, position > size
    position = torch.where(low, -position, torch.where(high, 2 * size - position, position))
    return position, torch.where(low | high, -velocity, velocity)


def _reset_rows(tensordict: TensorDictBase | None) -> torch.Tensor | None:
    """The envs a partial reset restarts (indices), or None when every env does."""
    mask = None if tensordict is None else tensordict.get("_reset", None)
    if mask is None:
        return None
    mask = mask.reshape(-1)
    return None if bool(mask.all()) else mask.nonzero().squeeze(-1)


def _timed(name: str, on: bool):
    """TorchRL's ``timeit(name)``, or nothing when not ``on`` or while ``torch.compile``
    traces the step."""
    if not on or torch.compiler.is_compiling():
        return contextlib.nullcontext()
    return timeit(name)


def _batch_last(x: torch.Tensor) -> torch.Tensor:
    """[B, K, 2] -> contiguous [2, K, B] (free when ``x`` is already such a view)."""
    return x.permute(2, 1, 0).contiguous()
