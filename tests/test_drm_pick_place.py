"""Dynamic pick-and-place with the DRM (UR5; KR6 when the ERICA data is present)."""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from robots.arm.pick_place import load_pick_place_scene
from robots.arm.roadmap import RoadmapOptions, build_roadmap
from robots.parallel import EngineOptions
from tasks.drm_pick_place import PickPlaceOptions, run_pick_place


@pytest.fixture(scope="module")
def ur5_roadmap():  # type: ignore[no-untyped-def]
    scene = load_pick_place_scene("ur5", seed=0, static=True)
    options = RoadmapOptions(
        nodes=150, voxel_size=0.1, neighbours=8, workspace_low=scene.workspace_low, workspace_high=scene.workspace_high
    )
    return build_roadmap(scene.cell, options, EngineOptions(serial=True), robot="ur5")


def test_static_box_executes_without_replanning(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    scene = load_pick_place_scene("ur5", seed=0, static=True)
    result = run_pick_place(scene, ur5_roadmap, keep_states=True)
    assert result.status == "done"
    assert result.replans == 0 and result.reaction_ms == []
    assert result.collisions == 0
    assert result.positions is not None and result.times is not None
    # it went pick -> place -> pick and the generator never jumped
    assert np.allclose(result.positions[-1], scene.pick, atol=1e-3)
    reached_place = np.min(np.max(np.abs(result.positions - scene.place), axis=1))
    assert reached_place < 1e-3
    steps = np.max(np.abs(np.diff(result.positions, axis=0)), axis=1)
    assert np.max(steps) <= np.max(scene.cell.arm.velocity_limits) * 0.5 * 0.004 + 1e-9


def test_moving_box_is_sensed_and_replanned(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # the box walks over the middle of the table, across the transfer: re-plans must happen,
    # each commanded after its measured computation (reaction >= one control period)
    replans = 0
    for seed in (1, 3):
        scene = load_pick_place_scene("ur5", seed=seed)
        result = run_pick_place(scene, ur5_roadmap, PickPlaceOptions(max_time=30.0))
        assert result.status in ("done", "timeout")
        replans += result.replans
        for reaction, compute in zip(result.reaction_ms, result.compute_ms, strict=True):
            # a path starts after its computation, at a control period (at the start its
            # delay-aware check assumed, which may be later)
            assert reaction >= compute - 1e-9 and reaction >= 4.0 - 1e-9
            assert abs(reaction / 4.0 - round(reaction / 4.0)) < 1e-6
    assert replans > 0


def test_charged_replans_start_when_their_check_assumed(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # with a fixed charge every new path starts exactly the charge (rounded up to the control
    # period) after its sensing: the start its delay-aware check rolled the old motion out to
    scene = load_pick_place_scene("ur5", seed=1)
    result = run_pick_place(scene, ur5_roadmap, PickPlaceOptions(compute_time=0.07, max_time=15.0))
    assert result.replans > 0
    assert np.allclose(result.reaction_ms, 72.0) and np.allclose(result.compute_ms, 70.0)
    assert result.late_starts == 0


def test_predicted_state_is_where_the_generator_gets() -> None:
    from robots.arm.online import OnlineTrajectoryGenerator

    scene = load_pick_place_scene("ur5", seed=0, static=True)
    gen = OnlineTrajectoryGenerator(scene.cell.arm, 0.004, 0.5)
    gen.reset(scene.pick)
    gen.set_target(scene.place)
    for _ in range(30):  # mid-motion: velocity and acceleration nonzero
        gen.step()
    before = gen.state.position
    predicted = gen.predict(20)
    assert np.allclose(gen.state.position, before)  # predicting does not advance the generator
    for _ in range(20):
        state = gen.step()
    assert np.allclose(predicted.position, state.position, atol=1e-6)
    assert np.allclose(predicted.velocity, state.velocity, atol=1e-5)
    # a rollout from the predicted state starts there
    ts, qs = gen.rollout(scene.pick[None], 0.05, 0.2, 0.024, start=predicted)
    assert ts[0] == 0.0 and np.allclose(qs[0], predicted.position)


def test_predicted_state_after_a_target_switch_is_exact() -> None:
    # mid-motion, switched to a new target: the prediction follows the trajectory the
    # generator follows (a trajectory computed anew from a mid-motion state can differ)
    from robots.arm.online import OnlineTrajectoryGenerator

    scene = load_pick_place_scene("ur5", seed=0, static=True)
    gen = OnlineTrajectoryGenerator(scene.cell.arm, 0.004, 0.5)
    gen.reset(scene.pick)
    gen.set_target(scene.place)
    for _ in range(60):
        gen.step()
    gen.set_target(scene.cell.home)
    for _ in range(25):
        gen.step()
    predicted = gen.predict(40)
    for _ in range(40):
        state = gen.step()
    assert np.allclose(predicted.position, state.position, atol=1e-9)
    assert np.allclose(predicted.velocity, state.velocity, atol=1e-9)
    assert np.allclose(gen.predict(100000).position, scene.cell.home, atol=1e-9)


def test_late_start_searches_again_from_the_real_start(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # every first check assumes a 20 ms computation, every search is charged 70 ms: the first
    # path of a re-plan starts later than its check assumed.  Taken anyway (session 8), a path
    # whose check failed at its real start is executed; searching again from the later start,
    # none is, and every executed path's check started from the state the arm was really in
    # when the path started (the executed states, not the prediction)
    scene = load_pick_place_scene("ur5", seed=1)
    options = PickPlaceOptions(compute_time=0.07, assumed_compute_time=0.02, max_time=15.0, late_start="search")
    taken = run_pick_place(scene, ur5_roadmap, replace(options, late_start="take"))
    assert taken.late_starts > 0 and taken.late_taken == taken.late_starts
    assert any(verdict == "late" for _t, _q, verdict in taken.path_starts)
    result = run_pick_place(scene, ur5_roadmap, options, keep_states=True)
    assert result.late_starts > 0 and result.late_searches > 0
    assert result.late_taken == 0 and all(verdict != "late" for _t, _q, verdict in result.path_starts)
    assert result.positions is not None and len(result.path_starts) > 0
    for start_time, checked_from, _verdict in result.path_starts:
        assert checked_from is not None
        executed = result.positions[round(start_time / options.control_period)]
        assert np.allclose(executed, checked_from, atol=1e-9)
    assert _independent_collisions(scene, result) == 0 and result.collisions == 0


def test_bad_pick_place_options() -> None:
    from robots.errors import InvalidInputError

    with pytest.raises(InvalidInputError, match="late_start"):
        PickPlaceOptions(late_start="ignore")
    with pytest.raises(InvalidInputError, match="assumed_compute_time"):
        PickPlaceOptions(assumed_compute_time=-0.01)

    with pytest.raises(InvalidInputError, match="camera_period"):
        PickPlaceOptions(camera_period=0.0)
    with pytest.raises(InvalidInputError, match="box_acceleration"):
        PickPlaceOptions(box_acceleration=-1.0)


def test_kr6_scene_loads() -> None:
    # the built-in KR6 R900: no shared data needed
    scene = load_pick_place_scene("kr6", seed=0)
    assert scene.cell.checker.is_valid(scene.pick) and scene.cell.checker.is_valid(scene.place)
    tcp = scene.cell.arm.fk(scene.pick)[:3, 3]
    assert np.all(tcp >= np.asarray(scene.workspace_low) - 1e-9) and np.all(tcp <= np.asarray(scene.workspace_high))


def test_box_driven_at_a_waiting_arm_is_escaped(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # the box starts on the place pose (the goal is blocked: the arm waits at the pick) and then
    # drives straight at the tool at the pick: the arm must move out of its way, not wait;
    # every executed state is checked against the box at its true position

    from robots.arm.moving_obstacle import scripted_obstacle
    from robots.world import Box

    scene = load_pick_place_scene("ur5", seed=0, static=True)
    assert isinstance(scene.box.shape, Box)
    half = scene.box.shape.half_extents
    z = scene.workspace_low[2] - 0.05 + half[2]
    arm = scene.cell.arm
    place, pick = arm.fk(scene.place)[:3, 3], arm.fk(scene.pick)[:3, 3]
    box = scripted_obstacle("box", Box(half), [[place[0], place[1], z], [pick[0], pick[1], z]], speed=0.3)
    scene = replace(scene, box=box)
    result = run_pick_place(scene, ur5_roadmap, PickPlaceOptions(max_time=8.0), keep_states=True)
    assert result.collisions == 0
    assert result.escapes >= 1
    assert result.positions is not None and result.times is not None
    # it left the pick while the box came (the box reaches the pick at ~|place - pick| / 0.3 s)
    arrival = float(np.linalg.norm(place[:2] - pick[:2]) / 0.3)
    at = int(np.searchsorted(result.times, arrival))
    assert np.max(np.abs(result.positions[at] - scene.pick)) > 0.05


def test_pick_place_gif_is_bounded(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from PIL import Image

    from tasks.drm_animation import GifOptions, frame_indices, save_pick_place_gif
    from tasks.drm_pick_place import PickPlaceResult

    scene = load_pick_place_scene("ur5", seed=0)
    times = np.arange(0.0, 30.0, 0.004)  # a 30 s run at the control period
    s = (times / times[-1])[:, None]
    result = PickPlaceResult("done", float(times[-1]), 0)
    result.times, result.positions = times, (1 - s) * scene.pick + s * scene.place
    result.box_centres = np.stack([scene.box.pose_at(float(t))[:3, 3] for t in times])
    options = GifOptions(fps=5, max_frames=12, size_in=3.0, dpi=50)
    picks = frame_indices(times, options)
    assert 2 <= len(picks) <= 12 and picks[0] == 0 and picks[-1] == len(times) - 1
    drawn: list[int] = []
    out = save_pick_place_gif(scene, result, tmp_path / "run.gif", options, progress=drawn.append)
    with Image.open(out) as gif:
        assert gif.n_frames == len(picks) and gif.size == (150, 150)
    assert len(drawn) >= len(picks)
    with pytest.raises(Exception, match="max_frames"):
        GifOptions(max_frames=1)


def test_stalled_box_seed_that_hit_a_waiting_arm_is_now_clear(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # seed 23 on this roadmap, computations charged 10 ms (reproducible): with the last sensed
    # speed only, the box stalled against a wall of its walk, the arm waiting next to it was not
    # "in danger" and 81 executed states collided (session 7).  Every executed state is checked
    # again here against the box at its true pose, by a checker of its own.
    from robots.arm.collision import ArmCollisionChecker

    scene = load_pick_place_scene("ur5", seed=23)
    result = run_pick_place(scene, ur5_roadmap, PickPlaceOptions(compute_time=0.01), keep_states=True)
    assert result.status == "done"
    assert result.positions is not None and result.times is not None
    truth = ArmCollisionChecker(scene.cell.arm, (*scene.cell.obstacles, scene.box))
    hits = 0
    for t, q in zip(result.times, result.positions, strict=True):
        truth.set_obstacle_pose(scene.box.name, scene.box.pose_at(float(t)))
        hits += int(not truth.is_valid(q))
    assert hits == 0 and result.collisions == 0


def test_speed_envelope_remembers_a_stalled_box() -> None:
    from robots.arm.moving_obstacle import predicted_box, speed_envelope
    from robots.world import Box

    moving = np.array([[0.3, 0.0, 0.0], [0.2, 0.1, 0.01], [0.0, 0.0, 0.0]])  # stalled at the last sensing
    bound = speed_envelope(moving)
    assert np.allclose(bound, [0.3, 0.3, 0.01])
    assert np.allclose(speed_envelope(np.zeros((0, 3))), 0.0)
    swept = predicted_box("b", (0.1, 0.1, 0.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, margin=bound)
    assert isinstance(swept.shape, Box)
    assert np.allclose(swept.shape.half_extents, [0.4, 0.4, 0.11])
    with pytest.raises(Exception, match="margin"):
        predicted_box("b", (0.1, 0.1, 0.1), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 1.0, margin=(-1.0, 0.0, 0.0))


def _independent_collisions(scene, result) -> int:  # type: ignore[no-untyped-def]
    """Executed states in collision with the box at its true pose (or the table), by a coal
    checker of the test's own."""
    from robots.arm.collision import ArmCollisionChecker

    assert result.positions is not None and result.times is not None
    truth = ArmCollisionChecker(scene.cell.arm, (*scene.cell.obstacles, scene.box))
    hits = 0
    for t, q in zip(result.times, result.positions, strict=True):
        truth.set_obstacle_pose(scene.box.name, scene.box.pose_at(float(t)))
        hits += int(not truth.is_valid(q))
    return hits


def test_late_start_replans_complete_and_stay_clear(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # a 120 ms charge per camera cycle (more than two 45 ms cycles): with the session-7 checks
    # (every new path checked as if it started at the sensing) seed 6 on this roadmap escapes
    # until the 25 s limit; checked from where the old motion takes the arm by the time the
    # computation ends, it completes, and no executed state touches the box at its true pose
    scene = load_pick_place_scene("ur5", seed=6)
    options = PickPlaceOptions(compute_time=0.12, max_time=25.0)
    old = run_pick_place(scene, ur5_roadmap, replace(options, delay_aware=False))
    assert old.status == "timeout"
    new = run_pick_place(scene, ur5_roadmap, options, keep_states=True)
    assert new.status == "done" and new.late_starts == 0
    assert _independent_collisions(scene, new) == 0 and new.collisions == 0


def test_deadline_stops_late_starts_and_charges_the_stop(ur5_roadmap) -> None:  # type: ignore[no-untyped-def]
    # every first check assumes a 20 ms computation, every search is charged 70 ms: each
    # re-plan's path starts later than its check assumed.  With the deadline nothing more is
    # computed on the old motion: a path that fails its check at its real start is replaced by
    # a stop, commanded when the computation ends (72 ms after its sensing: charged), from the
    # state the old motion reaches by then; no executed state touches the box (own check)
    scene = load_pick_place_scene("ur5", seed=1)
    options = PickPlaceOptions(compute_time=0.07, assumed_compute_time=0.02, max_time=15.0)
    result = run_pick_place(scene, ur5_roadmap, options, keep_states=True)
    assert result.late_starts > 0 and result.late_stops > 0
    assert result.late_searches == 0 and result.late_taken == 0
    verdicts = [verdict for _t, _q, verdict in result.path_starts]
    assert "late" not in verdicts and "stop" in verdicts
    assert result.positions is not None
    period, camera = options.control_period, options.camera_period
    sensings = {math.ceil(k * camera / period - 1e-9) for k in range(int(options.max_time / camera) + 2)}
    for start_time, commanded_from, verdict in result.path_starts:
        step = round(start_time / period)
        assert commanded_from is not None
        assert np.allclose(result.positions[step], commanded_from, atol=1e-9)
        if verdict == "stop":
            assert step - math.ceil(0.07 / period - 1e-9) in sensings  # charged, not at the sensing
    assert _independent_collisions(scene, result) == 0 and result.collisions == 0


KR6_ROADMAP_ENV = "OMPL_TAMP_DRM_KR6_ROADMAP"


@pytest.mark.skipif(
    not os.environ.get(KR6_ROADMAP_ENV),
    reason=f"needs the session-7 KR6 roadmap (2000 nodes, 8 cm voxels, 12 min to build): set ${KR6_ROADMAP_ENV}",
)
@pytest.mark.parametrize("seed", [20, 35])
def test_kr6_seeds_that_collided_with_a_late_start_are_clear(seed: int) -> None:
    # session 7: KR6 seeds 20 and 35 collided (87 and 130 states) when a camera cycle's
    # computation (charged 80 ms) outlasted the 45 ms cycle: the checks assumed the new path
    # started at the sensing.  The same replay with the session-7 checks still collides; with
    # the delay-aware checks every executed state is clear of the box at its true pose.
    from robots.arm.roadmap_store import load_roadmap

    scene = load_pick_place_scene("kr6", seed=seed, box_speed=0.3)
    roadmap = load_roadmap(os.environ[KR6_ROADMAP_ENV], scene.cell.arm, scene.cell.obstacles, scene.cell.name)
    old = run_pick_place(scene, roadmap, PickPlaceOptions(compute_time=0.08, delay_aware=False), keep_states=True)
    assert _independent_collisions(scene, old) > 0
    new = run_pick_place(scene, roadmap, PickPlaceOptions(compute_time=0.08), keep_states=True)
    assert new.status == "done"
    assert _independent_collisions(scene, new) == 0 and new.collisions == 0
