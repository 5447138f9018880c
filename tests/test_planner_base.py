"""The Python planner base: parameters by name, statuses, progress, Benchmark."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from ompl import base as ob

from ompl_ext.benchmark import BenchmarkRequest, run_benchmark
from ompl_ext.ompl_planners import make_ompl_planner
from ompl_ext.planner_base import TampPlanner, planner_status
from ompl_ext.spaces import array_to_path, array_to_state
from ompl_ext.world_setup import setup_for_world
from ompl_tamp.errors import InvalidInputError, UnknownNameError
from robots.world_file import world_from_dict


class StraightLine(TampPlanner):
    """Test planner: the straight segment from the first start to the goal, if valid."""

    def __init__(self, si: ob.SpaceInformation, fail: bool = False) -> None:
        super().__init__(si, "StraightLine")
        self.step = 1.0
        self.fail = fail
        self.declare_typed_param("step", float, self._set_step, lambda: self.step, "0.1:0.1:10")
        self.add_progress_property("draws INTEGER", lambda: int(self.rng.integers(100)))

    def _set_step(self, value: float) -> None:
        if not value > 0:
            raise InvalidInputError(f"step: expected > 0, got {value}")
        self.step = value

    def solve_starts(self, starts: np.ndarray, ptc: ob.PlannerTerminationCondition) -> str:
        if self.fail:
            raise RuntimeError("boom")
        goal = self.getProblemDefinition().getGoal().getState()
        path = array_to_path(self.getSpaceInformation(), np.vstack([starts[0], [goal[0], goal[1]]]))
        self.getProblemDefinition().addSolutionPath(path, False, 0.0, self.getName())
        self.record_progress()
        return "EXACT_SOLUTION"


@pytest.fixture
def problem(box_world_dict: dict):
    return setup_for_world(world_from_dict(box_world_dict))


def test_parameters_by_name(problem) -> None:
    planner = StraightLine(problem.si)
    planner.set_param("step", "2.5")
    assert planner.get_param("step") == "2.5"
    planner.set_param("seed", 42)
    assert planner.seed == 42
    first = planner.rng.random()
    planner.set_param("seed", 42)
    assert planner.rng.random() == first
    assert set(planner.params_dict()) == {"seed", "step"}
    with pytest.raises(UnknownNameError, match="available: seed, step"):
        planner.set_param("stepsize", 1)
    with pytest.raises(InvalidInputError):
        planner.set_param("step", "-1")
    with pytest.raises(InvalidInputError):
        planner.set_param("step", "fast")


def test_statuses(problem) -> None:
    planner = StraightLine(problem.si)
    problem.setup.setPlanner(planner)
    problem.set_pair(0, 2)
    status = problem.setup.solve(1.0)
    assert status.getStatus() == ob.PlannerStatus.EXACT_SOLUTION
    assert len(planner.progress) == 1 and "time REAL" in planner.progress[0]
    # a start in collision: OMPL drops it, our base reports INVALID_START with a message
    problem.setup.clear()
    problem.setup.setStartAndGoalStates(array_to_state(problem.si, [5, 5]), array_to_state(problem.si, [9, 9]))
    status = problem.setup.solve(1.0)
    assert status.getStatus() == ob.PlannerStatus.INVALID_START
    assert "start" in planner.last_message
    # an exception inside the algorithm is a CRASH status, never an exception into C++
    crashing = StraightLine(problem.si, fail=True)
    problem.setup.setPlanner(crashing)
    problem.set_pair(0, 1)
    assert problem.setup.solve(1.0).getStatus() == ob.PlannerStatus.CRASH
    with pytest.raises(UnknownNameError):
        planner_status("DONE")


def test_python_and_cpp_planners_side_by_side_in_benchmark(problem, tmp_path: Path) -> None:
    problem.set_pair(0, 1)
    summary = run_benchmark(
        problem.setup,
        {"straight": lambda si: StraightLine(si), "RRTConnect": lambda si: make_ompl_planner("RRTConnect", si)},
        BenchmarkRequest(max_time_s=0.2, runs=2),
        tmp_path / "bench.log",
    )
    assert (tmp_path / "bench.db").is_file()
    names = set(summary)
    assert any("StraightLine" in n for n in names) and any("RRTConnect" in n for n in names)
    for item in summary.values():
        assert item.runs == 2
    rrt = next(v for k, v in summary.items() if "RRTConnect" in k)
    assert rrt.solved == 2


def test_a_planner_without_solve_starts_cannot_be_built(problem) -> None:
    class Incomplete(TampPlanner):
        pass

    with pytest.raises(TypeError, match="must implement solve_starts"):
        Incomplete(problem.si, "incomplete")
