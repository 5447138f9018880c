"""Dynamic roadmaps (DRM): an OMPL planner answering arm queries in milliseconds while obstacles move.

Thesis 3.4.2 (after Kallman and Mataric, Leven and Hutchinson): a roadmap built offline for one
robot in one cell is mapped to workspace voxels; online, the voxels an obstacle occupies switch
off the nodes and edges they touch and A* searches what is left.  One query (thesis Table 3.3):

1. **update** (3.4.2.1) - :meth:`DRM.set_obstacles`: restore the nodes and edges the previous
   obstacles invalidated, then invalidate those mapped to the new occupied voxels (bit arrays);
2. **insert** - connect start and goal to their nearest valid nodes (kd-tree), each connection
   checked with the space's collision checker (the current obstacles);
3. **search** (3.4.2.2) - A* over the valid graph; the heuristic, the joint-space distance to
   the goal, is admissible because every edge costs its joint-space length;
4. **smooth** - greedy shortcutting of the A* path against the current obstacles (the thesis
   smooths with B-splines; shortcuts shorten the path as well) and an independent dense check of
   the result with the checker (not the voxels);
5. **parameterise** - TOPP-RA within the arm's velocity and acceleration limits; a spline that
   leaves the checked polyline into a collision is replaced by rest-to-rest straight moves.

When the valid roadmap holds no path, RRT-Connect answers the query from scratch within
``fallback_time`` (``DrmResult.fallback`` says so).  The planner never sees robot geometry: it
takes a *workspace mapper* (:class:`WorkspaceMapper`, e.g. :class:`robots.arm.roadmap_store.Roadmap`)
that owns the voxel index.
"""

from __future__ import annotations

import itertools
import logging
import time
from collections.abc import Callable, Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray
from ompl import base as ob
from ompl import geometric as og

from ompl_ext.ompl_planners import solve_simplified
from ompl_ext.planner_base import TampPlanner
from ompl_ext.spaces import array_to_path, array_to_state, goal_state_array, space_bounds
from ompl_ext.validity import check_edges, checker_of, edge_sample_points, resolution_of
from planners.drm_bridge import find_bridge
from planners.drm_graph import astar, dijkstra_cost, query_components, roadmap_labels, sides_meet
from planners.drm_options import BREAKDOWN_KEYS, SPLINE_CHECK_SPACING, DrmOptions, DrmResult, WorkspaceMapper
from planners.drm_postprocess import parameterise_path, shortcut_greedy
from robots.errors import InvalidInputError

FloatArray = NDArray[np.float64]

# the planner's public names keep their ``planners.drm`` import path (README, registry)
__all__ = [
    "BREAKDOWN_KEYS",
    "DRM",
    "SPLINE_CHECK_SPACING",
    "DrmOptions",
    "DrmResult",
    "WorkspaceMapper",
    "astar",
    "dijkstra_cost",
    "parameterise_path",
]

logger = logging.getLogger(__name__)


class DRM(TampPlanner):
    """The dynamic-roadmap planner (see the module docstring); use via SimpleSetup or a ProblemDefinition."""

    def __init__(
        self,
        si: ob.SpaceInformation,
        mapper: WorkspaceMapper,
        options: DrmOptions | None = None,
        seed: int = 0,
        name: str = "DRM",
    ) -> None:
        super().__init__(si, name, seed)
        from scipy.spatial import cKDTree

        self.options = options or DrmOptions()
        self.mapper = mapper
        nodes = np.asarray(mapper.nodes, dtype=np.float64)
        dim = int(si.getStateDimension())
        if nodes.ndim != 2 or nodes.shape[1] != dim:
            raise InvalidInputError(f"roadmap nodes have shape {nodes.shape}, the space has {dim} dimensions")
        self._nodes = nodes
        self._edges = np.asarray(mapper.edges, dtype=np.int64)
        self._costs = np.asarray(mapper.edge_lengths, dtype=np.float64)
        n, e = len(nodes), len(self._edges)
        # two extra vertices (start n, goal n + 1) and a block of spare edge ids for their
        # connections, the direct move and the bridges
        self._spare = 2 * self.options.insert_neighbours + 1 + self.options.max_bridges
        self._adjacency: list[list[tuple[int, int, float]]] = [[] for _ in range(n + 2)]
        for k, ((a, b), c) in enumerate(zip(self._edges.tolist(), self._costs.tolist(), strict=True)):
            self._adjacency[a].append((b, k, c))
            self._adjacency[b].append((a, k, c))
        self._base_degree = [len(adj) for adj in self._adjacency]
        self._touched: list[int] = []
        self._node_ok = np.ones(n, dtype=bool)
        self._edge_ok = np.ones(e + self._spare, dtype=bool)
        self._invalid_nodes = np.zeros(0, dtype=np.int64)
        self._invalid_edges = np.zeros(0, dtype=np.int64)
        self._tree = cKDTree(nodes)
        self._longest_edge = float(self._costs.max()) if self._costs.size else 1.0
        self._update_time = 0.0
        self._labels: NDArray[np.int32] | None = None
        self._dynamic_checker: Any = None
        if self.options.velocity_limits is not None:
            import toppra  # noqa: F401  (a one-time ~1 s import: paid at setup, not by the first query)
        if len(nodes) >= 2:
            # the edge sampler is a Numba kernel (ompl_ext.sample_kernels) whose first call loads
            # it: profiled in session 9, 0.4 s CPU of the first UR5 query; paid at setup instead
            edge_sample_points(nodes[:1], nodes[1:2], 0.02)

        self.last_result: DrmResult | None = None
        self._kept: list[Any] = []
        self.declare_typed_param(
            "shortcut_attempts",
            int,
            lambda v: self._set(shortcut_attempts=v),
            lambda: self.options.shortcut_attempts,
            "0:1:100",
        )
        self.declare_typed_param(
            "insert_neighbours",
            int,
            lambda v: self._set(insert_neighbours=v),
            lambda: self.options.insert_neighbours,
            "1:1:50",
        )

    def _set(self, **changes: Any) -> None:
        from dataclasses import replace

        if "insert_neighbours" in changes and 2 * changes["insert_neighbours"] + 1 > self._spare:
            raise InvalidInputError(f"insert_neighbours can be at most {self._spare // 2} for this planner")
        if "max_bridges" in changes and changes["max_bridges"] > self.options.max_bridges:
            raise InvalidInputError(f"max_bridges can be at most {self.options.max_bridges} for this planner")
        self.options = replace(self.options, **changes)

    # ------------------------------------------------------------------ update
    def set_obstacles(
        self,
        obstacles: Iterable[Any] = (),
        points: FloatArray | None = None,
        t: float = 0.0,
        dynamic_checker: Any = None,
    ) -> tuple[int, int]:
        """Restore what the previous obstacles invalidated, then invalidate what these touch (3.4.2.1).

        ``dynamic_checker`` (optional) checks configurations against these obstacles only (no
        static cell, no self-collision): the dense check of roadmap edges, which were checked
        against the static cell offline, then costs a fraction of the full check.  Returns the
        numbers of invalid nodes and edges; the time counts as the next query's update.
        """
        t0 = time.perf_counter()
        self._dynamic_checker = dynamic_checker
        self._node_ok[self._invalid_nodes] = True
        self._edge_ok[self._invalid_edges] = True
        nodes, edges = self.mapper.blocked(obstacles, points, self.options.inflate, t)
        self._invalid_nodes = np.asarray(nodes, dtype=np.int64)
        self._invalid_edges = np.asarray(edges, dtype=np.int64)
        self._node_ok[self._invalid_nodes] = False
        self._edge_ok[self._invalid_edges] = False
        self._labels = None  # component labels of the valid roadmap, computed when a query needs them
        self._update_time = time.perf_counter() - t0
        return int(self._invalid_nodes.size), int(self._invalid_edges.size)

    @property
    def valid_nodes(self) -> NDArray[np.bool_]:
        """Current validity of every roadmap node (a copy)."""
        return self._node_ok.copy()

    @property
    def valid_edges(self) -> NDArray[np.bool_]:
        """Current validity of every roadmap edge (a copy)."""
        return self._edge_ok[: len(self._edges)].copy()

    # ------------------------------------------------------------------ query
    def _checker(self) -> Any:
        checker = checker_of(self.getSpaceInformation())
        if checker is None:
            raise InvalidInputError("DRM needs a space information set up by ompl_ext (install_validity)")
        return checker

    def _resolution(self) -> float:
        return float(resolution_of(self.getSpaceInformation()) or 0.02)

    def _nearest_valid(self, q: FloatArray) -> list[tuple[int, float]]:
        k = min(len(self._nodes), 4 * self.options.insert_neighbours)
        dist, idx = self._tree.query(q, k=k)
        dist, idx = np.atleast_1d(dist), np.atleast_1d(idx)
        keep = self._node_ok[idx]
        dist, idx = dist[keep][: self.options.insert_neighbours], idx[keep][: self.options.insert_neighbours]
        return [(int(i), float(d)) for i, d in zip(idx, dist, strict=True)]

    def query(self, start: FloatArray, goal: FloatArray, time_left: Callable[[], float] | None = None) -> DrmResult:
        """Answer one query from ``start`` to ``goal`` (dof,) with the current obstacles (no OMPL problem needed).

        Start and goal connections are checked lazily (as in Lazy PRM): A* may use any of the
        ``insert_neighbours`` nearest valid nodes; the connections on the path found are checked
        with the space's checker, a blocked one is removed and A* runs again.  The roadmap edges
        on the path get the independent dense check against the current obstacles.

        ``time_left`` (optional; s, on the caller's clock) is a deadline: no bridge is searched
        and no fallback started once it is <= 0, and the fallback's budget is at most what is
        left; a query cut short says so (``DrmResult.deadline``, status ``no_path``).
        """
        opts = self.options
        cut = False
        checker = self._checker()
        res = self._resolution()
        dense = opts.check_resolution or res / 4.0
        breakdown = dict.fromkeys(BREAKDOWN_KEYS, 0.0)
        breakdown["check"] = 0.0
        breakdown["update"] = self._update_time
        self._update_time = 0.0
        start = np.asarray(start, dtype=np.float64)
        goal = np.asarray(goal, dtype=np.float64)
        empty = np.zeros((0, start.size))
        if not checker.is_valid(start):
            return DrmResult(
                "invalid_start",
                empty,
                breakdown_s=breakdown,
                message=f"start {start.tolist()} is in collision or outside the joint limits",
            )
        if not checker.is_valid(goal):
            return DrmResult(
                "invalid_goal",
                empty,
                breakdown_s=breakdown,
                message=f"goal {goal.tolist()} is in collision or outside the joint limits",
            )
        t0 = time.perf_counter()
        n, e = len(self._nodes), len(self._edges)
        s_links = self._nearest_valid(start)
        g_links = self._nearest_valid(goal)
        adjacency = self._adjacency
        for node in self._touched:  # drop the previous query's start and goal connections
            del adjacency[node][self._base_degree[node] :]
        self._touched = [node for links in (s_links, g_links) for node, _d in links]
        for u in (n, n + 1):
            adjacency[u] = []
        spare = e
        for virtual, links in ((n, s_links), (n + 1, g_links)):
            for node, d in links:
                adjacency[virtual].append((node, spare, d))
                adjacency[node].append((virtual, spare, d))
                self._edge_ok[spare] = True
                spare += 1
        # the straight start -> goal move is a connection too (checked lazily like the others):
        # A* tries it first whenever it is free, and a blocked one costs a few coarse-to-fine checks
        direct = float(np.linalg.norm(goal - start))
        adjacency[n].append((n + 1, spare, direct))
        adjacency[n + 1].append((n, spare, direct))
        self._edge_ok[spare] = True
        edge_ok = self._edge_ok.tolist()
        checked: set[int] = set()
        heuristic = np.append(np.linalg.norm(self._nodes - goal, axis=1), [np.linalg.norm(start - goal), 0.0]).tolist()
        breakdown["insert"] = time.perf_counter() - t0

        path: FloatArray | None = None
        roadmap_path: FloatArray | None = None
        dynamic = self._dynamic_checker
        bridges = 0
        bridged: list[tuple[int, int]] = []
        blocked_links, links_batched = 0, False
        polylines: dict[int, FloatArray] = {}  # bridge edge id -> interior waypoints, from its lower end
        attempts = opts.max_repairs + 2 * opts.insert_neighbours + 2
        while attempts > 0:
            attempts -= 1
            t0 = time.perf_counter()
            # A* fails only after exploring all the start reaches: skip it when the component
            # labels already show that start and goal are apart (profiled: the exhaustive
            # searches, repeated after every blocked connection, were a third of a failing query)
            apart = not self._sides_meet(adjacency, edge_ok, bridged)
            found = None if apart else astar(adjacency, edge_ok, heuristic, n, n + 1)
            breakdown["search"] += time.perf_counter() - t0
            if found is None:
                # the valid graph is split between start and goal: bridge it (checked online)
                if bridges >= opts.max_bridges or opts.bridge_attempts == 0:
                    break
                if time_left is not None and time_left() <= 0.0:
                    cut = True
                    break
                t0 = time.perf_counter()
                bridge = self._bridge(adjacency, edge_ok, start, goal, checker, res, dense)
                breakdown["search"] += time.perf_counter() - t0
                if bridge is None:
                    break
                u, v, d, via = bridge
                eid = spare + 1 + bridges  # after the connections and the direct move
                bridges += 1
                if via is not None:
                    polylines[eid] = via if u < v else via[::-1].copy()
                adjacency[u].append((v, eid, d))
                adjacency[v].append((u, eid, d))
                self._touched.extend(w for w in (u, v) if w < n)
                edge_ok[eid] = True
                checked.add(eid)
                bridged.append((u, v))
                attempts += 1
                continue
            seq = found[0]
            edge_ids = [next(eid for v, eid, _c in adjacency[a] if v == b) for a, b in itertools.pairwise(seq)]
            points = [start if w == n else goal if w == n + 1 else self._nodes[w] for w in seq]
            candidate = np.vstack(points)
            # connections (new edges): the full checker; roadmap edges (checked offline against the
            # static cell): the dense check against the current obstacles
            bad: list[int] = []
            for k, eid in enumerate(edge_ids):
                if eid in checked:
                    continue
                t0 = time.perf_counter()
                if eid >= e:
                    good = bool(check_edges(checker, candidate[k][None], candidate[k + 1][None], res)[0])
                    breakdown["insert"] += time.perf_counter() - t0
                else:
                    good = bool(check_edges(dynamic or checker, candidate[k][None], candidate[k + 1][None], dense)[0])
                    breakdown["check"] += time.perf_counter() - t0
                if good:
                    checked.add(eid)
                else:
                    bad.append(eid)
                    break
            if not bad:
                if any(eid in polylines for eid in edge_ids):
                    # an RRT-Connect bridge (checked when made): its waypoints between its ends
                    expanded = [candidate[0]]
                    for k, eid in enumerate(edge_ids):
                        via = polylines.get(eid)
                        if via is not None:
                            expanded.extend(via if seq[k] < seq[k + 1] else via[::-1])
                        expanded.append(candidate[k + 1])
                    candidate = np.asarray(expanded, dtype=np.float64)
                path = candidate
                roadmap_path = candidate
                break
            for eid in bad:
                edge_ok[eid] = False
                if eid < e:  # a roadmap edge the mapping tolerance let through: off until the next update
                    self._edge_ok[eid] = False
                    self._invalid_edges = np.append(self._invalid_edges, eid)
                    self._labels = None
                    logger.info("DRM: the dense check rejected roadmap edge %d; searching again", eid)
                else:
                    blocked_links += 1
            if blocked_links >= 2 and not links_batched:
                # lazy checks cost one A* search per blocked connection (profiled: 7 searches of
                # ~8 ms in a hard UR5 query); after two, check the remaining ones in one batch
                links_batched = True
                t0 = time.perf_counter()
                todo = [
                    (u, v, eid)
                    for u in (n, n + 1)
                    for v, eid, _c in adjacency[u]
                    if edge_ok[eid] and eid not in checked and e <= eid < spare + 1
                ]
                if todo:
                    ends_a = np.asarray([start if u == n else goal for u, _v, _eid in todo])
                    ends_b = np.asarray([goal if v == n + 1 else self._nodes[v] for _u, v, _eid in todo])
                    free = check_edges(checker, ends_a, ends_b, res)
                    for (_u, _v, eid), good in zip(todo, free.tolist(), strict=True):
                        if good:
                            checked.add(eid)
                        else:
                            edge_ok[eid] = False
                breakdown["insert"] += time.perf_counter() - t0

        fallback = False
        if path is None:
            budget = opts.fallback_time if time_left is None else min(opts.fallback_time, time_left())
            if cut or (opts.fallback and budget <= 0.0):
                cut_short = "the deadline passed"
                return DrmResult(
                    "no_path", empty, breakdown_s=breakdown, message=cut_short, bridges=bridges, deadline=True
                )
            if not opts.fallback:
                return DrmResult(
                    "no_path", empty, breakdown_s=breakdown, message="the valid roadmap connects no start to goal"
                )
            t0 = time.perf_counter()
            path = self._rrt_connect(start, goal, budget)
            breakdown["search"] += time.perf_counter() - t0
            fallback = True
            if path is None:
                return DrmResult(
                    "no_path",
                    empty,
                    fallback=True,
                    breakdown_s=breakdown,
                    message=f"no roadmap path and RRT-Connect found none in {budget:.3f} s",
                )
            if not bool(check_edges(checker, path[:-1], path[1:], dense).all()):
                # OMPL checked the fallback's edges at the space's resolution only
                return DrmResult(
                    "no_path",
                    empty,
                    fallback=True,
                    breakdown_s=breakdown,
                    message=f"RRT-Connect's path failed the independent check at {dense:.4f} rad",
                )

        t0 = time.perf_counter()
        path = self._shortcut(path, checker, dense)
        breakdown["smooth"] = time.perf_counter() - t0
        result = DrmResult(
            "exact", path, fallback=fallback, breakdown_s=breakdown, roadmap_path=roadmap_path, bridges=bridges
        )
        if opts.velocity_limits is not None and opts.acceleration_limits is not None:
            t0 = time.perf_counter()
            result.trajectory = self._parameterise(path, checker, dense)
            result.execution_time_s = float(result.trajectory.duration)
            breakdown["parameterise"] = time.perf_counter() - t0
        return result

    def _bridge(
        self,
        adjacency: list[list[tuple[int, int, float]]],
        edge_ok: list[bool],
        start: FloatArray,
        goal: FloatArray,
        checker: Any,
        res: float,
        dense: float,
    ) -> tuple[int, int, float, FloatArray | None] | None:
        """A checked connection between what start and goal reach (:func:`planners.drm_bridge.find_bridge`)."""
        labels = self._components(adjacency, edge_ok)
        bounds = space_bounds(self.getSpaceInformation())
        return find_bridge(
            self._nodes, labels, start, goal, checker, res, dense, self.options, self._longest_edge, bounds, self.rng
        )

    def _roadmap_labels(self) -> NDArray[np.int32]:
        """Connected-component labels of the roadmap nodes over the valid roadmap edges (cached
        until the next update or a rejected edge)."""
        if self._labels is None:
            self._labels = roadmap_labels(len(self._nodes), self._edges, self._edge_ok)
        return self._labels

    def _sides_meet(
        self, adjacency: list[list[tuple[int, int, float]]], edge_ok: list[bool], bridged: list[tuple[int, int]]
    ) -> bool:
        return sides_meet(self._roadmap_labels(), adjacency, edge_ok, bridged)

    def _components(self, adjacency: list[list[tuple[int, int, float]]], edge_ok: list[bool]) -> NDArray[np.int32]:
        return query_components(
            len(self._nodes), self._edges, self._edge_ok, adjacency, edge_ok, self._touched, self._base_degree
        )

    def _shortcut(self, path: FloatArray, checker: Any, res: float) -> FloatArray:
        return shortcut_greedy(path, checker, res, self.options.shortcut_attempts)

    def _parameterise(self, path: FloatArray, checker: Any, res: float) -> Any:
        opts = self.options
        assert opts.velocity_limits is not None and opts.acceleration_limits is not None
        return parameterise_path(
            path,
            checker,
            res,
            opts.velocity_limits,
            opts.acceleration_limits,
            opts.speed_scale,
            opts.topp_gridpoints_per_segment,
        )

    def _rrt_connect(self, start: FloatArray, goal: FloatArray, budget: float) -> FloatArray | None:
        si = self.getSpaceInformation()
        planner = og.RRTConnect(si)
        planner.setup()
        out = solve_simplified(planner, si, start, goal, budget)
        del planner
        return None if out is None else np.asarray(out, dtype=np.float64)

    # ------------------------------------------------------------------ OMPL contract
    def solve_starts(self, starts: FloatArray, ptc: ob.PlannerTerminationCondition) -> str:
        si = self.getSpaceInformation()
        pdef = self.getProblemDefinition()
        goal = goal_state_array(pdef, int(si.getStateDimension()))
        if goal is None:
            self.last_message = "DRM answers a single goal state (ob.GoalState)"
            return "UNRECOGNIZED_GOAL_TYPE"
        result = self.query(starts[0], goal)
        self.last_result = result
        self.last_message = result.message
        if result.status == "invalid_goal":
            return "INVALID_GOAL"
        if result.status == "invalid_start":
            return "INVALID_START"
        if not result.ok:
            return "TIMEOUT"
        path = array_to_path(si, result.path)
        self._kept.append(path)
        pdef.addSolutionPath(path, False, 0.0, self.getName())
        return "EXACT_SOLUTION"

    def clear_planner(self) -> None:
        self._kept.clear()
        self.last_result = None

    def plan(self, start: FloatArray, goal: FloatArray, time_limit: float = 1.0) -> DrmResult:
        """Solve through a fresh ``ProblemDefinition`` (the OMPL path); returns the query's result."""
        si = self.getSpaceInformation()
        pdef = ob.ProblemDefinition(si)
        sa, sb = array_to_state(si, start), array_to_state(si, goal)
        pdef.setStartAndGoalStates(sa, sb)
        self.setProblemDefinition(pdef)
        self.last_result = None
        status = self.solve(time_limit)
        result = self.last_result
        if result is None:
            result = DrmResult(
                {"INVALID_START": "invalid_start", "INVALID_GOAL": "invalid_goal"}.get(
                    self.last_status_name, "no_path"
                ),
                np.zeros((0, len(start))),
                message=self.last_message or str(status),
            )
        self.clear()
        self.last_result = result
        del pdef, sa, sb
        return result
