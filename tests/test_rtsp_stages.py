"""The staged RTSP plan (tasks.rtsp.plan / tasks.rtsp.stages) on the synthetic 3-DoF arm."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from test_rtsp_pipeline import BallChecker, FakeArm, _points, fake_ik

from ompl_tamp.errors import InvalidInputError
from tasks.rtsp import stages
from tasks.rtsp.motion import MotionOptions, SegmentPlanner
from tasks.rtsp.pipeline import ClusterRTSP, plan_stages, plan_task
from tasks.rtsp.plan import RTSPPlan
from tasks.rtsp.sequencing import sequence_configurations

FREE = BallChecker([5.0, 5.0, 5.0], 0.1)
VARIANTS: dict[str, dict[str, Any]] = {
    "cluster-rtsp": {"method": "cluster-rtsp"},
    "tsp": {"method": "tsp"},
    "fixed-k": {"method": "fixed-k", "k": 4},
    "robotsp": {"method": "robotsp"},
    "plus": {"method": "cluster-rtsp", "metric": "trapezoid", "refine": True, "population": "exact"},
    "lkh": {"method": "cluster-rtsp", "solver": "lkh", "metric": "max_time"},
}
MOTION = MotionOptions(time_limit=0.5, first_time_limit=None, shortcut_iterations=0, improve_queries=0)


def _reference(opts: ClusterRTSP, pts: np.ndarray, nrm: np.ndarray, checker: Any) -> Any:
    """The code path before the split: every reached point's IK set into sequence_configurations."""
    from tasks.rtsp.assignment import arm_joint_weights

    arm = FakeArm()
    sets = fake_ik(arm, checker, pts, nrm, 0.5, 0.0)
    reached = np.flatnonzero([s.shape[0] > 0 for s in sets])
    seq = sequence_configurations(
        [sets[i] for i in reached],
        arm.home,
        options=opts.sequencing_options(),
        points=pts[reached],
        home_point=arm.fk(arm.home)[:3, 3],
        velocity_limits=arm.velocity_limits * opts.motion.velocity_scale,
        acceleration_limits=arm.acceleration_limits * opts.motion.acceleration_scale,
        joint_weights=arm_joint_weights(arm),
    )
    return reached[seq.order], seq


@pytest.mark.parametrize("variant", sorted(VARIANTS))
def test_staged_plan_sequences_as_before_the_split(variant: str) -> None:
    pts, nrm = _points(75, 7)
    pts[[4, 40]] = [3.0, 0.0, 0.0]  # unreachable
    opts = ClusterRTSP(plan_motion=False, seed=3, **VARIANTS[variant])
    res = plan_task(FakeArm(), FREE, pts, nrm, opts, ik=fake_ik)
    order, seq = _reference(opts, pts, nrm, FREE)
    assert res.sequence.tolist() == order.tolist()
    assert np.array_equal(res.configurations, seq.configurations)
    assert res.labels.tolist() == seq.labels.tolist() and res.clusters == seq.clusters
    assert res.extra["sequencing_cost"] == pytest.approx(seq.cost, rel=1e-12)


def test_collision_aware_rounds_as_before_the_split() -> None:
    pts, nrm = _points(60, 1)
    checker = BallChecker([1.0, 0.0, 0.0], 0.35)  # blocks straight moves between the clusters
    opts = ClusterRTSP(plan_motion=False, edge_rounds=3, seed=2)
    res = plan_task(FakeArm(), checker, pts, nrm, opts, ik=fake_ik)
    from tasks.rtsp.stages import _edge_checker

    arm = FakeArm()
    sets = fake_ik(arm, checker, pts, nrm, 0.5, 0.0)
    reached = np.flatnonzero([s.shape[0] > 0 for s in sets])
    from tasks.rtsp.assignment import arm_joint_weights

    seq = sequence_configurations(
        [sets[i] for i in reached],
        arm.home,
        options=opts.sequencing_options(),
        velocity_limits=arm.velocity_limits * 0.5,
        acceleration_limits=arm.acceleration_limits * 0.5,
        joint_weights=arm_joint_weights(arm),
        edge_valid=_edge_checker(checker, opts.edge_check_resolution),
    )
    assert res.sequence.tolist() == reached[seq.order].tolist()
    assert np.array_equal(res.configurations, seq.configurations)


def test_stages_one_by_one_and_their_invariants() -> None:
    pts, nrm = _points(90, 2)
    arm = FakeArm()
    plan = stages.new_plan(arm, pts, nrm, ClusterRTSP(plan_motion=False, seed=1))
    with pytest.raises(InvalidInputError, match="no IK stage"):
        stages.assign(plan)
    stages.solve_ik(plan, arm, FREE, ik=fake_ik)
    assert plan.ik_sets is not None and len(plan.ik_sets) == 90
    assignment = stages.assign(plan)
    sets = [plan.ik_sets[i] for i in plan.reached]
    for s, row, q in zip(sets, assignment.choice, assignment.configurations, strict=True):
        assert np.array_equal(s[row], q)  # the assigned configuration is that IK row
    clusters = stages.cluster(plan)
    assert clusters.count >= 3
    for c in range(clusters.centroids.shape[0]):
        assert np.allclose(clusters.centroids[c], assignment.configurations[clusters.labels == c].mean(axis=0))
    glob = stages.plan_global_tour(plan)
    assert sorted(glob.cluster_order.tolist()) == sorted(set(clusters.labels.tolist()))
    for c in plan.visit_order():
        tour = stages.plan_cluster_tour(plan, c)
        t = plan.visit_order().index(c)
        assert sorted(tour.points.tolist()) == sorted(plan.cluster_members(c).tolist())
        assert tour.points[0] == glob.entry_points[t] and tour.points[-1] == glob.exit_points[t]
    assert sorted(plan.sequence().tolist()) == list(range(90))
    whole = plan_stages(arm, FREE, pts, nrm, ClusterRTSP(plan_motion=False, seed=1), ik=fake_ik)
    assert whole.sequence().tolist() == plan.sequence().tolist()
    assert np.array_equal(whole.configurations(), plan.configurations())


def test_one_cluster_replanned_from_a_state_visits_the_rest_once() -> None:
    pts, nrm = _points(90, 5)
    arm = FakeArm()
    plan = plan_stages(arm, FREE, pts, nrm, ClusterRTSP(plan_motion=False, seed=0), ik=fake_ik)
    c = plan.visit_order()[1]
    before = {k: v.points.copy() for k, v in plan.cluster_tours.items()}
    tour = plan.cluster_tours[c]
    left = tour.points[2:][::-1].tolist()  # two visited, the rest in some order
    state = tour.configurations[1] + 0.01
    new = stages.plan_cluster_tour(plan, c, start_configuration=state, points=left)
    assert sorted(new.points.tolist()) == sorted(left)
    assert new.points[-1] == plan.global_tour.exit_points[1]  # still leaves at the exit point
    assert np.array_equal(new.start_configuration, state)
    for k, v in plan.cluster_tours.items():
        if k != c:
            assert np.array_equal(v.points, before[k])  # other clusters untouched
    with pytest.raises(InvalidInputError, match="not a reached point of cluster"):
        stages.plan_cluster_tour(plan, c, points=[int(plan.cluster_tours[plan.visit_order()[0]].points[0])])


def test_cluster_motions_replanned_for_one_cluster() -> None:
    pts, nrm = _points(30, 3)
    arm = FakeArm()
    checker = BallChecker([5.0, 5.0, 5.0], 0.1)
    plan = plan_stages(arm, checker, pts, nrm, ClusterRTSP(seed=0, motion=MOTION), ik=fake_ik)
    planner = SegmentPlanner(arm, checker, MOTION)
    c = plan.visit_order()[-1]
    old = plan.motions[c]
    start = stages.entry_configuration(plan, c)
    assert np.array_equal(old.start_configuration, start)
    new = stages.plan_cluster_motions(plan, c, planner, start_configuration=start + 0.05)
    assert len(new.segments) == plan.cluster_tours[c].points.size and new.verified
    assert np.allclose(new.segments[0].waypoints[0], start + 0.05)
    assert np.allclose(new.segments[-1].waypoints[-1], plan.cluster_tours[c].configurations[-1])
    assert len(plan.segments()) == plan.sequence().size + 1


def test_plan_json_round_trip(tmp_path: Path) -> None:
    from ompl_tamp.output import load_schema

    pts, nrm = _points(30, 4)
    pts[7] = [3.0, 0.0, 0.0]
    arm = FakeArm()
    checker = BallChecker([0.9, 0.0, 0.2], 0.3)
    plan = plan_stages(arm, checker, pts, nrm, ClusterRTSP(seed=1, motion=MOTION), ik=fake_ik)
    path = tmp_path / "plan.json"
    plan.save_json(path)
    data = json.loads(path.read_text())
    import jsonschema

    jsonschema.validate(data, load_schema("rtsp_plan.schema.json"))
    back = RTSPPlan.load_json(path)
    assert back.options == plan.options
    assert back.sequence().tolist() == plan.sequence().tolist()
    assert np.array_equal(back.configurations(), plan.configurations())
    assert back.unreachable.tolist() == [7]
    assert back.global_tour is not None and plan.global_tour is not None
    assert np.array_equal(back.global_tour.entry_points, plan.global_tour.entry_points)
    assert back.clusters is not None and plan.clusters is not None
    assert np.array_equal(back.clusters.centroids, plan.clusters.centroids)
    assert all(np.array_equal(a, b) for a, b in zip(back.ik_sets or [], plan.ik_sets or [], strict=True))
    for a, b in zip(back.segments(), plan.segments(), strict=True):
        assert a.status == b.status and a.verified == b.verified and a.duration_s == pytest.approx(b.duration_s)
        t = np.linspace(0.0, b.duration_s, 7)
        assert np.allclose(a.trajectory.sample(t)[0], np.asarray(b.trajectory.sample(t)[0]), atol=5e-3)
    res, res_back = plan.to_result(1.0), back.to_result(1.0)
    assert res_back.execution_time_s == pytest.approx(res.execution_time_s)
    assert res_back.status == res.status
    assert json.loads(json.dumps(back.to_dict())) == json.loads(json.dumps(plan.to_dict()))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "other"}')
    with pytest.raises(InvalidInputError, match="expected format"):
        RTSPPlan.load_json(bad)


def test_thesis_ik_sampling_reaches_the_solver() -> None:
    from robots.arm.ik import THESIS_IK

    seen: list[Any] = []

    def ik(model: Any, checker: Any, points: Any, normals: Any, **kwargs: Any) -> list:
        seen.append(kwargs.get("options"))
        return fake_ik(model, checker, points, normals, kwargs["yaw_step"], kwargs["standoff"])

    pts, nrm = _points(12, 0)
    plan_task(FakeArm(), FREE, pts, nrm, ClusterRTSP(plan_motion=False, ik_sampling="thesis"), ik=ik)
    plan_task(FakeArm(), FREE, pts, nrm, ClusterRTSP(plan_motion=False), ik=ik)
    assert seen == [THESIS_IK, None]
    with pytest.raises(Exception, match="IK sampling"):
        ClusterRTSP(ik_sampling="dense")
