"""World files: loading, round trips and clear errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ompl_tamp.errors import OmplTampError, WorldFileError
from robots.world import Box, Cylinder, Polygon, Sphere
from robots.world_file import load_world, save_world, world_from_dict


def test_load_json_and_yaml_round_trip(tmp_path: Path, box_world_dict: dict) -> None:
    world = world_from_dict(box_world_dict, "mem")
    assert world.dimension == 2
    assert [type(o.shape) for o in world.obstacles] == [Box, Sphere, Polygon]
    np.testing.assert_array_equal(world.landmarks, [[1, 1], [9, 9], [1, 9]])
    for suffix in (".json", ".yaml"):
        path = tmp_path / f"w{suffix}"
        save_world(world, path)
        again = load_world(path)
        assert again.name == world.name
        np.testing.assert_allclose(again.landmarks, world.landmarks)
        for a, b in zip(again.obstacles, world.obstacles, strict=True):
            assert type(a.shape) is type(b.shape)
            np.testing.assert_allclose(a.pose, b.pose, atol=1e-12)


def test_dynamic_fields(box_world_dict: dict) -> None:
    data = dict(box_world_dict)
    data["obstacles"] = [
        {"type": "box", "center": [5, 5], "size": [1, 1], "hidden": True},
        {
            "type": "circle",
            "center": [2, 2],
            "radius": 0.5,
            "trajectory": {"times": [0, 10], "offsets": [[0, 0], [5, 0]], "loop": False},
        },
    ]
    world = world_from_dict(data)
    assert len(world.hidden_obstacles) == 1 and len(world.known_obstacles) == 1
    mover = world.obstacles[1]
    np.testing.assert_allclose(mover.pose_at(5.0)[:2, 3], [4.5, 2.0])
    np.testing.assert_allclose(mover.pose_at(100.0)[:2, 3], [7.0, 2.0])


def test_3d_world_with_cylinder_and_mesh(tmp_path: Path) -> None:
    import trimesh

    mesh_file = tmp_path / "cube.stl"
    trimesh.creation.box((1, 1, 1)).export(mesh_file)
    world = world_from_dict(
        {
            "dimension": 3,
            "bounds": {"low": [-1, -1, 0], "high": [1, 1, 2]},
            "obstacles": [
                {"type": "cylinder", "center": [0, 0, 1], "radius": 0.1, "height": 0.5},
                {"type": "mesh", "file": "cube.stl", "scale": 0.001, "center": [0.5, 0, 0.5], "rpy": [0, 0, 1.0]},
            ],
        },
        "cell.json",
        tmp_path,
    )
    assert isinstance(world.obstacles[0].shape, Cylinder)
    from robots.world import obstacle_to_coal

    geom, transform = obstacle_to_coal(world.obstacles[1])
    assert geom is not None and transform is not None


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d.pop("bounds"), "bounds"),
        (lambda d: d["bounds"].update(high=[0, 10]), "bounds.high"),
        (lambda d: d["obstacles"][0].update(type="cube"), "obstacles[0].type"),
        (lambda d: d["obstacles"][0].update(size=[2, -1]), "obstacles[0].size[1]"),
        (lambda d: d["obstacles"][1].update(radius="big"), "obstacles[1].radius"),
        (
            lambda d: d["obstacles"][2].update(vertices=[[0, 0], [2, 0], [1, 0.2], [2, 2], [0, 2]]),
            "obstacles[2].vertices",
        ),
        (lambda d: d["obstacles"][0].update(colour="red"), "obstacles[0].colour"),
        (lambda d: d["landmarks"].append([50, 50]), "landmarks[3]"),
        (lambda d: d["robot"].update(radius=-1), "robot.radius"),
        (lambda d: d.update(dimension=4), "dimension"),
        (lambda d: d["obstacles"].append({"type": "mesh", "file": "nowhere.stl"}), "obstacles[3].file"),
    ],
)
def test_malformed_files_name_file_and_field(tmp_path: Path, box_world_dict: dict, mutate, field: str) -> None:
    data = json.loads(json.dumps(box_world_dict))
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(WorldFileError) as info:
        load_world(path)
    message = str(info.value)
    assert str(path) in message
    assert f"'{field}'" in message
    assert "expected" in message
    assert isinstance(info.value, OmplTampError)


def test_syntax_error_and_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("bounds: [unclosed\n")
    with pytest.raises(WorldFileError, match=r"broken\.yaml"):
        load_world(path)
    with pytest.raises(WorldFileError, match="existing world file"):
        load_world(tmp_path / "absent.json")


def test_the_moved_functions_keep_their_old_import_paths() -> None:
    import robots.arm.loading
    import robots.arm.model
    import robots.world
    import robots.world_file

    with pytest.warns(DeprecationWarning, match="robots.world_file.load_world"):
        assert robots.world.load_world is robots.world_file.load_world
    with pytest.warns(DeprecationWarning, match="robots.arm.loading.load_arm"):
        assert robots.arm.model.load_arm is robots.arm.loading.load_arm
    with pytest.raises(AttributeError):
        _ = robots.world.no_such_name
