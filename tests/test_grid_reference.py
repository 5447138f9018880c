"""The grid reference optimum: analytic free-space cases and a brute-force Dijkstra on a small grid."""

from __future__ import annotations

import heapq
import math

import numpy as np
import pytest

from planners.grid_reference import GRID16_LENGTH_ERROR, GridReferenceOptions, grid_offsets, grid_reference
from robots.errors import InvalidInputError


def _length(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.asarray(np.linalg.norm(np.asarray(b) - np.asarray(a), axis=-1), dtype=np.float64)


def _disc_obstacle(center: tuple[float, float], radius: float):  # type: ignore[no-untyped-def]
    c = np.asarray(center)

    def states_valid(q: np.ndarray) -> np.ndarray:
        return np.asarray(np.linalg.norm(np.atleast_2d(q) - c, axis=1) > radius)

    def edges_valid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        t = np.linspace(0.0, 1.0, 33)[1:]
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        return np.asarray(np.all(np.linalg.norm(pts - c, axis=2) > radius, axis=1))

    return states_valid, edges_valid


def _free(q: np.ndarray) -> np.ndarray:
    return np.ones(len(np.atleast_2d(q)), dtype=bool)


def _free_edges(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.ones(len(a), dtype=bool)


def test_lattice_direction_is_exact_and_any_direction_within_the_known_error() -> None:
    low, high = np.zeros(2), np.full(2, 10.0)
    marks = np.array([[1.0, 1.0], [9.0, 5.0], [1.0, 9.0], [3.3, 7.1]])  # 0->1 is 4 x (2, 1)
    ref = grid_reference(
        marks, low, high, _length, _free_edges, _free, GridReferenceOptions(spacing=0.5, shortcut=False)
    )
    straight = _length(marks[:, None, :], marks[None, :, :])
    assert ref.grid_costs[0, 1] == pytest.approx(straight[0, 1], rel=1e-9)
    i, j = np.triu_indices(4, 1)
    ratio = ref.grid_costs[i, j] / straight[i, j]
    assert np.all(ratio >= 1.0 - 1e-9)
    # off-lattice landmarks add at most an attachment detour of ~h on top of the lattice error
    assert np.all(ref.grid_costs[i, j] <= GRID16_LENGTH_ERROR * straight[i, j] + 2 * 0.5)
    # shortcut in free space: the straight segment
    short = grid_reference(marks, low, high, _length, _free_edges, _free, GridReferenceOptions(spacing=0.5))
    assert np.allclose(short.costs[i, j], straight[i, j], rtol=1e-9)


def _brute_force(marks, low, h, shape, valid_state, valid_edge, radius):  # type: ignore[no-untyped-def]
    """Textbook Dijkstra (heapq) over an explicitly enumerated 16-connected grid."""
    nodes = {}
    for x in range(shape[0]):
        for y in range(shape[1]):
            p = low + h * np.array([x, y], dtype=float)
            if valid_state(p[None])[0]:
                nodes[(x, y)] = p
    steps = [(dx, dy) for dx in range(-2, 3) for dy in range(-2, 3) if (dx, dy) != (0, 0) and math.gcd(dx, dy) == 1]
    assert len(steps) == 16
    adj: dict[object, list[tuple[object, float]]] = {k: [] for k in nodes}
    for (x, y), p in nodes.items():
        for dx, dy in steps:
            q = nodes.get((x + dx, y + dy))
            if q is not None and valid_edge(p[None], q[None])[0]:
                adj[(x, y)].append(((x + dx, y + dy), float(_length(p, q))))
    for k, m in enumerate(marks):
        adj[("m", k)] = []
        for key, p in nodes.items():
            d = float(_length(p, m))
            if d <= radius + 1e-12 and valid_edge(p[None], m[None])[0]:
                adj[key].append((("m", k), d))
                adj[("m", k)].append((key, d))
    out = np.full((len(marks), len(marks)), math.inf)
    for s in range(len(marks)):
        dist = {("m", s): 0.0}
        heap = [(0.0, 0, ("m", s))]
        count = 1
        while heap:
            d, _, u = heapq.heappop(heap)
            if d > dist.get(u, math.inf):
                continue
            for v, w in adj[u]:
                if d + w < dist.get(v, math.inf):
                    dist[v] = d + w
                    heapq.heappush(heap, (d + w, count, v))
                    count += 1
        for t in range(len(marks)):
            out[s, t] = dist.get(("m", t), math.inf)
    return out


def test_matches_brute_force_dijkstra_around_an_obstacle() -> None:
    low, high = np.zeros(2), np.full(2, 6.0)
    states_valid, edges_valid = _disc_obstacle((3.0, 3.0), 1.3)
    marks = np.array([[0.7, 3.1], [5.2, 2.9], [3.05, 0.4]])
    h = 0.5
    ref = grid_reference(
        marks, low, high, _length, edges_valid, states_valid, GridReferenceOptions(spacing=h, shortcut=False)
    )
    brute = _brute_force(marks, low, h, (13, 13), states_valid, edges_valid, 2.5 * h)
    assert np.allclose(ref.grid_costs, brute, rtol=1e-12)
    # around the disc: longer than the straight line, at least the length of the tangent path
    assert ref.grid_costs[0, 1] > _length(marks[0], marks[1])
    shortcut = grid_reference(marks, low, high, _length, edges_valid, states_valid, GridReferenceOptions(spacing=h))
    assert np.all(shortcut.costs <= ref.grid_costs + 1e-12)
    for (i, j), path in shortcut.paths.items():
        assert np.allclose(path[0], marks[i]) and np.allclose(path[-1], marks[j])
        assert np.all(edges_valid(path[:-1], path[1:]))
        assert float(np.sum(_length(path[:-1], path[1:]))) == pytest.approx(shortcut.costs[i, j])


def test_unreachable_pair_is_infinite_and_options_are_checked() -> None:
    def wall(q: np.ndarray) -> np.ndarray:
        return np.asarray(np.abs(np.atleast_2d(q)[:, 0] - 5.0) > 0.6)

    def wall_edges(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return np.asarray((a[:, 0] - 5.0) * (b[:, 0] - 5.0) > 0)

    marks = np.array([[1.0, 5.0], [9.0, 5.0], [2.0, 2.0]])
    box = (np.zeros(2), np.full(2, 10.0))
    ref = grid_reference(marks, *box, _length, wall_edges, wall, GridReferenceOptions(cells=20))
    assert math.isinf(ref.costs[0, 1]) and math.isinf(ref.costs[1, 2]) and math.isfinite(ref.costs[0, 2])
    assert len(grid_offsets(8)) == 4 and len(grid_offsets(16)) == 8
    with pytest.raises(InvalidInputError, match="connectivity"):
        GridReferenceOptions(connectivity=12)
    with pytest.raises(InvalidInputError, match="spacing"):
        GridReferenceOptions(spacing=-1.0)
