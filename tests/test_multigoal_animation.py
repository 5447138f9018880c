"""``ompl-tamp multigoal --gif``: frames captured while planning, bounded, with events; same result as without."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from ompl_tamp.cli import main


def _world_file(tmp_path: Path) -> Path:
    world = {
        "name": "small",
        "bounds": {"low": [0, 0], "high": [20, 20]},
        "robot": {"radius": 0.3},
        "landmarks": [[2, 2], [18, 18], [2, 18]],
        "obstacles": [{"type": "box", "center": [10, 10], "size": [4, 4]}],
    }
    path = tmp_path / "small.json"
    path.write_text(json.dumps(world))
    return path


BASE = ["--iterations", "2500", "--seed", "3", "--param", "initial_temperature=0.1", "--param", "range=1"]


def test_gif_has_bounded_frames_and_does_not_change_the_result(tmp_path: Path) -> None:
    world = _world_file(tmp_path)
    plain, animated, gif = tmp_path / "plain.json", tmp_path / "anim.json", tmp_path / "run.gif"
    assert main(["multigoal", str(world), *BASE, "--json", str(plain)]) in (0, 1)
    args = ["multigoal", str(world), *BASE, "--json", str(animated), "--gif", str(gif), "--frames", "6", "--fps", "2"]
    assert main(args) in (0, 1)
    a, b = json.loads(plain.read_text()), json.loads(animated.read_text())
    # snapshots only read the planner: the same seeded search, the same paths
    assert a["cost_matrix"] == b["cost_matrix"] and a["paths"] == b["paths"] and a["nodes"] == b["nodes"]
    with Image.open(gif) as image:
        assert image.format == "GIF"
        # 6 snapshots (the last one held a second) at most, and more than one distinct picture
        assert 2 <= image.n_frames <= 6 + 2
        first = np.asarray(image.convert("RGB"), dtype=np.int16)
        image.seek(image.n_frames - 1)
        last = np.asarray(image.convert("RGB"), dtype=np.int16)
    assert np.abs(first - last).sum() > 0


def test_gif_with_events_shows_the_obstacles_and_the_repair(tmp_path: Path) -> None:
    from robots.world_file import load_world
    from tasks.multigoal_animation import FrameOptions, FrameRecorder

    world_file = _world_file(tmp_path)
    events = tmp_path / "events.yaml"
    events.write_text(
        "events:\n  - at_iteration: 1200\n    obstacles:\n      - {type: box, center: [6, 14], size: [2, 2]}\n"
    )
    gif = tmp_path / "events.gif"
    out = tmp_path / "out.json"
    args = ["multigoal", str(world_file), *BASE, "--events", str(events), "--gif", str(gif), "--json", str(out)]
    assert main([*args, "--frames", "8"]) in (0, 1)
    assert json.loads(out.read_text())["events"][0]["invalid_paths"] == 0
    with Image.open(gif) as image:
        assert image.n_frames >= 3

    # the recorder itself: the event frames in order, the obstacle known after the repair
    from ompl_ext.multigoal import make_disc_problem
    from planners.registry import allocate_planner
    from tasks.world_events import load_events, run_with_events

    world = load_world(world_file)
    loaded = load_events(events, world)
    problem = make_disc_problem(world)
    planner = allocate_planner("multi-trrt-star", problem.si, 3)
    planner.set_param("initial_temperature", 0.1)
    planner.set_param("range", 1.0)
    planner.setProblemDefinition(problem.pdef)
    planner.setup()
    recorder = FrameRecorder(planner, FrameOptions(max_frames=8), budget_iterations=2500, events=1)
    run_with_events(planner, problem.checker, world, loaded, 60.0, 2500, recorder=recorder)
    recorder.finish(planner.result())
    frames = recorder.frames
    assert len(frames) <= 8
    appearing = [k for k, f in enumerate(frames) if f.appearing]
    assert len(appearing) == 1
    k = appearing[0]
    assert not frames[k].known_obstacles and frames[k + 1].known_obstacles == loaded[0].obstacles
    assert frames[-1].label == "final" and frames[-1].known_obstacles == loaded[0].obstacles
    assert [f.iteration for f in frames] == sorted(f.iteration for f in frames)
    # the frames' tree paths are the planner's trees at that moment: every path starts and ends at landmarks
    for frame in frames:
        for (i, j), (_, states) in frame.paths.items():
            np.testing.assert_allclose(states[0], world.landmarks[i])
            np.testing.assert_allclose(states[-1], world.landmarks[j])


@pytest.mark.parametrize(
    ("extra", "flag"),
    [
        (["--frames", "5"], "--frames"),  # without --gif
        (["--gif", "x.gif", "--frames", "1"], "--frames"),
        (["--gif", "x.gif", "--fps", "100"], "--fps"),
        (["--gif", "x.png"], "--gif"),
    ],
)
def test_animation_flags_are_checked_before_planning(tmp_path: Path, capsys, extra: list[str], flag: str) -> None:
    extra = [str(tmp_path / e) if e.endswith((".gif", ".png")) else e for e in extra]
    code = main(["multigoal", str(_world_file(tmp_path)), "--iterations", "10", *extra])
    assert code == 2
    err = capsys.readouterr().err
    assert flag in err and "Traceback" not in err


def test_mp4_is_written_with_the_bundled_ffmpeg(tmp_path: Path) -> None:
    """ffmpeg on the PATH or imageio-ffmpeg's static binary (a dependency): an MP4 container."""
    out = tmp_path / "a.mp4"
    code = main(
        ["multigoal", str(_world_file(tmp_path)), "--iterations", "200", "--gif", str(out), "--frames", "3", "-q"]
    )
    assert code in (0, 1)  # 1: not every pair connected in 200 iterations (the animation is still written)
    head = out.read_bytes()[:12]
    assert head[4:8] == b"ftyp", head  # an ISO base media (MP4) file starts with its ftyp box
