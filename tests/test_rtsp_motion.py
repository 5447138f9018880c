"""Motion stage of the RTSP pipeline: OMPL segments, TOPP-RA, the independent re-check; CLI."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.motion import SegmentPlanner, densify
from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.pipeline import ClusterRTSP, plan_task

sys.path.insert(0, str(Path(__file__).parent))
from test_rtsp_pipeline import BallChecker, FakeArm, _points, fake_ik


def _independent_check(traj_q: np.ndarray, traj_qd: np.ndarray, checker: object, v: np.ndarray) -> None:
    assert np.all(checker.is_valid_batch(traj_q))  # type: ignore[attr-defined]
    assert np.all(np.abs(traj_qd) <= v * 1.05 + 1e-6)


def test_trapezoid_metric_matches_toppra_on_straight_moves() -> None:
    from robots.arm.trajectory import time_parameterize

    rng = np.random.default_rng(0)
    v = np.array([1.0, 0.8, 1.5])
    a = np.array([2.0, 1.0, 3.0])
    for _ in range(4):
        q0, q1 = rng.uniform(-1.5, 1.5, (2, 3))
        est = configuration_distances(q0, q1, metric="trapezoid", velocity_limits=v, acceleration_limits=a)[0, 0]
        # two waypoints: the closed-form profile; three collinear ones go through TOPP-RA itself
        exact = time_parameterize(np.vstack([q0, q1]), v, a, scale=1.0)
        grid = time_parameterize(np.vstack([q0, 0.5 * (q0 + q1), q1]), v, a, scale=1.0)
        assert exact.duration == pytest.approx(est, rel=1e-12)
        # TOPP-RA cannot beat the optimum (up to its grid); its clamped spline is a little slower
        assert est * 0.99 <= grid.duration <= est * 1.08
        t = np.linspace(0.0, exact.duration, 2001)
        q, qd, qdd = exact.sample(t)
        assert np.allclose(q[0], q0) and np.allclose(q[-1], q1)
        assert np.allclose(qd[[0, -1]], 0.0)
        assert np.all(np.abs(qd) <= v + 1e-9) and np.all(np.abs(qdd) <= a + 1e-9)
        # positions are the integral of the velocities (trapezoid rule)
        steps = np.cumsum(0.5 * (qd[1:] + qd[:-1]) * np.diff(t)[:, None], axis=0)
        assert np.allclose(q[1:], q0 + steps, atol=1e-6)
        # on the line from q0 to q1
        frac = (q - q0) @ (q1 - q0) / np.dot(q1 - q0, q1 - q0)
        assert np.allclose(q, q0 + frac[:, None] * (q1 - q0)) and np.all(np.diff(frac) >= -1e-12)


def test_segment_around_an_obstacle_is_planned_and_verified() -> None:
    arm = FakeArm()
    checker = BallChecker([0.0, 0.0, 0.0], 0.5)
    planner = SegmentPlanner(arm, checker, MotionOptions(time_limit=2.0))
    qa, qb = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    seg = planner.plan(qa, qb)
    assert seg.status == "planned" and seg.verified
    assert np.allclose(seg.waypoints[0], qa) and np.allclose(seg.waypoints[-1], qb)
    t = np.linspace(0.0, seg.duration_s, 400)
    q, qd, _ = seg.trajectory.sample(t)
    _independent_check(q, qd, checker, arm.velocity_limits * 0.5)
    direct = planner.plan(np.array([1.0, 1.0, 0.0]), np.array([1.0, 1.2, 0.3]))
    assert direct.status == "direct" and direct.verified and direct.duration_s > 0
    assert densify(np.array([[0.0, 0.0], [1.0, 0.0]]), 0.3).shape == (5, 2)


def test_full_plan_on_synthetic_arm_within_limits_and_collision_free() -> None:
    pts, nrm = _points(24, 6)
    checker = BallChecker([1.0, 0.0, 0.25], 0.3)  # between two blobs
    res = plan_task(FakeArm(), checker, pts, nrm, ClusterRTSP(motion=MotionOptions(time_limit=2.0)), ik=fake_ik)
    assert res.status == "success", res.message
    assert len(res.segments) == res.points_reached + 1
    assert all(s.verified for s in res.segments)
    assert res.execution_time_s == pytest.approx(sum(s.duration_s for s in res.segments))
    t, q = res.sample(0.01)
    assert np.all(np.diff(t) > 0) and np.allclose(q[0], 0.0) and np.allclose(q[-1], 0.0)
    assert np.all(checker.is_valid_batch(q))
    speed = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
    assert np.all(speed <= FakeArm.velocity_limits * 0.5 * 1.05 + 1e-6)
    for key, value in res.breakdown_s.items():
        assert value >= 0.0, key


@pytest.fixture(scope="module")
def cell_c() -> object:
    from robots.arm.cells import load_cell

    return load_cell("C", robot="kr6", points=18, seed=3)


def test_real_arm_cell_plan_is_verified_independently(cell_c: object) -> None:
    c = cell_c
    res = plan_task(
        c.arm,  # type: ignore[attr-defined]
        c.checker,  # type: ignore[attr-defined]
        c.points,  # type: ignore[attr-defined]
        c.normals,  # type: ignore[attr-defined]
        ClusterRTSP(motion=MotionOptions(time_limit=3.0)),
        home=c.home,  # type: ignore[attr-defined]
        yaw_step=c.yaw_step,  # type: ignore[attr-defined]
        standoff=c.standoff,  # type: ignore[attr-defined]
    )
    assert res.points_reached + res.unreachable.size == 18
    assert sorted([*res.sequence.tolist(), *res.unreachable.tolist()]) == list(range(18))
    ok = [s for s in res.segments if s.status != "failed"]
    assert ok, "no segment planned"
    for seg in ok:
        assert seg.verified
        t = np.linspace(0.0, seg.duration_s, max(3, int(seg.duration_s / 0.01)))
        q, qd, qdd = seg.trajectory.sample(t)
        assert np.all(c.checker.is_valid_batch(q))  # type: ignore[attr-defined]
        assert np.all(np.abs(qd) <= c.arm.velocity_limits * 0.5 * 1.05 + 1e-6)  # type: ignore[attr-defined]
        assert np.all(np.abs(qdd) <= c.arm.acceleration_limits * 0.5 * 1.05 + 1e-6)  # type: ignore[attr-defined]
        assert np.all(q >= c.arm.lower - 1e-6) and np.all(q <= c.arm.upper + 1e-6)  # type: ignore[attr-defined]


def _parser() -> argparse.ArgumentParser:
    from ompl_tamp.commands import rtsp

    ap = argparse.ArgumentParser()
    rtsp.register(ap.add_subparsers())
    return ap


def test_cli_writes_contract_json_png_and_csv(tmp_path: Path) -> None:
    out = tmp_path / "plan.json"
    extra = ["--png", str(tmp_path / "tour.png"), "--csv", str(tmp_path / "traj.csv"), "--time-limit", "2"]
    args = _parser().parse_args(["rtsp", "A", "--robot", "kr6", "--points", "10", "--json", str(out), *extra])
    code = args.func(args)
    assert code in (0, 1)
    data = json.loads(out.read_text())
    for key in ("status", "method", "points_requested", "points_reached", "unreachable", "sequence"):
        assert key in data
    for key in ("configurations", "execution_time_s", "planning_time_s", "breakdown_s", "clusters"):
        assert key in data
    assert data["points_requested"] == 10 and len(data["configurations"]) == data["points_reached"]
    assert (tmp_path / "tour.png").stat().st_size > 1000
    csv = np.loadtxt(tmp_path / "traj.csv", delimiter=",", skiprows=1)
    assert csv.shape[1] == 7 and np.all(np.diff(csv[:, 0]) > 0)


def test_cli_bad_points_file_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    f = tmp_path / "pts.csv"
    f.write_text("0.5,0,0.5,0,0,1\n0.5,nan,0.5,0,0,1\n")
    from ompl_tamp.cli import main

    assert main(["rtsp", "A", "--robot", "kr6", "--points-file", str(f), "--no-motion"]) == 2
    assert "NaN" in capsys.readouterr().err


def test_piecewise_fallback_follows_the_polyline() -> None:
    from robots.arm.shortcut import SplicedTrajectory
    from tasks.rtsp.motion import _parameterize

    path = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])
    v, a = np.ones(3), np.ones(3)
    pw = SplicedTrajectory.chain([_parameterize(path[k : k + 2], v, a, 0.5, 0.5) for k in range(2)])
    t = np.linspace(0.0, pw.duration, 200)
    q, qd, _ = pw.sample(t)
    assert np.allclose(q[0], path[0]) and np.allclose(q[-1], path[-1])
    on_first = np.isclose(q[:, 1], 0.0) & (q[:, 0] <= 1.0 + 1e-9)
    on_second = np.isclose(q[:, 0], 1.0)
    assert np.all(on_first | on_second)  # never cuts the corner
    assert np.all(np.abs(qd) <= 0.5 * 1.05)


def test_bench_rtsp_script_contract(tmp_path: Path) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_rtsp", Path(__file__).parents[1] / "scripts/bench_rtsp.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    out = tmp_path / "runs.json"
    argv = ["--cells", "A", "--robots", "kr6", "--points", "8", "--methods", "cluster-rtsp", "robotsp"]
    assert mod.main([*argv, "--time-limit", "2", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert [r["method"] for r in data["runs"]] == ["cluster-rtsp", "robotsp"]
    for r in data["runs"]:
        for key in ("cell", "robot", "points", "method", "execution_time_s", "planning_time_s", "points_reached"):
            assert key in r
        assert "clusters" in r and r["k"] == r["clusters"]
        assert r["points_requested"] == 8 and r["home_substituted"] is False and r["ik_sampling"] == "thesis"
        # the execution lower bound holds for every method's plan
        assert r["lower_bound_s"] <= r["execution_time_s"] + 1e-9
    spec2 = importlib.util.spec_from_file_location(
        "summarise_rtsp", Path(__file__).parents[1] / "scripts/summarise_rtsp.py"
    )
    assert spec2 is not None and spec2.loader is not None
    summ = importlib.util.module_from_spec(spec2)
    spec2.loader.exec_module(summ)
    assert summ.main([str(out), str(out), "--json", str(tmp_path / "summary.json")]) == 0
    from test_bench_scripts import validate_report

    validate_report("bench_rtsp", data)
    validate_report("summarise_rtsp", json.loads((tmp_path / "summary.json").read_text()))
    cells = json.loads((tmp_path / "summary.json").read_text())["execution_time_s"]["cells"]
    assert 0 < cells["A"]["lower_bound"] <= cells["A"]["cluster-rtsp"]
    assert summ.main([str(tmp_path / "missing.json")]) == 2
    table = summ.markdown(summ.summarise([out, out])).splitlines()
    head = "| cell | robot | n | reached | RoboTSP exec (s) | cluster-rtsp | ceiling | free detours"
    assert table[0].startswith(head)
    row = table[2].split(" | ")
    robotsp = next(r for r in data["runs"] if r["method"] == "robotsp")
    assert row[0] == "| A" and float(row[4]) == pytest.approx(robotsp["execution_time_s"], abs=0.05)
    cr = next(r for r in data["runs"] if r["method"] == "cluster-rtsp")
    assert float(row[5].split()[0]) == pytest.approx(cr["execution_time_s"] / robotsp["execution_time_s"], abs=5e-4)
    free = cr["estimated_time_s"] / robotsp["execution_time_s"]
    assert float(row[7].split()[0]) == pytest.approx(free, abs=5e-4)


def test_motion_option_checks_and_coarse_to_fine_order() -> None:
    from ompl_ext.validity import coarse_to_fine_order
    from ompl_tamp.errors import InvalidInputError, UnknownNameError

    with pytest.raises(UnknownNameError, match="RRTConnect"):
        MotionOptions(fallback_planner="RRTSharp")
    with pytest.raises(InvalidInputError, match="first_time_limit"):
        MotionOptions(first_time_limit=0.0)
    for m in (1, 2, 7, 16, 33):
        order = coarse_to_fine_order(m)
        assert sorted(order.tolist()) == list(range(m)) and order[0] == m - 1
    assert coarse_to_fine_order(8).tolist()[:3] == [7, 3, 1]  # end, midpoint, quarter


def test_fallback_planner_is_used_for_the_retreat_attempts() -> None:
    arm = FakeArm()
    checker = BallChecker([0.0, 0.0, 0.0], 0.5)
    used: list[str] = []
    planner = SegmentPlanner(arm, checker, MotionOptions(time_limit=1.0, fallback_planner="LBKPIECE1"))
    original = planner._plan_ompl

    def spy(qa: np.ndarray, qb: np.ndarray, time_limit: float | None = None, planner_name: str | None = None):  # type: ignore[no-untyped-def]
        used.append(planner_name or planner.options.planner)
        return original(qa, qb, time_limit, planner_name)

    planner._plan_ompl = spy  # type: ignore[method-assign]
    planner.retreat_path = lambda q: q[None, :] + 0.0  # type: ignore[method-assign]  # a "retreat" to itself
    assert planner._path(np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), attempt=1)[1] is not None
    assert used == ["LBKPIECE1"]


def test_fallback_planner_runs_from_the_task_configurations_before_any_retreat() -> None:
    arm = FakeArm()
    checker = BallChecker([0.0, 0.0, 0.0], 0.5)
    planner = SegmentPlanner(arm, checker, MotionOptions(fallback_planner="LBKPIECE1", fallback_time_limit=1.0))
    original = planner._plan_ompl
    calls: list[tuple[str, float | None, bool]] = []
    qa, qb = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])

    def spy(a: np.ndarray, b: np.ndarray, time_limit: float | None = None, planner_name: str | None = None):  # type: ignore[no-untyped-def]
        name = planner_name or planner.options.planner
        calls.append((name, time_limit, bool(np.array_equal(a, qa) and np.array_equal(b, qb))))
        return None if name == "RRTConnect" else original(a, b, time_limit, planner_name)  # primary "fails"

    planner._plan_ompl = spy  # type: ignore[method-assign]
    retreats: list[np.ndarray] = []
    planner.retreat_path = lambda q: retreats.append(q)  # type: ignore[method-assign,func-returns-value]
    status, path = planner._path(qa, qb, attempt=0)
    assert status == "planned" and path is not None and not retreats  # solved before any retreat
    assert np.array_equal(path[0], qa) and np.array_equal(path[-1], qb)
    assert calls == [("RRTConnect", 0.3, True), ("LBKPIECE1", 1.0, True)]
    # when the fallback fails too, the first attempt ends with the primary planner between retreats
    calls.clear()
    planner._plan_ompl = lambda a, b, t=None, name=None: calls.append((name or "RRTConnect", t, True))  # type: ignore[method-assign,func-returns-value]
    planner.retreat_path = lambda q: q[None, :] + np.array([0.0, 0.0, 0.1])  # type: ignore[method-assign]
    assert planner._path(qa, qb, attempt=0) == ("planned", None)
    assert [c[0] for c in calls] == ["RRTConnect", "LBKPIECE1", "RRTConnect"] and calls[-1][1] is None
    with pytest.raises(InvalidInputError, match="fallback_time_limit"):
        MotionOptions(fallback_time_limit=-1.0)
    with pytest.raises(InvalidInputError, match="improve_time_limit"):
        MotionOptions(improve_time_limit=0.0)
    with pytest.raises(UnknownNameError, match="AORRTC"):
        MotionOptions(improve_planner="RRTSharp")


def test_slow_planned_segments_are_planned_again_and_the_fastest_kept() -> None:
    arm = FakeArm()
    checker = BallChecker([0.0, 0.0, 0.0], 0.5)
    qa, qb = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    base = SegmentPlanner(arm, checker, MotionOptions(improve_queries=0, time_limit=2.0)).plan(qa, qb)
    assert base.status == "planned" and base.verified
    planner = SegmentPlanner(arm, checker, MotionOptions(improve_queries=2, improve_ratio=1.0, time_limit=2.0))
    budgets: list[float | None] = []
    original = planner._plan_ompl

    def spy(a: np.ndarray, b: np.ndarray, time_limit: float | None = None, planner_name: str | None = None):  # type: ignore[no-untyped-def]
        budgets.append(time_limit)
        return original(a, b, time_limit, planner_name)

    planner._plan_ompl = spy  # type: ignore[method-assign]
    seg = planner.plan(qa, qb)
    assert seg.status == "planned" and seg.verified
    assert len(budgets) == 3  # the first query and two more (improve_ratio 1: always slower than straight)
    assert all(b is not None and 0.05 <= b <= 1.0 for b in budgets[1:])
    t = np.linspace(0.0, seg.duration_s, 300)
    q, qd, _ = seg.trajectory.sample(t)
    _independent_check(q, qd, checker, arm.velocity_limits * 0.5)
    with pytest.raises(InvalidInputError, match="improve"):
        MotionOptions(improve_ratio=0.5)
    named = SegmentPlanner(
        arm,
        checker,
        MotionOptions(improve_queries=1, improve_ratio=1.0, improve_planner="RRT", improve_time_limit=0.2),
    )
    queries: list[tuple[str | None, float | None]] = []
    named_original = named._plan_ompl

    def named_spy(a: np.ndarray, b: np.ndarray, time_limit: float | None = None, planner_name: str | None = None):  # type: ignore[no-untyped-def]
        queries.append((planner_name, time_limit))
        return named_original(a, b, time_limit, planner_name)

    named._plan_ompl = named_spy  # type: ignore[method-assign]
    assert named.plan(qa, qb).verified
    assert queries[-1] == ("RRT", 0.2)


@pytest.mark.shared_data
def test_retreat_detours_follow_the_checked_retreat_steps() -> None:
    """Regression (cell D, KR6, seed 1): a detour between two retreats whose path used only the
    chords task configuration -> last retreat step hit the workpiece and failed the independent
    check in every attempt; through every checked step it verifies.  The configurations were
    found with the ERICA example's KR6 meshes in the session-4 cell D (before issue 15 rebuilt the
    cells), so that cell is rebuilt here around that robot."""
    from ompl_ext.validity import check_edges
    from robots.arm.cells import _box, _reach
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.loading import ArmOverrides
    from robots.arm.scenario import find_erica_folder, load_scenario_robot
    from robots.world import Cylinder, Obstacle, pose_from_xyz_rpy

    arm = load_scenario_robot(find_erica_folder(), ArmOverrides(base_pose=np.eye(4)))
    r, shoulder = _reach(arm)
    h = shoulder[2]
    session4_d = (
        _box("ceiling", (0.35 * r, 0.0, h + 0.75 * r), (0.55 * r, 0.8 * r, 0.02 * r)),
        _box("back_wall", (-0.45 * r, 0.0, h), (0.02 * r, 0.8 * r, 0.8 * r)),
        _box("side_wall_left", (0.1 * r, 0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
        _box("side_wall_right", (0.1 * r, -0.72 * r, h), (0.6 * r, 0.02 * r, 0.8 * r)),
        Obstacle("pillar_left", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, 0.42 * r, h))),
        Obstacle("pillar_right", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((0.35 * r, -0.42 * r, h))),
        Obstacle("pillar_back", Cylinder(0.04 * r, 0.6 * r), pose_from_xyz_rpy((-0.25 * r, 0.35 * r, h))),
        _box("low_block", (0.42 * r, 0.0, h - 0.45 * r), (0.08 * r, 0.25 * r, 0.06 * r)),
        _box("bar_upper", (0.50 * r, 0.0, h + 0.45 * r), (0.03 * r, 0.6 * r, 0.03 * r)),
        Obstacle("post_front", Cylinder(0.03 * r, 0.25 * r), pose_from_xyz_rpy((0.50 * r, 0.0, h))),
    )
    cell = SimpleNamespace(arm=arm, checker=ArmCollisionChecker(arm, session4_d))
    qa = np.array([-2.868643376496562, -2.7178125043612598, -1.5569430893376432])
    qa = np.concatenate([qa, [3.1415921022856406, 0.4376331581977717, -2.345044101550551]])
    qb = np.array([-2.359756161160397, -2.6816310435345154, -1.7152775196520944])
    qb = np.concatenate([qb, [3.1415916372066564, 0.315480331493752, -1.8361564193400692]])
    planner = SegmentPlanner(cell.arm, cell.checker, MotionOptions())
    steps = planner.retreat_path(qa)
    assert steps is not None and np.allclose(planner.retreat(qa), steps[-1])
    chain = np.vstack([qa, steps])
    assert np.all(check_edges(cell.checker, chain[:-1], chain[1:], planner.options.resolution))
    status, path = planner._path(qa, qb, attempt=1)
    assert status == "planned" and path is not None
    assert np.allclose(path[1 : len(steps)], steps[:-1])  # out through every step
    seg = planner.plan(qa, qb)
    assert seg.status == "planned" and seg.verified


def test_control_period_check_rejects_every_trajectory_whose_replay_touches() -> None:
    """Straight moves grazing a small joint-space ball: whatever the 4 ms execution replay finds
    in contact, the check at the control period rejects (it tests the same states); the
    arc-length samples alone (the session-6 check) pass some of them."""
    from robots.arm.executor import ExecutionSimulator
    from robots.arm.trajectory import time_parameterize
    from tasks.rtsp.motion import verify_trajectory

    rng = np.random.default_rng(11)
    arm = FakeArm()
    vel, acc = arm.velocity_limits * 0.5, arm.acceleration_limits * 0.5
    period = 0.004
    touched = arc_missed = 0
    for _ in range(150):
        qa, qb = rng.uniform(-1.0, 1.0, (2, 3))
        along = qa + rng.uniform(0.2, 0.8) * (qb - qa)
        side = np.cross(qb - qa, rng.normal(size=3))
        radius = 0.004
        centre = along + side / np.linalg.norm(side) * radius * rng.uniform(0.3, 0.95)
        checker = BallChecker(centre, radius)
        traj = time_parameterize(np.vstack([qa, qb]), vel, acc, scale=1.0)
        replay = ExecutionSimulator(arm, period, checker).run_trajectory(traj)  # type: ignore[arg-type]
        common = {"period": 0.005, "tolerance": 0.05, "resolution": 0.02}
        ok_control, _ = verify_trajectory(
            traj, checker, arm.lower, arm.upper, vel, acc, control_period=period, **common
        )
        ok_arc, _ = verify_trajectory(traj, checker, arm.lower, arm.upper, vel, acc, **common)
        if replay.collision_time is not None:
            touched += 1
            assert not ok_control
            arc_missed += ok_arc
        else:
            assert ok_control or not np.all(checker.is_valid_batch(traj.positions(1e-3)))
    assert touched > 20 and arc_missed > 0


def test_control_period_option_is_checked() -> None:
    with pytest.raises(InvalidInputError, match="control_period"):
        MotionOptions(control_period=0.0)
    assert MotionOptions(control_period=None).control_period is None


def test_planned_segments_pass_the_replay_where_the_arc_length_check_alone_would_not() -> None:
    """The segment planner screens with the arc-length check and checks the trajectory it keeps
    at the control period: a straight move grazing a small ball between arc-length samples is
    planned again, and what it returns as verified replays without a contact."""
    from robots.arm.executor import ExecutionSimulator
    from robots.arm.trajectory import time_parameterize
    from tasks.rtsp.motion import verify_trajectory

    rng = np.random.default_rng(5)
    arm = FakeArm()
    vel, acc = arm.velocity_limits * 0.5, arm.acceleration_limits * 0.5
    common = {"period": 0.005, "tolerance": 0.05, "resolution": 0.02}
    cases = verified = 0
    for _ in range(400):
        qa, qb = rng.uniform(-1.0, 1.0, (2, 3))
        side = np.cross(qb - qa, rng.normal(size=3))
        centre = qa + 0.5 * (qb - qa) + side / np.linalg.norm(side) * 0.004 * rng.uniform(0.3, 0.9)
        checker = BallChecker(centre, 0.004)
        straight = time_parameterize(np.vstack([qa, qb]), vel, acc, scale=1.0)
        simulator = ExecutionSimulator(arm, 0.004, checker)  # type: ignore[arg-type]
        if simulator.run_trajectory(straight).collision_time is None:
            continue
        if not verify_trajectory(straight, checker, arm.lower, arm.upper, vel, acc, **common)[0]:
            continue  # the arc-length check catches this one: not the case under test
        seg = SegmentPlanner(arm, checker, MotionOptions(time_limit=1.0, retreat_distance=0.0)).plan(qa, qb)
        if seg.verified:
            assert simulator.run_trajectory(seg.trajectory).collision_time is None
            verified += 1
        cases += 1
        if cases == 3:
            break
    assert cases == 3 and verified >= 1


class _WallChecker(BallChecker):
    """A wall across joint 1 (|q1| < 0.2 collides): no path joins the two sides."""

    def clearance_batch(self, qs: Any) -> np.ndarray:
        return np.abs(np.atleast_2d(qs)[:, 0]) - 0.2


def test_cpu_clock_budgets_the_queries_in_process_cpu_time() -> None:
    import time

    with pytest.raises(UnknownNameError):
        MotionOptions(clock="gpu")
    planner = SegmentPlanner(FakeArm(), _WallChecker([0.0] * 3, 0.0), MotionOptions(clock="cpu", first_time_limit=0.3))
    assert planner._clock is time.process_time
    qa, qb = np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    c0 = time.process_time()
    assert planner._plan_ompl(qa, qb, 0.3) is None  # no path: the query runs its whole budget
    spent = time.process_time() - c0
    assert 0.3 <= spent < 1.5
    # a failed segment reports its planning time in the same clock (every attempt's budget)
    seg = SegmentPlanner(
        FakeArm(),
        _WallChecker([0.0] * 3, 0.0),
        MotionOptions(clock="cpu", first_time_limit=0.1, fallback_time_limit=0.1, time_limit=0.1, attempts=1),
    ).plan(qa, qb)
    assert seg.status == "failed" and seg.planning_time_s >= 0.2
