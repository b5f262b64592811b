"""Rendering: frames like the paper's Fig. 1, PNG/GIF files, the CLI, the zoom."""

from __future__ import annotations

import re

import numpy as np
import pytest
import torch
from PIL import Image
from tensordict import TensorDict

from effcov import EffectiveCoverageEnv
from effcov.render import (
    FrameRenderer,
    render_frame,
    render_rollout,
    save_gif,
    save_png,
    view_limits,
)
from effcov.render.__main__ import main

SIZE = 200


@pytest.fixture(scope="module")
def env() -> EffectiveCoverageEnv:
    return EffectiveCoverageEnv(2, seed=0)


def _n_colours(frame: np.ndarray) -> int:
    return len(np.unique(frame.reshape(-1, 3), axis=0))


def test_frame_is_rgb_uint8_of_the_requested_size_and_not_blank(env):
    frame = render_frame(env.reset(), env.params, env_index=1, size_px=(SIZE, SIZE + 40))
    assert frame.shape == (SIZE + 40, SIZE, 3)
    assert frame.dtype == np.uint8
    assert _n_colours(frame) > 20  # PoI colours, disks, text, colorbar


def _start_at(env: EffectiveCoverageEnv, agents: list[list[float]]) -> TensorDict:
    position = torch.tensor([agents])
    group = TensorDict({"position": position}, batch_size=position.shape[:2])
    return env.reset(TensorDict({"agents": group}, batch_size=[1]))


def test_frame_links_agents_within_comm_range_and_draws_trails():
    env = EffectiveCoverageEnv(1, seed=0)
    line = [[4.0, 5.0], [5.0, 5.0], [6.0, 5.0], [7.0, 5.0]]  # spacing 1, R = 2
    td = _start_at(env, line)
    renderer = FrameRenderer(env.params, size_px=SIZE)
    view = view_limits(env.params)
    plain = renderer(td, view=view)
    assert len(renderer._links.get_segments()) == 5  # all pairs but the 3-apart one
    assert renderer.title.endswith("connected")
    trail = torch.tensor(line).expand(3, 4, 2) + torch.tensor([0.0, 2.0])
    with_trail = renderer(td, trail=trail, view=view)
    assert (plain != with_trail).any()
    np.testing.assert_array_equal(renderer(td, view=view), plain)  # nothing left behind


def test_connectivity_in_the_title_follows_the_positions():
    env = EffectiveCoverageEnv(1, seed=0, n_agents=2)
    params = env.params
    renderer = FrameRenderer(params, size_px=SIZE)
    td = env.reset().exclude("connected")  # then computed from the positions
    renderer(td.update({("agents", "position"): torch.tensor([[[1.0, 1.0], [2.0, 1.0]]])}))
    assert renderer.title.endswith("connected") and "DISCONNECTED" not in renderer.title
    renderer(td.update({("agents", "position"): torch.tensor([[[1.0, 1.0], [9.0, 1.0]]])}))
    assert "DISCONNECTED" in renderer.title


def test_view_is_the_workspace_with_a_margin_when_agents_are_inside():
    params = EffectiveCoverageEnv(1, seed=0).params
    x0, x1, y0, y1 = view_limits(params, np.array([[5.0, 5.0], [9.5, 0.5]]))
    w = params.workspace_size
    assert x0 < 0 < w < x1 and y0 < 0 < w < y1
    assert x1 - x0 == pytest.approx(y1 - y0)
    assert x1 - x0 < w + 4  # not the 30 x 30 boundary


def test_view_zooms_out_to_include_an_agent_outside_the_workspace():
    env = EffectiveCoverageEnv(1, seed=0)
    far = [[-6.0, 17.0], [5.0, 5.0], [5.5, 5.0], [6.0, 5.0]]
    td = _start_at(env, far)
    x0, x1, y0, y1 = view_limits(env.params, np.array(far))
    r = env.params.sensing_radius
    assert x0 <= -6.0 - r and y1 >= 17.0 + r  # the agent and its sensing disk
    assert x1 >= env.params.workspace_size and y0 <= 0.0  # the workspace stays in view
    renderer = FrameRenderer(env.params, size_px=SIZE)
    renderer(td)
    assert renderer.axes.get_xlim() == pytest.approx((x0, x1))
    assert renderer.axes.get_ylim() == pytest.approx((y0, y1))
    assert "boundary hit" not in renderer.title  # -6 is inside [-10, 20]


def test_render_rollout_draws_every_state_of_the_episode(env):
    rollout = env.rollout(6)
    frames = render_rollout(rollout, env.params, env_index=1, size_px=SIZE)
    assert len(frames) == 7  # the reset state and one per step
    assert all(f.shape == (SIZE, SIZE, 3) for f in frames)
    assert (frames[0] != frames[-1]).any()
    assert len(render_rollout(rollout, env.params, every=4, size_px=SIZE)) == 3  # 0, 4, 6


def test_render_rollout_restarts_trails_after_an_automatic_reset():
    env = EffectiveCoverageEnv(1, seed=0, max_steps=2)
    rollout = env.rollout(4, break_when_any_done=False)
    frames = render_rollout(rollout, env.params, size_px=SIZE)
    assert len(frames) == 6  # (reset, 2 steps) twice
    # the states: reset 0, step 1, step 2 (truncated), reset 1, step 3, step 4
    states = [rollout[:, 0].exclude("next"), *(rollout[:, t]["next"] for t in (0, 1))]
    states += [rollout[:, 2].exclude("next"), *(rollout[:, t]["next"] for t in (2, 3))]
    positions = torch.cat([s["agents", "position"] for s in states]).numpy()  # [6, N, 2]
    view = view_limits(env.params, positions)
    renderer = FrameRenderer(env.params, size_px=SIZE)
    # the second episode's frames trail only its own states, none of the first episode's
    for i, start in ((1, 0), (2, 0), (3, 3), (4, 3), (5, 3)):
        expected = renderer(states[i], trail=positions[start:i] if i > start else None, view=view)
        np.testing.assert_array_equal(frames[i], expected, err_msg=f"frame {i}")
    carried_on = renderer(states[4], trail=positions[:4], view=view)
    assert (frames[4] != carried_on).any()


def test_png_and_gif_files_can_be_read_back(tmp_path, env):
    frames = render_rollout(env.rollout(3), env.params, size_px=SIZE)
    save_png(frames[-1], tmp_path / "last.png")
    save_gif(frames, tmp_path / "episode.gif", fps=5)
    with Image.open(tmp_path / "last.png") as png:
        assert png.size == (SIZE, SIZE)
        np.testing.assert_array_equal(np.asarray(png.convert("RGB")), frames[-1])
    with Image.open(tmp_path / "episode.gif") as gif:
        assert gif.n_frames == len(frames) == 4
        assert gif.size == (SIZE, SIZE)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["episode.gif", "last.png"]  # no temp


def test_save_gif_rejects_frames_of_other_shapes(tmp_path):
    frames = [np.zeros((8, 8, 3), np.uint8), np.zeros((8, 9, 3), np.uint8)]
    with pytest.raises(ValueError, match="one shape"):
        save_gif(frames, tmp_path / "bad.gif")
    assert list(tmp_path.iterdir()) == []


def test_cli_writes_a_gif_and_the_last_frame(tmp_path):
    gif, png = tmp_path / "episode.gif", tmp_path / "last.png"
    argv = ["--out", str(gif), "--png", str(png), "--steps", "3", "--size", "160"]
    frames = main([*argv, "--n-agents", "3", "--n-pois", "7", "--seed", "1"])
    assert len(frames) == 4
    with Image.open(gif) as image:
        assert image.n_frames == 4
    with Image.open(png) as image:
        assert image.size == (160, 160)
        np.testing.assert_array_equal(np.asarray(image.convert("RGB")), frames[-1])
    assert frames[0].shape == (160, 160, 3) and (frames[0] != frames[-1]).any()
    again = main([*argv, "--n-agents", "3", "--n-pois", "7", "--seed", "1"])
    assert all((a == b).all() for a, b in zip(frames, again, strict=True))  # reproducible


@pytest.mark.parametrize(
    "args,message",
    [
        (["--every", "0"], "--every 0 must be >= 1"),
        (["--fps", "0"], "--fps 0.0 must be > 0"),
        (["--size", "8"], "--size 8 at least 32"),
        (["--seed", "-1"], "--seed -1 must be an integer"),
    ],
)
def test_cli_names_a_bad_argument_before_simulating(tmp_path, args, message):
    with pytest.raises(SystemExit, match=re.escape(message)):
        main(["--out", str(tmp_path / "e.gif"), *args])
    assert list(tmp_path.iterdir()) == []
