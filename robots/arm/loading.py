"""Loading arms: built-in names and URDF files to :class:`~robots.arm.model.ArmModel`.

:func:`load_arm` takes a built-in name (``ur3``, ``ur5``, ``ur10``, ``panda`` from
example-robot-data; ``kr6``, the KUKA KR6 R900 sixx shipped in this package, :data:`KR6_URDF`)
or any URDF path; :func:`build_arm` reads a URDF (and its SRDF self-collision filter) with
pinocchio and coal, locks the joints that are not the arm's (a gripper's fingers) and applies
the :class:`ArmOverrides` (limits, home, base pose, tool).
"""

from __future__ import annotations

import logging
import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from robots.arm.model import ArmModel, ToolSpec, check_joint_limits, joint_vector, se3_to_matrix
from robots.errors import InvalidInputError, RobotModelError, UnknownNameError

__all__ = ["BUILTIN_ARMS", "INSPECTION_TOOL", "KR6_SRDF", "KR6_URDF", "ArmOverrides", "build_arm", "load_arm"]

_log = logging.getLogger(__name__)

KR6_URDF = Path(__file__).resolve().parent / "data" / "kr6_r900.urdf"
"""The built-in KUKA KR6 R900 sixx: the manufacturer's kinematics, primitive collision geometry."""
KR6_SRDF = KR6_URDF.with_suffix(".srdf")
"""Its self-collision filter (adjacent links and pairs the real arm cannot bring together)."""

BUILTIN_ARMS: tuple[str, ...] = ("ur3", "ur5", "ur10", "panda", "kr6")
"""Names :func:`load_arm` accepts besides a URDF path."""


INSPECTION_TOOL = ToolSpec(tcp_offset=0.07, radius=0.02, length=0.07)
"""The ERICA scanning tool (cylinder r 0.02 m, 0.07 m long, TCP at its tip): default on UR arms."""


@dataclass(frozen=True)
class ArmOverrides:
    """Optional replacements for what a URDF or built-in default gives (``None`` keeps it)."""

    name: str | None = None
    """Model name."""
    lower: Sequence[float] | None = None
    """Lower joint limits (rad)."""
    upper: Sequence[float] | None = None
    """Upper joint limits (rad)."""
    velocity_limits: Sequence[float] | None = None
    """Joint speed limits (rad/s)."""
    acceleration_limits: Sequence[float] | None = None
    """Joint acceleration limits (rad/s^2)."""
    jerk_limits: Sequence[float] | None = None
    """Joint jerk limits (rad/s^3), used by the online (Ruckig) generator."""
    home: Sequence[float] | None = None
    """Home configuration (rad)."""
    base_pose: Any = None
    """(4, 4) pose of the robot's root link in the world frame."""
    tool: ToolSpec | None = None
    """Tool on the flange."""
    flange_frame: str | None = None
    """Name of the flange frame in the URDF (``tool0`` for UR and KUKA, ``panda_hand_tcp``)."""
    srdf: str | None = None
    """SRDF file whose ``disable_collisions`` entries filter the self-collision pairs."""
    package_dirs: Sequence[str] | None = None
    """Folders in which mesh paths of the URDF are resolved (default: the URDF's folder)."""


# Defaults for the example-robot-data arms.  UR and Panda publish velocity limits (in the URDF);
# the Panda's acceleration and jerk limits are Franka's datasheet values.  Arms without
# published acceleration limits get 2 x velocity /s and jerk 10 x acceleration /s (documented
# heuristics; override them with real values).
_HALF_PI = math.pi / 2
_UR_HOME = (0.0, -_HALF_PI, _HALF_PI, -_HALF_PI, -_HALF_PI, 0.0)
_BUILTIN_DEFAULTS: dict[str, dict[str, Any]] = {
    "ur3": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "ur5": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "ur10": {"flange_frame": "tool0", "home": _UR_HOME, "tool": INSPECTION_TOOL},
    "panda": {
        "flange_frame": "panda_hand_tcp",
        "home": (0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398),
        "acceleration_limits": (15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0),
        "jerk_limits": (7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0),
        "tool": ToolSpec(),
    },
    # The KR6 as the thesis author's public example (the ERICA cell) runs it, so that cells A-D
    # and the ERICA cell drive the same robot: joint limits 5 deg inside the mechanical ones
    # (a1 +-165, a2 -185/+40, a3 -115/+151, a4 +-180, a5 +-115, a6 +-345 deg), the example's
    # acceleration limits (KUKA publishes none), its home and its scanning tool (a cylinder of
    # r 0.02 m, 0.07 m long, TCP at its tip).  Speeds are the datasheet's, from the URDF.
    "kr6": {
        "flange_frame": "tool0",
        "srdf": str(KR6_SRDF),
        "lower": tuple(math.radians(d) for d in (-165.0, -185.0, -115.0, -180.0, -115.0, -345.0)),
        "upper": tuple(math.radians(d) for d in (165.0, 40.0, 151.0, 180.0, 115.0, 345.0)),
        "acceleration_limits": (2.955, 3.03, 5.607, 6.0, 18.75, 3.0),
        "home": (0.0, -math.pi / 3, 2 * math.pi / 3, 0.0, -math.pi / 3, 0.0),
        "tool": INSPECTION_TOOL,
    },
}


def load_arm(name_or_urdf: str, **overrides: Any) -> ArmModel:
    """Load an arm by built-in name (``ur3``, ``ur5``, ``ur10``, ``panda``, ``kr6``) or URDF path.

    ``overrides`` are the fields of :class:`ArmOverrides` (limits, home, base pose, tool, ...).
    ``kr6`` is the KUKA KR6 R900 sixx of this package (:data:`KR6_URDF`: the manufacturer's
    kinematics, boxes and a cylinder as collision geometry) with the limits, home and tool of the
    thesis's ERICA example, base at the origin; it needs no external data.  The ERICA cell's own
    URDF with its meshes is what ``load_cell("erica")`` or its URDF path loads.
    Raises :class:`UnknownNameError` for an unknown name, :class:`RobotModelError` for a URDF
    that cannot be loaded (missing file or mesh, unsupported joints, bad limits).
    """
    try:
        opts = ArmOverrides(**overrides)
    except TypeError as exc:
        known = [f.name for f in fields(ArmOverrides)]
        bad = next((k for k in overrides if k not in known), str(exc))
        raise UnknownNameError("arm override", bad, known) from None
    key = str(name_or_urdf).strip()
    if key.lower() == "kr6":
        return build_arm(KR6_URDF, _with_defaults(opts, "kr6"))
    if key.lower() in _BUILTIN_DEFAULTS:
        return _load_builtin(key.lower(), opts)
    path = Path(key).expanduser()
    if path.suffix.lower() == ".urdf" or path.is_file():
        return build_arm(path, opts)
    raise UnknownNameError("robot", key, [*BUILTIN_ARMS, "<path to a .urdf>"])


def _load_builtin(name: str, opts: ArmOverrides) -> ArmModel:
    try:
        from example_robot_data.robots_loader import ROBOTS, getModelPath
    except ImportError as exc:  # pragma: no cover - a declared dependency
        raise RobotModelError("example-robot-data is not installed") from exc
    # The loader's file layout, without letting it build (and mesh-load) the robot a second time.
    loader = ROBOTS[name]
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    model_path = loader.model_path or getModelPath(relative)
    urdf = os.path.join(model_path, relative)
    srdf = (
        os.path.join(model_path, loader.path, loader.srdf_subpath, loader.srdf_filename)
        if loader.srdf_filename
        else None
    )
    merged = _with_defaults(opts, name)
    if merged.srdf is None and srdf is not None:
        merged = replace(merged, srdf=srdf)
    # URDF meshes are "package://example-robot-data/robots/...": the package folder's parent.
    share_dir = Path(urdf).resolve().parents[4]
    merged = replace(merged, package_dirs=[*(merged.package_dirs or []), str(share_dir)])
    return build_arm(Path(urdf), merged)


def _with_defaults(opts: ArmOverrides, name: str) -> ArmOverrides:
    """``opts`` with the built-in defaults of arm ``name`` where it leaves a field unset."""
    merged = {f.name: getattr(opts, f.name) for f in fields(ArmOverrides)}
    for key, value in _BUILTIN_DEFAULTS[name].items():
        if merged[key] is None:
            merged[key] = value
    if merged["name"] is None:
        merged["name"] = name
    return ArmOverrides(**merged)


def _srdf_disabled(srdf: str | None) -> set[frozenset[str]]:
    if srdf is None:
        return set()
    path = Path(srdf)
    if not path.is_file():
        raise RobotModelError(f"SRDF file not found: {srdf}")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise RobotModelError(f"{srdf}: not valid XML: {exc}") from exc
    return {frozenset((el.get("link1", ""), el.get("link2", ""))) for el in root.iter("disable_collisions")}


def build_arm(urdf: str | Path, opts: ArmOverrides | None = None) -> ArmModel:
    """Build an :class:`ArmModel` from a URDF file with optional overrides."""
    import coal
    import pinocchio as pin

    opts = opts or ArmOverrides()
    urdf_path = Path(urdf).expanduser().resolve()
    if not urdf_path.is_file():
        raise RobotModelError(f"URDF file not found: {urdf_path}")
    package_dirs = [str(urdf_path.parent), *(opts.package_dirs or [])]
    try:
        full_model, full_geom, _visual = pin.buildModelsFromUrdf(str(urdf_path), package_dirs)
    except Exception as exc:  # pinocchio raises ValueError/RuntimeError with the cause
        raise RobotModelError(f"cannot load {urdf_path}: {exc}") from exc

    flange = opts.flange_frame or "tool0"
    if not full_model.existFrame(flange):
        available = [f.name for f in full_model.frames if f.type == pin.FrameType.BODY]
        raise UnknownNameError("flange frame", flange, available)
    flange_id = full_model.getFrameId(flange)
    last_joint = full_model.frames[flange_id].parentJoint
    chain: list[int] = []
    j = last_joint
    while j != 0:
        chain.append(j)
        j = full_model.parents[j]
    chain.reverse()
    lock = [j for j in range(1, full_model.njoints) if j not in chain]
    if lock:
        q_ref = pin.neutral(full_model)
        model, geom_model = pin.buildReducedModel(full_model, full_geom, lock, q_ref)
    else:
        model, geom_model = full_model, full_geom
    dof = model.nq
    if dof == 0:
        raise RobotModelError(f"{urdf_path}: no actuated joint between the root and '{flange}'")
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        if jm.nq != 1 or jm.nv != 1 or model.parents[jid] != jid - 1:
            raise RobotModelError(
                f"{urdf_path}: joint '{model.names[jid]}' is not a 1-DoF revolute joint of a serial chain "
                f"(continuous and prismatic arm joints are not supported)"
            )
    data0 = model.createData()
    axes = np.empty((dof, 3))
    for jid in range(1, model.njoints):
        s = np.asarray(data0.joints[jid].S, dtype=np.float64).reshape(6, -1)[:, 0]
        if np.linalg.norm(s[:3]) > 1e-12 or abs(np.linalg.norm(s[3:]) - 1.0) > 1e-9:
            raise RobotModelError(f"{urdf_path}: joint '{model.names[jid]}' is not revolute")
        axes[jid - 1] = s[3:]

    # Base pose: move the root joint, the frames and geometry attached to the universe.
    base = np.eye(4) if opts.base_pose is None else np.asarray(opts.base_pose, dtype=np.float64)
    if base.shape != (4, 4) or not np.all(np.isfinite(base)):
        raise InvalidInputError(f"base_pose must be a finite (4, 4) matrix, got shape {base.shape}")
    base_se3 = pin.SE3(base[:3, :3].copy(), base[:3, 3].copy())
    model.jointPlacements[1] = base_se3 * model.jointPlacements[1]
    for frame in model.frames:
        if frame.parentJoint == 0 and frame.name != "universe":
            frame.placement = base_se3 * frame.placement
    for geom in geom_model.geometryObjects:
        if geom.parentJoint == 0:
            geom.placement = base_se3 * geom.placement

    flange_id = model.getFrameId(flange)
    flange_frame = model.frames[flange_id]
    if flange_frame.parentJoint != dof:
        raise RobotModelError(f"{urdf_path}: flange '{flange}' is not on the last arm joint")
    flange_in_joint = se3_to_matrix(flange_frame.placement)

    tool = opts.tool or ToolSpec()
    tcp = np.eye(4)
    tcp[2, 3] = tool.tcp_offset
    tcp_in_last = flange_in_joint @ tcp

    def link_of(geom: Any) -> str:
        return str(model.frames[geom.parentFrame].name)

    links = [link_of(g) for g in geom_model.geometryObjects]
    flange_link = (
        str(model.frames[flange_frame.parentFrame].name) if flange_frame.parentFrame < len(model.frames) else flange
    )
    # The link that owns the flange frame: the body frame on the last joint.
    body_links = [f.name for f in model.frames if f.parentJoint == dof and f.type == pin.FrameType.BODY]
    tool_link = flange_link if flange_link in links else (body_links[0] if body_links else flange)
    tool_geometry: Any = None
    tool_local = np.eye(4)
    if tool.mesh is not None:
        from robots.world import Mesh, Obstacle, obstacle_to_coal

        mesh_file = Path(tool.mesh)
        if not mesh_file.is_file():
            raise RobotModelError(f"tool mesh not found: {mesh_file}")
        tool_geometry, _ = obstacle_to_coal(Obstacle("tool", Mesh(str(mesh_file), (tool.mesh_scale,) * 3)))
    elif tool.radius > 0:
        tool_geometry = coal.Cylinder(tool.radius, tool.length)
        tool_local[2, 3] = tool.length / 2
    if tool_geometry is not None:
        placement = flange_in_joint @ tool_local
        obj = pin.GeometryObject(
            "tool",
            dof,
            flange_frame.parentFrame,
            pin.SE3(placement[:3, :3].copy(), placement[:3, 3].copy()),
            tool_geometry,
        )
        geom_model.addGeometryObject(obj)
        links.append(tool_link)

    # Self-collision pairs: all pairs on different joints, minus the SRDF's disabled pairs or,
    # without an SRDF, minus pairs on the same or adjacent joints (and the tool's link rules).
    disabled = _srdf_disabled(opts.srdf)
    geoms = list(geom_model.geometryObjects)
    pairs: list[tuple[int, int]] = []
    for a in range(len(geoms)):
        for b in range(a + 1, len(geoms)):
            ja, jb = geoms[a].parentJoint, geoms[b].parentJoint
            if ja == jb:
                continue
            la, lb = links[a], links[b]
            if disabled:
                if frozenset((la, lb)) in disabled:
                    continue
                if (geoms[a].name == "tool" or geoms[b].name == "tool") and abs(ja - jb) <= 1:
                    continue
            elif abs(ja - jb) <= 1:
                continue
            pairs.append((a, b))

    name = opts.name or urdf_path.stem
    joint_names = tuple(model.names[j] for j in range(1, model.njoints))
    lower = np.asarray(model.lowerPositionLimit, dtype=np.float64).copy()
    upper = np.asarray(model.upperPositionLimit, dtype=np.float64).copy()
    vel = np.asarray(model.velocityLimit, dtype=np.float64).copy()
    if opts.lower is not None:
        lower = joint_vector(opts.lower, dof, "lower")
    if opts.upper is not None:
        upper = joint_vector(opts.upper, dof, "upper")
    if opts.velocity_limits is not None:
        vel = joint_vector(opts.velocity_limits, dof, "velocity_limits")
    if np.any(vel <= 0):
        raise RobotModelError(f"{name}: the URDF gives no velocity limit for some joints; pass velocity_limits")
    acc = (
        joint_vector(opts.acceleration_limits, dof, "acceleration_limits")
        if opts.acceleration_limits is not None
        else 2.0 * vel
    )
    jerk = joint_vector(opts.jerk_limits, dof, "jerk_limits") if opts.jerk_limits is not None else 10.0 * acc
    home = joint_vector(opts.home, dof, "home") if opts.home is not None else np.clip(np.zeros(dof), lower, upper)
    check_joint_limits(lower, upper, vel, acc, jerk, home, name)
    model.lowerPositionLimit = lower
    model.upperPositionLimit = upper

    placements = np.stack([se3_to_matrix(model.jointPlacements[j]) for j in range(1, model.njoints)])
    arm = ArmModel(
        name=name,
        dof=dof,
        joint_names=joint_names,
        lower=lower,
        upper=upper,
        velocity_limits=vel,
        acceleration_limits=acc,
        jerk_limits=jerk,
        home=home,
        base_pose=base.copy(),
        flange_frame=flange,
        tool=tool,
        tcp_in_last_joint=tcp_in_last,
        joint_placements=placements,
        joint_axes=axes,
        pin_model=model,
        collision_model=geom_model,
        geometry_links=tuple(links),
        self_collision_pairs=tuple(pairs),
        urdf_path=str(urdf_path),
        srdf_path=opts.srdf,
        _data=model.createData(),
    )
    _log.debug("loaded arm %s: dof %d, %d geometries, %d self pairs", name, dof, len(geoms), len(pairs))
    return arm
