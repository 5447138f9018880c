"""Plot of an RTSP tour: task points coloured by cluster, the visiting order drawn as a polyline."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from robots.errors import InvalidInputError
from tasks.rtsp.result import RTSPResult

__all__ = ["plot_tour"]


def plot_tour(
    result: RTSPResult,
    path: str | Path,
    points: NDArray[np.float64] | None = None,
    *,
    home_point: NDArray[np.float64] | None = None,
    title: str | None = None,
) -> Path:
    """Write a PNG of the tour of ``result`` over the task ``points`` (N,3) it was planned for
    (default: ``result.points``).

    Visited points are coloured by their cluster, unreachable ones drawn as grey crosses, and the
    order (from ``home_point`` when given) as a thin line.  Returns the written path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if points is None:
        points = result.points
    if home_point is None and "home_point" in result.extra:
        home_point = np.asarray(result.extra["home_point"], dtype=np.float64)
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] != result.points_requested:
        raise InvalidInputError(f"points must be the ({result.points_requested}, 3) task points of the plan")
    fig = plt.figure(figsize=(8, 7))
    ax = fig.add_subplot(projection="3d")
    seq = result.sequence
    visited = p[seq]
    route = visited
    if home_point is not None:
        hp = np.asarray(home_point, dtype=np.float64).reshape(1, 3)
        route = np.vstack([hp, visited, hp])
        ax.scatter(*hp.T, marker="*", s=150, c="k", label="home")
    ax.plot(*route.T, lw=0.6, c="0.3", alpha=0.8)
    labels = result.labels if result.labels.size == seq.size else np.zeros(seq.size, dtype=np.intp)
    # a discrete colour per cluster (tab20, tab20b, tab20c: 60 distinct colours before repeating)
    from matplotlib.colors import BoundaryNorm, ListedColormap

    n_colours = max(1, int(result.clusters), int(labels.max()) + 1 if labels.size else 1)
    palette = [c for name in ("tab20", "tab20b", "tab20c") for c in plt.get_cmap(name).colors]  # type: ignore[attr-defined]
    cmap = ListedColormap([palette[k % len(palette)] for k in range(n_colours)])
    norm = BoundaryNorm(np.arange(-0.5, n_colours + 0.5), n_colours)
    sc = ax.scatter(*visited.T, c=labels, cmap=cmap, norm=norm, s=12, depthshade=False)
    if result.unreachable.size:
        ax.scatter(*p[result.unreachable].T, marker="x", c="0.6", s=12, label="unreachable")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)", labelpad=6)
    ax.set_title(
        title
        or f"{result.method}: {result.points_reached}/{result.points_requested} points, {result.clusters} clusters, "
        + (f"{result.execution_time_s:.1f} s" if np.isfinite(result.execution_time_s) else "sequence only")
    )
    if result.clusters > 1:
        # ticks at the cluster numbers (every few when there are many); padded clear of the z label
        step = max(1, int(np.ceil(n_colours / 20)))
        bar = fig.colorbar(sc, ax=ax, shrink=0.6, pad=0.12, ticks=np.arange(0, n_colours, step))
        bar.set_label(f"cluster ({n_colours})")
    if home_point is not None or result.unreachable.size:
        ax.legend(loc="upper left")
    out = Path(path)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
