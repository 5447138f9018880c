"""The built-in KUKA KR6 R900 against its published dimensions and against the ERICA example's URDF."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robots.arm.ik import solve_ik_batch
from robots.arm.ik_opw import derive_opw_parameters
from robots.arm.loading import KR6_SRDF, KR6_URDF, load_arm
from robots.arm.model import ArmModel, ToolSpec


def _erica_arm() -> ArmModel:
    from robots.arm.scenario import find_erica_folder, load_scenario_robot

    return load_scenario_robot(find_erica_folder())


def test_builtin_kr6_is_package_data_with_the_datasheet_geometry() -> None:
    assert KR6_URDF.is_file() and KR6_SRDF.is_file()
    flange = load_arm("kr6", tool=ToolSpec())
    params = derive_opw_parameters(flange)
    assert params is not None
    # KUKA KR6 R900 sixx: 400 mm to axis 2, 25 mm offset, 455 mm upper arm, 35 mm elbow offset,
    # 420 mm forearm, 80 mm wrist centre to flange (the OPW convention's signs)
    got = (params.a1, params.a2, params.b, params.c1, params.c2, params.c3, params.c4)
    assert got == pytest.approx((0.025, -0.035, 0.0, 0.400, 0.455, 0.420, 0.080), abs=1e-12)
    arm = load_arm("kr6")
    assert all(g.geometry.__class__.__name__ in ("Box", "Cylinder") for g in arm.collision_model.geometryObjects)


@pytest.mark.shared_data
def test_builtin_and_erica_kr6_have_the_same_kinematics_and_ik_solutions() -> None:
    erica = _erica_arm()
    builtin = load_arm("kr6", base_pose=erica.base_pose)
    for name in ("lower", "upper", "velocity_limits", "acceleration_limits", "jerk_limits", "home", "base_pose"):
        assert np.allclose(getattr(builtin, name), getattr(erica, name), atol=1e-6), name
    assert builtin.tool.tcp_offset == erica.tool.tcp_offset
    rng = np.random.default_rng(21)
    Q = rng.uniform(builtin.lower, builtin.upper, (200, 6))
    assert np.allclose(builtin.fk_batch(Q), erica.fk_batch(Q), atol=1e-12)
    poses = erica.fk_batch(Q[:40])
    for ours, theirs in zip(solve_ik_batch(builtin, poses), solve_ik_batch(erica, poses), strict=True):
        assert ours.solutions.shape == theirs.solutions.shape and ours.solutions.shape[0] > 0
        a = ours.solutions[np.lexsort(ours.solutions.T[::-1])]
        b = theirs.solutions[np.lexsort(theirs.solutions.T[::-1])]
        assert np.allclose(a, b, atol=1e-9)


def _inside(points: np.ndarray, geometry: object, local_from_joint: np.ndarray) -> np.ndarray:
    """Which of ``points`` (N, 3) in the joint frame lie inside a coal Box or Cylinder (1 um slack)."""
    p = points @ local_from_joint[:3, :3].T + local_from_joint[:3, 3]
    if geometry.__class__.__name__ == "Box":
        half = np.asarray(geometry.halfSide)  # type: ignore[attr-defined]
        return np.asarray(np.all(np.abs(p) <= half + 1e-6, axis=1))
    radius, half_length = geometry.radius, geometry.halfLength  # type: ignore[attr-defined]
    return np.asarray((np.hypot(p[:, 0], p[:, 1]) <= radius + 1e-6) & (np.abs(p[:, 2]) <= half_length + 1e-6))


@pytest.mark.shared_data
def test_primitives_enclose_every_vertex_of_the_erica_meshes() -> None:
    from robots.arm.scenario import find_erica_folder

    erica = load_arm(str(find_erica_folder() / "kr6r900sixx.urdf"))  # base at the origin, no tool
    builtin = load_arm("kr6", tool=ToolSpec())
    for geom in erica.collision_model.geometryObjects:
        vertices = np.asarray(geom.geometry.vertices(), dtype=np.float64)
        assert vertices.ndim == 2 and vertices.shape[1] == 3
        joint_from_mesh = geom.placement.homogeneous
        points = vertices @ joint_from_mesh[:3, :3].T + joint_from_mesh[:3, 3]
        covered = np.zeros(len(points), dtype=bool)
        ours = [g for g in builtin.collision_model.geometryObjects if g.parentJoint == geom.parentJoint]
        assert ours, geom.name
        for g in ours:
            local_from_joint = np.linalg.inv(g.placement.homogeneous)
            covered |= _inside(points, g.geometry, local_from_joint)
        assert covered.all(), f"{geom.name}: {int((~covered).sum())} of {len(points)} vertices outside"


def test_builtin_cells_and_erica_differ_only_in_collision_geometry_not_in_ik() -> None:
    """Cells A-D drive the built-in kr6; its IK solutions reproduce their poses (no data needed)."""
    from robots.arm.cells import load_cell

    cell = load_cell("C", points=12, seed=2)
    assert cell.arm.name == "kr6" and cell.arm.urdf_path == str(KR6_URDF)
    q = cell.arm.home + np.array([0.2, -0.1, 0.1, 0.3, -0.2, 0.4])
    pose = cell.arm.fk(q)
    result = solve_ik_batch(cell.arm, pose[None])[0]
    assert result.complete and result.solutions.shape[0] >= 2
    assert np.min(np.abs(result.solutions - q).max(axis=1)) < 1e-9
    assert np.allclose(cell.arm.fk_batch(result.solutions)[:, :3, 3], pose[:3, 3], atol=1e-9)
    assert math.isclose(cell.arm.tool.tcp_offset, 0.07)
