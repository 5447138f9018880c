"""Re-shortcutting after a world change: only the pairs the change touched (planners.result_assembly)."""

from __future__ import annotations

import numpy as np
import pytest

from planners.result_assembly import AssemblyOptions, ResultAssembler

LANDMARKS = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]])


class _World:
    """Boxes that block segments and a cost weight per box region (a stand-in cost field)."""

    def __init__(self) -> None:
        self.blocks: list[tuple[np.ndarray, np.ndarray]] = []
        self.heavy: list[tuple[np.ndarray, np.ndarray, float]] = []

    def _samples(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        t = np.linspace(0.0, 1.0, 41)
        return a[:, None, :] + (b - a)[:, None, :] * t[None, :, None]  # (n, 41, 2)

    def edges_valid(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        pts = self._samples(a, b)
        ok = np.ones(len(a), dtype=bool)
        for low, high in self.blocks:
            inside = np.all((pts >= low) & (pts <= high), axis=2)
            ok &= ~np.any(inside, axis=1)
        return ok

    def segments(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        length = np.linalg.norm(b - a, axis=1)
        weight = np.ones(len(a))
        mid = (a + b) / 2.0
        for low, high, w in self.heavy:
            weight = np.where(np.all((mid >= low) & (mid <= high), axis=1), w, weight)
        return length * weight


def _zigzag(p: np.ndarray, q: np.ndarray, rng: np.random.Generator, offset: np.ndarray | None = None) -> np.ndarray:
    """A jagged tree-like path p -> q (through ``offset`` when given): shortcutting has work to do."""
    via = [p] if offset is None else [p, offset]
    pts = []
    for a, b in zip([*via], [*via[1:], q], strict=True):
        t = np.linspace(0.0, 1.0, 9)[1:]
        seg = a + (b - a) * t[:, None]
        normal = np.array([-(b - a)[1], (b - a)[0]]) / max(1e-12, float(np.linalg.norm(b - a)))
        seg[:-1] += normal * rng.uniform(-0.3, 0.3, (len(seg) - 1, 1))
        pts.append(seg)
    return np.vstack([p[None], *pts])


def _tree_paths(paths: dict[tuple[int, int], np.ndarray], world: _World) -> dict:
    return {pair: (float(np.sum(world.segments(s[:-1], s[1:]))), (lambda s=s: s.copy())) for pair, s in paths.items()}


def _assemble(assembler: ResultAssembler, tree: dict, world: _World):  # type: ignore[no-untyped-def]
    m = len(LANDMARKS)
    return assembler.assemble(
        LANDMARKS, tree, world.segments, world.edges_valid, AssemblyOptions(), np.zeros((m, m), dtype=bool)
    )


@pytest.mark.parametrize("seed", range(4))
def test_only_touched_pairs_are_reshortcut_and_the_result_equals_full_reshortcutting(seed: int) -> None:
    rng = np.random.default_rng(seed)
    world = _World()
    pairs = [(0, 1), (1, 2), (2, 3), (0, 3), (0, 2)]
    raw = {p: _zigzag(LANDMARKS[p[0]], LANDMARKS[p[1]], rng) for p in pairs}
    incremental, full = ResultAssembler(), ResultAssembler()
    before = _assemble(incremental, _tree_paths(raw, world), world)
    _assemble(full, _tree_paths(raw, world), world)
    assert sorted(incremental.last_post_processed) == sorted(pairs)
    # the change: a box across the bottom edge (pair 0-1 gets a new tree path around it) and a
    # heavier cost along the top edge (pair 2-3 keeps its tree path, re-costed)
    world.blocks.append((np.array([4.0, -1.0]), np.array([6.0, 1.0])))
    world.heavy.append((np.array([2.0, 9.0]), np.array([8.0, 11.0]), 3.0))
    raw[(0, 1)] = _zigzag(LANDMARKS[0], LANDMARKS[1], rng, offset=np.array([5.0, -2.0]))
    assert np.all(world.edges_valid(raw[(0, 1)][:-1], raw[(0, 1)][1:]))
    incremental.world_changed(world.segments, world.edges_valid)
    full.world_changed(world.segments, world.edges_valid, full=True)
    tree = _tree_paths(raw, world)
    after = _assemble(incremental, tree, world)
    reference = _assemble(full, tree, world)
    touched = {(0, 1), (2, 3)}
    assert set(incremental.last_post_processed) == touched  # 0-1: new tree path; 2-3: re-costed
    assert sorted(full.last_post_processed) == sorted(pairs)
    for i, j in pairs:
        # the same paths and costs as re-shortcutting every pair
        assert np.array_equal(after.paths[(i, j)], reference.paths[(i, j)])
        assert after.cost_matrix[i, j] == pytest.approx(reference.cost_matrix[i, j], rel=1e-12)
        states = after.paths[(i, j)]
        assert np.all(world.edges_valid(states[:-1], states[1:]))  # valid in the changed world
        if (i, j) not in touched:
            assert np.array_equal(states, before.paths[(i, j)])  # untouched: its path kept
    assert not np.array_equal(after.paths[(0, 1)], before.paths[(0, 1)])


def test_a_pair_whose_kept_path_became_invalid_is_reshortcut_even_with_the_same_tree_cost() -> None:
    rng = np.random.default_rng(7)
    world = _World()
    raw = {(0, 1): _zigzag(LANDMARKS[0], LANDMARKS[1], rng, offset=np.array([5.0, 3.0]))}
    assembler = ResultAssembler()
    kept = _assemble(assembler, _tree_paths(raw, world), world).paths[(0, 1)]
    # a thin box that cuts the shortcut path but not the tree path's vertices' segments
    mid = kept[len(kept) // 2]
    world.blocks.append((mid - 0.05, mid + 0.05))
    valid_tree = bool(np.all(world.edges_valid(raw[(0, 1)][:-1], raw[(0, 1)][1:])))
    dropped = assembler.world_changed(world.segments, world.edges_valid)
    assert dropped == [(0, 1)]
    result = _assemble(assembler, _tree_paths(raw, world), world)
    assert assembler.last_post_processed == [(0, 1)]
    if valid_tree:
        states = result.paths[(0, 1)]
        assert np.all(world.edges_valid(states[:-1], states[1:]))
