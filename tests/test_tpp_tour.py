"""Simulated DA-TPP tours: sensing, local correction vs global re-planning, the command's errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.cli import main
from robots.errors import InvalidInputError, UnknownNameError, WorldFileError
from robots.office_world import all_connected, office_world
from robots.world import Box, Obstacle, Sphere, World, pose_from_xyz_rpy
from robots.world_file import save_world
from tasks.tpp.motion import MotionOptions, ScratchMotionLayer
from tasks.tpp.repairing import MotionLayerUnavailableError, RepairingMotionLayer, repair_available
from tasks.tpp.sensing import RangeSensor
from tasks.tpp.tour import TourOptions, collisions_in, run_tour

FAST = MotionOptions(connect_time_s=60.0, correction_time_s=10.0, range=0.3)


def _box(name: str, cx: float, cy: float, sx: float, sy: float, hidden: bool = False) -> Obstacle:
    return Obstacle(name, Box((sx / 2, sy / 2, 1.0)), pose_from_xyz_rpy((cx, cy)), hidden)


def _ring_world(blocked: bool) -> World:
    """A block in the middle of a 10 x 6 room: corridors below and above; a hidden wall may close
    the lower one (the only short way from the base to landmark 1; the tour command test adds
    it through ``--unknown``)."""
    obstacles = [_box("block", 5.0, 3.0, 6.0, 3.0)]
    if blocked:
        obstacles.append(_box("blocker", 5.0, 0.75, 0.4, 1.5, hidden=True))
    marks = np.array([[1.0, 0.75], [9.0, 0.75], [9.0, 5.25], [1.0, 5.25]])
    return World(
        "ring",
        2,
        np.zeros(2),
        np.array([10.0, 6.0]),
        tuple(obstacles),
        marks,
        ("base", "l1", "l2", "l3"),
        robot_radius=0.2,
        sensing_range=2.5,
    )


def test_range_sensor_hits_at_the_surface_and_walls_occlude() -> None:
    disc = Obstacle("disc", Sphere(0.5), pose_from_xyz_rpy((3.0, 0.0)), hidden=True)
    sensor = RangeSensor(5.0, math.radians(10.0), rays=3)
    scan = sensor.scan(np.zeros(2), 0.0, [disc])
    assert scan.seen == (0,) and scan.hits[1]
    assert np.linalg.norm(scan.ends[1]) == pytest.approx(2.5, abs=2e-3)
    wall = _box("wall", 1.5, 0.0, 0.2, 4.0)
    behind = sensor.scan(np.zeros(2), 0.0, [wall, disc])
    assert behind.seen == (0,)  # only the wall: the disc is behind it
    assert sensor.scan(np.zeros(2), math.pi, [disc]).seen == ()


def test_office_variants_keep_every_landmark_reachable() -> None:
    for seed in range(3):
        world = office_world(seed)
        assert len(world.hidden_obstacles) == 5 and len(world.landmarks) == 8
        assert all_connected(list(world.obstacles), world.low, world.high, world.landmarks, world.robot_radius)
    assert office_world(0).obstacles != office_world(1).obstacles


def test_no_unknown_obstacles_executes_the_initial_plan() -> None:
    world = _ring_world(blocked=False)
    result = run_tour(world, ScratchMotionLayer(world, 1, FAST), TourOptions(anytime=False, speed=1.0))
    assert result.status == "COMPLETED"
    assert result.local_corrections == 0 and result.global_replans == 0
    assert result.executed_order == result.task_plan
    assert result.collisions == 0 == collisions_in(world, result.executed_path, 0.02)
    assert result.executed_length == pytest.approx(result.initial_length, rel=1e-6)
    steps = np.linalg.norm(np.diff(result.executed_path, axis=0), axis=1)
    assert steps.max() <= 0.1 + 1e-9  # at most the sensor step apart (half the radius)


def test_from_scratch_policy_replans_at_every_event_without_local_correction() -> None:
    world = _ring_world(blocked=True)
    result = run_tour(
        world, ScratchMotionLayer(world, 2, FAST), TourOptions(anytime=False, speed=1.0, policy="from-scratch")
    )
    assert result.status == "COMPLETED" and result.local_corrections == 0 and result.global_replans >= 1
    assert result.collisions == 0


def test_bad_input_gives_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(UnknownNameError, match="task-planning engine"):
        TourOptions(engine="metric-ff")
    with pytest.raises(InvalidInputError, match="eta_d"):
        TourOptions(eta_d=0.9)
    with pytest.raises(InvalidInputError, match="replan_deadline_s"):
        TourOptions(replan_deadline_s=0.0)
    lonely = World("lonely", 2, np.zeros(2), np.ones(2) * 5, (), np.zeros((0, 2)))
    with pytest.raises(InvalidInputError, match="base"):
        run_tour(lonely, ScratchMotionLayer(lonely, 0, FAST))
    if not repair_available()[0]:
        with pytest.raises(MotionLayerUnavailableError, match="local_path_correction"):
            RepairingMotionLayer(_ring_world(False))
    world_file = tmp_path / "ring.yaml"
    save_world(_ring_world(False), world_file)
    bad = tmp_path / "unknown.yaml"
    bad.write_text("obstacles:\n  - {type: box, size: [1, 1], center: [5, 5], colour: red}\n", encoding="utf-8")
    extra = tmp_path / "extra.yaml"
    extra.write_text("obstacles: []\nwhen: later\n", encoding="utf-8")
    out = tmp_path / "out.json"
    from ompl_tamp.commands.tour import load_unknown

    with pytest.raises(WorldFileError, match="colour"):
        load_unknown(str(bad), _ring_world(False))
    with pytest.raises(WorldFileError, match="when"):
        load_unknown(str(extra), _ring_world(False))
    assert main(["tour", str(world_file), "--unknown", str(bad), "--json", str(out)]) == 2
    assert main(["tour", str(world_file), "--engine", "metric-ff", "--json", str(out)]) == 2
    assert main(["tour", str(tmp_path / "missing.yaml"), "--json", str(out)]) == 2
    assert main(["tour", str(world_file), "--wait-budget", "-1", "--json", str(out)]) == 2
    assert main(["tour", str(world_file), "--replan-deadline", "0", "--json", str(out)]) == 2
    assert main(["tour", str(world_file), "--replan-deadline", "nan", "--json", str(out)]) == 2
    assert not out.exists()


def test_tour_command_writes_the_contract(tmp_path: Path) -> None:
    world_file = tmp_path / "ring.yaml"
    save_world(_ring_world(False), world_file)
    unknown = tmp_path / "unknown.yaml"
    unknown.write_text(
        "obstacles:\n  - {type: box, name: blocker, size: [0.4, 1.5], center: [5, 0.75]}\n", encoding="utf-8"
    )
    out = tmp_path / "tour.json"
    code = main(
        [
            "-q",
            "tour",
            str(world_file),
            "--unknown",
            str(unknown),
            "--speed",
            "1",
            "--no-anytime",
            "--motion",
            "scratch",
            "--seed",
            "2",
            "--wait-budget",
            "0.25",
            "--replan-deadline",
            "0.4",
            "--json",
            str(out),
        ]
    )
    data = json.loads(out.read_text())
    import jsonschema

    from ompl_tamp.output import load_schema

    jsonschema.validate(data, load_schema("tour.schema.json"))
    assert code == 0 and data["status"] == "COMPLETED" and data["motion_layer"] == "scratch"
    assert data["planner_status"] == "EXACT_SOLUTION"
    assert data["wait_budget_s"] == 0.25 and data["replan_deadline_s"] == 0.4
    for key in (
        "task_plan",
        "executed_order",
        "initial_length",
        "executed_length",
        "hindsight_length",
        "collisions",
        "local_corrections",
        "global_replans",
        "initial_planning_time_s",
        "mean_local_correction_s",
        "mean_global_replan_s",
        "events",
        "executed_path",
    ):
        assert key in data
    assert data["task_plan"][0] == data["task_plan"][-1] == 0
    # the unknown wall closes the lower corridor (the short way to landmark 1): the corrected
    # path is far longer than eta_d x the old one, so a global re-plan follows the correction
    assert data["local_corrections"] >= 1 and data["global_replans"] >= 1
    kinds = [e["kind"] for e in data["events"]]
    assert kinds.index("local_correction") < kinds.index("global_replan")
    assert sorted(data["executed_order"][1:-1]) == [1, 2, 3] and data["executed_order"][-1] == 0
    assert data["collisions"] == 0 and "blocker" in data["seen_obstacles"]
    assert data["hindsight_length"] > 0


@pytest.mark.skipif(not repair_available()[0], reason="needs the tree repair operations of the tree repair issue")
def test_repairing_layer_completes_the_blocked_tour() -> None:
    world = _ring_world(blocked=True)
    result = run_tour(world, RepairingMotionLayer(world, 2, FAST), TourOptions(anytime=False, speed=1.0))
    assert result.status == "COMPLETED", result.events
    assert result.local_corrections >= 1 and result.global_replans >= 1
    assert sorted(result.executed_order[1:-1]) == [1, 2, 3] and result.collisions == 0
    # every wait is recorded with its cause (the robot drives on while it corrects: maybe none);
    # the longest is max_wait_s
    causes = {"local_correction", "global_replan_standing", "virtual_landmark", "replan", "final_connect"}
    assert all(set(w["cause"].split("+")) <= causes and w["duration_s"] > 0 for w in result.waits)
    assert result.max_wait_s == max([0.0, *(w["duration_s"] for w in result.waits)])
    replans = [e.duration_s for e in result.events if e.kind == "global_replan"]
    assert len(result.global_replan_total_s) == len(replans)
    assert all(total >= d for total, d in zip(result.global_replan_total_s, replans, strict=True))
    assert json.loads(json.dumps(result.to_json()))["waits"] == result.waits


def test_the_virtual_landmark_prediction_is_the_longest_replan_bounded_by_the_deadline() -> None:
    from tasks.tpp.tour import TourEvent, _Run

    world = _ring_world(blocked=True)
    run = _Run(world, ScratchMotionLayer(world, 1, FAST), TourOptions(replan_deadline_s=0.5), frames=False)
    run.result.initial_planning_time_s = 0.3
    assert run._predicted_replan_s() == 0.3  # no re-plan yet: the initial planning time
    run.result.events = [TourEvent(1.0, "global_replan", 0.07), TourEvent(2.0, "global_replan", 0.4)]
    assert run._predicted_replan_s() == 0.4  # the longest, not the mean (0.235)
    run.result.events.append(TourEvent(3.0, "global_replan", 7.0))
    assert run._predicted_replan_s() == 0.5  # bounded by the deadline


def test_tour_animation_uses_the_shared_writer(tmp_path: Path) -> None:
    from PIL import Image

    from tasks.tpp.animation import save_tour_animation

    world = _ring_world(blocked=True)
    result = run_tour(world, ScratchMotionLayer(world, 1, FAST), TourOptions(anytime=False, speed=1.0), frames=True)
    gif = save_tour_animation(world, result, tmp_path / "tour.gif", max_frames=4, fps=4)
    with Image.open(gif) as image:
        assert image.format == "GIF" and 2 <= image.n_frames <= 4


def test_tour_animation_flags_are_checked_before_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    world_file = tmp_path / "ring.yaml"
    save_world(_ring_world(False), world_file)
    out = str(tmp_path / "t.json")
    assert main(["tour", str(world_file), "--json", out, "--frames", "5"]) == 2
    assert main(["tour", str(world_file), "--json", out, "--gif", str(tmp_path / "a.gif"), "--frames", "1"]) == 2
    err = capsys.readouterr().err
    assert "--frames" in err and "Traceback" not in err
    assert not (tmp_path / "t.json").exists()


@pytest.mark.skipif(not repair_available()[0], reason="needs the tree repair operations of the tree repair issue")
def test_a_replan_cut_short_by_its_deadline_still_visits_every_landmark() -> None:
    """wait_budget_s = 0: every global re-plan returns as soon as the robot can go somewhere; the
    landmarks it had not connected yet are connected while driving and still visited."""
    world = _ring_world(blocked=True)
    layer = RepairingMotionLayer(world, 2, FAST)
    result = run_tour(world, layer, TourOptions(anytime=False, speed=1.0, wait_budget_s=0.0))
    assert result.status == "COMPLETED", result.events
    assert sorted(result.executed_order[1:-1]) == [1, 2, 3] and result.unreachable == []
    assert result.collisions == 0 and result.global_replans >= 1


@pytest.mark.skipif(not repair_available()[0], reason="needs the tree repair operations of the tree repair issue")
def test_replan_with_a_deadline_returns_a_start_that_can_go_somewhere() -> None:
    world = _ring_world(blocked=True)
    layer = RepairingMotionLayer(world, 4, FAST)
    layer.plan()
    blocker = [o for o in world.obstacles if o.hidden]
    robot = np.array([3.0, 0.75])
    start = layer.replan(robot, blocker, [1, 2, 3, 0], deadline_s=0.0)
    costs = layer.result().cost_matrix
    assert np.any(np.isfinite(costs[start, [1, 2, 3]]))  # a task to go to (not only the way home)
    # no deadline: every needed pair (the robot's landmark included) is connected before it returns
    layer.replan(robot + 0.1, [], [1, 2, 3, 0])
    start = layer._virtual
    needed = [start, 0, 1, 2, 3]
    assert np.all(np.isfinite(layer.result().cost_matrix[np.ix_(needed, needed)]))


def test_the_free_prefix_of_a_route_ends_where_the_robot_first_touches_the_obstacle() -> None:
    from tasks.tpp.routes import free_prefix as _free_prefix

    route = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]])
    wall = _box("wall", 4.0, 2.0, 2.0, 0.2)  # across the second leg, y in [1.9, 2.1]
    free = _free_prefix(route, [wall], 0.2, 0.01)
    assert free == pytest.approx(4.0 + 1.7, abs=0.011)  # the disc (radius 0.2) touches at y = 1.7
    assert _free_prefix(route, [_box("far", 10.0, 10.0, 1.0, 1.0)], 0.2, 0.01) == pytest.approx(8.0)
