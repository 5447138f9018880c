"""The RTSP pipeline on a synthetic 3-DoF 'arm' (fake IK and collision checker, no meshes)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError, UnknownNameError
from tasks.rtsp.pipeline import ClusterRTSP, plan_task
from tasks.rtsp.points import read_points_csv
from tasks.rtsp.sequencing import sequence_configurations


class FakeArm:
    """3 joints; the 'TCP' is the configuration itself (enough for weights and the home point)."""

    name = "fake3"
    dof = 3
    lower = np.full(3, -np.pi)
    upper = np.full(3, np.pi)
    velocity_limits = np.array([1.0, 1.0, 2.0])
    acceleration_limits = np.array([2.0, 2.0, 4.0])
    home = np.zeros(3)

    def fk(self, q: Any) -> np.ndarray:
        t = np.eye(4)
        t[:3, 3] = np.asarray(q, dtype=float)
        return t

    def fk_batch(self, qs: Any) -> np.ndarray:
        q = np.atleast_2d(np.asarray(qs, dtype=float))
        t = np.tile(np.eye(4), (q.shape[0], 1, 1))
        t[:, :3, 3] = q
        return t


class BallChecker:
    """Collision-free unless inside a ball of joint space."""

    dimension = 3

    def __init__(self, centre: Any, radius: float) -> None:
        self.centre = np.asarray(centre, dtype=float)
        self.radius = radius

    def clearance_batch(self, qs: Any) -> np.ndarray:
        return np.linalg.norm(np.atleast_2d(qs) - self.centre, axis=1) - self.radius

    def clearance(self, q: Any) -> float:
        return float(self.clearance_batch(q)[0])

    def is_valid_batch(self, qs: Any) -> np.ndarray:
        return self.clearance_batch(qs) > 0

    def is_valid(self, q: Any) -> bool:
        return bool(self.is_valid_batch(q)[0])


def fake_ik(
    model: Any, checker: Any, points: np.ndarray, normals: np.ndarray, yaw_step: float, standoff: float
) -> list:
    """Five 'branches' per point (it and 4 symmetric shifts); points with x > 2 unreachable."""
    out = []
    for p in points:
        if p[0] > 2.0:
            out.append(np.zeros((0, 3)))
            continue
        branches = p + np.array([[0.0, 0, 0], [6.0, 0, 0], [-6.0, 0, 0], [0, 6.0, 0], [0, -6.0, 0]])
        out.append(branches[checker.is_valid_batch(branches)])
    return out


def _points(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    centres = np.array([[0.5, 0.5, 0.2], [1.5, -0.5, 0.3], [-0.8, 1.2, -0.4]])
    pts = np.vstack([c + rng.normal(0, 0.1, (n // 3, 3)) for c in centres])
    normals = np.tile([0.0, 0.0, 1.0], (pts.shape[0], 1))
    return pts, normals


@pytest.mark.parametrize("method", ["cluster-rtsp", "robotsp", "tsp", "fixed-k"])
def test_plan_visits_every_reachable_point_once(method: str) -> None:
    pts, nrm = _points(60, 0)
    pts[[3, 17]] = [3.0, 0.0, 0.0]  # unreachable
    opts = ClusterRTSP(method=method, plan_motion=False, seed=1)  # type: ignore[arg-type]
    res = plan_task(FakeArm(), BallChecker([5.0, 5.0, 5.0], 0.1), pts, nrm, opts, ik=fake_ik)
    assert res.status == "sequenced"
    assert res.unreachable.tolist() == [3, 17]
    assert sorted(res.sequence.tolist()) == sorted(set(range(60)) - {3, 17})
    assert res.points_reached == 58 and res.configurations.shape == (58, 3)
    path = res.path_configurations()
    assert np.array_equal(path[0], np.zeros(3)) and np.array_equal(path[-1], np.zeros(3))
    sets = fake_ik(None, BallChecker([5.0, 5.0, 5.0], 0.1), pts, nrm, 0.5, 0.0)
    for i, q in zip(res.sequence, res.configurations, strict=True):
        assert np.any(np.all(np.isclose(sets[i], q), axis=1))  # an IK solution of that point
    d = res.to_dict()
    for key in ("status", "method", "points_requested", "points_reached", "unreachable", "sequence"):
        assert key in d
    for key in ("configurations", "execution_time_s", "planning_time_s", "breakdown_s", "clusters"):
        assert key in d


def test_cluster_rtsp_picks_consistent_branch_and_clusters() -> None:
    pts, nrm = _points(90, 2)
    res = plan_task(FakeArm(), BallChecker([5.0, 5.0, 5.0], 0.1), pts, nrm, ClusterRTSP(plan_motion=False), ik=fake_ik)
    # the unshifted branch is nearest both the population and home: always chosen
    assert np.allclose(res.configurations, pts[res.sequence])
    assert res.clusters >= 3
    visited = res.labels
    assert np.count_nonzero(np.diff(visited)) == res.clusters - 1  # clusters visited contiguously


def test_json_roundtrip(tmp_path: Path) -> None:
    pts, nrm = _points(30, 3)
    res = plan_task(FakeArm(), BallChecker([5.0, 5.0, 5.0], 0.1), pts, nrm, ClusterRTSP(plan_motion=False), ik=fake_ik)
    out = tmp_path / "plan.json"
    res.save_json(out)
    data = json.loads(out.read_text())
    assert data["sequence"] == res.sequence.tolist() and data["status"] == "sequenced"
    assert data["execution_time_s"] is None  # NaN without motion planning


def test_bad_inputs_give_clear_errors(tmp_path: Path) -> None:
    pts, nrm = _points(12, 4)
    arm = FakeArm()
    free = BallChecker([5.0, 5.0, 5.0], 0.1)
    opts = ClusterRTSP(plan_motion=False)
    with pytest.raises(InvalidInputError, match="home"):
        plan_task(arm, BallChecker([0.0, 0.0, 0.0], 0.2), pts, nrm, opts, ik=fake_ik)
    with pytest.raises(InvalidInputError, match="reachable"):
        plan_task(arm, free, pts + np.array([5.0, 0.0, 0.0]), nrm, opts, ik=fake_ik)
    bad = pts.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InvalidInputError, match="NaN"):
        plan_task(arm, free, bad, nrm, opts, ik=fake_ik)
    f = tmp_path / "pts.csv"
    f.write_text("0,0,0,0,0,1\n1,2,3,0,0\n")
    with pytest.raises(InvalidInputError, match="6 columns"):
        read_points_csv(f)
    f.write_text("0,0,0,0,0,1\nnan,2,3,0,0,1\n")
    with pytest.raises(InvalidInputError, match="NaN"):
        read_points_csv(f)
    f.write_text("0,0,0,0,0,1\n1,2,3,0,1,0\n")
    p, n = read_points_csv(f)
    assert p.shape == (2, 3) and np.allclose(np.linalg.norm(n, axis=1), 1.0)
    with pytest.raises(UnknownNameError):
        ClusterRTSP(method="annealing")  # type: ignore[arg-type]
    with pytest.raises(UnknownNameError):
        ClusterRTSP(solver="concorde")
    with pytest.raises(InvalidInputError):
        ClusterRTSP(b_s=0.7, b_0=0.7)
    with pytest.raises(InvalidInputError):
        sequence_configurations([], np.zeros(3))


def test_max_time_metric_and_lkh_solver() -> None:
    pts, nrm = _points(45, 5)
    for solver in ("2opt", "lkh"):
        opts = ClusterRTSP(plan_motion=False, metric="max_time", solver=solver)
        res = plan_task(FakeArm(), BallChecker([5.0, 5.0, 5.0], 0.1), pts, nrm, opts, ik=fake_ik)
        assert sorted(res.sequence.tolist()) == list(range(45))
