"""The execution-time lower bound: exact against brute force, below every real plan."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError
from tasks.rtsp.bounds import execution_lower_bound, joint_minimum_time
from tasks.rtsp.metrics import configuration_distances
from tasks.rtsp.motion_options import MotionOptions
from tasks.rtsp.pipeline import ClusterRTSP, plan_task

sys.path.insert(0, str(Path(__file__).parent))
from test_rtsp_pipeline import BallChecker, FakeArm, _points, fake_ik

V = np.array([1.0, 0.8, 1.5])
A = np.array([2.0, 1.0, 3.0])


def _brute_force(sets: list[np.ndarray], home: np.ndarray) -> float:
    groups = [home[None, :], *sets]
    total = 0.0
    for g, rows in enumerate(groups):
        others = np.vstack([s for h, s in enumerate(groups) if h != g])
        total += float(joint_minimum_time(others[:, None, :] - rows[None, :, :], V, A).min())
    return total


def _brute_force_degree(sets: list[np.ndarray], home: np.ndarray) -> float:
    groups = [home[None, :], *sets]
    total = 0.0
    for g, rows in enumerate(groups):
        best = np.inf
        for q in rows:
            per_node = sorted(
                float(joint_minimum_time(s - q[None, :], V, A).min()) for h, s in enumerate(groups) if h != g
            )
            best = min(best, 2 * per_node[0] if len(per_node) == 1 else per_node[0] + per_node[1])
        total += 0.5 * best
    return total


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4, 5])
def test_bound_equals_brute_force(seed: int) -> None:
    rng = np.random.default_rng(seed)
    sets = [rng.uniform(-2, 2, (int(rng.integers(1, 6)), 3)) for _ in range(int(rng.integers(1, 12)))]
    if seed == 5:
        sets = sets[:1]  # one point: both moves of a node touch the same other node
    home = rng.uniform(-1, 1, 3)
    bound = execution_lower_bound(sets, home, V, A)
    assert bound.entry_s == pytest.approx(_brute_force(sets, home), rel=1e-12)
    assert bound.degree_s == pytest.approx(_brute_force_degree(sets, home), rel=1e-12)
    assert bound.degree_s >= bound.entry_s - 1e-12
    assert bound.total_s == max(bound.entry_s, bound.degree_s)
    assert bound.per_point_s.shape == (len(sets),) and np.all(bound.per_point_s > 0)


def test_degree_bound_on_many_clustered_configurations_matches_brute_force() -> None:
    # many configurations per point, so the kd-tree search must grow k before it can stop
    rng = np.random.default_rng(11)
    centres = rng.uniform(-3, 3, (30, 3))
    sets = [c + rng.normal(0.0, 0.05, (int(rng.integers(5, 40)), 3)) for c in centres]
    home = np.zeros(3)
    bound = execution_lower_bound(sets, home, V, A)
    assert bound.degree_s == pytest.approx(_brute_force_degree(sets, home), rel=1e-12)


def test_bound_is_below_every_tour_of_a_tiny_instance() -> None:
    rng = np.random.default_rng(5)
    sets = [rng.uniform(-2, 2, (2, 3)) for _ in range(4)]
    home = np.zeros(3)
    bound = execution_lower_bound(sets, home, V, A).total_s
    best = np.inf
    for order in itertools.permutations(range(4)):  # the degree bound is tight enough to matter here
        for choice in itertools.product(range(2), repeat=4):
            chain = np.vstack([home, *[sets[i][c] for i, c in zip(order, choice, strict=True)], home])
            best = min(best, float(joint_minimum_time(np.diff(chain, axis=0), V, A).sum()))
    assert bound <= best + 1e-12


def test_joint_minimum_time_never_exceeds_the_straight_synchronised_move() -> None:
    rng = np.random.default_rng(3)
    a, b = rng.uniform(-2, 2, (2, 50, 3))
    straight = np.diag(configuration_distances(a, b, metric="trapezoid", velocity_limits=V, acceleration_limits=A))
    assert np.all(joint_minimum_time(b - a, V, A) <= straight + 1e-12)


def test_every_planned_segment_lasts_at_least_its_joint_minimum_time() -> None:
    pts, nrm = _points(16, 4)
    checker = BallChecker([1.0, 0.0, 0.25], 0.3)
    res = plan_task(FakeArm(), checker, pts, nrm, ClusterRTSP(motion=MotionOptions(time_limit=2.0)), ik=fake_ik)
    v = FakeArm.velocity_limits * 0.5 * 1.05
    a = FakeArm.acceleration_limits * 0.5 * 1.05
    for seg in res.segments:
        assert seg.duration_s >= float(joint_minimum_time(seg.waypoints[-1] - seg.waypoints[0], v, a)) - 1e-9
    sets = fake_ik(FakeArm(), checker, pts, nrm, yaw_step=0.5, standoff=0.0)
    bound = execution_lower_bound([s for s in sets if len(s)], np.zeros(3), v, a)
    assert bound.total_s <= res.execution_time_s


def test_bound_bad_input() -> None:
    with pytest.raises(InvalidInputError, match="positive"):
        execution_lower_bound([np.zeros((1, 3))], np.zeros(3), -V, A)
    with pytest.raises(InvalidInputError, match="at least one"):
        execution_lower_bound([np.zeros((0, 3))], np.zeros(3), V, A)
