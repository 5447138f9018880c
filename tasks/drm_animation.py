"""An animated GIF of a dynamic pick-and-place run: the arm (its joint chain), the table and the
box, in 3-D (matplotlib), each frame at the simulated time of the run.

The run must keep its states (:func:`tasks.drm_pick_place.run_pick_place` with
``keep_states=True``).  Frames are bounded (:attr:`GifOptions.max_frames`, spread evenly over
the run) so that a long run does not write a huge file; ``progress`` is called once per
rendered frame (a tqdm bar's ``update``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.arm.pick_place import PickPlaceScene
from robots.errors import InvalidInputError
from robots.plot2d import frames_at_rate
from robots.world import Box
from tasks.drm_pick_place import PickPlaceResult

FloatArray = NDArray[np.float64]

__all__ = ["GifOptions", "frame_indices", "save_pick_place_gif"]


@dataclass(frozen=True)
class GifOptions:
    """Options of :func:`save_pick_place_gif`."""

    fps: int = 10
    """Frames per second of the GIF (and of simulated time sampled, up to ``max_frames``)."""
    max_frames: int = 150
    """Upper bound of the frame count (the file size grows with it)."""
    size_in: float = 5.0
    """Figure side (inches)."""
    dpi: int = 80
    """Pixels per inch."""

    def __post_init__(self) -> None:
        if self.fps < 1:
            raise InvalidInputError(f"fps must be > 0, got {self.fps}")
        if self.max_frames < 2:
            raise InvalidInputError(f"max_frames must be >= 2, got {self.max_frames}")
        if not (self.size_in > 0 and self.dpi > 0):
            raise InvalidInputError(f"size_in and dpi must be > 0, got {self.size_in}, {self.dpi}")


def frame_indices(times: FloatArray, options: GifOptions) -> NDArray[np.intp]:
    """Indices into ``times`` of the frames drawn: one per 1/fps s, at most ``max_frames``."""
    t = np.asarray(times, dtype=np.float64)
    if t.size == 0:
        raise InvalidInputError("the run has no states")
    return frames_at_rate(t, options.fps, options.max_frames)


def _box_edges(centre: FloatArray, half: FloatArray) -> list[FloatArray]:
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half + centre
    pairs = [(a, b) for a in range(8) for b in range(a + 1, 8) if bin(a ^ b).count("1") == 1]
    return [corners[[a, b]] for a, b in pairs]


def save_pick_place_gif(
    scene: PickPlaceScene,
    result: PickPlaceResult,
    path: str | Path,
    options: GifOptions | None = None,
    progress: Callable[[int], Any] | None = None,
) -> Path:
    """Write the GIF of ``result`` (a run of ``scene`` with its states kept) to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    opts = options or GifOptions()
    if result.positions is None or result.times is None or result.box_centres is None:
        raise InvalidInputError("the run kept no states: run_pick_place(..., keep_states=True)")
    picks = frame_indices(result.times, opts)
    arm = scene.cell.arm
    frames = arm.joint_frames_batch(result.positions[picks])[:, :, :3, 3]  # (F, joints + tool, 3)
    box_shape = scene.box.shape
    if not isinstance(box_shape, Box):
        raise InvalidInputError("the pick-and-place obstacle must be a box")
    box_half = np.asarray(box_shape.half_extents)
    tables = [o for o in scene.cell.obstacles if isinstance(o.shape, Box)]
    low, high = np.asarray(scene.workspace_low), np.asarray(scene.workspace_high)
    span = np.vstack([frames.reshape(-1, 3), low, high])
    lo, hi = span.min(axis=0), span.max(axis=0)
    centre, radius = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
    tool_down = np.stack([arm.fk(q)[:3, 3] for q in (scene.pick, scene.place)])

    fig = plt.figure(figsize=(opts.size_in, opts.size_in))
    ax = fig.add_subplot(projection="3d")

    def draw(k: int) -> Any:
        ax.clear()
        ax.set_xlim(centre[0] - radius, centre[0] + radius)
        ax.set_ylim(centre[1] - radius, centre[1] + radius)
        ax.set_zlim(centre[2] - radius, centre[2] + radius)
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        for table in tables:
            assert isinstance(table.shape, Box)
            for edge in _box_edges(np.asarray(table.pose)[:3, 3], np.asarray(table.shape.half_extents)):
                ax.plot(*edge.T, color="saddlebrown", linewidth=0.8)
        i = int(picks[k])
        for edge in _box_edges(np.asarray(result.box_centres)[i], box_half):
            ax.plot(*edge.T, color="tab:red", linewidth=1.5)
        chain = frames[k]
        ax.plot(*chain.T, "-o", color="tab:blue", linewidth=3, markersize=3)
        ax.scatter(*tool_down.T, color="tab:green", s=20, label="pick / place")
        ax.set_title(f"{scene.cell.arm.name}: t = {float(np.asarray(result.times)[i]):.2f} s ({result.status})")
        if progress is not None:
            progress(1)
        return []

    anim = FuncAnimation(fig, draw, frames=len(picks), blit=False)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    anim.save(str(out), writer=PillowWriter(fps=opts.fps), dpi=opts.dpi)
    plt.close(fig)
    return out
