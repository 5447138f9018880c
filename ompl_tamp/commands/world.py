"""``ompl-tamp world``: generate, draw and check world files.

Exit codes: 0 written / valid, 2 bad input (a malformed or inconsistent world file, a flag the
chosen kind does not take, an output path that cannot be written).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from ompl_tamp.arguments import EXIT_OK, add_command, fraction, nonneg_int, positive_float
from ompl_tamp.errors import InvalidInputError, WorldFileError
from ompl_tamp.output import IMAGE_SUFFIXES, atomic_path, check_output_file

WORLD_SUFFIXES = (".json", ".yaml", ".yml")

# the flags each generator kind takes besides --landmarks and --seed
_KIND_FLAGS = {"clutter": ("size", "occupancy"), "maze": ("size", "variant"), "mountain": ("size",), "office": ()}
_DEFAULTS = {"size": 100.0, "occupancy": 0.25, "variant": 1}


def register(subparsers: argparse._SubParsersAction) -> None:  # type: ignore[type-arg]
    parser = add_command(subparsers, "world", help="generate, draw or check a world file", description=__doc__)
    actions = parser.add_subparsers(dest="world_action", metavar="ACTION", required=True)

    gen = actions.add_parser("generate", help="write a generated world file (JSON or YAML by suffix)")
    gen.add_argument("--kind", choices=tuple(_KIND_FLAGS), required=True)
    gen.add_argument(
        "--size", type=positive_float, default=None, help="clutter, maze, mountain: side of the square (default 100)"
    )
    gen.add_argument(
        "--occupancy", type=fraction, default=None, help="clutter: occupied fraction of the area (default 0.25)"
    )
    gen.add_argument("--variant", type=int, default=None, choices=(1, 2), help="maze: 1 coarse (default), 2 fine")
    gen.add_argument(
        "--landmarks",
        type=nonneg_int,
        default=5,
        help="number of landmarks, 0 for none (the first is the robot base; office: 1 to 9)",
    )
    gen.add_argument("--seed", type=nonneg_int, default=0, help="generator seed (>= 0)")
    gen.add_argument("--out", required=True, help="output world file (.json, .yaml, .yml)")
    gen.set_defaults(func=_generate)

    show = actions.add_parser("show", help="draw a world file to an image (PNG, SVG, PDF, ...)")
    show.add_argument("file")
    show.add_argument("--png", required=True, help="output image (format from the suffix)")
    show.set_defaults(func=_show)

    check = actions.add_parser(
        "check",
        help="validate a world file: fields, and every landmark clear of every obstacle (exit 2 if invalid)",
    )
    check.add_argument("file")
    check.set_defaults(func=_check)


def _generate(args: argparse.Namespace) -> int:
    from robots.generators import generate_world, occupancy_fraction
    from robots.world_file import save_world

    out = check_output_file(args.out, "--out", suffixes=WORLD_SUFFIXES)
    assert out is not None
    taken = _KIND_FLAGS[args.kind]
    for flag in ("size", "occupancy", "variant"):
        if getattr(args, flag) is not None and flag not in taken:
            others = ", ".join(f"--{f}" for f in taken) or "neither --size, --occupancy nor --variant"
            raise InvalidInputError(f"--{flag}: the {args.kind} world does not take it (it takes {others})")
    values = {flag: _DEFAULTS[flag] if getattr(args, flag) is None else getattr(args, flag) for flag in _DEFAULTS}
    if args.kind == "office" and not 1 <= args.landmarks <= 9:
        raise InvalidInputError(
            f"--landmarks: the office world has a base and 8 rooms: expected 1 to 9, got {args.landmarks}"
        )
    world = generate_world(
        args.kind, float(values["size"]), float(values["occupancy"]), args.landmarks, args.seed, int(values["variant"])
    )
    with atomic_path(out) as tmp:
        save_world(world, tmp)
    occupancy = occupancy_fraction(world)
    print(
        f"wrote {out}: {world.name}, {len(world.obstacles)} obstacles "
        f"({len(world.hidden_obstacles)} hidden), occupancy {occupancy:.3f}, {len(world.landmarks)} landmarks"
    )
    return EXIT_OK


def _show(args: argparse.Namespace) -> int:
    from ompl_tamp.output import save_figure
    from robots.plot2d import draw_world, new_figure
    from robots.world_file import load_world

    png = check_output_file(args.png, "--png", suffixes=IMAGE_SUFFIXES)
    assert png is not None
    world = load_world(args.file)
    if world.dimension != 2:
        raise WorldFileError(args.file, "dimension", "a 2-D world to draw (3-D worlds are drawn by their cells)")
    fig, ax = new_figure(world)
    draw_world(ax, world)
    fig.tight_layout()
    save_figure(fig, png)
    print(f"wrote {png}")
    return EXIT_OK


def _check(args: argparse.Namespace) -> int:
    from robots.disc_robot import check_landmarks_clear
    from robots.world_file import load_world

    world = load_world(Path(args.file))
    check_landmarks_clear(world, args.file)
    print(
        f"{args.file}: valid {world.dimension}-D world '{world.name}', {len(world.obstacles)} obstacles, "
        f"{len(world.landmarks)} landmarks clear of every obstacle"
    )
    return EXIT_OK
