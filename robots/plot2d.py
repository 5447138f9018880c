"""Pictures of 2-D worlds, trees and paths (matplotlib, headless-safe)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.world import Box, Cylinder, Obstacle, Polygon, Sphere, World

FloatArray = NDArray[np.float64]

__all__ = [
    "ANIMATION_SUFFIXES",
    "check_animation_path",
    "draw_obstacle",
    "draw_paths",
    "draw_tree_edges",
    "draw_world",
    "frames_at_rate",
    "new_figure",
    "save_figure",
    "write_animation",
]


def new_figure(world: World, width_inches: float = 7.0) -> tuple[Any, Any]:
    """A figure and axes sized to the world's aspect ratio (Agg backend, no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    extent = world.extent
    aspect = float(extent[1] / extent[0])
    fig, ax = plt.subplots(figsize=(width_inches, max(2.5, width_inches * aspect)))
    return fig, ax


def draw_world(
    ax: Any, world: World, show_hidden: bool = True, label_landmarks: bool = True, colorbar: bool = True
) -> None:
    """Draw bounds, height map, obstacles (hidden ones dashed) and landmarks on ``ax``
    (``colorbar``: the height map's elevation key; off when redrawing animation frames)."""
    low, high = world.low, world.high
    if world.height_map is not None:
        hm = world.height_map
        image = ax.imshow(
            hm.values, origin="lower", extent=(hm.low[0], hm.high[0], hm.low[1], hm.high[1]), cmap="terrain", alpha=0.8
        )
        if colorbar:
            ax.figure.colorbar(image, ax=ax, fraction=0.046, pad=0.04, label="elevation")
    for obstacle in world.obstacles:
        if obstacle.hidden and not show_hidden:
            continue
        style: dict[str, Any] = (
            {"facecolor": "none", "edgecolor": "tab:red", "linestyle": "--", "linewidth": 1.0}
            if obstacle.hidden
            else {"facecolor": "0.35", "edgecolor": "0.2", "linewidth": 0.3}
        )
        draw_obstacle(ax, obstacle, **style)
    if len(world.landmarks):
        ax.scatter(world.landmarks[:, 0], world.landmarks[:, 1], s=60, c="tab:orange", edgecolors="k", zorder=5)
        if label_landmarks:
            for name, p in zip(world.landmark_names, world.landmarks, strict=False):
                ax.annotate(name, (p[0], p[1]), textcoords="offset points", xytext=(5, 5), fontsize=8, zorder=6)
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_aspect("equal")
    ax.set_title(world.name)


def draw_obstacle(ax: Any, obstacle: Obstacle, **style: Any) -> None:
    """Draw one obstacle's footprint (box, circle of a sphere or cylinder, polygon) with
    matplotlib patch ``style`` (facecolor, edgecolor, alpha, linestyle, zorder, ...)."""
    from matplotlib import patches

    pose = obstacle.pose
    shape = obstacle.shape
    if isinstance(shape, Box):
        hx, hy = shape.half_extents[0], shape.half_extents[1]
        corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]]) @ pose[:2, :2].T + pose[:2, 3]
        ax.add_patch(patches.Polygon(corners, closed=True, **style))
    elif isinstance(shape, Sphere | Cylinder):
        ax.add_patch(patches.Circle((pose[0, 3], pose[1, 3]), shape.radius, **style))
    elif isinstance(shape, Polygon):
        corners = np.asarray(shape.vertices) @ pose[:2, :2].T + pose[:2, 3]
        ax.add_patch(patches.Polygon(corners, closed=True, **style))


def draw_tree_edges(ax: Any, parents_xy: FloatArray, children_xy: FloatArray, color: Any = "tab:blue") -> None:
    """Draw tree edges given as parallel arrays of parent and child positions."""
    from matplotlib.collections import LineCollection

    if len(parents_xy) == 0:
        return
    segments = np.stack([parents_xy[:, :2], children_xy[:, :2]], axis=1)
    ax.add_collection(LineCollection(list(segments), colors=[color], linewidths=0.3, alpha=0.5, zorder=2))


def draw_paths(ax: Any, paths: Sequence[FloatArray], colors: Sequence[Any] | None = None, width: float = 1.8) -> None:
    """Draw piecewise-linear paths (each an (N, >=2) array)."""
    for k, path in enumerate(paths):
        arr = np.asarray(path)
        if len(arr) == 0:
            continue
        color = colors[k % len(colors)] if colors else f"C{k % 10}"
        ax.plot(arr[:, 0], arr[:, 1], "-", color=color, linewidth=width, zorder=4)


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """Save and close a figure; returns the path."""
    import matplotlib.pyplot as plt

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out


ANIMATION_SUFFIXES = (".gif", ".mp4")
"""Animation formats: GIF (Pillow) and MP4 (ffmpeg: the one on the PATH, else the static binary
the ``imageio-ffmpeg`` dependency ships)."""


def ffmpeg_available() -> bool:
    """Whether matplotlib's ``FFMpegWriter`` can run; points it at imageio-ffmpeg's bundled
    binary when no ffmpeg is on the PATH (the same encoder, so the same MP4)."""
    import matplotlib
    from matplotlib.animation import FFMpegWriter

    if FFMpegWriter.isAvailable():
        return True
    try:
        import imageio_ffmpeg

        matplotlib.rcParams["animation.ffmpeg_path"] = imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError):  # not installed, or no binary for this platform
        return False
    return bool(FFMpegWriter.isAvailable())


def check_animation_path(path: Path, flag: str) -> None:
    """Reject an animation format this machine cannot write, before any work: ``.mp4`` needs
    ffmpeg (:func:`ffmpeg_available`); ``.gif`` is written by Pillow."""
    suffix = path.suffix.lower()
    if suffix not in ANIMATION_SUFFIXES:
        raise InvalidInputError(f"{flag}: expected a file name ending in .gif or .mp4, got '{path}'")
    if suffix == ".mp4" and not ffmpeg_available():
        raise InvalidInputError(
            f"{flag}: writing '{path}' (MP4) needs ffmpeg, found neither on the PATH nor from imageio-ffmpeg; "
            "install ffmpeg or name a .gif file"
        )


def frames_at_rate(times: FloatArray, fps: int, max_frames: int, start: float = 0.0) -> NDArray[np.intp]:
    """Indices into the increasing ``times`` (s, not empty) of the states drawn as frames: one
    per 1/``fps`` s of ``[start, times[-1]]``, at least 2 and at most ``max_frames`` before
    duplicates are dropped."""
    t = np.asarray(times, dtype=np.float64)
    count = min(max_frames, max(2, int(np.ceil(float(t[-1]) * fps)) + 1))
    wanted = np.linspace(start, float(t[-1]), count)
    return np.unique(np.clip(np.searchsorted(t, wanted), 0, t.size - 1))


def write_animation(
    fig: Any,
    draw_frame: Callable[[int], None],
    frame_count: int,
    path: str | Path,
    *,
    fps: int = 5,
    dpi: int = 80,
    progress: bool = False,
    suffix: str | None = None,
) -> Path:
    """Render ``frame_count`` frames (``draw_frame(k)`` redraws the figure for frame k) into an
    animated GIF (Pillow) or MP4 (ffmpeg), chosen by ``suffix`` (default: the path's).

    ``progress``: a tqdm bar on stderr while rendering.  The figure is closed afterwards.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
    from tqdm import tqdm

    if frame_count < 1:
        raise InvalidInputError(f"animation: expected at least one frame, got {frame_count}")
    if fps < 1:
        raise InvalidInputError(f"animation: expected fps >= 1, got {fps}")
    out = Path(path)
    kind = (suffix or out.suffix).lower()
    if kind not in ANIMATION_SUFFIXES:
        raise InvalidInputError(f"animation: expected a .gif or .mp4 file, got '{out}'")
    if kind == ".mp4" and not ffmpeg_available():
        raise InvalidInputError(f"animation: writing '{out}' (MP4) needs ffmpeg, which is not available here")
    writer = FFMpegWriter(fps=fps) if kind == ".mp4" else PillowWriter(fps=fps)

    def update(k: int) -> list[Any]:
        draw_frame(k)
        return []

    anim = FuncAnimation(fig, update, frames=frame_count, blit=False, repeat=False)
    with tqdm(total=frame_count, desc=f"rendering {out.name}", unit="frame", disable=not progress, leave=False) as bar:

        def advance(done: int, total: int) -> None:
            bar.n = done + 1
            bar.refresh()

        try:
            anim.save(str(out), writer=writer, dpi=dpi, progress_callback=advance)
        finally:
            plt.close(fig)
    return out
