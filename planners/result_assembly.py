"""From tree paths to the planner's result: shortcutting, the anytime cache, the result object.

Each connected pair's tree path (graph or direct, :mod:`planners.graph_search`) is shortcut
with the cost-aware triplet rule (thesis Algorithm 1 line 28, :mod:`planners.shortcut`) and
optionally refined.  The final path of a pair is kept between calls: within one world
version no pair's cost ever rises (anytime planning, thesis 5.3).  When the world changes
(:meth:`ResultAssembler.world_changed`, after a tree repair) every kept path is re-checked
against the current validity checker and re-costed under the current cost field; a path
that became invalid is dropped, never returned.

Only the pairs a change touched are post-processed (shortcut) again: those whose kept path was
dropped or re-costed to a different cost, and those whose tree path changed (its tree cost is
the key of the last post-processing).  An untouched pair keeps its path; re-shortcutting every
pair after every repair (``world_changed(full=True)``, the earlier behaviour) cost 0.13 s per
task query in the dynamic tour.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ompl_ext.multigoal import MultiGoalResult
from planners.graph_search import PathMaker
from planners.shortcut import RefineOptions, ShortcutOptions, refine_path, shortcut_path

FloatArray = NDArray[np.float64]
SegmentCosts = Callable[[FloatArray, FloatArray], FloatArray]
EdgesValid = Callable[[FloatArray, FloatArray], NDArray[np.bool_]]

logger = logging.getLogger(__name__)

__all__ = ["AssemblyOptions", "ResultAssembler"]


@dataclass(frozen=True)
class AssemblyOptions:
    """Post-processing of the final paths (the planner's ``shortcut*`` / ``refine_rounds``)."""

    shortcut: bool = True
    shortcut_random_rounds: int = 0
    refine_rounds: int = 0
    refine_step: float = 1.0
    seed: int = 0


class ResultAssembler:
    """Final paths per pair, kept across calls (see the module docstring)."""

    def __init__(self) -> None:
        self._final: dict[tuple[int, int], tuple[float, FloatArray]] = {}
        self._final_key: dict[tuple[int, int], float] = {}
        self.dropped_invalid = 0
        """Kept final paths dropped because a world change made them invalid (since creation)."""
        self.post_processed = 0
        """Pairs post-processed (shortcut) since creation: what :meth:`assemble` re-did."""
        self.last_post_processed: list[tuple[int, int]] = []
        """The pairs the last :meth:`assemble` post-processed."""

    def clear(self) -> None:
        self._final.clear()
        self._final_key.clear()

    def forget_landmark(self, index: int) -> None:
        """Drop the pairs of landmark ``index`` and renumber the later landmarks."""

        def shift(k: int) -> int:
            return k - 1 if k > index else k

        self._final = {(shift(i), shift(j)): v for (i, j), v in self._final.items() if index not in (i, j)}
        self._final_key = {(shift(i), shift(j)): v for (i, j), v in self._final_key.items() if index not in (i, j)}

    def world_changed(
        self, segments: SegmentCosts, edges_valid: EdgesValid, full: bool = False
    ) -> list[tuple[int, int]]:
        """Re-check and re-cost every kept path under the current world; returns the pairs dropped.

        The pairs the change touched (dropped, or re-costed to another cost) are post-processed
        again at the next :meth:`assemble`; so are pairs whose tree path changed.  ``full``:
        every pair is post-processed again (the behaviour before; for comparison)."""
        dropped: list[tuple[int, int]] = []
        if full:
            self._final_key.clear()
        if not self._final:
            return dropped
        keys = sorted(self._final)
        starts = np.vstack([self._final[k][1][:-1] for k in keys])
        ends = np.vstack([self._final[k][1][1:] for k in keys])
        ok = edges_valid(starts, ends)
        cost = segments(starts, ends)
        at = 0
        for k in keys:
            n = len(self._final[k][1]) - 1
            old_cost, states = self._final[k]
            if bool(np.all(ok[at : at + n])):
                new_cost = float(np.sum(cost[at : at + n]))
                self._final[k] = (new_cost, states)
                if abs(new_cost - old_cost) > 1e-9 * max(1.0, abs(old_cost)):
                    self._final_key.pop(k, None)  # the cost field changed along it: touched
            else:
                del self._final[k]
                self._final_key.pop(k, None)
                dropped.append(k)
            at += n
        self.dropped_invalid += len(dropped)
        return dropped

    def kept_pairs(self) -> list[tuple[int, int]]:
        return sorted(self._final)

    def assemble(
        self,
        landmarks: FloatArray,
        tree_paths: dict[tuple[int, int], tuple[float, PathMaker]],
        segments: SegmentCosts,
        edges_valid: EdgesValid,
        options: AssemblyOptions,
        direct: NDArray[np.bool_],
        **fields: object,
    ) -> MultiGoalResult:
        """The :class:`MultiGoalResult` of the current trees (``fields``: nodes, iterations, ...)."""
        m = len(landmarks)
        matrix = np.full((m, m), math.inf)
        np.fill_diagonal(matrix, 0.0)
        tree_costs = matrix.copy()
        paths: dict[tuple[int, int], FloatArray] = {}
        self.last_post_processed = []
        for (i, j), (tree_cost, make_states) in sorted(tree_paths.items()):
            tree_costs[i, j] = tree_costs[j, i] = tree_cost
            if self._final_key.get((i, j)) != tree_cost:
                self._final_key[(i, j)] = tree_cost
                self.last_post_processed.append((i, j))
                self.post_processed += 1
                states, cost = self._post_process(make_states(), i, j, segments, edges_valid, options)
                previous = self._final.get((i, j))
                if previous is None or cost < previous[0]:
                    self._final[(i, j)] = (cost, states)
        for (i, j), (cost, states) in sorted(self._final.items()):
            if i >= m or j >= m:
                continue
            matrix[i, j] = matrix[j, i] = cost
            paths[(i, j)] = states
            paths[(j, i)] = np.ascontiguousarray(states[::-1])
        total = m * (m - 1) // 2
        connected = int(np.count_nonzero(np.isfinite(matrix[np.triu_indices(m, 1)])))
        status = "APPROXIMATE_SOLUTION" if connected else "TIMEOUT"
        if m > 1 and connected == total:
            status = "EXACT_SOLUTION"
        return MultiGoalResult(
            landmarks=landmarks.copy(),
            cost_matrix=matrix,
            paths=paths,
            status=status,
            tree_costs=tree_costs,
            direct_connected=direct.copy(),
            **fields,  # type: ignore[arg-type]
        )

    @staticmethod
    def _post_process(
        states: FloatArray, i: int, j: int, segments: SegmentCosts, edges_valid: EdgesValid, options: AssemblyOptions
    ) -> tuple[FloatArray, float]:
        cost = float(np.sum(segments(states[:-1], states[1:])))
        if options.shortcut:
            short = shortcut_path(
                states,
                segments,
                edges_valid,
                ShortcutOptions(random_rounds=options.shortcut_random_rounds, seed=options.seed + 31 * i + j),
            )
            states, cost = short.states, short.cost
        if options.refine_rounds:
            refined = refine_path(
                states,
                segments,
                edges_valid,
                RefineOptions(options.refine_rounds, options.refine_step, seed=options.seed + 17 * i + j),
            )
            states, cost = refined.states, refined.cost
        return states, cost
