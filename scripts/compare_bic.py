"""X-means BIC readings side by side: k, execution and planning time of whole Cluster-RTSP plans.

Plans the same cells (built-in KR6, thesis IK sampling ``THESIS_IK``, thesis settings otherwise)
with Cluster-RTSP under each BIC reading of :mod:`tasks.rtsp.xmeans` (``eq6.7``: Eq. 6.6-6.9 as
written; ``author``: the thesis author's code - sum of distances, farthest-point splits; ``author-pc``:
the same with pyclustering's per-cluster penalty) and RoboTSP as the reference, in one run, and
prints k and the execution / planning time ratios to RoboTSP.  Same rules for all: same IK sets
(the IK time is shared and included in every planning time), same motion planner and budget.

    python scripts/compare_bic.py --cells C D --points 224 --seeds 0 1 --json /work/notes/bic.json
"""

from __future__ import annotations

import argparse
import faulthandler
import functools
import json
import logging
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench_common import check_json_file

from ompl_tamp.output import write_json
from robots.arm.cells import load_cell
from robots.arm.ik import THESIS_IK, solve_task_points
from tasks.rtsp.pipeline import ClusterRTSP, plan_task
from tasks.rtsp.sequencing import SequencingOptions

READINGS = {
    "eq6.7": {"variance": "eq6.7", "split": "2means", "penalty": "total"},
    "author": {"variance": "distance_sum", "split": "farthest", "penalty": "total"},
    "author-pc": {"variance": "distance_sum", "split": "farthest", "penalty": "per_cluster"},
}


@dataclass(frozen=True)
class _WithReading(ClusterRTSP):
    """Cluster-RTSP options whose X-means (clustering and assignment) use one BIC reading."""

    reading: str = "eq6.7"

    def sequencing_options(self) -> SequencingOptions:
        base = super().sequencing_options()
        kw = READINGS[self.reading]
        clustering = replace(base.clustering, **kw)  # type: ignore[arg-type]
        assignment = replace(base.assignment, xmeans=replace(base.assignment.xmeans, **kw))  # type: ignore[arg-type]
        return replace(base, clustering=clustering, assignment=assignment)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--cells", nargs="+", default=["C", "D"])
    parser.add_argument("--points", type=int, default=224)
    parser.add_argument("--seeds", nargs="+", type=int, default=[0])
    parser.add_argument("--readings", nargs="+", default=list(READINGS), choices=list(READINGS))
    parser.add_argument("--quick", action="store_true", help="cell C, 100 points, seed 0")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--quiet", action="store_true")
    args = parser.parse_args(argv)
    check_json_file(args.json)
    faulthandler.enable()
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr)
    cells, points, seeds = (["C"], 100, [0]) if args.quick else (args.cells, args.points, args.seeds)
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        for name in cells:
            cell = load_cell(name, points=points, seed=seed)
            t0 = time.perf_counter()
            sets = solve_task_points(
                cell.arm, cell.checker, cell.points, cell.normals, cell.yaw_step, cell.standoff, THESIS_IK
            )
            ik_time = time.perf_counter() - t0

            def cached(*_a: Any, _sets: list[np.ndarray] = sets, **_k: Any) -> list[np.ndarray]:
                return _sets

            methods: list[tuple[str, ClusterRTSP]] = [("robotsp", ClusterRTSP(method="robotsp", seed=seed))]
            methods += [(f"cluster-rtsp[{r}]", _WithReading(seed=seed, reading=r)) for r in args.readings]
            results = {}
            for label, opts in methods:
                res = plan_task(
                    cell.arm,
                    cell.checker,
                    cell.points,
                    cell.normals,
                    opts,
                    home=cell.home,
                    yaw_step=cell.yaw_step,
                    standoff=cell.standoff,
                    ik=functools.partial(cached),
                )
                results[label] = res
                row = {
                    "cell": name,
                    "points": points,
                    "seed": seed,
                    "method": label,
                    "reached": int(points - res.unreachable.size),
                    "k": int(np.unique(res.labels).size) if res.labels.size else 0,
                    "status": res.status,
                    "execution_time_s": res.execution_time_s,
                    "planning_time_s": res.planning_time_s + ik_time,
                    "home_substituted": cell.home_substituted,
                }
                rows.append(row)
                if not args.quiet:
                    print(json.dumps(row), file=sys.stderr)
            base = results["robotsp"]
            for row in rows[-len(methods) :]:
                row["execution_ratio"] = row["execution_time_s"] / base.execution_time_s
                row["planning_ratio"] = row["planning_time_s"] / (base.planning_time_s + ik_time)
            if args.json:
                write_json(args.json, {"rows": rows})
    print("| cell | n | seed | method | k | status | execution (s) | vs RoboTSP | planning (s) | vs RoboTSP |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['cell']} | {r['points']} | {r['seed']} | {r['method']} | {r['k']} | {r['status']} | "
            f"{r['execution_time_s']:.1f} | {r['execution_ratio']:.3f} | {r['planning_time_s']:.1f} | "
            f"{r['planning_ratio']:.3f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
