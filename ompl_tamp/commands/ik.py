"""``ompl-tamp ik``: every collision-free IK solution of one task point (point + outward normal).

Examples::

    ompl-tamp ik ur5 --point 0.5 0.1 0.3 --normal -1 0 0 --json sols.json
    ompl-tamp ik kr6 --point 0.4375 -0.16 0.6 --normal 1 0 0 --cell erica --json sols.json
    ompl-tamp ik path/to/arm.urdf --point 0.4 0 0.5 --normal 0 0 1 --flange tool0 --json out.json

The tool axis points along ``-normal`` at ``point + standoff * normal``; the rotation about
the tool axis is sampled every ``--yaw-step`` rad.  Without ``--cell`` only self-collisions
are filtered.  The JSON holds ``solutions`` (list of joint vectors, rad), ``reachable``,
``max_position_error_m``, ``max_orientation_error_rad``, plus ``method``, ``complete``,
``poses`` and ``planner_status`` (EXACT_SOLUTION when reachable; INFEASIBLE when a complete
closed-form solver found none; UNKNOWN when the numeric solver found none).  Schema:
``ompl_tamp/schemas/ik.schema.json``.  Numbers may be written in any float notation
(``--point 3.7e-01 -1.38e-01 7.9e-01``).

Exit codes: 0 written (reachable or not), 2 bad input.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys

import numpy as np

from ompl_tamp.arguments import EXIT_OK, add_command, finite_float, positive_float
from ompl_tamp.errors import InvalidInputError

__all__ = ["register", "run"]

log = logging.getLogger(__name__)


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    """Add the ``ik`` sub-command to the ``ompl-tamp`` parser."""
    p = add_command(
        subparsers,
        "ik",
        help="all IK solutions of a task point (UR / OPW closed form, numeric fallback)",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("robot", help="ur3, ur5, ur10, panda, kr6 or a URDF path")
    p.add_argument("--point", type=finite_float, nargs=3, required=True, metavar=("X", "Y", "Z"), help="task point (m)")
    p.add_argument(
        "--normal",
        type=finite_float,
        nargs=3,
        required=True,
        metavar=("NX", "NY", "NZ"),
        help="outward surface normal; the tool points along -normal",
    )
    p.add_argument("--yaw-step", type=positive_float, default=np.pi / 6, help="free-rotation step (rad, default pi/6)")
    p.add_argument(
        "--standoff",
        type=finite_float,
        default=None,
        help="stand-off along the normal (m; default: the cell's, else 0)",
    )
    p.add_argument("--cell", default=None, help="filter collisions in a cell (A, B, C, D, pipe, erica, or a folder)")
    p.add_argument("--flange", default=None, help="flange frame of a URDF robot (default tool0; not with --cell)")
    p.add_argument("--method", choices=("auto", "ur", "opw", "numeric"), default="auto")
    p.add_argument("--no-collision", action="store_true", help="do not filter collisions at all")
    p.add_argument("--json", default=None, help="output file (default: stdout)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Solve and write the JSON; returns the exit code."""
    from ompl_tamp.output import check_output_file, write_json
    from robots.arm.collision import ArmCollisionChecker
    from robots.arm.ik import IKOptions, solve_ik_batch
    from robots.arm.loading import load_arm
    from robots.arm.targets import poses_for_target

    json_path = check_output_file(args.json, "--json", suffixes=(".json",))
    if args.flange is not None and args.cell is not None:
        raise InvalidInputError("--flange: the cell defines its robot's flange; drop --flange or --cell")
    if not np.linalg.norm(args.normal) > 1e-9:
        raise InvalidInputError(f"--normal: expected a non-zero vector, got {args.normal}")
    overrides = {"flange_frame": args.flange} if args.flange else {}
    checker = None
    standoff = 0.0
    if args.cell is not None:
        from robots.arm.cells import load_cell

        cell = load_cell(args.cell, robot=args.robot)
        arm = cell.arm
        checker = None if args.no_collision else cell.checker
        standoff = cell.standoff
    else:
        arm = load_arm(args.robot, **overrides)
        checker = None if args.no_collision else ArmCollisionChecker(arm, ())
    if args.standoff is not None:
        standoff = args.standoff
    poses = poses_for_target(args.point, args.normal, args.yaw_step, standoff)
    results = solve_ik_batch(arm, poses, IKOptions(method=args.method))
    rows = [r.solutions for r in results]
    errs_p = [r.position_errors for r in results]
    errs_o = [r.orientation_errors for r in results]
    sols = np.concatenate(rows) if rows else np.zeros((0, arm.dof))
    pe = np.concatenate(errs_p) if errs_p else np.zeros(0)
    oe = np.concatenate(errs_o) if errs_o else np.zeros(0)
    if checker is not None and sols.shape[0]:
        keep = checker.is_valid_batch(sols)
        sols, pe, oe = sols[keep], pe[keep], oe[keep]
    out = {
        "robot": arm.name,
        "solutions": sols.tolist(),
        "reachable": bool(sols.shape[0] > 0),
        "max_position_error_m": float(pe.max()) if pe.size else 0.0,
        "max_orientation_error_rad": float(oe.max()) if oe.size else 0.0,
        "method": results[0].method if results else "",
        "complete": bool(results[0].complete) if results else True,
        "poses": int(poses.shape[0]),
    }
    complete = bool(out["complete"])
    out["planner_status"] = "EXACT_SOLUTION" if out["reachable"] else ("INFEASIBLE" if complete else "UNKNOWN")
    if json_path is None:
        sys.stdout.write(json.dumps(out, indent=1) + "\n")
    else:
        write_json(json_path, out)
        log.info("%d solutions written to %s", sols.shape[0], json_path)
    return EXIT_OK
