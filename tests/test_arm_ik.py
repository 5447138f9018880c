"""IK: closed forms reproduce their targets, find every numeric solution, respect the limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from ompl_tamp.errors import InvalidInputError
from robots.arm.ik import THESIS_IK, IKOptions, solve_ik, solve_ik_batch, solve_task_points
from robots.arm.ik_numeric import NumericIKOptions
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel
from robots.arm.targets import poses_for_target, poses_for_targets


@pytest.fixture(scope="module")
def ur5() -> ArmModel:
    return load_arm("ur5")


@pytest.fixture(scope="module")
def kr6() -> ArmModel:
    return load_arm("kr6")


def _random_poses(arm: ArmModel, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    Q = np.random.default_rng(seed).uniform(arm.lower, arm.upper, (n, arm.dof))
    return Q, arm.fk_batch(Q)


@pytest.mark.parametrize("name", ["ur5", "kr6"])
def test_analytic_solutions_reproduce_targets(name: str, ur5: ArmModel, kr6: ArmModel) -> None:
    arm = ur5 if name == "ur5" else kr6
    Q, T = _random_poses(arm, 60, seed=3)
    results = solve_ik_batch(arm, T)
    for q, pose, res in zip(Q, T, results, strict=True):
        assert res.complete and res.method == ("ur" if name == "ur5" else "opw")
        assert res.reachable
        got = arm.fk_batch(res.solutions)
        assert np.abs(got[:, :3, 3] - pose[:3, 3]).max() < 1e-6
        assert np.abs(got[:, :3, :3] - pose[:3, :3]).max() < 1e-6
        assert np.all(arm.within_limits(res.solutions))
        # the configuration the pose came from is one of the solutions
        assert np.min(np.max(np.abs(res.solutions - q), axis=1)) < 1e-6
        assert res.max_position_error < 1e-6


@pytest.mark.parametrize("name", ["ur5", "kr6"])
def test_analytic_finds_every_numeric_solution(name: str, ur5: ArmModel, kr6: ArmModel) -> None:
    arm = ur5 if name == "ur5" else kr6
    _Q, T = _random_poses(arm, 3, seed=4)
    numeric = IKOptions(method="numeric", numeric=NumericIKOptions(seeds=40, max_iterations=120, seed=1))
    for pose in T:
        found = solve_ik(arm, pose, numeric)
        assert not found.complete
        analytic = solve_ik(arm, pose)
        for q in found.solutions:
            assert np.min(np.max(np.abs(analytic.solutions - q), axis=1)) < 1e-4


def test_extra_turns_of_wide_joints(kr6: ArmModel) -> None:
    _Q, T = _random_poses(kr6, 20, seed=5)
    with_turns = solve_ik_batch(kr6, T)
    without = solve_ik_batch(kr6, T, IKOptions(extra_turns=False))
    assert sum(r.solutions.shape[0] for r in with_turns) > sum(r.solutions.shape[0] for r in without)
    for res in with_turns:
        q6 = res.solutions[:, 5]
        assert np.all(q6 >= kr6.lower[5] - 1e-9) and np.all(q6 <= kr6.upper[5] + 1e-9)
        # every solution's wrapped copy is also the same pose (FK is 2 pi periodic)
        assert np.allclose(kr6.fk_batch(res.solutions)[:, :3, 3], T[with_turns.index(res)][:3, 3], atol=1e-6)


def test_thesis_sampling_is_eight_principal_branches_per_pose(kr6: ArmModel) -> None:
    _Q, T = _random_poses(kr6, 30, seed=11)
    thesis = solve_ik_batch(kr6, T, THESIS_IK)
    extended = solve_ik_batch(kr6, T)
    for pose, few, many in zip(T, thesis, extended, strict=True):
        assert few.solutions.shape[0] <= 8 <= max(8, many.solutions.shape[0])
        assert np.allclose(kr6.fk_batch(few.solutions)[:, :3, 3], pose[:3, 3], atol=1e-6) if few.reachable else True
        inside = (few.solutions >= kr6.lower - 1e-9) & (few.solutions <= kr6.upper + 1e-9)
        assert np.all(inside)
        # principal values: a6 (+-350 deg) stays in [-pi, pi]; each thesis solution is one of ours
        assert np.all(np.abs(few.solutions[:, 5]) <= math.pi + 1e-9)
        for q in few.solutions:
            diff = np.abs(many.solutions - q).max(axis=1)
            assert diff.min() < 1e-6
        # the single-pose path gives the same set
        one = solve_ik(kr6, pose, THESIS_IK)
        assert np.allclose(np.sort(one.solutions, axis=0), np.sort(few.solutions, axis=0))
    # a point at pi/6 has at most 8 x 12 = 96 solutions (thesis 6.3.2)
    sets = solve_task_points(kr6, None, T[:5, :3, 3], -T[:5, :3, 2], math.pi / 6, 0.0, THESIS_IK)
    assert all(s.shape[0] <= 96 for s in sets) and any(s.shape[0] > 48 for s in sets)


def test_numeric_fallback_for_the_panda() -> None:
    panda = load_arm("panda")
    q = panda.home + 0.2
    res = solve_ik(panda, panda.fk(q), IKOptions(numeric=NumericIKOptions(seeds=16, redundant_samples=3)))
    assert res.method == "numeric" and not res.complete
    assert res.reachable
    got = panda.fk_batch(res.solutions)
    assert np.abs(got[:, :3, 3] - panda.fk(q)[:3, 3]).max() < 1e-6


def test_unreachable_and_bad_targets(ur5: ArmModel, kr6: ArmModel) -> None:
    far = np.eye(4)
    far[:3, 3] = [5.0, 5.0, 5.0]
    for arm in (ur5, kr6):
        res = solve_ik(arm, far)
        assert not res.reachable and res.solutions.shape == (0, 6)
    bad = np.eye(4)
    bad[0, 0] = math.nan
    with pytest.raises(InvalidInputError):
        solve_ik(ur5, bad)
    with pytest.raises(InvalidInputError):
        solve_ik(ur5, np.diag([2.0, 1.0, 1.0, 1.0]))  # not a rotation
    with pytest.raises(InvalidInputError):
        solve_ik(ur5, np.eye(3))


def test_targets_point_the_tool_into_the_surface() -> None:
    point, normal = np.array([0.5, 0.1, 0.3]), np.array([0.0, -2.0, 0.0])
    poses = poses_for_target(point, normal, math.pi / 6, standoff=0.01)
    assert poses.shape == (12, 4, 4)
    assert np.allclose(poses[:, :3, 2], [0.0, 1.0, 0.0])  # tool z = -unit normal
    assert np.allclose(poses[:, :3, 3], point + 0.01 * np.array([0.0, -1.0, 0.0]))
    for T in poses:
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and np.linalg.det(T[:3, :3]) > 0
    steps = np.einsum("ki,ki->k", poses[:-1, :3, 0], poses[1:, :3, 0])  # consecutive x axes
    assert np.allclose(np.arccos(np.clip(steps, -1, 1)), math.pi / 6)
    assert poses_for_targets(np.zeros((3, 3)), np.ones((3, 3)), 2 * math.pi).shape == (3, 1, 4, 4)
    with pytest.raises(InvalidInputError):
        poses_for_target(point, normal, 0.0)
    with pytest.raises(InvalidInputError):
        poses_for_target(point, np.zeros(3), 0.5)


def test_task_points_are_collision_free_and_verified(kr6: ArmModel) -> None:
    from robots.arm.collision import ArmCollisionChecker
    from robots.world import Box, Obstacle, pose_from_xyz_rpy

    wall = Obstacle("wall", Box((0.02, 1.0, 1.0)), pose_from_xyz_rpy((0.95, 0.0, 1.0)))
    checker = ArmCollisionChecker(kr6, [wall])
    points = np.array([[0.7, 0.0, 1.0], [0.7, 0.2, 0.9], [4.0, 0.0, 1.0]])
    normals = np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
    sols = solve_task_points(kr6, checker, points, normals, math.pi / 6, 0.0)
    assert len(sols) == 3
    assert sols[2].shape == (0, 6)  # out of reach: empty, not an error
    for sol, p, n in zip(sols[:2], points, normals, strict=False):
        assert sol.shape[0] > 0 and sol.dtype == np.float64
        assert np.all(checker.is_valid_batch(sol))
        T = kr6.fk_batch(sol)
        assert np.abs(T[:, :3, 3] - p).max() < 1e-6
        assert np.allclose(T[:, :3, 2], -n, atol=1e-6)
    unfiltered = solve_task_points(kr6, None, points, normals, math.pi / 6, 0.0)
    assert all(u.shape[0] >= s.shape[0] for u, s in zip(unfiltered, sols, strict=True))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(-math.pi, math.pi, allow_nan=False), min_size=6, max_size=6))
def test_ur_closed_form_property(ur5: ArmModel, q: list[float]) -> None:
    """For any non-singular configuration, its pose's solutions contain it and reproduce the pose.

    At the wrist singularity (sin q5 = 0) and the stretched elbow (sin q3 = 0) the solution
    set is a continuum (or degenerate); the solver then returns representatives.
    """
    assume(abs(math.sin(q[4])) > 1e-2 and abs(math.sin(q[2])) > 1e-2)
    pose = ur5.fk(np.array(q))
    res = solve_ik(ur5, pose)
    assert np.min(np.max(np.abs(res.solutions - np.array(q)), axis=1)) < 1e-6
    assert res.max_position_error < 1e-6 and res.max_orientation_error < 1e-6


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(0.0, 1.0, allow_nan=False), min_size=6, max_size=6))
def test_opw_closed_form_property(kr6: ArmModel, u: list[float]) -> None:
    """The KR6 (OPW) closed form finds any non-singular configuration inside the limits."""
    q = kr6.lower + np.array(u) * (kr6.upper - kr6.lower)
    assume(abs(math.sin(q[4])) > 1e-2)
    res = solve_ik(kr6, kr6.fk(q))
    assert res.reachable
    assert np.min(np.max(np.abs(res.solutions - q), axis=1)) < 1e-6
    assert res.max_position_error < 1e-6 and res.max_orientation_error < 1e-6


def test_wrist_singular_poses_still_get_solutions(kr6: ArmModel, ur5: ArmModel) -> None:
    """At theta5 = 0 the closed forms lose branches; the tilted retry recovers verified ones."""
    for arm, q in (
        (kr6, np.array([0.0, kr6.upper[1], kr6.upper[2], math.pi, 0.0, 1.0])),
        (ur5, np.array([0.3, -1.0, 1.2, 0.4, 0.0, 0.5])),
    ):
        pose = arm.fk(q)
        res = solve_ik(arm, pose)
        assert res.reachable
        got = arm.fk_batch(res.solutions)
        assert np.abs(got[:, :3, 3] - pose[:3, 3]).max() < 1e-6
        assert np.abs(got[:, :3, :3] - pose[:3, :3]).max() < 1e-5
        assert np.all(arm.within_limits(res.solutions))


def _same_solution_sets(a: np.ndarray, b: np.ndarray, tol: float = 1e-9) -> bool:
    if a.shape != b.shape:
        return False
    if a.shape[0] == 0:
        return True
    d = np.abs(a[:, None, :] - b[None, :, :]).max(axis=2)
    return bool(d.min(axis=1).max() < tol and d.min(axis=0).max() < tol)


def _mixed_poses(arm: ArmModel, n: int, seed: int) -> np.ndarray:
    """Reachable poses, wrist-singular ones (q5 = 0) and random ones (many out of reach)."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    Q = rng.uniform(arm.lower, arm.upper, (n, arm.dof))
    Q[: n // 10, 4] = 0.0
    reachable = arm.fk_batch(Q)
    wild = np.tile(np.eye(4), (n // 4, 1, 1))
    wild[:, :3, :3] = Rotation.random(n // 4, random_state=seed).as_matrix()
    wild[:, :3, 3] = rng.uniform(-1.2, 1.2, (n // 4, 3))
    return np.concatenate([reachable, wild])


@pytest.mark.parametrize(
    ("name", "limits"),
    [("ur5", "pi"), ("ur5", "urdf"), ("kr6", "urdf")],
)
def test_single_pose_path_matches_batch(name: str, limits: str, ur5: ArmModel, kr6: ArmModel) -> None:
    """solve_ik (its own single-pose path) returns the batch path's solutions, errors and flags."""
    arm = ur5 if name == "ur5" else kr6
    if limits == "pi":  # the benchmark cells' UR5; the URDF's +-2 pi gives ~200 extra-turn copies
        arm = arm.with_limits(lower=[-math.pi] * 6, upper=[math.pi] * 6)
    poses = _mixed_poses(arm, 80 if limits == "urdf" and name == "ur5" else 300, seed=11)
    for opts in (IKOptions(), IKOptions(extra_turns=False)):
        batch = solve_ik_batch(arm, poses, opts)
        for pose, ref in zip(poses, batch, strict=True):
            got = solve_ik(arm, pose, opts)
            assert (got.complete, got.method) == (ref.complete, ref.method)
            assert _same_solution_sets(got.solutions, ref.solutions)
            assert got.solutions.flags.c_contiguous and got.solutions.dtype == np.float64
            assert np.allclose(np.sort(got.position_errors), np.sort(ref.position_errors), rtol=0, atol=1e-12)
            assert np.allclose(np.sort(got.orientation_errors), np.sort(ref.orientation_errors), rtol=0, atol=1e-12)
            assert got.max_position_error <= opts.position_tolerance
            assert got.max_orientation_error <= opts.orientation_tolerance


def test_single_pose_input_forms(ur5: ArmModel) -> None:
    pose = ur5.fk(ur5.home + 0.3)
    ref = solve_ik(ur5, pose)
    assert ref.reachable
    assert _same_solution_sets(solve_ik(ur5, pose[None]).solutions, ref.solutions)
    assert _same_solution_sets(solve_ik(ur5, pose.tolist()).solutions, ref.solutions)
    with pytest.raises(InvalidInputError, match="use solve_ik_batch"):
        solve_ik(ur5, np.stack([pose, pose]))
    with pytest.raises(InvalidInputError, match="non-finite"):
        solve_ik(ur5, np.full((2, 4, 4), math.nan))
    flipped = pose.copy()
    flipped[:3, 0] *= -1.0  # orthogonal, determinant -1
    with pytest.raises(InvalidInputError, match="proper rotation"):
        solve_ik(ur5, flipped)


@pytest.mark.parametrize("name", ["ur5", "kr6"])
def test_solver_single_pose_branches_match_batch(name: str, ur5: ArmModel, kr6: ArmModel) -> None:
    """The closed forms' solve_one gives solve's branches (same slots, NaN where missing)."""
    from robots.arm.ik import get_solver

    arm = ur5 if name == "ur5" else kr6
    solver = get_solver(arm)
    poses = _mixed_poses(arm, 200, seed=12)
    batch = solver.solve(poses)
    for pose, ref in zip(poses, batch, strict=True):
        one = solver.solve_one(pose)  # type: ignore[attr-defined]
        assert one.shape == ref.shape
        assert np.array_equal(np.isnan(one), np.isnan(ref))
        diff = np.abs(one - ref)[~np.isnan(ref)]
        assert np.all(np.minimum(diff, 2 * math.pi - diff) < 1e-9)  # equal modulo the [-pi, pi) wrap


def test_chain_fk_matches_model_fk(ur5: ArmModel, kr6: ArmModel) -> None:
    from robots.arm.ik_branches import chain_fk as _chain_fk
    from robots.arm.ik_branches import kinematic_chain as _chain

    for arm in (ur5, kr6, load_arm("panda")):
        Q = np.random.default_rng(13).uniform(arm.lower, arm.upper, (50, arm.dof))
        assert np.abs(_chain_fk(_chain(arm), Q) - arm.fk_batch(Q)).max() < 1e-12


def test_singular_pose_result_does_not_depend_on_the_batch(kr6: ArmModel) -> None:
    """A wrist-singular pose whose raw branches all lie outside the limits still gets its retry alone."""
    q = np.clip(np.array([0.0, math.pi / 2, math.pi, math.pi, 0.0, 1.0]), kr6.lower, kr6.upper)
    pose = kr6.fk(q)
    alone = solve_ik(kr6, pose)
    assert alone.reachable
    in_batch = solve_ik_batch(kr6, np.stack([pose, kr6.fk(kr6.home)]))[0]
    assert _same_solution_sets(alone.solutions, in_batch.solutions)
    assert _same_solution_sets(solve_ik_batch(kr6, pose[None])[0].solutions, in_batch.solutions)
