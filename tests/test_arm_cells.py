"""Work cells: generated A-D and pipe cells, the ERICA scenario folder, schema errors."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import ScenarioError, UnknownNameError
from robots.arm.cells import elbow_up, load_cell
from robots.arm.ik import THESIS_IK, solve_task_points
from robots.arm.scenario import find_erica_folder, load_scenario
from robots.errors import HomeInCollisionError


@pytest.mark.parametrize("robot", ["kr6", "ur5"])
def test_generated_cells_share_points_and_have_free_homes(robot: str) -> None:
    cells = {name: load_cell(name, robot=robot, points=40, seed=3) for name in "ABCD"}
    for cell in cells.values():
        assert cell.points.shape == (40, 3) and cell.normals.shape == (40, 3)
        assert np.allclose(np.linalg.norm(cell.normals, axis=1), 1.0)
        assert cell.checker.is_valid(cell.home) and not cell.home_substituted
        assert cell.arm.name == robot
        assert np.allclose(cell.points, cells["A"].points)  # same task points in every environment
    assert len(cells["A"].obstacles) == 0
    assert len(cells["B"].obstacles) == 3 and len(cells["C"].obstacles) == 1
    assert len(cells["D"].obstacles) > 5
    reach = {}
    for name, cell in cells.items():
        sols = solve_task_points(cell.arm, cell.checker, cell.points, cell.normals, cell.yaw_step, cell.standoff)
        reach[name] = sum(s.shape[0] > 0 for s in sols)
    assert reach["A"] == 40  # clutter-free: every point reachable
    assert reach["D"] < reach["A"]


def test_cell_c_matches_tables_6_2_and_6_4_and_its_bar_takes_elbow_up_on_its_side() -> None:
    """Cell C as the thesis measured it (KR6, thesis IK): about 80 % of the points reached (Table
    6.4) and 0.92-0.95 of cell A's collision-free IK solutions per reached point (Table 6.2);
    the bar beside joint 2 takes the elbow-up solutions of upper points on its side only."""
    a, c = load_cell("A", points=64, seed=0), load_cell("C", points=64, seed=0)
    args = (a.points, a.normals, a.yaw_step, a.standoff, THESIS_IK)
    free = solve_task_points(a.arm, a.checker, *args)
    in_c = solve_task_points(c.arm, c.checker, *args)
    # independent check: every C solution really is collision-free and a solution of A too
    rows = np.vstack([s for s in in_c if s.shape[0]])
    assert np.all(c.checker.is_valid_batch(rows))
    assert all(
        np.all(np.min(np.linalg.norm(s[:, None, :] - f[None, :, :], axis=2), axis=1) < 1e-9)
        for s, f in zip(in_c, free, strict=True)
        if s.shape[0]
    )
    count_a = np.array([s.shape[0] for s in free])
    count_c = np.array([s.shape[0] for s in in_c])
    reached = count_c > 0
    assert 0.774 <= reached.mean() <= 0.834  # Table 6.4: 80.4 % at 224 points, within 3 points
    assert 0.92 <= count_c[reached].mean() / count_a.mean() <= 0.95  # Table 6.2: 8324/180 over 11206/224
    upper = a.points[:, 2] > np.median(a.points[:, 2])
    bar_side = a.points[:, 1] < 0.0  # the bar runs beside joint 2 on the robot's right
    had = np.array([bool(elbow_up(a.arm, s).any()) for s in free])
    has = np.array([s.shape[0] > 0 and bool(elbow_up(c.arm, s).any()) for s in in_c])
    assert had[upper].mean() > 0.9  # without the bar nearly every upper point has an elbow-up solution
    assert (had & upper & bar_side & ~has).sum() > 0.3 * (had & upper & bar_side).sum()
    assert not (had & upper & ~bar_side & ~has).any()  # on the other side the bar takes none
    assert reached[~bar_side].all()  # and every point there stays reached
    assert elbow_up(a.arm, a.home[None])[0] and c.checker.is_valid(c.home)  # nor the home's
    assert has[~upper].mean() > 0.5  # lower points keep elbow-up solutions


def test_home_in_collision_is_an_error_unless_a_fallback_is_asked() -> None:
    bad = np.array([1.5708, -0.4, 1.5708, 0.0, 0.0, 0.0])  # upper arm turned right, 23 deg up: through C's bar
    with pytest.raises(HomeInCollisionError, match=r"link_2.* - bar"):
        load_cell("C", points=5, home=bad)
    with pytest.raises(HomeInCollisionError, match="outside the joint limits"):
        load_cell("A", points=5, home=np.full(6, 3.1))
    cell = load_cell("C", points=5, home=bad, home_fallback=True)
    assert cell.home_substituted and np.array_equal(cell.requested_home, bad)
    assert cell.checker.is_valid(cell.home) and not np.array_equal(cell.home, bad)
    plain = load_cell("C", points=5)
    assert not plain.home_substituted and plain.requested_home is None


def test_pipe_cell_points_lie_on_pipe_surfaces() -> None:
    cell = load_cell("pipe", points=30)
    assert cell.arm.name == "ur5" and cell.points.shape == (30, 3)
    pipes = [o for o in cell.obstacles if o.name.startswith("pipe")]
    assert len(pipes) == 4
    for p in cell.points:
        gaps = [abs(np.hypot(*(p[:2] - o.pose[:2, 3])) - o.shape.radius) for o in pipes]  # type: ignore[union-attr]
        assert min(gaps) < 1e-9


@pytest.mark.shared_data
def test_erica_scenario_folder() -> None:
    folder = find_erica_folder()
    scenario = load_scenario(folder)
    assert scenario.points.shape == (1113, 3)
    assert len(scenario.obstacles) == 11
    assert scenario.standoff == pytest.approx(1e-6)
    assert scenario.yaw_step == pytest.approx(math.pi / 6)
    cell = load_cell(str(folder), points=100, seed=1)
    assert cell.points.shape == (100, 3) and cell.arm.name == "kr6r900sixx"  # its own URDF, not kr6
    again = load_cell(str(folder), points=100, seed=1)
    assert np.array_equal(cell.points, again.points)


def test_scenario_errors_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match=r"cell\.json"):
        load_scenario(tmp_path)
    (tmp_path / "cell.json").write_text(json.dumps({"name": "x", "robot": {"urdf": "nope.urdf"}}))
    with pytest.raises(ScenarioError, match=r"robot\.urdf"):
        load_scenario(tmp_path)
    (tmp_path / "cell.json").write_text("{not json")
    with pytest.raises(ScenarioError, match="invalid JSON"):
        load_scenario(tmp_path)
    with pytest.raises(UnknownNameError):
        load_cell(str(tmp_path / "missing_folder"))


@pytest.mark.shared_data
def test_other_robot_on_the_scenario_mount() -> None:
    cell = load_cell("erica", robot="ur5", points=20)
    assert cell.arm.name == "ur5"
    assert cell.arm.base_pose[2, 3] == pytest.approx(0.59)
    assert cell.checker.is_valid(cell.home)
