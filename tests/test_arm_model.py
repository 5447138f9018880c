"""Arm models: loading, limits, base pose, FK (single and batch), Jacobian, bad inputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError, RobotModelError, UnknownNameError
from robots.arm.loading import load_arm
from robots.arm.model import ArmModel, ToolSpec


@pytest.fixture(scope="module")
def arms() -> dict[str, ArmModel]:
    return {name: load_arm(name) for name in ("ur5", "kr6", "panda")}


def test_builtin_arms_expose_arm_joints_and_float64_limits(arms: dict[str, ArmModel]) -> None:
    assert arms["ur5"].dof == 6 and arms["kr6"].dof == 6
    assert arms["panda"].dof == 7  # the two finger joints are locked
    for arm in arms.values():
        for arr in (arm.lower, arm.upper, arm.velocity_limits, arm.acceleration_limits, arm.home):
            assert arr.dtype == np.float64 and arr.shape == (arm.dof,)
        assert np.all(arm.upper > arm.lower)
        assert arm.within_limits(arm.home)[0]
        assert arm.self_collision_pairs


def test_builtin_kr6_has_the_erica_example_limits_home_and_tool(arms: dict[str, ArmModel]) -> None:
    kr6 = arms["kr6"]
    assert kr6.name == "kr6" and Path(kr6.urdf_path).name == "kr6_r900.urdf"  # shipped in the package
    assert np.allclose(kr6.base_pose, np.eye(4))
    assert np.allclose(np.degrees(kr6.lower), [-165, -185, -115, -180, -115, -345])
    assert np.allclose(np.degrees(kr6.upper), [165, 40, 151, 180, 115, 345])
    assert np.allclose(kr6.acceleration_limits, [2.955, 3.03, 5.607, 6.0, 18.75, 3.0])
    assert np.allclose(np.degrees(kr6.velocity_limits), [360, 300, 360, 381, 388, 615], atol=0.01)
    assert np.allclose(kr6.home, [0, -math.pi / 3, 2 * math.pi / 3, 0, -math.pi / 3, 0])
    assert kr6.tool.tcp_offset == pytest.approx(0.07)
    assert (kr6.tool.radius, kr6.tool.length) == pytest.approx((0.02, 0.07))
    # TCP = flange + 0.07 m along the flange z axis
    no_tool = load_arm("kr6", tool=ToolSpec())
    q = kr6.home
    assert np.allclose(kr6.fk(q)[:3, 3], no_tool.fk(q)[:3, 3] + 0.07 * no_tool.fk(q)[:3, 2])
    # the manufacturer's dimensions: at q = 0 (arm stretched forward) the flange centre is
    # 25 + 455 + 420 + 80 mm forward of axis 1 and 400 + 35 mm above the mounting face
    assert np.allclose(no_tool.fk(np.zeros(6))[:3, 3], [0.980, 0.0, 0.435], atol=1e-9)


@pytest.mark.parametrize("name", ["ur5", "kr6", "panda"])
def test_fk_batch_matches_pinocchio(arms: dict[str, ArmModel], name: str) -> None:
    arm = arms[name]
    rng = np.random.default_rng(1)
    Q = rng.uniform(arm.lower, arm.upper, (40, arm.dof))
    batch = arm.fk_batch(Q)
    assert batch.shape == (40, 4, 4) and batch.dtype == np.float64
    for q, T in zip(Q, batch, strict=True):
        assert np.allclose(arm.fk(q), T, atol=1e-12)


def test_jacobian_matches_finite_differences(arms: dict[str, ArmModel]) -> None:
    arm = arms["panda"]
    Q = np.random.default_rng(2).uniform(arm.lower, arm.upper, (3, arm.dof))
    tcp, J = arm.jacobian_batch(Q)
    eps = 1e-7
    for k in range(arm.dof):
        dq = np.zeros(arm.dof)
        dq[k] = eps
        moved = arm.fk_batch(Q + dq)
        assert np.allclose((moved[:, :3, 3] - tcp[:, :3, 3]) / eps, J[:, :3, k], atol=1e-5)


def test_base_pose_moves_the_tcp() -> None:
    base = np.eye(4)
    base[:3, 3] = [1.0, 2.0, 3.0]
    shifted = load_arm("ur5", base_pose=base)
    plain = load_arm("ur5")
    q = plain.home
    assert np.allclose(shifted.fk(q)[:3, 3], plain.fk(q)[:3, 3] + [1.0, 2.0, 3.0])


def test_overrides_and_bad_inputs(tmp_path: Path) -> None:
    arm = load_arm("ur5", lower=[-3.0] * 6, upper=[3.0] * 6, acceleration_limits=[1.0] * 6)
    assert np.allclose(arm.upper, 3.0) and np.allclose(arm.acceleration_limits, 1.0)
    with pytest.raises(UnknownNameError, match="available"):
        load_arm("no_such_robot")
    with pytest.raises(UnknownNameError):
        load_arm("ur5", not_an_option=1)
    with pytest.raises(RobotModelError):
        load_arm(str(tmp_path / "missing.urdf"))
    with pytest.raises(RobotModelError):
        load_arm("ur5", lower=[1.0] * 6, upper=[0.0] * 6)
    with pytest.raises(InvalidInputError):
        arm.fk([0.0] * 5)
    with pytest.raises(InvalidInputError):
        arm.fk([math.nan] * 6)


def test_missing_mesh_is_a_robot_model_error(tmp_path: Path) -> None:
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(
        """<robot name="bad">
  <link name="base"><collision><geometry><mesh filename="meshes/nowhere.stl"/></geometry></collision></link>
  <link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="tool0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="0"/></joint>
</robot>"""
    )
    with pytest.raises(RobotModelError, match="nowhere"):
        load_arm(str(urdf))


def test_with_limits_copies_the_model(arms: dict[str, ArmModel]) -> None:
    ur5 = arms["ur5"]
    tight = ur5.with_limits(lower=[-1.0] * 6, upper=[1.0] * 6, home=[0.0] * 6)
    assert np.allclose(tight.upper, 1.0) and np.allclose(ur5.upper[0], 2 * math.pi)
    assert not tight.within_limits(np.full(6, 1.5))[0]
    with pytest.raises(UnknownNameError):
        ur5.with_limits(colour=1)


@pytest.mark.shared_data
def test_plain_urdf_path_gets_its_closed_form() -> None:
    from robots.arm.ik import get_solver
    from robots.arm.scenario import find_erica_folder

    arm = load_arm(str(find_erica_folder() / "kr6r900sixx.urdf"))
    assert arm.dof == 6 and arm.tool.tcp_offset == 0.0 and np.allclose(arm.base_pose, np.eye(4))
    assert get_solver(arm).method == "opw"  # parameters derived from this URDF, no tool


def test_model_does_not_import_the_scenario_layer() -> None:
    """robots.arm.scenario builds on robots.arm.model, never the other way round (no import circle)."""
    import ast

    import robots.arm.model as model_module

    tree = ast.parse(Path(model_module.__file__).read_text(encoding="utf-8"))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom) and node.module}
    imported |= {alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names}
    assert not {name for name in imported if name.startswith(("robots.arm.scenario", "robots.arm.cells"))}
