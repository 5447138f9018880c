"""d-Cluster-RTSP executions (seeded, behavioural): every executed state checked against the
obstacle's true pose; a parked obstacle; sub-task re-planning; points added and removed."""

from __future__ import annotations

import numpy as np
import pytest

from robots.world import Obstacle, Sphere, Trajectory, pose_from_xyz_rpy
from tasks.rtsp.dynamic import DynamicOptions, DynamicRTSP, replanning_motion_options
from tasks.rtsp.dynamic_scenario import DynamicScenario
from tasks.rtsp.pipeline import ClusterRTSP

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def cell():  # type: ignore[no-untyped-def]
    from robots.arm.cells import load_cell

    return load_cell("A", points=10, seed=2)


def _options(**kw: object) -> DynamicOptions:
    base: dict[str, object] = {
        "cluster": ClusterRTSP(population="exact", seed=2, k_min=2),
        "motion": replanning_motion_options(),
        "planning_delay": "none",
        "final_retry_s": 20.0,
        "max_time_s": 200.0,
        "seed": 2,
    }
    base.update(kw)
    return DynamicOptions(**base)  # type: ignore[arg-type]


def _scenario(obstacle: Obstacle, speed: float) -> DynamicScenario:
    return DynamicScenario(obstacle, speed, 0.05, "scripted", None)


def _far_away() -> Obstacle:
    return Obstacle("drone", Sphere(0.05), pose_from_xyz_rpy((3.0, 3.0, 3.0)), hidden=True)


def _assert_sound(result, run) -> None:  # type: ignore[no-untyped-def]
    assert result.collisions == 0
    visited = result.visited.tolist()
    assert len(visited) == len(set(visited))  # every point at most once
    # every visit at a stored IK solution of that point, the arm at rest there
    for p, q in zip(visited, result.visit_configurations, strict=True):
        assert np.min(np.abs(run.plan.ik_sets[p] - q).max(axis=1)) < 1e-6
    assert np.allclose(run.q, run.plan.home, atol=1e-6)  # back home
    # every simulated control period is booked to exactly one activity, up to each visit too
    assert sum(result.activity_s.values()) == pytest.approx(result.execution_time_s, abs=1e-6)
    assert result.visit_activity_s.shape == (len(visited), len(result.activity_s))
    assert np.all(np.diff(result.visit_activity_s, axis=0) >= -1e-9)
    assert np.all(result.visit_activity_s.sum(axis=1) <= result.visit_times_s + 1e-6)


def test_parked_obstacle_puts_its_point_on_the_unreachable_list_until_it_leaves(cell) -> None:  # type: ignore[no-untyped-def]
    from tasks.rtsp.dynamic_plan import initial_plan

    plan = initial_plan(cell, ClusterRTSP(population="exact", seed=2, k_min=2))
    from robots.arm.obstacle_distance import ObstacleDistance

    # the point farthest from the arm at home whose parked obstacle leaves the arm at home free
    tcp = np.asarray(cell.arm.fk(cell.home))[:3, 3]
    probe = ObstacleDistance(cell.arm, Obstacle("probe", Sphere(0.05)))
    target, above = -1, np.zeros(3)
    for p in np.argsort(-np.linalg.norm(cell.points - tcp, axis=1)).tolist():
        above = cell.points[p] + 0.07 * cell.normals[p]
        probe.set_pose(pose_from_xyz_rpy(above))
        if plan.ik_sets[p].shape[0] and probe.distance(cell.home) > 0.3:
            target = p
            break
    assert target >= 0
    leave = 6.0
    park = Trajectory((0.0, leave, leave + 2.0), ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.2, 0.0, 1.0)))
    drone = Obstacle("drone", Sphere(0.05), pose_from_xyz_rpy(above), hidden=True, trajectory=park)
    run = DynamicRTSP(cell, _scenario(drone, 0.8), _options(trace_period_s=0.008), plan=plan)
    result = run.run()
    _assert_sound(result, run)
    blocked = [e for e in result.events if e.kind == "unreachable" and target in e.points]
    assert blocked and blocked[0].time_s < leave
    assert target in result.visited.tolist()
    assert result.visit_times_s[result.visited.tolist().index(target)] > leave
    assert result.unreachable_at_end.size == 0 and result.status == "complete"
    # continuous velocity through every halt, escape and start (no jump between control steps)
    dv = np.abs(np.diff(result.trace_qd, axis=0)).max(axis=0) / 0.008
    assert np.all(dv <= cell.arm.acceleration_limits * 0.5 * 2.5)


def test_subtask_replanning_visits_every_remaining_point_once(cell) -> None:  # type: ignore[no-untyped-def]
    run = DynamicRTSP(cell, _scenario(_far_away(), 0.3), _options())
    first = run.plan.tour[0]
    cluster_points = set(run.plan.order_of(first).tolist())
    run.step(1.0)
    run.replan_subtask()
    result = run.run()
    _assert_sound(result, run)
    replans = result.events_of("subtask_replan")
    assert replans and set(replans[0].points) <= cluster_points
    remaining = set(replans[0].points)
    visited = result.visited.tolist()
    assert remaining <= set(visited)
    # the re-sequenced points were visited right after the replan, each once, before other clusters
    after = [p for p, t in zip(visited, result.visit_times_s, strict=True) if t > replans[0].time_s]
    assert set(after[: len(remaining)]) == remaining
    assert sorted(visited) == sorted(np.flatnonzero(run.plan.has_ik).tolist())


def test_points_added_and_removed_during_execution(cell) -> None:  # type: ignore[no-untyped-def]
    run = DynamicRTSP(cell, _scenario(_far_away(), 0.3), _options())
    run.step(1.5)
    pending = [p for p in run.plan.sequence.tolist() if p not in {v[0] for v in run.visits}]
    removed = pending[-2:]
    run.remove_points(removed)
    source = run.plan.sequence[:2]
    tangent = np.cross(cell.normals[source], np.array([0.0, 0.0, 1.0]) + 1e-3)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    added = run.add_points(cell.points[source] + 0.02 * tangent, cell.normals[source])
    result = run.run()
    _assert_sound(result, run)
    visited = set(result.visited.tolist())
    assert not visited & set(removed) and set(result.removed.tolist()) == set(removed)
    reachable_added = [p for p in added.tolist() if run.plan.ik_sets[p].shape[0] > 0]
    assert reachable_added and set(reachable_added) <= visited
    assert {e.kind for e in result.events} >= {"points_added", "points_removed"}


def test_cli_dynamic_writes_the_contract_and_refuses_bad_input(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    import jsonschema

    from ompl_tamp.cli import main
    from ompl_tamp.output import load_schema

    scenario = tmp_path / "drone.yaml"
    scenario.write_text(
        "obstacle:\n  model: scripted\n  shape: {type: sphere, radius: 0.05}\n  speed: 0.3\n"
        "  waypoints: [[1.0, -0.9, 0.4], [1.0, 0.9, 0.4]]\nsensing_period_s: 0.05\n"
    )
    out, gif = tmp_path / "run.json", tmp_path / "run.gif"
    args = ["rtsp", "A", "--points", "5", "--population", "exact", "--dynamic", str(scenario), "--json", str(out)]
    code = main([*args, "--gif", str(gif), "--gif-frames", "4"])
    data = json.loads(out.read_text())
    from PIL import Image

    with Image.open(gif) as image:  # the tool path, the points by cluster and the obstacle, frame by frame
        assert 2 <= image.n_frames <= 4
    jsonschema.validate(data, load_schema("rtsp_dynamic.schema.json"))
    assert code == (0 if data["status"] == "success" else 1)
    assert data["collisions"] == 0 and data["sequence"] == data["visited"]
    assert data["completion_time_s"] >= data["pre_execution_time_s"]
    assert main(["rtsp", "A", "--points", "5", "--dynamic", str(scenario), "--png", str(tmp_path / "a.png")]) == 2
    assert main(["rtsp", "A", "--points", "5", "--no-motion", "--gif", str(tmp_path / "b.gif")]) == 2
    assert main([*args, "--gif", str(tmp_path / "b.png")]) == 2
    bad = tmp_path / "bad.yaml"
    bad.write_text("obstacle: {model: scripted}\nsensing_period_s: 0\n")
    assert main(["rtsp", "A", "--points", "5", "--dynamic", str(bad)]) == 2


def test_escape_from_a_box_spawned_next_to_the_arm_touches_nothing() -> None:
    """The drone benchmark's seed 2: the box starts 6.6 cm from the arm at home and flies at it
    at 0.25 m/s; the escape (hard limits, near-future ranking, hysteresis) must keep every
    executed state free of the box at its true pose (it hit the arm before)."""
    from robots.arm.cells import load_cell
    from tasks.rtsp.dynamic_scenario import scenario_from_dict

    scenario = scenario_from_dict(
        {
            "obstacle": {
                "model": "random_walk",
                "shape": {"type": "box", "size": [0.3, 0.3, 0.1]},
                "speed": 0.25,
                "region": {"low": [0.5, -0.6, 0.05], "high": [1.0, 0.6, 0.9]},
                "seed": 2,
                "duration_s": 60.0,
            },
            "sensing_period_s": 0.05,
        },
        "drone",
    )
    cell_a = load_cell("A", points=20, seed=2)
    run = DynamicRTSP(cell_a, scenario, _options(cluster=ClusterRTSP(seed=2), planning_delay="none"))
    run.distance.set_pose(run._true_pose(0.0))
    assert run.distance.distance(run.plan.home) < 0.1  # the case: the box starts at the arm
    run.step(3.0)
    result = run.result()
    assert result.collisions == 0
    assert result.events_of("escape")  # it did move away


def test_next_subtask_is_planned_while_the_current_one_executes(cell) -> None:  # type: ignore[no-untyped-def]
    run = DynamicRTSP(cell, _scenario(_far_away(), 0.3), _options(planning_delay="measured"))
    result = run.run()
    _assert_sound(result, run)
    plans = result.events_of("subtask_plan")
    assert len(plans) == len(run.plan.tour)
    assert all("planned ahead" in e.detail for e in plans[1:])  # every sub-task after the first
    # the arm idles at most for the planning it waited on (the first plan precedes execution)
    waited = sum(
        e.duration_s for e in result.events if e.kind in ("subtask_plan", "subtask_replan", "trajectory_replan")
    )
    assert result.idle_time_s <= waited - plans[0].duration_s + 0.01
    assert result.visit_idle_s.size == result.visited.size
    assert np.all(np.diff(result.visit_idle_s) >= 0)


@pytest.mark.parametrize(
    "field,value", [("escape_limit_scale", 0.0), ("escape_limit_scale", 1.5), ("escape_switch_m", -1.0)]
)
def test_escape_options_are_checked(field: str, value: float) -> None:
    from robots.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match=field):
        DynamicOptions(**{field: value})  # type: ignore[arg-type]


def test_periodic_reclustering_regroups_the_later_points_and_still_visits_each_once(cell) -> None:  # type: ignore[no-untyped-def]
    """Beyond the thesis (8.3): once enough points changed assignment, the points of the later
    sub-tasks are clustered again; each stays pending exactly once and the run visits them all."""
    run = DynamicRTSP(cell, _scenario(_far_away(), 0.1), _options(recluster_share=0.1))
    assert len(run.tour) >= 2
    later = sorted(p for c in run.tour[1:] for p in run.pending[c])
    first = run.tour[0]
    run._changed_since_cluster = len(later)  # as if every later point had been reassigned
    for _ in run._maybe_recluster(0):
        pass
    assert run.tour[0] == first and len(run.tour) >= 2
    regrouped = [p for c in run.tour[1:] for p in run.pending[c]]
    assert sorted(regrouped) == later  # the same points, each once
    assert all(run.labels[p] == c for c in run.tour[1:] for p in run.pending[c])
    assert [e.kind for e in run.events].count("recluster") == 1
    result = run.run()
    _assert_sound(result, run)
    assert set(later) <= set(result.visited.tolist())
    with pytest.raises(Exception, match="recluster_share"):
        _options(recluster_share=0.0)
