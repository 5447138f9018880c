"""The 3-D viewer without a browser: what the page's animation holds, JSON reloading, errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import InvalidInputError
from ompl_tamp.viewer import ArmScene, ViewerOptions, draw_scene, scene_from_json
from ompl_tamp.viewer.export import _RecordingWindow
from robots.arm.loading import load_arm
from robots.arm.moving_obstacle import scripted_obstacle
from robots.world import Box, Obstacle, Sphere, pose_from_xyz_rpy

NONE = np.zeros(0, dtype=np.intp)


@pytest.fixture(scope="module")
def arm():  # type: ignore[no-untyped-def]
    return load_arm("ur5")


def _recorded(scene: ArmScene, options: ViewerOptions) -> tuple[_RecordingWindow, list[str]]:
    import meshcat

    window = _RecordingWindow()
    notes = draw_scene(meshcat.Visualizer(window=window), scene, options)
    return window, notes


def _animation(window: _RecordingWindow) -> dict[str, dict]:  # type: ignore[type-arg]
    """The set_animation command: clip of each animated path."""
    import umsgpack

    command = umsgpack.unpackb(window.tree.animation)
    return {a["path"]: a["clip"] for a in command["animations"]}


def _track(clip: dict, name: str) -> tuple[np.ndarray, np.ndarray]:  # type: ignore[type-arg]
    track = next(t for t in clip["tracks"] if t["name"] == "." + name)
    times = np.array([k["time"] for k in track["keys"]]) / clip["fps"]
    return times, np.array([k["value"] for k in track["keys"]])


def test_robot_and_moving_obstacle_keyed_in_real_time(arm) -> None:  # type: ignore[no-untyped-def]
    drone = scripted_obstacle("drone", Sphere(0.05), [[0.5, -0.4, 0.6], [0.5, 0.4, 0.6]], speed=0.4)
    wall = Obstacle("wall", Box((0.01, 0.5, 0.5)), pose_from_xyz_rpy((-0.6, 0.0, 0.3)))
    times = np.linspace(0.0, 2.0, 21)
    q = np.outer(times / 2.0, np.array([1.0, -0.5, 0.5, 0.0, 0.3, 0.0])) + arm.home
    points = np.array([[0.4, 0.1, 0.3], [0.4, -0.1, 0.3], [0.5, 0.0, 0.2]])
    scene = ArmScene(arm, (drone, wall), times, q, points, np.array([0, 1, -1]), np.array([0, 1]))
    window, notes = _recorded(scene, ViewerOptions(fps=10, geometry="collision"))
    assert notes == []
    clips = _animation(window)
    drone_clip = clips["/meshcat/cell/obstacles/drone"]
    t, position = _track(drone_clip, "position")
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.0)  # real time: key k at k / fps seconds
    expected = np.array([drone.pose_at(float(s))[:3, 3] for s in t])
    np.testing.assert_allclose(position, expected, atol=1e-12)
    assert "/meshcat/cell/obstacles/wall" not in clips  # static obstacles are not animated
    robot_paths = [p for p in clips if p.startswith("/meshcat/robot/visuals/")]
    assert len(robot_paths) == len(arm.collision_model.geometryObjects)
    # the last link follows the arm's forward kinematics at every key
    import pinocchio as pin

    last = arm.collision_model.geometryObjects[-1]
    t_link, p_link = _track(clips[f"/meshcat/robot/visuals/{last.name}"], "position")
    data, gdata = arm.pin_model.createData(), pin.GeometryData(arm.collision_model)
    for s, p in zip(t_link, p_link, strict=True):
        pin.forwardKinematics(arm.pin_model, data, scene.configuration_at(float(s)))
        pin.updateGeometryPlacements(arm.pin_model, data, arm.collision_model, gdata)
        np.testing.assert_allclose(p, gdata.oMg[len(arm.collision_model.geometryObjects) - 1].translation, atol=1e-9)


def test_long_motion_keyed_at_a_lower_rate_with_a_note(arm) -> None:  # type: ignore[no-untyped-def]
    times = np.array([0.0, 100.0])
    scene = ArmScene(arm, (), times, np.vstack([arm.home, arm.home + 0.1]), np.zeros((0, 3)), NONE, NONE)
    window, notes = _recorded(scene, ViewerOptions(fps=25, max_frames=50, geometry="collision"))
    clip = next(iter(_animation(window).values()))
    t, _ = _track(clip, "position")
    assert t.size <= 50 and t[-1] == pytest.approx(100.0)
    assert any("max_frames 50" in n for n in notes)


def test_scene_input_checks(arm) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match="configurations"):
        ArmScene(arm, (), np.array([0.0, 1.0]), np.zeros((2, 5)), np.zeros((0, 3)), NONE, NONE)
    with pytest.raises(InvalidInputError, match="never decrease"):
        ArmScene(arm, (), np.array([0.0, 1.0, 0.5]), np.zeros((3, 6)), np.zeros((0, 3)), NONE, NONE)
    with pytest.raises(InvalidInputError, match="fps"):
        ViewerOptions(fps=0)
    with pytest.raises(InvalidInputError, match="geometry"):
        ViewerOptions(geometry="mesh")


def test_json_errors_name_what_is_missing(tmp_path: Path) -> None:
    missing = tmp_path / "none.json"
    with pytest.raises(InvalidInputError, match="no such file"):
        scene_from_json(missing)
    old = tmp_path / "old.json"
    old.write_text(json.dumps({"status": "success", "configurations": [], "sequence": [], "labels": []}))
    with pytest.raises(InvalidInputError, match="names no cell"):
        scene_from_json(old)
    wrong = tmp_path / "wrong.json"
    spec = {"name": "A", "robot": "ur5", "points": 5, "seed": 0, "points_file": None}
    wrong.write_text(
        json.dumps(
            {
                "cell_spec": spec,
                "configurations": [],
                "sequence": [],
                "labels": [],
                "home": [0.0] * 6,
                "points": [[0.0, 0.0, 0.0]] * 5,
            }
        )
    )
    with pytest.raises(InvalidInputError, match="other task points"):
        scene_from_json(wrong)


def test_sequenced_result_shows_poses_and_says_so(tmp_path: Path) -> None:
    from robots.arm.cells import load_cell

    cell = load_cell("A", robot="ur5", points=4, seed=0)
    q = np.vstack([cell.home + 0.05, cell.home - 0.05])
    path = tmp_path / "seq.json"
    spec = {"name": "A", "robot": "ur5", "points": 4, "seed": 0, "points_file": None}
    data = {
        "cell_spec": spec,
        "status": "sequenced",
        "method": "cluster-rtsp",
        "configurations": q.tolist(),
        "sequence": [2, 0],
        "labels": [0, 1],
        "home": cell.home.tolist(),
        "points": cell.points.tolist(),
    }
    path.write_text(json.dumps(data))
    scene = scene_from_json(path)
    assert scene.times.tolist() == [0.0, 1.0, 2.0, 3.0]
    np.testing.assert_allclose(scene.configurations[1:3], q)
    assert scene.point_clusters.tolist() == [1, -1, 0, -1]
    assert any("no motion" in n for n in scene.notes)
