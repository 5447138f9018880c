"""Draw an :class:`~ompl_tamp.viewer.scene.ArmScene` into a meshcat visualizer.

The robot is pinocchio's own :class:`pinocchio.visualize.MeshcatVisualizer` on the arm's
pinocchio model: its URDF's visual meshes (or its collision geometry when the URDF has no visual
elements, which the caption says), in one colour so that it stands out from the cell.  Obstacles
go through :func:`robots.world.obstacle_to_coal` and pinocchio's primitive/mesh converters, so
the viewer draws exactly the geometry the collision checker uses.  The motion is one meshcat
animation (its "Animations" panel has play, pause and the time slider) with one key per frame,
frame ``k`` at ``k / fps`` seconds, so that playback runs at real time; moving obstacles are keyed
on the same frames.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ompl_tamp.errors import InvalidInputError
from ompl_tamp.viewer.scene import ArmScene

FloatArray = NDArray[np.float64]

__all__ = ["ROBOT_NODE", "ViewerOptions", "draw_scene"]

log = logging.getLogger(__name__)

ROBOT_NODE = "robot"
"""meshcat path (under ``/meshcat``) of the robot's geometry."""

# tab10 without its orange (the robot's colour) and grey (points not visited)
_CLUSTER_COLOURS = (
    (0.122, 0.467, 0.706),
    (0.173, 0.627, 0.173),
    (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.890, 0.467, 0.761),
    (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812),
)
_UNVISITED = (0.25, 0.25, 0.25)


@dataclass(frozen=True)
class ViewerOptions:
    """How a scene is drawn.

    ``fps``: animation keys per second of motion (frames/s; playback is real time whatever the
    value); ``max_frames``: upper bound of animation frames (a longer motion is keyed at a lower
    rate, which the caption says), so that a long plan does not write a huge page;
    ``robot_color``: RGB in [0, 1] of every robot part; ``obstacle_color``/``obstacle_opacity``:
    the cell's obstacles; ``point_size``: task-point marker size (m); ``path_color``: the tool
    path; ``geometry``: ``"visual"`` (the URDF's visual meshes; its collision geometry when there
    are none) or ``"collision"``.
    """

    fps: float = 25.0
    max_frames: int = 6000
    robot_color: tuple[float, float, float] = (1.0, 0.4, 0.0)
    obstacle_color: tuple[float, float, float] = (0.55, 0.6, 0.65)
    obstacle_opacity: float = 0.35
    point_size: float = 0.03
    path_color: tuple[float, float, float] = (0.1, 0.1, 0.1)
    geometry: str = "visual"

    def __post_init__(self) -> None:
        if not (math.isfinite(self.fps) and self.fps > 0):
            raise InvalidInputError(f"fps must be > 0 frames/s, got {self.fps}")
        if self.max_frames < 2:
            raise InvalidInputError(f"max_frames must be >= 2, got {self.max_frames}")
        if not 0 < self.obstacle_opacity <= 1:
            raise InvalidInputError(f"obstacle_opacity must lie in (0, 1], got {self.obstacle_opacity}")
        if not self.point_size > 0:
            raise InvalidInputError(f"point_size must be > 0 m, got {self.point_size}")
        if self.geometry not in ("visual", "collision"):
            raise InvalidInputError(f"geometry must be 'visual' or 'collision', got {self.geometry!r}")
        for name in ("robot_color", "obstacle_color", "path_color"):
            rgb = getattr(self, name)
            if len(rgb) != 3 or not all(0 <= c <= 1 for c in rgb):
                raise InvalidInputError(f"{name} must be three values in [0, 1], got {rgb}")


def _hex(rgb: tuple[float, float, float]) -> int:
    r, g, b = (round(255 * c) for c in rgb)
    return (r << 16) | (g << 8) | b


def _visual_model(arm: Any, geometry: str) -> tuple[Any, str]:
    """The geometry model to draw and a note when it is not the one asked for."""
    import pinocchio as pin

    if geometry == "visual" and arm.urdf_path:
        package_dirs = [str(Path(arm.urdf_path).parent), *_package_dirs(arm)]
        try:
            visual = pin.buildGeomFromUrdf(arm.pin_model, arm.urdf_path, pin.GeometryType.VISUAL, None, package_dirs)
        except Exception as exc:  # pinocchio raises ValueError/RuntimeError naming the missing mesh
            raise InvalidInputError(f"cannot load the visual meshes of {arm.name}: {exc}") from exc
        if len(visual.geometryObjects):
            base = pin.SE3(arm.base_pose[:3, :3].copy(), arm.base_pose[:3, 3].copy())
            for obj in visual.geometryObjects:  # the base mount, as build_arm applies it to the collision model
                if obj.parentJoint == 0:
                    obj.placement = base * obj.placement
            return visual, ""
        note = f"{arm.name}: its URDF has no visual elements; drawn from its collision geometry"
    else:
        note = "" if geometry == "collision" else f"{arm.name}: no URDF; drawn from its collision geometry"
    return arm.collision_model.copy(), note


def _package_dirs(arm: Any) -> list[str]:
    """Folders that resolve the arm's ``package://`` mesh paths (example-robot-data's share)."""
    urdf = Path(arm.urdf_path).resolve()
    return [str(p) for p in urdf.parents[:6]]


def _one_colour_visualizer() -> Any:
    """pinocchio's MeshcatVisualizer loading Collada meshes as geometry only, so that the robot's
    material (its one colour) applies (pinocchio's own Collada path keeps the file's materials),
    and meshes coal has loaded from their triangles, so that the browser computes their normals
    (STL files often carry zero normals, which render black)."""
    import coal
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer
    from pinocchio.visualize.meshcat_visualizer import loadMesh

    class OneColourVisualizer(MeshcatVisualizer):  # type: ignore[misc]
        def loadMeshFromFile(self, geometry_object: Any) -> Any:
            if Path(geometry_object.meshPath).suffix.lower() == ".dae":
                return mg.DaeMeshGeometry.from_file(geometry_object.meshPath)
            if isinstance(geometry_object.geometry, coal.BVHModelBase):
                return loadMesh(geometry_object.geometry)
            return super().loadMeshFromFile(geometry_object)

    return OneColourVisualizer


def _obstacle_object(obstacle: Any, viz: Any) -> Any:
    """The meshcat geometry of an obstacle, through coal and pinocchio's converters."""
    import coal
    import pinocchio as pin
    from pinocchio.visualize.meshcat_visualizer import loadMesh

    from robots.world import obstacle_to_coal

    geom, _ = obstacle_to_coal(obstacle, 0.0)
    if isinstance(geom, coal.ShapeBase):
        return viz.loadPrimitive(pin.GeometryObject(obstacle.name, 0, 0, pin.SE3.Identity(), geom))
    return loadMesh(geom)


def _frame_times(scene: ArmScene, options: ViewerOptions) -> tuple[FloatArray, float, str]:
    """Animation key times (s), the key rate used (frames/s) and a note when it was lowered."""
    fps = options.fps
    note = ""
    if scene.duration * fps + 1 > options.max_frames:
        fps = (options.max_frames - 1) / scene.duration
        note = f"{scene.duration:.0f} s of motion keyed at {fps:.1f} frames/s (max_frames {options.max_frames})"
    steps = max(1, math.ceil(scene.duration * fps - 1e-9))
    times = np.arange(steps + 1, dtype=np.float64) / fps
    times[-1] = min(times[-1], scene.duration) if scene.duration > 0 else 0.0
    return times, fps, note


def _sight_blockers(obstacles: tuple[Any, ...], eye: FloatArray, targets: FloatArray) -> int:
    """How many (obstacle, target) lines of sight from ``eye`` an obstacle crosses (coal)."""
    import coal
    import pinocchio as pin

    from robots.world import obstacle_to_coal

    shapes = [obstacle_to_coal(o, 0.0) for o in obstacles]
    hits = 0
    for target in targets:
        d = target - eye
        length = float(np.linalg.norm(d))
        if length < 1e-9:
            continue
        rot = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), d / length).matrix()
        ray = coal.Capsule(0.005, length)
        pose = coal.Transform3s(rot, 0.5 * (eye + target))
        for geom, tf in shapes:
            result = coal.CollisionResult()
            hits += int(coal.collide(ray, pose, geom, tf, coal.CollisionRequest(), result) > 0)
    return hits


def _camera(vis: Any, scene: ArmScene, tcp: FloatArray) -> None:
    """Look at the middle of the robot's work from the clearest of a few viewpoints: front-left
    and above first, then other sides, heights and distances, the one whose lines of sight to the
    robot and the task points cross the fewest obstacles (walls, a ceiling)."""
    base = scene.arm.base_pose[:3, 3]
    step = max(1, scene.configurations.shape[0] // 50)
    joints = scene.arm.joint_frames_batch(scene.configurations[::step])[:, :, :3, 3].reshape(-1, 3)
    cloud = np.vstack([base[None, :], joints, tcp, scene.points.reshape(-1, 3)])
    low, high = cloud.min(axis=0), cloud.max(axis=0)
    centre = 0.5 * (low + high)
    radius = max(0.5, 0.5 * float(np.linalg.norm(high - low)))
    targets = np.vstack([centre, 0.5 * (base + tcp.mean(axis=0)), tcp.mean(axis=0)])
    best: tuple[int, FloatArray] | None = None
    for distance in (2.2, 1.5, 1.0):
        for elevation in (0.4, 0.8, 1.2):
            for azimuth in (0.5, 0.0, -0.5, 1.2, -1.2, 2.2, -2.2, math.pi):
                direction = np.array([math.cos(azimuth), math.sin(azimuth), 0.0]) * math.cos(elevation)
                direction[2] = math.sin(elevation)
                eye = centre + distance * radius * direction
                blockers = _sight_blockers(scene.obstacles, eye, targets) if scene.obstacles else 0
                if best is None or blockers < best[0]:
                    best = (blockers, eye)
                if blockers == 0:
                    break
            if best is not None and best[0] == 0:
                break
        if best is not None and best[0] == 0:
            break
    assert best is not None
    # meshcat 0.3.2's orbit controls look at the world origin: the drawing is shifted so that the
    # middle of the work sits there (the camera orbits around it)
    shift = np.eye(4)
    shift[:3, 3] = -centre
    vis.set_transform(shift)
    offset = best[1] - centre
    # the camera's frame under "rotated" has y up: world (x, y, z) is (x, z, -y) there
    vis["/Cameras/default/rotated/<object>"].set_property("position", [offset[0], offset[2], -offset[1]])
    vis["/Grid"].set_property("visible", False)  # the cell has its own floor, or none
    vis["/Axes"].set_property("visible", False)


def draw_scene(vis: Any, scene: ArmScene, options: ViewerOptions | None = None) -> list[str]:
    """Draw ``scene`` into the meshcat visualizer ``vis``; returns the caption lines (notes)."""
    import meshcat.geometry as mg
    import pinocchio as pin
    from meshcat.animation import Animation

    opts = options or ViewerOptions()
    notes = list(scene.notes)
    arm = scene.arm
    visual_model, note = _visual_model(arm, opts.geometry)
    if note:
        notes.append(note)
    for obj in visual_model.geometryObjects:  # one colour for the whole robot
        obj.meshColor = np.array([*opts.robot_color, 1.0])
        obj.overrideMaterial = True
    viz = _one_colour_visualizer()(arm.pin_model, arm.collision_model, visual_model, copy_models=True)
    viz.initViewer(viewer=vis)
    viz.loadViewerModel(rootNodeName=ROBOT_NODE)
    viz.display(scene.configurations[0])

    # the cell
    material = mg.MeshLambertMaterial(color=_hex(opts.obstacle_color), opacity=opts.obstacle_opacity, transparent=True)
    for obstacle in scene.obstacles:
        obj = _obstacle_object(obstacle, viz)
        if obj is None:
            notes.append(f"obstacle {obstacle.name}: its shape cannot be drawn")
            continue
        node = vis["cell/obstacles"][obstacle.name]
        node.set_object(obj, material)
        node.set_transform(obstacle.pose_at(0.0))

    # task points, coloured by cluster (grey: not visited)
    if scene.points.size:
        colours = np.array(
            [_UNVISITED if c < 0 else _CLUSTER_COLOURS[c % len(_CLUSTER_COLOURS)] for c in scene.point_clusters]
        )
        vis["cell/task_points"].set_object(
            mg.Points(
                mg.PointsGeometry(scene.points.T, color=colours.T),
                mg.PointsMaterial(size=opts.point_size),
            )
        )

    # the tool path: the TCP along the whole motion
    tcp = arm.fk_batch(scene.configurations)[:, :3, 3]
    if tcp.shape[0] >= 2:
        vis["cell/tool_path"].set_object(
            mg.Line(mg.PointsGeometry(tcp.T), mg.LineBasicMaterial(color=_hex(opts.path_color), linewidth=2))
        )
    _camera(vis, scene, tcp)

    # the motion: robot and moving obstacles keyed on the same frames
    times, fps, note = _frame_times(scene, opts)
    if note:
        notes.append(note)
    if times.size >= 2:
        animation = Animation(default_framerate=fps)
        model, data = viz.model, viz.data
        gmodel, gdata = viz.visual_model, viz.visual_data
        names = [viz.getViewerNodeName(g, pin.GeometryType.VISUAL) for g in gmodel.geometryObjects]
        scaled = [
            (k, [float(s) for s in g.meshScale])
            for k, g in enumerate(gmodel.geometryObjects)
            if not np.allclose(g.meshScale, 1.0)
        ]
        moving = [o for o in scene.obstacles if o.trajectory is not None]
        for t in times:
            pin.forwardKinematics(model, data, scene.configuration_at(float(t)))
            pin.updateGeometryPlacements(model, data, gmodel, gdata)
            with animation.at_frame(vis, float(t) * fps) as keyed:
                for k, name in enumerate(names):
                    keyed[name].set_transform(gdata.oMg[k].homogeneous)
                for k, scale in scaled:  # the mesh scale is a separate track (keys hold position + rotation)
                    keyed[names[k]].set_property("scale", "vector3", scale)
                for obstacle in moving:
                    keyed["cell/obstacles"][obstacle.name].set_transform(obstacle.pose_at(float(t)))
        vis.set_animation(animation, play=True)  # plays once on opening; the slider works after
    return notes
