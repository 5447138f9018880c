"""Pictures of a Multi-T-RRT* run: snapshots captured while it plans, one frame drawing, the animation.

A :class:`FrameRecorder` is polled from the planner's termination condition (every 16
iterations of Algorithm 1, see ``MultiTrrtStar.solve_starts``) and keeps at most
``max_frames`` snapshots, evenly spread over the budget (seconds or iterations), plus one
just before and one just after each world event (the obstacles appearing across the trees,
then the repaired trees, thesis 5.4) and a final one with the shortcut paths.  A snapshot
copies the tree edges (float32) and the best tree path of every connected pair; it only reads
the planner (no generator draw, no cache it relies on), so a run with frames gives the same
result as one without for the same seed and iteration budget.  With no recorder the planner
runs exactly as before (nothing is polled).

:func:`draw_multigoal_frame` is the one drawing of a multigoal picture: ``ompl-tamp multigoal
--png`` draws the final result with it and :func:`save_multigoal_animation` every frame
(GIF or MP4 through :func:`robots.plot2d.write_animation`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from robots.world import Obstacle, World

FloatArray = NDArray[np.float64]
EdgeArrays = tuple[NDArray[np.float32], NDArray[np.float32]]

__all__ = [
    "PAIR_COLOURMAP",
    "TREE_COLOURS",
    "FrameOptions",
    "FrameRecorder",
    "MultigoalFrame",
    "draw_multigoal_frame",
    "frame_from_result",
    "save_multigoal_animation",
]

TREE_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown", "tab:pink", "tab:olive")
"""Tree k (rooted at landmark k) is drawn thin and pale in ``TREE_COLOURS[k % 8]``."""
PAIR_COLOURMAP = "Dark2"
"""Pair paths are drawn thick in this qualitative colour map (another palette than the trees')."""
LEGEND_PAIRS = 15
"""At most this many pair paths are named in the legend (the rest are counted)."""


@dataclass(frozen=True)
class FrameOptions:
    """How many snapshots a run keeps and how they are rendered."""

    max_frames: int = 40
    """Snapshots kept over the whole run, event and final frames included (2..1000)."""
    fps: int = 5
    """Frames per second of the animation."""
    dpi: int = 80
    """Resolution of a frame (dots per inch of a 9 x 5.5 inch figure; 30..300)."""

    def __post_init__(self) -> None:
        if not 2 <= self.max_frames <= 1000:
            raise InvalidInputError(f"frames: expected 2..1000 snapshots, got {self.max_frames}")
        if not 1 <= self.fps <= 60:
            raise InvalidInputError(f"fps: expected 1..60, got {self.fps}")
        if not 30 <= self.dpi <= 300:
            raise InvalidInputError(f"frame dpi: expected 30..300, got {self.dpi}")


@dataclass(frozen=True)
class MultigoalFrame:
    """One snapshot of the planner."""

    time_s: float
    """Seconds since planning started."""
    iteration: int
    nodes: int
    trees: tuple[EdgeArrays, ...]
    """(parent positions, child positions) of every edge of tree k (rooted at landmark k)."""
    paths: Mapping[tuple[int, int], tuple[float, FloatArray]]
    """(i < j) -> (cost, states) of each connected pair's best path."""
    known_obstacles: tuple[Obstacle, ...] = ()
    """Obstacles added by events so far (drawn filled dark red)."""
    appearing: tuple[Obstacle, ...] = ()
    """Obstacles appearing at this frame, before the trees are repaired (drawn hatched)."""
    label: str = ""
    paths_kind: str = "tree paths"


def _edges(planner: Any) -> tuple[EdgeArrays, ...]:
    out = []
    for tree in planner.tree_arrays():
        parents, children = tree.edges()
        out.append((parents[:, :2].astype(np.float32), children[:, :2].astype(np.float32)))
    return tuple(out)


@dataclass
class FrameRecorder:
    """Snapshots of ``planner`` (a :class:`planners.multi_trrt_star.MultiTrrtStar`) during a run.

    ``budget_s`` / ``budget_iterations`` (one of them finite) spread the regular snapshots;
    ``events`` reserves two snapshots per world event; one is reserved for the final result.
    """

    planner: Any
    options: FrameOptions = field(default_factory=FrameOptions)
    budget_s: float = math.inf
    budget_iterations: int | None = None
    events: int = 0
    frames: list[MultigoalFrame] = field(default_factory=list)
    capture_time_s: float = 0.0
    """Seconds spent taking snapshots (planning time they cost)."""
    _started: float = field(default=0.0, repr=False)
    _regular: int = field(default=1, repr=False)
    _taken: int = field(default=0, repr=False)
    _known: tuple[Obstacle, ...] = field(default=(), repr=False)

    def __post_init__(self) -> None:
        if self.budget_iterations is None and not math.isfinite(self.budget_s):
            raise InvalidInputError("frames: expected a time or iteration budget to spread the snapshots over")
        self._regular = max(1, self.options.max_frames - 1 - 2 * self.events)
        self.start()

    def start(self) -> None:
        """Restart the clock (call just before planning starts)."""
        self._started = time.perf_counter()

    def _slot(self) -> int:
        """The regular snapshot slot the run is in now: k while at k / regular of the budget."""
        if self.budget_iterations is not None:
            fraction = self.planner.iterations / max(1, self.budget_iterations)
        else:
            fraction = (time.perf_counter() - self._started) / self.budget_s
        return math.floor(fraction * self._regular)

    def poll(self) -> None:
        """Take a regular snapshot when the run has entered a new slot (call from the termination
        condition); slots skipped while the planner was busy elsewhere (an event) are not caught up."""
        if self._taken >= self._regular or self.planner.context is None:
            return
        slot = self._slot()
        if slot >= self._taken:
            self._taken = min(slot, self._regular - 1) + 1
            self.capture()

    def capture(self, label: str = "", appearing: Sequence[Obstacle] = ()) -> None:
        """Take a snapshot now (trees and best tree paths)."""
        began = time.perf_counter()
        planner = self.planner
        forest = planner.forest
        self.frames.append(
            MultigoalFrame(
                time_s=began - self._started,
                iteration=int(planner.iterations),
                nodes=int(forest.node_count) if forest is not None else 0,
                trees=_edges(planner),
                paths=planner.tree_pair_paths(),
                known_obstacles=self._known,
                appearing=tuple(appearing),
                label=label,
            )
        )
        self.capture_time_s += time.perf_counter() - began

    def before_event(self, obstacles: Sequence[Obstacle]) -> None:
        """The obstacles of an event are about to be added: a snapshot with them over the old trees."""
        self.capture(f"{len(obstacles)} obstacle(s) appear", appearing=obstacles)

    def after_event(self, obstacles: Sequence[Obstacle], record: Mapping[str, Any]) -> None:
        """The trees were repaired for ``obstacles``: a snapshot of the repaired trees."""
        self._known = (*self._known, *obstacles)
        removed = record.get("removed_nodes", 0)
        self.capture(
            f"trees repaired: {removed} nodes removed in {1000 * float(record.get('repair_time_s', 0)):.0f} ms"
        )

    def finish(self, result: Any) -> None:
        """The final snapshot: the trees and the returned (shortcut) paths of ``result``."""
        began = time.perf_counter()
        self.frames.append(replace(frame_from_result(self.planner, result, self._known), time_s=began - self._started))
        self.capture_time_s += time.perf_counter() - began


def frame_from_result(planner: Any, result: Any, known_obstacles: Sequence[Obstacle] = ()) -> MultigoalFrame:
    """A frame of the planner's trees with the paths of a ``MultiGoalResult`` (shortcut, Alg. 1 line 28)."""
    paths = {
        (i, j): (float(result.cost_matrix[i, j]), np.asarray(states))
        for (i, j), states in sorted(result.paths.items())
        if i < j
    }
    return MultigoalFrame(
        time_s=float(result.time_s),
        iteration=int(result.iterations),
        nodes=int(result.nodes),
        trees=_edges(planner),
        paths=paths,
        known_obstacles=tuple(known_obstacles),
        label="final",
        paths_kind="returned paths",
    )


def draw_multigoal_frame(
    ax: Any, world: World, frame: MultigoalFrame, pairs_total: int, colorbar: bool = True, legend: bool = True
) -> None:
    """Draw the world, the obstacles events added, each tree (thin, pale, one colour per landmark's
    tree), each connected pair's path (thick, one colour per pair) and a legend naming them."""
    from matplotlib import colormaps
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    from robots.plot2d import draw_obstacle, draw_paths, draw_tree_edges, draw_world

    draw_world(ax, world, colorbar=colorbar)
    handles: list[Any] = [
        Line2D([], [], marker="o", color="none", markerfacecolor="tab:orange", markeredgecolor="k",
               markersize=7, label="landmark (start and goal of its pairs)"),
    ]  # fmt: skip
    for obstacle in frame.known_obstacles:
        draw_obstacle(ax, obstacle, facecolor="darkred", edgecolor="k", alpha=0.8, linewidth=0.5, zorder=3)
    for obstacle in frame.appearing:
        draw_obstacle(ax, obstacle, facecolor="none", edgecolor="red", hatch="///", linewidth=1.5, zorder=6)
    if frame.known_obstacles:
        handles.append(Patch(facecolor="darkred", edgecolor="k", label="obstacles added by events"))
    if frame.appearing:
        handles.append(Patch(facecolor="none", edgecolor="red", hatch="///", label="appearing now (before repair)"))
    names = list(world.landmark_names)

    def name(k: int) -> str:
        return names[k] if k < len(names) else f"l{k}"

    for k, (parents, children) in enumerate(frame.trees):
        colour = TREE_COLOURS[k % len(TREE_COLOURS)]
        draw_tree_edges(ax, parents, children, color=colour)  # type: ignore[arg-type]
        handles.append(Line2D([], [], color=colour, linewidth=1.0, alpha=0.7, label=f"tree of {name(k)}"))
    pairs = sorted(frame.paths.items())
    palette = colormaps[PAIR_COLOURMAP].colors  # type: ignore[attr-defined]
    colours = [palette[k % len(palette)] for k in range(len(pairs))]
    draw_paths(ax, [states for _, (_, states) in pairs], colors=colours, width=2.2)
    for ((i, j), (cost, _)), colour in list(zip(pairs, colours, strict=True))[:LEGEND_PAIRS]:
        handles.append(Line2D([], [], color=colour, linewidth=2.2, label=f"{name(i)} - {name(j)}: {cost:.2f}"))
    if len(pairs) > LEGEND_PAIRS:
        handles.append(Line2D([], [], color="none", label=f"... and {len(pairs) - LEGEND_PAIRS} more pair paths"))
    if pairs_total > len(pairs):
        handles.append(Line2D([], [], color="none", label=f"{pairs_total - len(pairs)} pair(s) not connected"))
    costs = [cost for _, (cost, _) in pairs]
    mean = f", mean pair cost {np.mean(costs):.2f}" if costs else ""
    label = f" - {frame.label}" if frame.label else ""
    ax.set_title(
        f"{world.name}: t = {frame.time_s:.2f} s, {frame.iteration} iterations, {frame.nodes} nodes{label}\n"
        f"{len(pairs)}/{pairs_total} pairs connected{mean}",
        fontsize=9,
    )
    if legend:
        ax.legend(
            handles=handles,
            loc="upper left",
            bbox_to_anchor=(1.02, 1.0),
            fontsize=7,
            title=f"trees / {frame.paths_kind} (cost, Eq. 4.1)",
            title_fontsize=8,
            frameon=False,
        )


def save_multigoal_animation(
    world: World,
    frames: Sequence[MultigoalFrame],
    path: str | Path,
    pairs_total: int,
    options: FrameOptions | None = None,
    progress: bool = False,
    suffix: str | None = None,
) -> Path:
    """Render ``frames`` to a GIF or MP4 (by ``suffix`` or the path's); the last frame is held
    for a second.  ``progress``: a tqdm bar on stderr while rendering."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from robots.plot2d import write_animation

    if not frames:
        raise InvalidInputError("multigoal animation: no frames were captured")
    opts = options or FrameOptions()
    aspect = float(world.extent[1] / world.extent[0])
    fig, ax = plt.subplots(figsize=(9.0, max(3.5, 5.5 * aspect)))
    fig.subplots_adjust(left=0.06, right=0.66, top=0.9, bottom=0.06)
    hold = opts.fps  # the final frame stays a second
    order = [*range(len(frames)), *([len(frames) - 1] * hold)]
    drawn_colorbar = False

    def draw(k: int) -> None:
        nonlocal drawn_colorbar
        ax.clear()
        draw_multigoal_frame(ax, world, frames[order[k]], pairs_total, colorbar=not drawn_colorbar)
        drawn_colorbar = True

    return write_animation(fig, draw, len(order), path, fps=opts.fps, dpi=opts.dpi, progress=progress, suffix=suffix)
