"""Episodes of a rollout as frames, and frames as PNG and GIF files (written atomically)."""

from __future__ import annotations

import os
from collections.abc import Sequence

import numpy as np
from tensordict import TensorDictBase

from effcov.files import atomic_path
from effcov.params import TaskParams
from effcov.render.frame import (
    DEFAULT_SIZE_PX,
    FrameRenderer,
    _arrays,
    _numpy,
    _pick,
    _State,
    view_limits,
)


def render_rollout(
    rollout_td: TensorDictBase,
    params: TaskParams,
    env_index: int = 0,
    every: int = 1,
    size_px: int | tuple[int, int] = DEFAULT_SIZE_PX,
) -> list[np.ndarray]:
    """Draw an episode of a TorchRL rollout, one frame per state.

    The states are the root keys before the first step, then the ``"next"`` keys after each
    step; a step that is done ends an episode and the next one starts from the root keys
    (rollouts with ``break_when_any_done=False``). Trails are the positions so far in the
    current episode; the view is fixed for the whole rollout (:func:`view_limits` of every
    position), so frames don't jump.

    Args:
        rollout_td (TensorDictBase): ``env.rollout(...)``'s output, of shape [B, T] (or [T]).
        params (TaskParams): the task (``env.params``).
        env_index (int): which env of the batch. Defaults to 0.
        every (int): keep every ``every``-th state (the last one is always kept). Defaults
            to 1.
        size_px (int or (int, int)): width and height in pixels. Defaults to
            :data:`DEFAULT_SIZE_PX`.

    Returns:
        a list of uint8 frames [H, W, 3]: ``T + 1`` of them for one episode and ``every=1``.

    Examples:
        >>> from effcov import EffectiveCoverageEnv
        >>> env = EffectiveCoverageEnv(2, seed=0)
        >>> frames = render_rollout(env.rollout(4), env.params, env_index=1, size_px=240)
        >>> len(frames), frames[0].shape
        (5, (240, 240, 3))
    """
    if every < 1:
        raise ValueError(f"every={every!r} must be >= 1.")
    td = rollout_td[env_index] if rollout_td.batch_dims >= 2 else rollout_td
    if td.batch_dims != 1:
        raise ValueError(f"rollout_td of shape {tuple(rollout_td.shape)}: expected [B, T] or [T].")
    before = _arrays(td.exclude("next"))
    after = _arrays(td.get("next"))
    done = td.get(("next", "done"), None)
    done = np.zeros(td.shape[0], bool) if done is None else _numpy(done).reshape(-1)

    states: list[_State] = []
    starts: list[int] = []  # index in `states` where each state's episode began
    for t in range(td.shape[0]):
        if t == 0 or done[t - 1]:
            states.append(_pick(before, t))
            starts.append(len(states) - 1)
        states.append(_pick(after, t))
        starts.append(starts[-1])
    keep = list(range(0, len(states), every))
    if keep[-1] != len(states) - 1:
        keep.append(len(states) - 1)

    positions = np.stack([s.agents for s in states])  # [S, N, 2]
    view = view_limits(params, positions)
    renderer = FrameRenderer(params, size_px=size_px)
    return [renderer._draw(states[i], trail=positions[starts[i] : i], view=view) for i in keep]


def save_png(frame: np.ndarray, path: str | os.PathLike) -> None:
    """Write an RGB frame as a PNG file, atomically (a temp file, then ``os.replace``).

    Args:
        frame (np.ndarray): uint8 [H, W, 3].
        path (str or PathLike): where to write; its folder is created if missing.

    Examples:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "black.png")
        >>> save_png(np.zeros((8, 8, 3), np.uint8), path)
    """
    from PIL import Image

    with atomic_path(path) as tmp:
        Image.fromarray(_check_frame(frame)).save(tmp, format="PNG")


def save_gif(frames: Sequence[np.ndarray], path: str | os.PathLike, fps: float = 10.0) -> None:
    """Write RGB frames as a looping GIF, atomically (a temp file, then ``os.replace``).

    All frames share one 256-colour palette taken from a few of them, without dithering: for
    these flat-colour plots that is exact enough, ten times faster than a palette per frame
    and a quarter of the size. Pillow merges consecutive identical frames into one longer
    frame.

    Args:
        frames (sequence of np.ndarray): uint8 [H, W, 3] each, all the same shape.
        path (str or PathLike): where to write; its folder is created if missing.
        fps (float): frames per second. Defaults to 10.

    Examples:
        >>> import tempfile, os
        >>> path = os.path.join(tempfile.mkdtemp(), "fade.gif")
        >>> save_gif([np.full((8, 8, 3), v, np.uint8) for v in (0, 128, 255)], path, fps=5)
    """
    from PIL import Image

    if len(frames) == 0:
        raise ValueError("save_gif needs at least one frame.")
    if fps <= 0:
        raise ValueError(f"fps={fps!r} must be > 0.")
    frames = [_check_frame(f) for f in frames]
    if any(f.shape != frames[0].shape for f in frames):
        raise ValueError("save_gif needs frames of one shape.")
    n = len(frames)
    samples = sorted({0, n // 3, (2 * n) // 3, n - 1})
    mosaic = Image.fromarray(np.concatenate([frames[i] for i in samples], 0))
    palette = mosaic.quantize(256, method=Image.Quantize.MEDIANCUT)
    images = [
        Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    with atomic_path(path) as tmp:
        images[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=max(int(round(1000 / fps)), 10),
            loop=0,
        )


def _check_frame(frame: np.ndarray) -> np.ndarray:
    frame = np.asarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[-1] != 3:
        raise ValueError(
            f"a frame must be uint8 [H, W, 3], got {frame.dtype} {tuple(frame.shape)}."
        )
    return frame
