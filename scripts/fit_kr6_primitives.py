"""Size the built-in KR6 R900's collision primitives from the ERICA example's collision meshes.

How ``robots/arm/data/kr6_r900.urdf`` got its ``<collision>`` elements (the kinematics there are the
manufacturer's dimensions and are not touched): each link mesh of the ERICA URDF is subdivided
to edges of at most 3 mm, cut into slabs across the link (2-4 cm thick; at the elbow and wrist
forks a slab is split where its vertices leave a gap in y), and each slab becomes the smallest
box holding its vertices, grown by ``--margin`` and rounded outwards to whole millimetres.  The
forearm gets cylinders about its own axis instead.  The flange disc (link_6) is kept as written.

    python scripts/fit_kr6_primitives.py --erica ../shared/benchmarks/erica_pipe_cell --check
    python scripts/fit_kr6_primitives.py --erica DIR --write     # rewrite the shipped URDF

``--check`` exits 1 when the shipped URDF differs from what the meshes give.  ``--compare`` measures
the shipped model against the meshes (self-collision rate of random configurations, reachable task
points of cells A-D, time of one validity check; ``--quick``: fewer points and samples).
``--json PATH`` writes the primitive counts per link and the comparison.  Needs the optional
shared data (README, "Optional data").
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_json_file

from ompl_tamp.output import write_json

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "robots" / "arm" / "data" / "kr6_r900.urdf"
Primitive = tuple[str, Any, Any]


def _dense_vertices(path: Path) -> np.ndarray:
    import trimesh
    from trimesh.remesh import subdivide_to_size

    mesh: Any = trimesh.load(path, force="mesh")
    vertices, _faces = subdivide_to_size(mesh.vertices, mesh.faces, max_edge=0.003, max_iter=30)
    return np.asarray(vertices, dtype=np.float64)


class _Fitter:
    def __init__(self, margin: float) -> None:
        self.margin = margin

    def bounds(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.floor((lo - self.margin) * 1000) / 1000, np.ceil((hi + self.margin) * 1000) / 1000

    def box(self, points: np.ndarray) -> Primitive:
        lo, hi = self.bounds(points.min(0), points.max(0))
        return ("box", lo, hi)

    def x_cylinder(self, points: np.ndarray) -> Primitive:
        radius = math.ceil((np.hypot(points[:, 1], points[:, 2]).max() + self.margin) * 1000) / 1000
        lo, hi = self.bounds(points[:, 0].min(), points[:, 0].max())
        return ("xcyl", radius, (float(lo), float(hi)))

    def slabs(self, points: np.ndarray, axis: int, edges: list[float], fork: bool) -> list[Primitive]:
        out: list[Primitive] = []
        for lo, hi in itertools.pairwise(edges):
            part = points[(points[:, axis] >= lo) & (points[:, axis] <= hi)]
            if len(part) == 0:
                continue
            for piece in _split_at_y_gap(part) if fork else [part]:
                out.append(self.box(piece))
        return out


def _split_at_y_gap(points: np.ndarray, min_gap: float = 0.008) -> list[np.ndarray]:
    """The two prongs of a fork: split where the sorted y values jump by more than ``min_gap``."""
    ys = np.sort(points[:, 1])
    gaps = np.diff(ys)
    if gaps.size and gaps.max() > min_gap:
        i = int(np.argmax(gaps))
        cut = (ys[i] + ys[i + 1]) / 2
        return [points[points[:, 1] < cut], points[points[:, 1] >= cut]]
    return [points]


def fit(erica: Path, margin: float) -> dict[str, list[Primitive]]:
    """Primitives per link (link frames of the ERICA URDF, which the built-in model shares)."""
    meshes = erica / "meshes" / "robot"
    f = _Fitter(margin)
    out: dict[str, list[Primitive]] = {}
    v = _dense_vertices(meshes / "base_link.stl")
    out["base_link"] = f.slabs(v, 2, [0, 0.18, 0.2, 0.22, 0.24, 0.2625], fork=False)
    v = _dense_vertices(meshes / "link_1.stl")
    out["link_1"] = f.slabs(v, 2, [-0.184, -0.1, 0.0, 0.087], fork=False)
    v = _dense_vertices(meshes / "link_2.stl")
    upper_arm = [-0.09, -0.06, 0.06, 0.10, 0.16, 0.22, 0.27, 0.30, 0.32, 0.335, 0.345, 0.355, 0.365, 0.38]
    out["link_2"] = f.slabs(v, 0, [*upper_arm, 0.40, 0.42, 0.455, 0.48, 0.50, 0.52, 0.546], fork=True)
    v = _dense_vertices(meshes / "link_3.stl")
    out["link_3"] = f.slabs(v, 0, [-0.077, -0.05, -0.02, 0.02, 0.06, 0.09, 0.118], fork=False)
    v = _dense_vertices(meshes / "link_4.stl")
    x = v[:, 0]
    forearm = ((0.10, 0.135), (0.135, 0.17), (0.17, 0.26), (0.26, 0.38))
    out["link_4"] = [f.x_cylinder(v[(x >= a) & (x <= b)]) for a, b in forearm]
    out["link_4"] += f.slabs(v, 0, [0.38, 0.40, 0.42, 0.44, 0.455, 0.467], fork=True)
    v = _dense_vertices(meshes / "link_5.stl")
    out["link_5"] = f.slabs(v, 0, [-0.04, -0.02, 0.0, 0.04, 0.08], fork=False)
    return out


def _num(x: float) -> str:
    text = f"{x:.4f}".rstrip("0").rstrip(".")
    return "0" if text in ("-0", "") else text


def collision_xml(link: str, primitives: list[Primitive]) -> str:
    lines = []
    for kind, a, b in primitives:
        if kind == "box":
            lo, hi = np.array(a, dtype=np.float64), np.array(b, dtype=np.float64)
            if link == "base_link":
                lo[2] = max(lo[2], 0.0)  # nothing below the mounting face
            c, size = (lo + hi) / 2, hi - lo
            lines.append(
                f'    <collision><origin xyz="{_num(c[0])} {_num(c[1])} {_num(c[2])}" rpy="0 0 0"/>'
                f'<geometry><box size="{_num(size[0])} {_num(size[1])} {_num(size[2])}"/></geometry></collision>'
            )
        else:
            lo_x, hi_x = b
            lines.append(
                f'    <collision><origin xyz="{_num((lo_x + hi_x) / 2)} 0 0" rpy="0 1.5707963267948966 0"/>'
                f'<geometry><cylinder radius="{_num(a)}" length="{_num(hi_x - lo_x)}"/></geometry></collision>'
            )
    return "\n".join(lines)


def render(text: str, primitives: dict[str, list[Primitive]]) -> str:
    """``text`` (the URDF) with the collision elements of every fitted link replaced."""
    for link, prims in primitives.items():
        head = f'<link name="{link}">\n'
        start = text.index(head) + len(head)
        end = text.index("\n  </link>", start)
        text = text[:start] + collision_xml(link, prims) + text[end:]
    return text


def compare(erica: Path, points: int, samples: int, seed: int) -> dict[str, Any]:
    """The built-in KR6 (shipped URDF) against the ERICA KR6 (meshes), both at the origin.

    Self-collision rate of ``samples`` uniform configurations, reachable fraction of ``points``
    task points at pi/6 in cells A-D, and the time of one validity check (median over 300).
    """
    import time

    from robots.arm.cells import _obstacles_abcd, _plane_points, _reach
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.ik import solve_task_points
    from robots.arm.loading import ArmOverrides, load_arm
    from robots.arm.scenario import load_scenario_robot

    arms = {"builtin": load_arm("kr6"), "meshes": load_scenario_robot(erica, ArmOverrides(base_pose=np.eye(4)))}
    rng = np.random.default_rng(seed)
    Q = rng.uniform(arms["builtin"].lower, arms["builtin"].upper, (samples, 6))
    out: dict[str, Any] = {"points": points, "samples": samples, "seed": seed}
    valid = {}
    for name, arm in arms.items():
        row: dict[str, Any] = {"geometries": len(arm.collision_model.geometryObjects)}
        row["self_pairs"] = len(arm.self_collision_pairs)
        valid[name] = ArmCollisionChecker(arm, ()).is_valid_batch(Q)
        row["self_collision_rate"] = float(1.0 - valid[name].mean())
        reach, shoulder = _reach(arm)
        task, normals = _plane_points(points, reach, shoulder, seed)
        row["reachable"] = {}
        row["validity_check_us"] = {}
        for cell in "ABCD":
            checker = ArmCollisionChecker(arm, _obstacles_abcd(cell, reach, shoulder))
            sols = solve_task_points(arm, checker, task, normals, math.pi / 6, 0.0)
            row["reachable"][cell] = float(np.mean([s.shape[0] > 0 for s in sols]))
            times = []
            for q in Q[:300]:
                t0 = time.perf_counter()
                checker.is_valid(q)
                times.append(time.perf_counter() - t0)
            row["validity_check_us"][cell] = float(np.median(times) * 1e6)
        out[name] = row
    out["builtin_only_self_collisions"] = float(np.mean(valid["meshes"] & ~valid["builtin"]))
    out["meshes_only_self_collisions"] = float(np.mean(valid["builtin"] & ~valid["meshes"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--erica", type=Path, required=True, help="the ERICA pipe-cell folder (read in place)")
    ap.add_argument("--margin", type=float, default=0.0005, help="growth of every primitive (m, default 0.5 mm)")
    ap.add_argument("--check", action="store_true", help="exit 1 if the shipped URDF differs")
    ap.add_argument("--write", action="store_true", help="rewrite the shipped URDF's collision elements")
    ap.add_argument("--compare", action="store_true", help="measure the built-in model against the meshes")
    ap.add_argument("--points", type=int, default=150, help="task points per cell of --compare")
    ap.add_argument("--samples", type=int, default=5000, help="random configurations of --compare")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="--compare with 40 points and 1000 samples")
    ap.add_argument("--json", type=Path, default=None, help="write primitive counts (and --compare) as JSON")
    args = ap.parse_args(argv)
    check_json_file(args.json)
    if args.quick:
        args.points, args.samples = 40, 1000
    if not (args.erica / "meshes" / "robot" / "link_2.stl").is_file():
        print(f"fit_kr6_primitives: error: --erica {args.erica}: no meshes/robot/link_2.stl", file=sys.stderr)
        return 2
    primitives = fit(args.erica, args.margin)
    shipped = URDF.read_text(encoding="utf-8")
    fitted = render(shipped, primitives)
    counts = {link: len(p) for link, p in primitives.items()}
    print(f"{sum(counts.values())} primitives: {counts}")
    report: dict[str, Any] = {"margin_m": args.margin, "primitives": counts}
    if args.compare:
        report["compare"] = compare(args.erica, args.points, args.samples, args.seed)
        print(json.dumps(report["compare"], indent=1))
    if args.json is not None:
        write_json(args.json, report)
    if args.write:
        URDF.write_text(fitted, encoding="utf-8")
        print(f"wrote {URDF}")
    if args.check and fitted != shipped:
        print(f"{URDF} differs from the fit of {args.erica}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
