"""One env's state as an RGB frame, like the paper's Fig. 1 (see :mod:`effcov.render`)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection, LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle
from tensordict import TensorDictBase

from effcov import geometry
from effcov.keys import AGENT_POSITION_KEY, COVERAGE_KEY, POI_POSITION_KEY
from effcov.params import TaskParams

DEFAULT_SIZE_PX = 480
"""Default frame size in pixels (width and height)."""


class _State(NamedTuple):
    """One env's state as numpy arrays."""

    agents: np.ndarray  # [N, 2]
    pois: np.ndarray  # [M, 2]
    coverage: np.ndarray  # [M], E_j
    step: int | None
    connected: bool | None  # None: computed from the positions


def view_limits(
    params: TaskParams, points: np.ndarray | None = None, margin: float | None = None
) -> tuple[float, float, float, float]:
    """The square view of a frame: the workspace plus a margin, grown to hold ``points``.

    Each point gets room for a sensing disk of radius r around it, so an agent outside the
    workspace is drawn whole; the view stays square (equal aspect, a constant frame layout).

    Args:
        params (TaskParams): the task (``env.params``).
        points (array-like, optional): positions [..., 2] to include (agents, trails).
        margin (float, optional): room around the workspace. Defaults to
            ``max(sensing_radius, 0.1 * workspace_size)``.

    Returns:
        ``(x_min, x_max, y_min, y_max)``.

    Examples:
        >>> from effcov import TaskParams
        >>> view_limits(TaskParams())
        (-1.0, 11.0, -1.0, 11.0)
        >>> [round(v, 2) for v in view_limits(TaskParams(), np.array([[-5.0, 5.0]]))]
        [-5.8, 11.0, -3.4, 13.4]
    """
    w = params.workspace_size
    m = max(params.sensing_radius, 0.1 * w) if margin is None else margin
    lo = np.array([-m, -m], dtype=np.float64)
    hi = np.array([w + m, w + m], dtype=np.float64)
    if points is not None:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.isfinite(pts).all(-1)]
        if len(pts):
            r = params.sensing_radius
            lo = np.minimum(lo, pts.min(0) - r)
            hi = np.maximum(hi, pts.max(0) + r)
    half = (hi - lo).max() / 2
    centre = (lo + hi) / 2
    return (
        float(centre[0] - half),
        float(centre[0] + half),
        float(centre[1] - half),
        float(centre[1] + half),
    )


class FrameRenderer:
    """Draws states of one task on a reused matplotlib figure, returning RGB frames.

    Building the figure costs tens of milliseconds; a frame then only moves the artists and
    redraws the Agg canvas. Use one renderer for many frames (:func:`render_rollout` does).

    Args:
        params (TaskParams): the task (``env.params``): sizes, radii, E*.

    Keyword Args:
        size_px (int or (int, int)): frame width and height in pixels (an int: a square).
            Defaults to :data:`DEFAULT_SIZE_PX`.
        dpi (int): resolution of the figure (sets the size of text and lines relative to
            the frame). Defaults to 100.
        cmap (str): matplotlib colormap of the PoIs' coverage progress. Defaults to
            ``"viridis"``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(1, seed=0)
        >>> renderer = FrameRenderer(env.params, size_px=240)
        >>> renderer(env.reset()).shape
        (240, 240, 3)
    """

    def __init__(
        self,
        params: TaskParams,
        *,
        size_px: int | tuple[int, int] = DEFAULT_SIZE_PX,
        dpi: int = 100,
        cmap: str = "viridis",
    ) -> None:
        self.params = params
        width, height = (size_px, size_px) if isinstance(size_px, int) else size_px
        if width < 32 or height < 32:
            raise ValueError(f"size_px={size_px!r} must be at least 32 pixels each way.")
        self.size_px = (int(width), int(height))
        self.figure = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        self._canvas = FigureCanvasAgg(self.figure)
        self._build(cmap)

    # ------------------------------------------------------------------ figure
    def _build(self, cmap: str) -> None:
        p = self.params
        n = p.n_agents
        fig = self.figure
        # A square plot (equal aspect) and a colorbar of its height, in fixed places.
        width, height = self.size_px
        side = min(0.84 * height, 0.74 * width)
        left, bottom = 0.09 * width, 0.07 * height + (0.84 * height - side) / 2
        ax = fig.add_axes((left / width, bottom / height, side / width, side / height))
        cax = fig.add_axes(
            ((left + side + 0.03 * width) / width, bottom / height, 0.03, side / height)
        )
        ax.set_aspect("equal", adjustable="box")
        ax.tick_params(labelsize=7)
        self.axes = ax

        w = p.workspace_size
        ax.add_patch(Rectangle((0.0, 0.0), w, w, facecolor="#f4f4f4", edgecolor="black", lw=1.2))
        lo = w / 2 - p.boundary_size / 2
        ax.add_patch(
            Rectangle(
                (lo, lo),
                p.boundary_size,
                p.boundary_size,
                fill=False,
                edgecolor="dimgrey",
                linestyle="--",
                lw=1.0,
            )
        )

        colours = colormaps["tab10"](np.arange(n) % 10)
        disk_faces = colours.copy()
        disk_faces[:, 3] = 0.15
        empty = np.empty((0, 2))
        self._trails = LineCollection([], colors=colours, linewidths=1.0, alpha=0.7, zorder=2)
        self._links = LineCollection([], colors="#222222", linewidths=1.5, zorder=3)
        self._disks = EllipseCollection(
            np.full(n, 2 * p.sensing_radius),
            np.full(n, 2 * p.sensing_radius),
            np.zeros(n),
            units="xy",
            offsets=np.zeros((n, 2)),
            offset_transform=ax.transData,
            facecolors=disk_faces,
            edgecolors=colours,
            linewidths=0.8,
            zorder=2,
        )
        norm = Normalize(0.0, 1.0)
        self._pois = ax.scatter(
            empty[:, 0],
            empty[:, 1],
            c=[],
            cmap=cmap,
            norm=norm,
            s=22,
            marker="o",
            edgecolors="black",
            linewidths=0.4,
            zorder=4,
        )
        self._covered = ax.scatter(
            empty[:, 0],
            empty[:, 1],
            s=70,
            marker="*",
            color=colormaps[cmap](1.0),
            edgecolors="black",
            linewidths=0.5,
            zorder=4,
        )
        self._agents = ax.scatter(
            np.zeros(n),
            np.zeros(n),
            s=46,
            marker="o",
            color=colours,
            edgecolors="black",
            linewidths=0.8,
            zorder=5,
        )
        for artist in (self._trails, self._links, self._disks):
            ax.add_collection(artist, autolim=False)
        bar = fig.colorbar(self._pois, cax=cax)
        bar.set_label("PoI coverage min(E/E*, 1)   (\u2605 covered)", fontsize=7)
        bar.ax.tick_params(labelsize=7)
        self._title = ax.set_title("", fontsize=8)
        # Blitting: the frame's static part (axes, ticks, squares, colorbar) is drawn once per
        # view and copied; a frame restores it and draws only these artists on top.
        self._dynamic = (
            self._trails,
            self._disks,
            self._links,
            self._pois,
            self._covered,
            self._agents,
            self._title,
        )
        for artist in self._dynamic:
            artist.set_animated(True)
        self._background = None
        self._background_view = None
        self._desired = np.asarray(p.desired_coverage_list, dtype=np.float64)
        self._bounds = (lo, lo + p.boundary_size)

    @property
    def title(self) -> str:
        """The title of the last frame drawn (step, coverage rate, connectivity)."""
        return self._title.get_text()

    # ------------------------------------------------------------------ frames
    def __call__(
        self,
        td: TensorDictBase,
        env_index: int = 0,
        trail: np.ndarray | torch.Tensor | None = None,
        view: tuple[float, float, float, float] | None = None,
    ) -> np.ndarray:
        """The frame of one env of ``td`` (see :func:`render_frame`)."""
        return self._draw(_state_of(td, env_index), trail=trail, view=view)

    def _draw(
        self,
        state: _State,
        trail: np.ndarray | torch.Tensor | None = None,
        view: tuple[float, float, float, float] | None = None,
    ) -> np.ndarray:
        """The frame of one env's state given as arrays."""
        p = self.params
        agents = state.agents
        if trail is not None:
            trail = _numpy(trail).reshape(-1, p.n_agents, 2)
        if view is None:
            view = view_limits(
                p, agents if trail is None else np.concatenate([trail, agents[None]])
            )
        view = tuple(float(v) for v in view)

        progress = np.minimum(state.coverage / self._desired, 1.0)
        covered = state.coverage >= self._desired
        self._pois.set_offsets(state.pois[~covered])
        self._pois.set_array(progress[~covered])
        self._covered.set_offsets(state.pois[covered])

        self._agents.set_offsets(agents)
        self._disks.set_offsets(agents)
        if trail is None or len(trail) == 0:
            self._trails.set_segments([])
        else:
            path = np.concatenate([trail, agents[None]])  # [T + 1, N, 2]
            self._trails.set_segments([path[:, i] for i in range(p.n_agents)])
        adj = geometry.adjacency(torch.from_numpy(agents).float(), p.comm_range)  # as the env
        i, k = np.nonzero(np.triu(adj.numpy(), 1))
        self._links.set_segments(np.stack([agents[i], agents[k]], 1))

        connected = state.connected
        if connected is None:
            lam = geometry.lambda2(adj)
            connected = bool(geometry.is_connected(lam, p.n_agents))
        n_covered = int(covered.sum())
        parts = [] if state.step is None else [f"step {state.step}"]
        parts.append(f"coverage {n_covered / len(covered):.0%} ({n_covered}/{len(covered)})")
        parts.append("connected" if connected else "DISCONNECTED")
        lo, hi = self._bounds
        if (agents < lo).any() or (agents > hi).any():
            parts.append("boundary hit")
        self._title.set_text("  |  ".join(parts))
        self._title.set_color("black" if connected else "firebrick")

        if view != self._background_view:
            self.axes.set_xlim(view[0], view[1])
            self.axes.set_ylim(view[2], view[3])
            self._canvas.draw()  # everything but the animated artists
            self._background = self._canvas.copy_from_bbox(self.figure.bbox)
            self._background_view = view
        else:
            self._canvas.restore_region(self._background)
        for artist in self._dynamic:
            self.figure.draw_artist(artist)
        return np.asarray(self._canvas.buffer_rgba())[..., :3].copy()


def render_frame(
    td: TensorDictBase,
    params: TaskParams,
    env_index: int = 0,
    trail: np.ndarray | torch.Tensor | None = None,
    size_px: int | tuple[int, int] = DEFAULT_SIZE_PX,
    *,
    view: tuple[float, float, float, float] | None = None,
) -> np.ndarray:
    """Draw one env's state like the paper's Fig. 1, as an RGB image.

    Builds a :class:`FrameRenderer` for this one frame; to draw many frames, build one
    renderer and call it (much faster), or use :func:`render_rollout`.

    Args:
        td (TensorDictBase): a state of the env, with ``("agents", "position")``,
            ``("pois", "position")`` and ``("pois", "coverage")`` (and, if present,
            ``step_count`` and ``connected``): ``env.reset()``'s output, a step's ``"next"``,
            batched [B] or unbatched.
        params (TaskParams): the task (``env.params``).
        env_index (int): which env of the batch. Ignored if ``td`` is unbatched. Defaults
            to 0.
        trail (array-like, optional): the agents' previous positions [T, N, 2], oldest
            first, drawn as a line up to the current position.
        size_px (int or (int, int)): width and height in pixels (an int: a square). Defaults
            to :data:`DEFAULT_SIZE_PX`.

    Keyword Args:
        view (tuple, optional): ``(x_min, x_max, y_min, y_max)``. Defaults to
            :func:`view_limits` of the agents and the trail.

    Returns:
        ``np.ndarray`` of dtype uint8 and shape [H, W, 3].

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(2, seed=0)
        >>> frame = render_frame(env.reset(), env.params, env_index=1, size_px=320)
        >>> frame.shape, frame.dtype
        ((320, 320, 3), dtype('uint8'))
    """
    return FrameRenderer(params, size_px=size_px)(td, env_index, trail=trail, view=view)


def _numpy(x: np.ndarray | torch.Tensor) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def _arrays(td: TensorDictBase) -> _State:
    """The state's arrays of a tensordict, with its batch dims leading (``None`` if absent)."""
    step = td.get("step_count", None)
    connected = td.get("connected", None)
    return _State(
        agents=_numpy(td.get(AGENT_POSITION_KEY)).astype(np.float64),
        pois=_numpy(td.get(POI_POSITION_KEY)).astype(np.float64),
        coverage=_numpy(td.get(COVERAGE_KEY)).astype(np.float64),
        step=None if step is None else _numpy(step).reshape(*td.shape, -1)[..., 0],
        connected=None if connected is None else _numpy(connected).reshape(*td.shape, -1)[..., 0],
    )


def _pick(arrays: _State, index: int) -> _State:
    """Entry ``index`` of batched state arrays, as one state."""
    return _State(
        agents=arrays.agents[index],
        pois=arrays.pois[index],
        coverage=arrays.coverage[index],
        step=None if arrays.step is None else int(arrays.step[index]),
        connected=None if arrays.connected is None else bool(arrays.connected[index]),
    )


def _state_of(td: TensorDictBase, env_index: int) -> _State:
    if td.batch_dims == 0:
        return _pick(_arrays(td.unsqueeze(0)), 0)
    if td.batch_dims != 1:
        raise ValueError(
            f"td of shape {tuple(td.shape)}: expected one env batch dim (use render_rollout "
            "for rollouts)."
        )
    return _pick(_arrays(td), env_index)
