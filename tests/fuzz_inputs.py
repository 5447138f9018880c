"""Hypothesis strategies of malformed user inputs, shared by tests/test_cli_fuzz.py and
scripts/fuzz_cli.py: world files (JSON, YAML, raw text), task-point CSVs, scenario folders and
``ompl-tamp`` argument lists.  Each input is written into a given folder; the CLI call is returned
as an argument list.

Every case must end in a success or a clean error (exit code 0, 1 or 2, no traceback).
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

from hypothesis import strategies as st

__all__ = [
    "VALID_CELL",
    "VALID_WORLD",
    "argv_cases",
    "csv_texts",
    "json_values",
    "mutated",
    "scenario_cases",
    "world_cases",
    "write_case",
]

VALID_WORLD: dict[str, Any] = {
    "name": "fuzz",
    "dimension": 2,
    "bounds": {"low": [0, 0], "high": [20, 20]},
    "robot": {"radius": 0.3, "sensing_range": 2.0},
    "landmarks": [{"name": "base", "position": [2, 2]}, [18, 18], [2, 18]],
    "obstacles": [
        {"type": "box", "name": "b", "center": [10, 10], "size": [4, 4], "yaw": 0.2},
        {"type": "circle", "name": "c", "center": [15, 5], "radius": 1.5},
        {"type": "polygon", "name": "p", "vertices": [[4, 8], [6, 8], [5, 10]]},
        {
            "type": "circle",
            "name": "m",
            "center": [5, 15],
            "radius": 0.5,
            "trajectory": {"times": [0, 5], "offsets": [[0, 0], [2, 0]], "loop": True},
        },
        {"type": "box", "name": "h", "center": [14, 14], "size": [1, 1], "hidden": True},
    ],
    "height_map": None,
    "metadata": {"kind": "fuzz"},
}

VALID_CELL: dict[str, Any] = {
    "name": "fuzzcell",
    "units": {"length": "m", "angle": "rad"},
    "robot": {"urdf": "robot.urdf", "base_translation": [0, 0, 0], "base_rpy": [0, 0, 0]},
    "obstacles": [
        {"name": "table", "type": "box", "center": [0.0, 0.0, -0.05], "half_extents": [0.3, 0.3, 0.02]},
        {"name": "post", "type": "cylinder", "center": [-0.4, 0.3, 0.3], "radius": 0.03, "half_length": 0.2},
        {"name": "ball", "type": "sphere", "center": [-0.4, -0.4, 0.4], "radius": 0.05},
    ],
    "task_points": {"file": "points.csv", "standoff": 0.0},
}

VALID_POINTS = "0.45,-0.10,0.55,-1,0,0\n0.45,0.10,0.55,-1,0,0\n0.50,0.00,0.45,-1,0,0\n"

_WEIRD_FLOATS = st.sampled_from(
    [0.0, -0.0, 1e-320, 1e308, -1e308, float("nan"), float("inf"), float("-inf"), 10**400, -(10**30), 0.5, -3.0]
)

json_values: st.SearchStrategy[Any] = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**6), max_value=10**6)
    | st.floats(allow_nan=True, allow_infinity=True)
    | _WEIRD_FLOATS
    | st.text(max_size=8),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=12,
)
"""Any JSON-like value, big integers, NaN and infinities included."""


def _paths(value: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(value, dict):
        for key, child in value.items():
            out += _paths(child, (*prefix, key))
    elif isinstance(value, list):
        for index, child in enumerate(value):
            out += _paths(child, (*prefix, index))
    return out


def _parent(doc: Any, path: tuple[Any, ...]) -> Any:
    for key in path[:-1]:
        doc = doc[key]
    return doc


@st.composite
def mutated(draw: st.DrawFn, base: dict[str, Any], max_mutations: int = 4) -> Any:
    """``base`` with 1..max_mutations random edits: a value replaced, a key or item deleted, an
    unknown key added, a list item duplicated, or the whole document replaced."""
    doc: Any = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, max_mutations))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        action = draw(st.sampled_from(["replace", "replace", "delete", "add", "duplicate", "root"]))
        if action == "root" or not path:
            if action == "root":
                doc = draw(json_values)
            continue
        parent = _parent(doc, path)
        key = path[-1]
        if action == "replace":
            parent[key] = draw(json_values)
        elif action == "delete":
            del parent[key]
        elif action == "add" and isinstance(parent, dict):
            parent[draw(st.text(max_size=6))] = draw(json_values)
        elif action == "duplicate" and isinstance(parent, list):
            parent.append(copy.deepcopy(parent[key]))
    return doc


def _yaml_text(doc: Any) -> str:
    import yaml

    try:
        return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
    except (yaml.YAMLError, ValueError, TypeError):
        return json.dumps(doc, default=str)


_YAML_SNIPPETS = st.sampled_from(
    [
        "bounds: {low: [0, 0], high: [1e999, 5]}\n",
        "bounds: {low: [0, 0], high: [2001-01-01, 5]}\n",
        "name: !!python/object:os.system 1\n",
        "? [a, b]\n: 1\n",
        "bounds: &a {low: [0, 0], high: *a}\n",
        "landmarks: [[.nan, 1]]\nbounds: {low: [0, 0], high: [1, 1]}\n",
        "bounds: {low: [0, 0], high: [10, 10]}\nobstacles: [{type: box, size: [0x10, 0o7]}]\n",
        "- just\n- a\n- list\n",
        "\t\tbad: indent\n",
        "",
    ]
)


@st.composite
def world_cases(draw: st.DrawFn) -> tuple[str, bytes]:
    """(file suffix, file content) of a world file: a mutated valid world as JSON or YAML, a YAML
    snippet, or raw text/bytes."""
    kind = draw(st.sampled_from(["json", "json", "yaml", "yaml", "snippet", "raw"]))
    if kind == "json":
        doc = draw(mutated(VALID_WORLD))
        text = json.dumps(doc, allow_nan=True)
        return ".json", text.encode()
    if kind == "yaml":
        doc = draw(mutated(VALID_WORLD))
        return draw(st.sampled_from([".yaml", ".yml"])), _yaml_text(doc).encode()
    if kind == "snippet":
        return ".yaml", draw(_YAML_SNIPPETS).encode()
    data = draw(st.binary(max_size=64) | st.text(max_size=64).map(str.encode))
    return draw(st.sampled_from([".json", ".yaml", ".txt", ""])), data


_CSV_TOKENS = st.sampled_from(
    ["0.4", "-0.1", "3.7e-01", "-1.38e-01", "1", "0", "nan", "inf", "-inf", "1e400", "x", "", " ", "0x1", "1,5", "#"]
)


@st.composite
def csv_texts(draw: st.DrawFn) -> bytes:
    """Task-point CSV content: rows of 0-8 fields from numbers, odd numbers and junk, with commas,
    semicolons or blanks, comments, blank lines, a BOM, or raw bytes."""
    if draw(st.integers(0, 9)) == 0:
        return draw(st.binary(max_size=80))
    sep = draw(st.sampled_from([",", ";", " ", "\t", ", "]))
    rows = []
    for _ in range(draw(st.integers(0, 5))):
        if draw(st.integers(0, 5)) == 0:
            rows.append(draw(st.sampled_from(["# comment", "", "   ", "x,y,z,nx,ny,nz"])))
            continue
        if draw(st.booleans()):
            fields = [draw(_CSV_TOKENS) for _ in range(draw(st.integers(0, 8)))]
        else:  # plausible rows: six numbers, normals possibly zero
            fields = [repr(draw(st.floats(-2, 2, allow_nan=False))) for _ in range(3)]
            fields += [draw(st.sampled_from(["1", "0", "-1", "0.0", "1e-30"])) for _ in range(3)]
        rows.append(sep.join(fields))
    text = "\n".join(rows) + draw(st.sampled_from(["", "\n", "\r\n"]))
    return (draw(st.sampled_from(["", "\ufeff"])) + text).encode()


@st.composite
def scenario_cases(draw: st.DrawFn) -> dict[str, bytes | None]:
    """Files of a scenario folder: ``cell.json`` (a mutated valid description, raw text, or
    missing) and ``points.csv`` (valid, fuzzed or missing)."""
    files: dict[str, bytes | None] = {}
    choice = draw(st.sampled_from(["mutated", "mutated", "mutated", "raw", "missing"]))
    if choice == "mutated":
        files["cell.json"] = json.dumps(draw(mutated(VALID_CELL, 3)), allow_nan=True).encode()
    elif choice == "raw":
        files["cell.json"] = draw(st.binary(max_size=40))
    else:
        files["cell.json"] = None
    points = draw(st.sampled_from(["valid", "fuzzed", "missing"]))
    files["points.csv"] = (
        VALID_POINTS.encode() if points == "valid" else (None if points == "missing" else draw(csv_texts()))
    )
    return files


def write_case(folder: Path, files: dict[str, bytes | None]) -> None:
    """Write the files of a case (None: leave the file out)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        if data is not None:
            (folder / name).write_bytes(data)


# ------------------------------------------------------------------ argument lists

_NUMBERS = ["0", "1", "-1", "2", "0.05", "3.7e-01", "-1.38e-01", "1e9", "nan", "inf", "-inf", "x", "", "1e400", "5"]


def _flag_values(flag: str, folder: Path) -> st.SearchStrategy[list[str]]:
    value = st.sampled_from(_NUMBERS)
    paths = st.sampled_from(
        [
            str(folder / "out.json"),
            str(folder / "out.png"),
            str(folder / "out.csv"),
            str(folder / "missing" / "o.json"),
            str(folder),
            str(folder / "o.jpgx"),
            str(folder / "o"),
            "",
        ]
    )
    if flag in ("--json", "--png", "--csv", "--out"):
        return paths.map(lambda p: [flag, p])
    if flag in ("--point", "--normal"):
        return st.lists(value, min_size=0, max_size=4).map(lambda v: [flag, *v])
    if flag in ("--until-connected", "--no-motion", "--refine", "--no-collision", "--quiet", "-q"):
        return st.just([flag])
    if flag == "--param":
        return st.sampled_from(["max_iterations=5", "range=0", "range=-1", "nosuch=1", "noequals", "goal_bias=2"]).map(
            lambda p: [flag, p]
        )
    if flag == "--kind":
        return st.sampled_from(["clutter", "maze", "mountain", "office", "nosuch"]).map(lambda k: [flag, k])
    if flag == "--method":
        return st.sampled_from(["cluster-rtsp", "tsp", "fixed-k", "robotsp", "nosuch"]).map(lambda k: [flag, k])
    if flag == "--planner":
        return st.sampled_from(["multi-trrt-star", "multi-trrt", "trrt-star", "RRTConnect", "BITstar", "nosuch"]).map(
            lambda k: [flag, k]
        )
    if flag == "--cell":
        return st.sampled_from(["A", "nosuch", str(folder)]).map(lambda k: [flag, k])
    return value.map(lambda v: [flag, v])


_COMMANDS: dict[str, tuple[list[str], list[str], list[str]]] = {
    # command: (fixed prefix choices, optional flags, budget flags one of which is always given)
    "world generate": (
        [],
        ["--kind", "--size", "--occupancy", "--variant", "--landmarks", "--seed", "--out", "--kind"],
        [],
    ),
    "world show": ([], ["--png"], []),
    "world check": ([], [], []),
    "multigoal": (
        [],
        ["--planner", "--seed", "--world-seed", "--landmarks", "--param", "--until-connected", "--json", "--png", "-q"],
        ["--iterations", "--time"],
    ),
    "ik": (
        [],
        ["--point", "--normal", "--yaw-step", "--standoff", "--cell", "--method", "--no-collision", "--json"],
        [],
    ),
    "demo": ([], ["--start", "--goal", "--seed", "--planner", "--out", "--world"], ["--time"]),
    "rtsp": (
        [],
        ["--points", "--k", "--method", "--no-motion", "--json", "--png", "--csv", "--period", "--scale", "--k-max"],
        [],
    ),
}


@st.composite
def argv_cases(draw: st.DrawFn, folder: Path, world_file: Path) -> list[str]:
    """An ``ompl-tamp`` argument list: a subcommand, its positional argument (good or bad) and a
    random selection of its flags with good, bad and odd values.  Runs that pass validation are
    kept short: multigoal and demo always get a small budget, rtsp always --no-motion and <= 3
    points on cell A."""
    command = draw(st.sampled_from(sorted(_COMMANDS)))
    _, optional, budget = _COMMANDS[command]
    argv = command.split()
    worlds = st.sampled_from([str(world_file), "maze", "nosuch", str(folder / "absent.json"), str(folder)])
    if command in ("world show", "world check", "multigoal"):
        argv.append(draw(worlds))
    elif command == "ik":
        argv.append(draw(st.sampled_from(["ur5", "kr6", "nosuch", str(folder / "absent.urdf")])))
    elif command == "rtsp":
        argv += [draw(st.sampled_from(["A", "A", "nosuch", str(folder)])), "--no-motion"]
    for flag in draw(st.lists(st.sampled_from(optional), max_size=5)) if optional else []:
        argv += draw(_flag_values(flag, folder))
    if command == "multigoal":
        flag = draw(st.sampled_from(budget))
        argv += [
            flag,
            draw(
                st.sampled_from(["1", "20", "0", "-5", "x"] if flag == "--iterations" else ["0.05", "0", "nan", "-1"])
            ),
        ]
    elif command == "demo":
        argv += ["--time", draw(st.sampled_from(["0.05", "0", "-1", "x"])), "--max-time", "0.2"]
        if "--out" not in argv:
            argv += ["--out", str(folder / "demo")]
    elif command == "rtsp":
        argv += ["--points", draw(st.sampled_from(["2", "3", "0", "-1", "x"]))]
    elif command == "world generate" and "--size" not in argv:
        argv += ["--size", "20"]
    return argv
