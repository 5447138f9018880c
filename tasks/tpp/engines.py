"""Task-planning engines chosen by name, each with a time limit (thesis 4.6, Table 4.1).

* ``auto`` (the default): Held-Karp (exact) up to ``AUTO_EXACT_TASKS`` tasks or whenever there
  are precedence constraints (up to :data:`tasks.tpp.exact.MAX_EXACT_TASKS`), LKH-3 beyond;
* ``held-karp``: :func:`tasks.tpp.exact.held_karp`, the judge;
* ``lkh``: :func:`tasks.tpp.lkh.lkh_tour` (no precedence);
* ``fast-downward-opt``: Fast Downward's optimal search with action costs, through
  unified-planning, on the classical domain (no precedence: UP's Fast Downward compiles its
  universal precondition into axioms, which the optimal configuration rejects);
* ``lama``: Fast Downward's LAMA 2011 anytime search (the best plan within the time limit);
* ``lpg``: LPG-td (the thesis's planner) on the durative domain of Listing A.1, searching for
  better plans with restarts until the time limit (the thesis's 0.5 s mode); stochastic
  (``seed``).  up-lpg 0.1.3 cannot read LPG-td's own plan output for durative actions (every
  line ends ``[5.0000])``); :class:`FixedLpgEngine` normalises those lines before UP's parser
  reads them and is registered in UP's factory as ``lpg-td``.

Every engine plans the reachable tasks only and reports the others (``TourPlan.unreachable``).
A PDDL engine's plan is parsed back to a landmark order and checked; its cost is recomputed on
the real (unscaled) costs.
"""

from __future__ import annotations

import logging
import math
import os
import tempfile
import time
from dataclasses import dataclass, replace
from typing import Any

from robots.errors import OmplTampError, UnknownNameError
from tasks.tpp.exact import MAX_EXACT_TASKS, held_karp
from tasks.tpp.lkh import lkh_tour
from tasks.tpp.pddl import domain_text, order_from_moves, problem_text
from tasks.tpp.problem import TourPlan, TourProblem, tour_cost, validate_order

logger = logging.getLogger(__name__)

__all__ = ["AUTO_EXACT_TASKS", "ENGINES", "EngineInfo", "EngineUnavailableError", "FixedLpgEngine", "solve_tour"]

AUTO_EXACT_TASKS = 13
"""``auto`` proves optimality (Held-Karp, < 0.1 s) up to this many tasks; LKH-3 beyond."""


class EngineUnavailableError(OmplTampError):
    """A task-planning engine is known but cannot run here (package or binary missing)."""


@dataclass(frozen=True)
class EngineInfo:
    name: str
    description: str
    stochastic: bool
    precedence: bool
    """Whether the engine accepts precedence constraints."""
    up_name: str = ""
    """The unified-planning engine behind it ('' for our own solvers)."""


ENGINES: dict[str, EngineInfo] = {
    "auto": EngineInfo("auto", "Held-Karp when small or with precedence, LKH-3 otherwise", False, True),
    "held-karp": EngineInfo("held-karp", "exact dynamic programming over subsets", False, True),
    "lkh": EngineInfo("lkh", "LKH-3 (elkai) on the asymmetric cost matrix", False, False),
    "fast-downward-opt": EngineInfo(
        "fast-downward-opt", "Fast Downward, optimal search", False, False, "fast-downward-opt"
    ),
    "lama": EngineInfo("lama", "Fast Downward LAMA 2011, anytime", False, True, "fast-downward"),
    "lpg": EngineInfo("lpg", "LPG-td on the durative domain (Listing A.1)", True, False, "lpg-td"),
}


def _lpg_base() -> Any:
    try:
        from up_lpg.lpg_planner import LPGEngine
    except Exception as exc:  # up-lpg needs pkg_resources (setuptools < 81)
        raise EngineUnavailableError(
            f"engine 'lpg': the up-lpg package cannot be imported ({exc}); install up-lpg==0.1.3 with setuptools<81"
        ) from None
    return LPGEngine


try:
    _LpgBase: Any = _lpg_base()
except EngineUnavailableError:  # reported when the engine is asked for
    _LpgBase = object


class FixedLpgEngine(_LpgBase):  # type: ignore[misc]
    """up-lpg's LPG engine with the durative plan lines repaired and a real search time."""

    @property
    def name(self) -> str:
        return "lpg-td"

    def _plan_from_file(self, problem: Any, plan_filename: str, get_item_named: Any) -> Any:
        # LPG-td writes "0.0002:   (MOVE_TO_BASE R W2 W0) [5.0000])": drop the ")" after "]"
        with open(plan_filename, encoding="utf-8") as handle:
            lines = [line.rstrip() for line in handle]
        fixed = [line[:-1] if line.endswith("])") else line for line in lines]
        with tempfile.NamedTemporaryFile("w", suffix=".SOL", delete=False, encoding="utf-8") as out:
            out.write("\n".join(fixed) + "\n")
            name = out.name
        try:
            return super()._plan_from_file(problem, name, get_item_named)
        finally:
            os.unlink(name)


def lpg_binary() -> str:
    """Path of the LPG-td binary shipped by up-lpg."""
    import sys

    base = _lpg_base()
    import pkg_resources

    return str(pkg_resources.resource_filename(base.__module__, {"win32": "winlpg.exe"}.get(sys.platform, "lpg")))


def fast_downward_script() -> str:
    try:
        import up_fast_downward
    except Exception as exc:
        raise EngineUnavailableError(f"engine Fast Downward: up-fast-downward cannot be imported ({exc})") from None
    return os.path.join(os.path.dirname(up_fast_downward.__file__), "downward", "fast-downward.py")


def _check_available(info: EngineInfo) -> None:
    if info.up_name == "lpg-td":
        path = lpg_binary()
        if not os.access(path, os.X_OK):
            raise EngineUnavailableError(f"engine 'lpg': the LPG-td binary {path} is missing or not executable")
    elif info.up_name:
        path = fast_downward_script()
        if not os.path.isfile(path):
            raise EngineUnavailableError(f"engine '{info.name}': the Fast Downward driver {path} is missing")


def _up_environment() -> Any:
    from unified_planning.shortcuts import get_environment

    env = get_environment()
    env.credits_stream = None
    env.error_used_name = False
    factory = env.factory
    if "lpg-td" not in factory.engines:
        factory.add_engine("lpg-td", __name__, "FixedLpgEngine")
    return env


def _up_solve(info: EngineInfo, problem: TourProblem, tasks: tuple[int, ...], time_limit: float, seed: int) -> TourPlan:
    import warnings

    from unified_planning.engines import PlanGenerationResultStatus as St
    from unified_planning.io import PDDLReader
    from unified_planning.shortcuts import AnytimePlanner, OneshotPlanner

    _check_available(info)
    env = _up_environment()
    durative = info.up_name == "lpg-td"
    up_problem = PDDLReader(env).parse_problem_string(
        domain_text("durative" if durative else "classical"), problem_text(problem, tasks, durative=durative)
    )
    started = time.perf_counter()
    plan: Any = None
    status = "NO_PLAN"
    message = ""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "cannot establish whether ... can solve this problem"
        if info.name == "lama":
            with AnytimePlanner(name="fast-downward") as planner:
                for res in planner.get_solutions(up_problem, timeout=time_limit):
                    if res.plan is not None:
                        plan = res.plan
                        status = "SOLVED"
        else:
            params: dict[str, str] = {}
            if durative:
                params = {"-n": "1000", "-cputime": f"{time_limit:g}", "-seed": str(max(1, seed))}
            with OneshotPlanner(name=info.up_name, params=params) as planner:
                # LPG-td stops itself after -cputime seconds of CPU; the wall-clock timeout is
                # only a safety net (on a loaded machine CPU time runs slower than the clock)
                result = planner.solve(up_problem, timeout=3.0 * time_limit + 10.0 if durative else time_limit)
            plan = result.plan
            if result.status == St.SOLVED_OPTIMALLY:
                status = "SOLVED_OPTIMALLY"
            elif result.status == St.SOLVED_SATISFICING:
                status = "SOLVED"
            elif result.status == St.TIMEOUT:
                status = "TIMEOUT"
            elif result.status in (St.UNSUPPORTED_PROBLEM, St.INTERNAL_ERROR):
                status, message = "UNSUPPORTED", f"{info.name}: {result.status.name}"
            if plan is None and not message:
                message = f"{info.name}: {result.status.name} (time limit {time_limit} s)"
    elapsed = time.perf_counter() - started
    if plan is None:
        return TourPlan(status if status != "SOLVED" else "NO_PLAN", engine=info.name, time_s=elapsed, message=message)
    if hasattr(plan, "timed_actions"):
        instances = [a for _, a, _ in sorted(plan.timed_actions, key=lambda item: item[0])]
    else:
        instances = list(plan.actions)
    moves = [(a.action.name, [str(p) for p in a.actual_parameters]) for a in instances]
    order = order_from_moves(problem, moves)
    why = validate_order(problem.restricted(tasks), order)
    if why is not None:
        return TourPlan("NO_PLAN", engine=info.name, time_s=elapsed, message=f"{info.name}: invalid plan: {why}")
    return TourPlan(status, order, tour_cost(problem.costs, order), info.name, elapsed)


def solve_tour(problem: TourProblem, engine: str = "auto", time_limit: float = 1.0, seed: int = 0) -> TourPlan:
    """Plan the tour with the engine of that name (see the module docstring)."""
    info = ENGINES.get(engine)
    if info is None:
        raise UnknownNameError("task-planning engine", engine, list(ENGINES))
    if not time_limit > 0:
        from robots.errors import InvalidInputError

        raise InvalidInputError(f"time_limit: expected a number of seconds > 0, got {time_limit}")
    started = time.perf_counter()
    reach, unreachable = problem.reachable_tasks()
    if engine == "auto":
        small = len(reach) <= AUTO_EXACT_TASKS or (problem.precedence and len(reach) <= MAX_EXACT_TASKS)
        plan = held_karp(problem) if small else lkh_tour(problem) if not problem.precedence else None
        if plan is None:
            plan = _up_solve(ENGINES["lama"], problem, reach, time_limit, seed)
        plan = replace(plan, engine=f"auto:{plan.engine}")
    elif engine == "held-karp":
        plan = held_karp(problem, time_limit)
    elif engine == "lkh":
        plan = lkh_tour(problem, seed=max(1, seed))
    elif problem.precedence and not info.precedence:
        plan = TourPlan("UNSUPPORTED", engine=engine, message=f"{engine}: precedence constraints are not supported")
    else:
        plan = _up_solve(info, problem, reach, time_limit, seed)
    elapsed = time.perf_counter() - started
    plan = replace(plan, unreachable=unreachable, time_s=elapsed)
    if plan.solved and not math.isfinite(plan.cost):
        plan = replace(plan, status="NO_PLAN", message="plan uses an unknown path")
    logger.debug("%s: %s cost %.4g in %.3f s", engine, plan.status, plan.cost, elapsed)
    return plan
