"""p-Cluster-RTSP (tasks.rtsp.partial) on the synthetic 3-DoF arm: sub-tasks planned in worker
processes, released only when verified, executed in simulated time."""

from __future__ import annotations

import concurrent.futures as cf
import functools
from typing import Any

import numpy as np
import pytest
from test_rtsp_pipeline import BallChecker, FakeArm, _points, fake_ik

from ompl_tamp.errors import InvalidInputError
from tasks.rtsp.motion import MotionOptions
from tasks.rtsp.partial import (
    ExecutionQueue,
    PartialOptions,
    SubTaskPool,
    SubTaskResult,
    plan_partial,
)
from tasks.rtsp.pipeline import ClusterRTSP, plan_task
from tasks.rtsp.result import SegmentResult

MOTION = MotionOptions(time_limit=0.5, first_time_limit=None, shortcut_iterations=0, improve_queries=0)


def fake_world(centre: tuple[float, float, float], radius: float) -> tuple[Any, Any]:
    """The worker's arm and checker (module level: picklable by name for spawned workers)."""
    return FakeArm(), BallChecker(list(centre), radius)


@pytest.fixture(scope="module")
def free_pool() -> Any:
    opts = ClusterRTSP(seed=3, motion=MOTION)
    with SubTaskPool(functools.partial(fake_world, (5.0, 5.0, 5.0), 0.1), opts, workers=2) as pool:
        pool.warm()
        yield pool


@pytest.mark.parametrize("chunk", [None, 4])
def test_partial_executes_exactly_the_cluster_rtsp_plan(free_pool: Any, chunk: int | None) -> None:
    pts, nrm = _points(90, 4)
    pts[11] = [3.0, 0.0, 0.0]  # unreachable
    arm, checker = fake_world((5.0, 5.0, 5.0), 0.1)
    opts = free_pool.options
    serial = plan_task(arm, checker, pts, nrm, opts, ik=fake_ik)
    part = PartialOptions(segments_per_subtask=chunk)
    run = plan_partial(arm, checker, pts, nrm, opts, pool=free_pool, ik=fake_ik, partial=part)
    res = run.result
    assert res.status == serial.status == "success"
    assert res.sequence.tolist() == serial.sequence.tolist()
    assert np.array_equal(res.configurations, serial.configurations)
    assert res.labels.tolist() == serial.labels.tolist() and serial.clusters >= 3
    assert len(res.segments) == len(serial.segments)
    for a, b in zip(res.segments, serial.segments, strict=True):  # free space: every move straight
        assert a.status == b.status == "direct"
        t = np.linspace(0.0, b.duration_s, 11)
        assert a.duration_s == b.duration_s
        assert np.array_equal(a.trajectory.sample(t)[0], b.trajectory.sample(t)[0])
    assert res.execution_time_s == pytest.approx(serial.execution_time_s, rel=1e-12)
    # the timeline: sub-tasks in tour order, none before it was released, none overlapping
    visited = [s.cluster for s in run.subtasks]
    assert [c for k, c in enumerate(visited) if k == 0 or visited[k - 1] != c] == run.plan.visit_order()
    if chunk is not None:
        assert len(run.subtasks) > len(run.plan.visit_order())
    for prev, cur in zip(run.subtasks, run.subtasks[1:], strict=False):
        assert cur.start_s >= prev.end_s - 1e-12 and cur.start_s >= cur.released_s - 1e-12
        assert cur.idle_before_s == pytest.approx(max(0.0, cur.released_s - prev.end_s))
    assert run.pre_execution_time_s == run.subtasks[0].released_s > 0
    assert run.execution_time_s == pytest.approx(serial.execution_time_s)
    assert run.completion_time_s == pytest.approx(run.pre_execution_time_s + run.execution_time_s + run.idle_time_s)
    assert run.idle_time_s == pytest.approx(sum(s.idle_before_s for s in run.subtasks))
    # what was executed starts and ends at home and passed the independent collision check
    assert run.collisions == 0
    assert np.allclose(run.executed_q[0], arm.home) and np.allclose(run.executed_q[-1], arm.home)
    assert np.all(np.diff(run.executed_t) >= -1e-12)
    data = run.to_dict()
    for key in ("pre_execution_time_s", "idle_time_s", "completion_time_s", "sequence", "status"):
        assert key in data


def test_partial_with_planned_segments_keeps_the_sequence() -> None:
    pts, nrm = _points(45, 2)
    centre, radius = (0.9, 0.0, 0.25), 0.3
    arm, checker = fake_world(centre, radius)
    opts = ClusterRTSP(seed=1, motion=MOTION, method="fixed-k", k=3)
    serial = plan_task(arm, checker, pts, nrm, opts, ik=fake_ik)
    with SubTaskPool(functools.partial(fake_world, centre, radius), opts, workers=1) as pool:
        run = plan_partial(arm, checker, pts, nrm, opts, pool=pool, ik=fake_ik, partial=PartialOptions(workers=1))
    assert run.result.sequence.tolist() == serial.sequence.tolist()
    assert [s.status for s in run.result.segments] == [s.status for s in serial.segments]
    assert sum(s.status == "planned" for s in serial.segments) >= 1  # the ball blocks some moves
    assert run.collisions == 0 and run.result.status == serial.status == "success"
    assert all(s.verified for s in run.result.segments)


def _segment(ok: bool) -> SegmentResult:
    return SegmentResult("direct", np.zeros((2, 3)), 1.0, 0.0, 0.0, ok)


def _done(result: SubTaskResult) -> cf.Future[SubTaskResult]:
    f: cf.Future[SubTaskResult] = cf.Future()
    f.set_result(result)
    return f


def test_queue_never_hands_out_an_unverified_subtask() -> None:
    bad = SubTaskResult(0, 7, np.array([0]), (_segment(True), _segment(False)), 0.1, 0)
    good = SubTaskResult(0, 7, np.array([0]), (_segment(True), _segment(True)), 0.1, 1)
    calls: list[tuple[int, int]] = []

    def resubmit(position: int, attempt: int) -> cf.Future[SubTaskResult]:
        calls.append((position, attempt))
        return _done(good)

    queue = ExecutionQueue(1, resubmit, retries=1)
    queue.add(0, _done(bad))
    out = queue.next()
    assert out is not None and out[0] is good and out[0].verified  # the re-plan, not the bad one
    assert calls == [(0, 1)] and queue.attempts == {0: 2}
    assert queue.next() is None

    never = ExecutionQueue(2, lambda p, a: _done(bad), retries=2)
    never.add(0, _done(bad))
    assert never.next() is None and never.failed is bad and never.attempts == {0: 3}
    # a sub-task after a failed one is never handed out either, and one still queued is cancelled
    never.add(1, _done(good))
    assert never.next() is None
    waiting: cf.Future[SubTaskResult] = cf.Future()
    never.add(1, waiting)
    never.cancel()
    assert waiting.cancelled()


def test_partial_refuses_whole_sequence_options(free_pool: Any) -> None:
    pts, nrm = _points(12, 0)
    arm, checker = fake_world((5.0, 5.0, 5.0), 0.1)
    for bad in (
        ClusterRTSP(seed=3, motion=MOTION, refine=True),
        ClusterRTSP(seed=3, motion=MOTION, method="robotsp"),
        ClusterRTSP(seed=4, motion=MOTION),
    ):
        with pytest.raises(InvalidInputError):
            plan_partial(arm, checker, pts, nrm, bad, pool=free_pool, ik=fake_ik)
    with pytest.raises(InvalidInputError, match="control_period"):
        # verified at one period, executed at another: refused before any work
        opts = ClusterRTSP(seed=3, motion=MOTION)
        plan_partial(
            arm, checker, pts, nrm, opts, pool=free_pool, ik=fake_ik, partial=PartialOptions(control_period_s=0.008)
        )
    with pytest.raises(InvalidInputError, match="workers"):
        PartialOptions(workers=0)


def test_cli_partial_writes_the_contract_and_the_partial_times(tmp_path: Any, capsys: Any) -> None:
    import json

    import jsonschema

    from ompl_tamp.cli import main
    from ompl_tamp.output import load_schema

    out = tmp_path / "partial.json"
    code = main(["rtsp", "A", "--points", "10", "--partial", "--workers", "1", "--json", str(out)])
    assert code == 0, capsys.readouterr().err
    data = json.loads(out.read_text())
    jsonschema.validate(data, load_schema("rtsp.schema.json"))
    assert data["status"] == "success" and data["home_substituted"] is False
    assert 0 < data["pre_execution_time_s"] <= data["completion_time_s"]
    assert data["completion_time_s"] == pytest.approx(
        data["pre_execution_time_s"] + data["execution_time_s"] + data["idle_time_s"]
    )
    assert main(["rtsp", "A", "--points", "10", "--partial", "--method", "robotsp"]) == 2
    assert main(["rtsp", "A", "--points", "10", "--workers", "2"]) == 2


def test_bench_partial_rtsp_tiny_run_matches_its_schema(tmp_path: Any) -> None:
    import json

    from test_bench_scripts import _script, _validate

    bench = _script("bench_partial_rtsp")
    out = tmp_path / "partial.json"
    argv = ["--cells", "A", "--points", "10", "--seeds", "1", "--planners", "1", "--quiet", "--json", str(out)]
    assert bench.main(argv) == 0
    data = json.loads(out.read_text())
    _validate("bench_partial_rtsp", data)
    methods = [r["method"] for r in data["runs"]]
    assert methods == ["cluster-rtsp", "partial", "partial-chunks"]
    for r in data["runs"][1:]:
        assert r["same_sequence_as_cluster_rtsp"] and r["direct_segments_identical"] and r["collisions"] == 0
        assert r["home_substituted"] is False and r["points_requested"] == 10
    assert set(data["summary"]["medians"]) == {"partial:A", "partial-chunks:A"}
