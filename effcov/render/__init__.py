"""Pictures of the task like the paper's Fig. 1: one env's state as an RGB frame, episodes as GIFs.

A frame shows the workspace W (solid square), the virtual boundary (dashed square), the PoIs
coloured by their coverage progress min(E_j / E*_j, 1) (covered ones drawn as stars), each
agent's sensing disk of radius r, the communication links between agents within R, the
agents' trails, and a title with the step, the coverage rate and whether the team is connected.

The view is the workspace plus a margin, grown (kept square) to hold every agent, its sensing
disk and its trail: the whole virtual boundary shows only when an agent goes out there.

Drawing reuses one matplotlib ``Figure`` on the Agg canvas (no pyplot, no global state) and
only updates its artists from frame to frame, so a 120-step episode renders in a few seconds.
Run ``python -m effcov.render --out episode.gif`` for a random-policy episode.

:mod:`~effcov.render.frame` draws one state (:class:`FrameRenderer`, :func:`render_frame`),
:mod:`~effcov.render.episode` draws rollouts and writes PNG/GIF files, ``__main__`` is the CLI.
"""

from effcov.render.episode import render_rollout, save_gif, save_png
from effcov.render.frame import DEFAULT_SIZE_PX, FrameRenderer, render_frame, view_limits

__all__ = [
    "DEFAULT_SIZE_PX",
    "FrameRenderer",
    "render_frame",
    "render_rollout",
    "save_gif",
    "save_png",
    "view_limits",
]
