"""Animation of a simulated tour: the robot, what it has seen, the trees and the current plan."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from robots.world import World
from tasks.tpp.tour import TourResult

__all__ = ["save_tour_animation"]


def save_tour_animation(
    world: World,
    result: TourResult,
    path: str | Path,
    max_frames: int = 80,
    fps: int = 8,
    progress: bool = False,
    suffix: str | None = None,
) -> Path:
    """Write an animated GIF or MP4 (by ``suffix`` or the path's) of ``result`` (needs a run with
    ``frames=True``); ``progress``: a tqdm bar on stderr while rendering."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from robots.plot2d import draw_obstacle, draw_tree_edges, draw_world, write_animation

    frames = result.frames
    if not frames:
        raise ValueError("save_tour_animation: the result has no frames (run the tour with frames=True)")
    picks = np.unique(np.linspace(0, len(frames) - 1, min(max_frames, len(frames))).astype(int))
    width = 7.0
    aspect = float(world.extent[1] / world.extent[0])
    fig, ax = plt.subplots(figsize=(width, width * aspect + 0.6))
    hidden = [k for k, o in enumerate(world.obstacles) if o.hidden]
    known_world = type(world)(**{**world.__dict__, "obstacles": world.known_obstacles})

    def draw(index: int) -> None:
        frame = frames[int(picks[index])]
        ax.clear()
        draw_world(ax, known_world, show_hidden=False)
        for k in hidden:  # seen: filled blue; not yet seen: faint outline
            obstacle = world.obstacles[k]
            seen = k in frame["seen"]
            draw_obstacle(
                ax,
                obstacle,
                facecolor="tab:blue" if seen else "none",
                edgecolor="tab:blue",
                alpha=0.7 if seen else 0.25,
                linestyle="--",
                zorder=3,
            )
        for colour, (parents, children) in zip(_colours(), frame["trees"], strict=False):
            draw_tree_edges(ax, parents, children, color=colour)
        for states in frame["plan"]:
            ax.plot(states[:, 0], states[:, 1], "-", color="tab:green", linewidth=1.2, alpha=0.8, zorder=4)
        route = frame["route"]
        ax.plot(route[:, 0], route[:, 1], "-", color="tab:red", linewidth=2.0, zorder=5)
        done = result.executed_path[: max(1, int(np.searchsorted(_times(result), frame["t"])))]
        ax.plot(done[:, 0], done[:, 1], "-", color="k", linewidth=1.5, zorder=5)
        if frame["scan"] is not None:
            ends = frame["scan"]
            segs = np.stack([np.repeat(frame["pos"][None], len(ends), axis=0), ends], axis=1)
            from matplotlib.collections import LineCollection

            ax.add_collection(LineCollection(list(segs), colors="gold", linewidths=0.4, alpha=0.5, zorder=3))
        from matplotlib import patches

        ax.add_patch(
            patches.Circle(
                frame["pos"], max(world.robot_radius, 0.01 * float(world.extent[0])), color="tab:red", zorder=7
            )
        )
        ax.set_title(f"{world.name}  t = {frame['t']:.1f} s")

    return write_animation(fig, draw, len(picks), path, fps=fps, dpi=100, progress=progress, suffix=suffix)


def _times(result: TourResult) -> np.ndarray:
    """Approximate simulated time of each executed state (uniform steps between frames)."""
    n = len(result.executed_path)
    return np.linspace(0.0, result.simulated_time_s, n) if n else np.zeros(0)


def _colours() -> list[str]:
    return ["tab:blue", "tab:orange", "tab:green", "tab:purple", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"] * 4
