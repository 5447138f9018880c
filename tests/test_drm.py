"""Dynamic roadmaps: offline mapping, storage, online invalidation, A*, queries (UR5, tiny roadmaps)."""

from __future__ import annotations

import numpy as np
import pytest

from ompl_ext.arm import make_arm_space_information
from ompl_ext.switchable import SwitchableChecker
from planners.drm import DRM, DrmOptions
from planners.drm_graph import astar, dijkstra_cost
from robots.arm.cells import load_cell
from robots.arm.collision import ArmCollisionChecker, CollisionOptions
from robots.arm.roadmap import RoadmapOptions, build_roadmap
from robots.arm.roadmap_store import load_roadmap, save_roadmap
from robots.arm.voxels import LinkPointCloud, VoxelGrid, configuration_voxels, edge_voxels_dense, edge_voxels_midpoint
from robots.errors import InvalidInputError, RoadmapError
from robots.parallel import EngineOptions
from robots.world import Box, Obstacle, pose_from_xyz_rpy

VOXEL = 0.1
SPACING = VOXEL / 4


@pytest.fixture(scope="module")
def cell():  # type: ignore[no-untyped-def]
    return load_cell("A", robot="ur5")


@pytest.fixture(scope="module")
def roadmap(cell):  # type: ignore[no-untyped-def]
    options = RoadmapOptions(nodes=120, voxel_size=VOXEL, neighbours=6, point_spacing=SPACING, mapping="points", seed=3)
    return build_roadmap(cell, options, EngineOptions(serial=True), robot="ur5")


@pytest.fixture(scope="module")
def cloud(cell):  # type: ignore[no-untyped-def]
    return LinkPointCloud.of(cell.arm, SPACING)


def _box_checker(arm, centre, side):  # type: ignore[no-untyped-def]
    box = Obstacle("probe", Box((side / 2,) * 3), pose_from_xyz_rpy(tuple(centre)))
    return ArmCollisionChecker(arm, (box,), CollisionOptions(self_collision=False, tool_contact_tolerance=0.0))


def test_mapped_voxels_collide_and_unmapped_do_not(cell, roadmap, cloud) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(0)
    grid = roadmap.grid
    for k in rng.choice(len(roadmap.nodes), 3, replace=False):
        q = roadmap.nodes[k]
        mapped = np.flatnonzero(np.diff(roadmap.node_indptr)[:] > 0)
        mine = np.array(
            [v for v in mapped if k in roadmap.node_indices[roadmap.node_indptr[v] : roadmap.node_indptr[v + 1]]]
        )
        assert mine.size > 0
        for v in rng.choice(mine, min(6, mine.size), replace=False):
            centre = grid.centres(np.array([v]))[0]
            assert not _box_checker(cell.arm, centre, grid.size).is_valid(q), f"mapped voxel {v} does not collide"
        # unmapped voxels next to the robot: a box shrunk by the point spacing never collides
        # (the documented tolerance of the point mapping)
        ijk = np.stack(np.unravel_index(mine, grid.shape), axis=1)
        near = {
            tuple(c + d)
            for c in ijk
            for d in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).T.reshape(-1, 3)
        }
        near_ids = grid.flat(np.array(sorted(near)))
        unmapped = np.setdiff1d(near_ids, mine)
        for v in rng.choice(unmapped, min(8, unmapped.size), replace=False):
            centre = grid.centres(np.array([v]))[0]
            assert _box_checker(cell.arm, centre, grid.size - 2 * SPACING).is_valid(q), f"unmapped voxel {v} collides"


def test_midpoint_procedure_finds_the_dense_voxels(cell, roadmap, cloud) -> None:  # type: ignore[no-untyped-def]
    rng = np.random.default_rng(1)
    pick = rng.choice(len(roadmap.edges), 5, replace=False)
    a, b = roadmap.nodes[roadmap.edges[pick, 0]], roadmap.nodes[roadmap.edges[pick, 1]]
    edge, vox, stats = edge_voxels_midpoint(cloud, roadmap.grid, a, b)
    dense = edge_voxels_dense(cloud, roadmap.grid, a, b, step=0.02)
    missed = sum(np.setdiff1d(d, vox[edge == k]).size for k, d in enumerate(dense))
    total = sum(d.size for d in dense)
    # documented tolerance: the midpoint recursion stops where a midpoint adds no voxel; it
    # misses at most 3 % of the voxels a 20 mrad interpolation finds (about 1 % on UR5 edges)
    assert missed <= 0.03 * total, f"missed {missed} of {total}"
    # and it finds nothing the dense interpolation does not (every voxel comes from a sample)
    for k, d in enumerate(dense):
        extra = np.setdiff1d(vox[edge == k], d)
        assert extra.size <= 0.02 * max(d.size, 1)
    assert stats["configurations"] >= 2 * len(pick)


def test_index_matches_direct_mapping(roadmap, cloud) -> None:  # type: ignore[no-untyped-def]
    rows, vox = configuration_voxels(cloud, roadmap.grid, roadmap.nodes[:5])
    for k in range(5):
        owners = [v for v in vox[rows == k]]
        for v in owners:
            assert k in roadmap.node_indices[roadmap.node_indptr[v] : roadmap.node_indptr[v + 1]]


def _planner(cell, roadmap, **kw):  # type: ignore[no-untyped-def]
    switch = SwitchableChecker(cell.checker)
    si = make_arm_space_information(cell.arm, switch)
    opts = DrmOptions(
        velocity_limits=tuple(cell.arm.velocity_limits), acceleration_limits=tuple(cell.arm.acceleration_limits), **kw
    )
    return DRM(si, roadmap, opts), switch, si


def test_invalidation_restores_nodes_when_the_obstacle_leaves(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    drm, _, _ = _planner(cell, roadmap)
    tcp = cell.arm.fk(roadmap.nodes[0])[:3, 3]
    box = Obstacle("b", Box((0.15, 0.15, 0.15)), pose_from_xyz_rpy(tuple(tcp)))
    nodes, edges = drm.set_obstacles([box])
    assert nodes > 0 and edges > 0
    assert not drm.valid_nodes[0]
    drm.set_obstacles([])
    assert drm.valid_nodes.all() and drm.valid_edges.all()
    far = Obstacle("far", Box((0.05, 0.05, 0.05)), pose_from_xyz_rpy((5.0, 5.0, 5.0)))
    assert drm.set_obstacles([far]) == (0, 0)


def test_astar_matches_dijkstra(roadmap) -> None:  # type: ignore[no-untyped-def]
    n = len(roadmap.nodes)
    adjacency: list[list[tuple[int, int, float]]] = [[] for _ in range(n)]
    for k, ((a, b), c) in enumerate(zip(roadmap.edges.tolist(), roadmap.edge_lengths.tolist(), strict=True)):
        adjacency[a].append((b, k, c))
        adjacency[b].append((a, k, c))
    rng = np.random.default_rng(2)
    ok = [True] * len(roadmap.edges)
    for _ in range(20):
        s, g = (int(v) for v in rng.integers(0, n, 2))
        h = np.linalg.norm(roadmap.nodes - roadmap.nodes[g], axis=1).tolist()
        found = astar(adjacency, ok, h, s, g)
        ref = dijkstra_cost(n, roadmap.edges, roadmap.edge_lengths, s, g)
        if np.isinf(ref):
            assert found is None
        else:
            assert found is not None and found[1] == pytest.approx(ref, abs=1e-9)
            seq = found[0]
            assert seq[0] == s and seq[-1] == g


def test_query_inside_an_obstacle_is_reported(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    drm, switch, _ = _planner(cell, roadmap)
    start, goal = roadmap.nodes[0], roadmap.nodes[1]
    box = Obstacle("b", Box((0.1, 0.1, 0.1)), pose_from_xyz_rpy(tuple(cell.arm.fk(goal)[:3, 3])))
    switch.switch(ArmCollisionChecker(cell.arm, (*cell.obstacles, box)))
    drm.set_obstacles([box])
    result = drm.plan(start, goal)
    assert result.status == "invalid_goal" and "goal" in result.message
    result = drm.plan(goal, start)
    assert result.status == "invalid_start"


def test_no_returned_path_collides(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    from ompl_ext.validity import check_edges

    drm, switch, _ = _planner(cell, roadmap)
    rng = np.random.default_rng(4)
    answered = 0
    for _ in range(8):
        i, j = (int(v) for v in rng.choice(len(roadmap.nodes), 2, replace=False))
        start, goal = roadmap.nodes[i], roadmap.nodes[j]
        mid = cell.arm.fk(0.5 * (start + goal))[:3, 3] + rng.normal(0, 0.1, 3)
        box = Obstacle("b", Box((0.08, 0.08, 0.08)), pose_from_xyz_rpy(tuple(mid)))
        full = ArmCollisionChecker(cell.arm, (*cell.obstacles, box))
        switch.switch(full)
        drm.set_obstacles(
            [box], dynamic_checker=ArmCollisionChecker(cell.arm, (box,), CollisionOptions(self_collision=False))
        )
        result = drm.plan(start, goal)
        if result.status in ("invalid_start", "invalid_goal", "no_path"):
            assert result.path.shape[0] == 0 and result.message
            continue
        assert result.ok, result.message
        answered += 1
        independent = ArmCollisionChecker(cell.arm, (*cell.obstacles, box))
        assert np.allclose(result.path[0], start) and np.allclose(result.path[-1], goal)
        assert check_edges(independent, result.path[:-1], result.path[1:], 0.005).all()
        samples = result.trajectory.sample(np.linspace(0, result.trajectory.duration, 400))[0]
        assert independent.is_valid_batch(samples).all()
        speed = np.abs(result.trajectory.sample(np.linspace(0, result.trajectory.duration, 200))[1])
        assert np.max(speed / (0.5 * cell.arm.velocity_limits)) <= 1.02, np.max(
            speed / (0.5 * cell.arm.velocity_limits)
        )
    assert answered >= 3


def test_simple_setup_solves_with_drm(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    from ompl import geometric as og

    from ompl_ext.spaces import array_to_state, path_to_array

    drm, _, si = _planner(cell, roadmap)
    ss = og.SimpleSetup(si)
    ss.setPlanner(drm)
    start, goal = array_to_state(si, roadmap.nodes[5]), array_to_state(si, roadmap.nodes[40])
    ss.setStartAndGoalStates(start, goal)
    assert bool(ss.solve(1.0))
    assert ss.haveExactSolutionPath()
    path = path_to_array(ss.getSolutionPath(), si)
    assert np.allclose(path[0], roadmap.nodes[5]) and np.allclose(path[-1], roadmap.nodes[40])


def test_stored_roadmap_round_trip_and_refusal(cell, roadmap, tmp_path) -> None:  # type: ignore[no-untyped-def]
    target = tmp_path / "r.npz"
    save_roadmap(roadmap, target)
    again = load_roadmap(target, cell.arm, cell.obstacles)
    assert np.array_equal(again.nodes, roadmap.nodes) and np.array_equal(again.edge_indices, roadmap.edge_indices)
    with pytest.raises(RoadmapError, match="robot"):
        load_roadmap(target, load_cell("A", robot="ur3").arm)
    with pytest.raises(RoadmapError, match="cell"):
        load_roadmap(target, cell.arm, load_cell("B", robot="ur5").obstacles, cell="B")
    data = target.read_bytes()
    (tmp_path / "cut.npz").write_bytes(data[: len(data) // 2])
    with pytest.raises(RoadmapError, match="truncated"):
        load_roadmap(tmp_path / "cut.npz")


def test_bad_input_gives_clear_errors(cell) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match="voxel size"):
        RoadmapOptions(voxel_size=0.0)
    with pytest.raises(InvalidInputError, match="voxel size"):
        VoxelGrid.around_arm(cell.arm, -1.0)
    with pytest.raises(InvalidInputError, match="empty"):
        RoadmapOptions(workspace_low=(0.5, 0.0, 0.0), workspace_high=(0.2, 1.0, 1.0))
    far = RoadmapOptions(
        nodes=10, workspace_low=(5.0, 5.0, 5.0), workspace_high=(6.0, 6.0, 6.0), max_attempts_per_node=5
    )
    with pytest.raises(InvalidInputError, match="empty or out of reach"):
        build_roadmap(cell, far, EngineOptions(serial=True), robot="ur5")


def test_wrist_reduction_holds_the_wrist(cell) -> None:  # type: ignore[no-untyped-def]
    from robots.arm.roadmap import sample_task_configurations

    opts = RoadmapOptions(nodes=20, reduce_wrist=True)
    Q, _ = sample_task_configurations(cell, 20, opts, np.random.default_rng(0))
    assert np.allclose(Q[:, 3:], cell.arm.home[3:])
    tcp = cell.arm.fk_batch(Q)[:, :3, 3]
    lo, hi = cell.points.min(axis=0) - 0.15, cell.points.max(axis=0) + 0.15
    assert np.all((tcp >= lo) & (tcp <= hi))


def test_point_clouds_and_spheres_occupy_their_voxels(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    from robots.arm.voxels import occupied_voxels
    from robots.world import Sphere

    grid = roadmap.grid
    rng = np.random.default_rng(5)
    centre = cell.arm.fk(roadmap.nodes[3])[:3, 3]
    points = centre + rng.uniform(-0.05, 0.05, (200, 3))
    ids = occupied_voxels(grid, points=points)
    assert np.array_equal(ids, grid.ids_of_points(points))
    ball = Obstacle("ball", Sphere(0.07), pose_from_xyz_rpy(tuple(centre)))
    sphere_ids = occupied_voxels(grid, [ball])
    # every voxel holding a point of the ball is occupied, and none lies farther than r + diagonal
    inside = points[np.linalg.norm(points - centre, axis=1) <= 0.07]
    assert np.isin(grid.ids_of_points(inside), sphere_ids).all()
    assert np.all(np.linalg.norm(grid.centres(sphere_ids) - centre, axis=1) <= 0.07 + grid.size * np.sqrt(3) / 2 + 1e-9)
    drm, _, _ = _planner(cell, roadmap)
    nodes, _ = drm.set_obstacles(points=points)
    assert nodes > 0 and not drm.valid_nodes[3]


def test_drm_is_named_in_the_registry(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    from ompl import geometric as og

    from ompl_ext.spaces import array_to_state
    from planners.drm import DRM
    from planners.registry import allocate_planner, planner_names
    from robots.errors import InvalidInputError

    _drm, _, si = _planner(cell, roadmap)
    assert "drm" in planner_names()
    with pytest.raises(InvalidInputError, match="mapper"):
        allocate_planner("drm", si)
    with pytest.raises(InvalidInputError, match="takes no roadmap"):
        allocate_planner("rrtconnect", si, mapper=roadmap)
    planner = allocate_planner("drm", si, seed=1, mapper=roadmap)
    assert isinstance(planner, DRM) and planner.getName() == "drm"
    ss = og.SimpleSetup(si)
    ss.setPlanner(planner)
    ss.setStartAndGoalStates(array_to_state(si, roadmap.nodes[5]), array_to_state(si, roadmap.nodes[40]))
    assert bool(ss.solve(1.0)) and ss.haveExactSolutionPath()


def test_split_components_are_joined_by_checked_motions(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    # the roadmap's nodes, its edges cut in two: connect_graph must join the halves with new
    # nodes/edges that an independent dense check finds free; connect_roadmap maps them too
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    from ompl_ext.validity import check_edges
    from robots.arm.roadmap_connect import ConnectOptions, connect_graph

    nodes = np.asarray(roadmap.nodes)
    half = len(nodes) // 2
    edges = np.asarray(roadmap.edges)
    same_side = (edges[:, 0] < half) == (edges[:, 1] < half)
    split = edges[same_side]

    def count(n: int, e: np.ndarray) -> tuple[int, np.ndarray]:
        m = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
        k, labels = connected_components(m, directed=False)
        return int(k), labels

    _, before = count(len(nodes), split)
    a, b = before[0], before[half]
    assert a != b
    out_nodes, out_edges, stats = connect_graph(
        nodes, split, cell.checker, cell.arm.lower, cell.arm.upper, ConnectOptions(joins=1, seed=1)
    )
    _, after = count(len(out_nodes), out_edges)
    assert after[0] == after[half]
    assert stats["joined"] >= 1 and np.array_equal(out_nodes[: len(nodes)], nodes)
    added = out_edges[~np.isin(out_edges[:, 0] * 10**6 + out_edges[:, 1], split[:, 0] * 10**6 + split[:, 1])]
    assert len(added) == stats["added_edges"] >= 1
    assert np.all(check_edges(cell.checker, out_nodes[added[:, 0]], out_nodes[added[:, 1]], 0.005))


class _SplitMapper:
    """The roadmap with the edges between its two halves of nodes removed (a WorkspaceMapper)."""

    def __init__(self, roadmap) -> None:  # type: ignore[no-untyped-def]
        self.roadmap = roadmap
        self.half = len(roadmap.nodes) // 2
        edges = np.asarray(roadmap.edges)
        self.keep = (edges[:, 0] < self.half) == (edges[:, 1] < self.half)
        self.nodes = np.asarray(roadmap.nodes)
        self.edges = edges[self.keep]
        self.edge_lengths = np.asarray(roadmap.edge_lengths)[self.keep]

    def blocked(self, obstacles=(), points=None, inflate=0.0, t=0.0):  # type: ignore[no-untyped-def]
        nodes, edges = self.roadmap.blocked(obstacles, points, inflate, t)
        renumber = np.cumsum(self.keep) - 1
        edges = np.asarray(edges, dtype=np.int64)
        return nodes, renumber[edges[self.keep[edges]]].astype(np.int32)


def test_a_passed_deadline_stops_bridges_and_fallback(cell, roadmap) -> None:  # type: ignore[no-untyped-def]
    # start and goal in different halves of a split roadmap: without a deadline the query is
    # answered by a bridge or the fallback; with the deadline passed it is cut short and says so
    mapper = _SplitMapper(roadmap)
    switch = SwitchableChecker(cell.checker)
    si = make_arm_space_information(cell.arm, switch)
    drm = DRM(si, mapper, DrmOptions(fallback_time=0.3), seed=2)
    drm.set_obstacles([])
    from ompl_ext.validity import check_edges

    start = mapper.nodes[0]
    others = mapper.nodes[mapper.half :]
    direct_free = check_edges(cell.checker, np.repeat(start[None], len(others), axis=0), others, 0.01)
    assert not direct_free.all()
    goal = others[int(np.flatnonzero(~direct_free)[0])]  # the direct move is blocked
    free = drm.query(start, goal)
    assert not free.deadline and (free.bridges > 0 or free.fallback)  # searched past the roadmap
    cut = drm.query(start, goal, time_left=lambda: 0.0)
    assert cut.status == "no_path" and cut.deadline and not cut.fallback and cut.bridges == 0
    assert "deadline" in cut.message
    later = drm.query(start, goal, time_left=lambda: 10.0)
    assert not later.deadline and (later.bridges > 0 or later.fallback)


def test_box_checkers_resized_in_place_answer_as_new_checkers(cell) -> None:  # type: ignore[no-untyped-def]
    from tasks.drm_box_checks import BoxCheckers

    arm = cell.arm
    rng = np.random.default_rng(5)
    Q = rng.uniform(arm.lower, arm.upper, (150, arm.dof))
    pose = pose_from_xyz_rpy((0.45, 0.1, 0.35))
    checkers = BoxCheckers(arm, tuple(cell.obstacles), "box")
    for half in ([0.05, 0.05, 0.05], [0.2, 0.1, 0.15], [0.031, 0.02, 0.08]):  # grown, then shrunk
        for full in (True, False):
            checker, held = checkers.get(np.asarray(half), pose, full)
            assert np.all(held >= np.asarray(half) - 1e-12) and np.all(held - np.asarray(half) < 0.005 + 1e-12)
            box = Obstacle("box", Box(tuple(float(h) for h in held)), pose)  # type: ignore[arg-type]
            fresh = (
                ArmCollisionChecker(arm, (*cell.obstacles, box))
                if full
                else ArmCollisionChecker(arm, (box,), CollisionOptions(self_collision=False))
            )
            assert np.array_equal(checker.is_valid_batch(Q), fresh.is_valid_batch(Q))
            assert [checker.is_valid(q) for q in Q[:40]] == [fresh.is_valid(q) for q in Q[:40]]
    with pytest.raises(InvalidInputError, match="half extents"):
        checker.resize_box("box", np.array([0.1, -0.1, 0.1]))
