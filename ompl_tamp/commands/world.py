"""``ompl-tamp world``: generate, draw and check world files."""

from __future__ import annotations

import argparse
from pathlib import Path

from ompl_tamp.errors import WorldFileError


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = subparsers.add_parser("world", help="generate, draw or check a world file")
    actions = parser.add_subparsers(dest="world_action", metavar="ACTION", required=True)

    gen = actions.add_parser("generate", help="write a generated world file (JSON or YAML by suffix)")
    gen.add_argument("--kind", choices=("clutter", "maze", "mountain", "office"), required=True)
    gen.add_argument("--size", type=float, default=100.0, help="side of the square world (units)")
    gen.add_argument("--occupancy", type=float, default=0.25, help="clutter: occupied fraction of the area")
    gen.add_argument("--variant", type=int, default=1, choices=(1, 2), help="maze: 1 coarse, 2 fine")
    gen.add_argument("--landmarks", type=int, default=5, help="number of landmarks (the first is the robot base)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", required=True, help="output world file (.json, .yaml)")
    gen.set_defaults(func=_generate)

    show = actions.add_parser("show", help="draw a world file to a PNG")
    show.add_argument("file")
    show.add_argument("--png", required=True)
    show.set_defaults(func=_show)

    check = actions.add_parser("check", help="validate a world file (exit 2 with a clear error if invalid)")
    check.add_argument("file")
    check.set_defaults(func=_check)


def _generate(args: argparse.Namespace) -> int:
    from robots.generators import generate_world, occupancy_fraction
    from robots.world import save_world

    world = generate_world(args.kind, args.size, args.occupancy, args.landmarks, args.seed, args.variant)
    save_world(world, args.out)
    occupancy = occupancy_fraction(world)
    print(
        f"wrote {args.out}: {world.name}, {len(world.obstacles)} obstacles "
        f"({len(world.hidden_obstacles)} hidden), occupancy {occupancy:.3f}, {len(world.landmarks)} landmarks"
    )
    return 0


def _show(args: argparse.Namespace) -> int:
    from robots.plot2d import draw_world, new_figure, save_figure
    from robots.world import load_world

    world = load_world(args.file)
    if world.dimension != 2:
        raise WorldFileError(args.file, "dimension", "a 2-D world to draw (3-D worlds are drawn by their cells)")
    fig, ax = new_figure(world)
    draw_world(ax, world)
    out = save_figure(fig, args.png)
    print(f"wrote {out}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from robots.world import load_world

    world = load_world(Path(args.file))
    print(
        f"{args.file}: valid {world.dimension}-D world '{world.name}', {len(world.obstacles)} obstacles, "
        f"{len(world.landmarks)} landmarks"
    )
    return 0
