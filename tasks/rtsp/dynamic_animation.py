"""An animation of a d-Cluster-RTSP run (``ompl-tamp rtsp --dynamic ... --gif``): the task points
coloured by cluster (filled once visited), the arm's tool path so far and the obstacle with its
recent track, in 3-D (matplotlib), each frame at the simulated time of the run.

The frames come from the run's recorded trace (:attr:`DynamicResult.trace_t`, every
``trace_period_s``), at most ``max_frames`` spread evenly over it; the file is written by the
project's one animation writer, :func:`robots.plot2d.write_animation` (GIF through Pillow, MP4
through ffmpeg).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.plot2d import frames_at_rate

FloatArray = NDArray[np.float64]

__all__ = ["DynamicGifOptions", "animation_frames", "save_dynamic_animation"]


@dataclass(frozen=True)
class DynamicGifOptions:
    """Options of :func:`save_dynamic_animation`: ``fps`` frames per second of the file (and of
    simulated time drawn, up to ``max_frames``); ``max_frames`` upper bound of the frames;
    ``trail_s`` how much of the obstacle's past track is drawn (s); ``size_in`` / ``dpi`` the
    figure's side (inches) and resolution."""

    fps: int = 10
    max_frames: int = 120
    trail_s: float = 3.0
    size_in: float = 5.5
    dpi: int = 80

    def __post_init__(self) -> None:
        if self.fps < 1 or self.max_frames < 2:
            raise InvalidInputError(f"fps must be >= 1 and max_frames >= 2, got {self.fps}, {self.max_frames}")
        if not (math.isfinite(self.trail_s) and self.trail_s >= 0):
            raise InvalidInputError(f"trail_s must be >= 0 s, got {self.trail_s}")
        if not (self.size_in > 0 and self.dpi > 0):
            raise InvalidInputError(f"size_in and dpi must be > 0, got {self.size_in}, {self.dpi}")


def animation_frames(trace_t: FloatArray, options: DynamicGifOptions) -> NDArray[np.intp]:
    """Indices into ``trace_t`` of the frames drawn: one per 1/fps s, at most ``max_frames``."""
    t = np.asarray(trace_t, dtype=np.float64)
    if t.size == 0:
        raise InvalidInputError("the run recorded no states (nothing to animate)")
    return frames_at_rate(t, options.fps, options.max_frames, start=float(t[0]))


def save_dynamic_animation(
    result: Any,
    points: FloatArray,
    tool_xyz: FloatArray,
    path: str | Path,
    options: DynamicGifOptions | None = None,
    *,
    progress: bool = False,
) -> Path:
    """Write the animation of ``result`` (a :class:`tasks.rtsp.dynamic_result.DynamicResult`) to
    ``path`` (.gif or .mp4): ``points`` (N, 3) the task points, ``tool_xyz`` (T, 3) the tool
    position at every traced state (the arm's forward kinematics of ``result.trace_q``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robots.plot2d import write_animation

    opts = options if options is not None else DynamicGifOptions()
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    tool = np.asarray(tool_xyz, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(result.trace_t, dtype=np.float64)
    obstacle = np.asarray(result.obstacle_xyz, dtype=np.float64).reshape(-1, 3)
    if tool.shape[0] != t.size or obstacle.shape[0] != t.size:
        raise InvalidInputError(
            f"expected one tool and obstacle position per traced state ({t.size}), got {tool.shape[0]} and "
            f"{obstacle.shape[0]}"
        )
    frames = animation_frames(t, opts)
    labels = np.asarray(result.labels, dtype=np.intp)
    if labels.size != P.shape[0]:
        raise InvalidInputError(f"expected {P.shape[0]} cluster labels, got {labels.size}")
    visit_t = dict(zip(np.asarray(result.visited).tolist(), np.asarray(result.visit_times_s).tolist(), strict=True))
    visit_times = np.array([visit_t.get(p, math.inf) for p in range(P.shape[0])])
    colours = plt.get_cmap("tab10")(np.mod(np.maximum(labels, 0), 10))
    colours[labels < 0] = (0.5, 0.5, 0.5, 1.0)
    every = np.vstack([P, tool, obstacle])
    low, high = every.min(0), every.max(0)
    centre, half = 0.5 * (low + high), 0.5 * float(np.max(high - low)) + 0.05

    fig = plt.figure(figsize=(opts.size_in, opts.size_in))
    ax = fig.add_subplot(projection="3d")

    def draw(k: int) -> None:
        i = int(frames[k])
        now = float(t[i])
        ax.cla()
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_zlim(centre[2] - half, centre[2] + half)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        done = visit_times <= now
        ax.scatter(*P[~done].T, s=18, facecolors="none", edgecolors=colours[~done], linewidths=0.8)
        ax.scatter(*P[done].T, s=18, c=colours[done])
        ax.plot(*tool[: i + 1].T, color="0.25", linewidth=0.8)
        ax.scatter(*tool[i], s=30, color="black", marker="^")
        trail = (t >= now - opts.trail_s) & (t <= now)
        ax.plot(*obstacle[trail].T, color="red", linewidth=0.8, alpha=0.6)
        ax.scatter(*obstacle[i], s=140, color="red", alpha=0.7)
        ax.set_title(f"d-Cluster-RTSP  t = {now:5.1f} s  visited {int(done.sum())}/{P.shape[0]}", fontsize=9)

    return write_animation(fig, draw, int(frames.size), path, fps=opts.fps, dpi=opts.dpi, progress=progress)
