"""Each OMPL 2.0.1 binding hazard that ompl_ext hides, pinned down.

Crashing hazards are exercised in a subprocess so that the test session survives them: the
raw binding use must crash (so that we notice if a new OMPL fixes it), the ompl_ext way must
not.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
from ompl import base as ob

from ompl_ext.spaces import array_to_state, ensure_setup, make_real_vector_space, state_to_array
from ompl_ext.validity import install_validity
from robots.disc_robot import DiscRobotChecker
from robots.world_file import world_from_dict

PLANNER_SCRIPT = textwrap.dedent(
    """
    import sys
    from ompl import base as ob, geometric as og
    from ompl_ext.spaces import make_real_vector_space, array_to_state, array_to_path, read_start_states
    space = make_real_vector_space([0, 0], [10, 10])
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: True)
    si = ss.getSpaceInformation()
    ss.setStartAndGoalStates(array_to_state(si, [1, 1]), array_to_state(si, [9, 9]))
    mode = sys.argv[1]

    class P(ob.Planner):
        def __init__(self, si):
            super().__init__(si, "P")

        def solve(self, ptc):
            pdef = self.getProblemDefinition()
            if mode == "raw":
                start = pdef.getStartState(0)
                values = [start[0], start[1]]
            else:
                values = read_start_states(self)[0].tolist()
            pdef.addSolutionPath(array_to_path(self.getSpaceInformation(), [values, [9, 9]]))
            return ob.PlannerStatus(ob.PlannerStatus.EXACT_SOLUTION)

    planner = P(si)
    ss.setPlanner(planner)
    for _ in range(2):
        ss.solve(1.0)
        ss.clear()
    print("survived")
    """
)


def _run(mode: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", PLANNER_SCRIPT, mode], capture_output=True, text=True, timeout=120, check=False
    )


def test_get_start_state_inside_python_solve_crashes_but_read_start_states_does_not() -> None:
    raw = _run("raw")
    assert raw.returncode != 0 and "survived" not in raw.stdout
    safe = _run("safe")
    assert safe.returncode == 0, safe.stderr[-2000:]
    assert "survived" in safe.stdout


def test_state_to_array_reads_exactly_the_dimension() -> None:
    # state[i] has no bounds check: the converter never indexes past the dimension
    space = make_real_vector_space([0, 0, 0], [1, 1, 1])
    state = array_to_state(space, [0.25, 0.5, 0.75])
    np.testing.assert_array_equal(state_to_array(state, 3), [0.25, 0.5, 0.75])


def test_array_to_state_sets_up_an_unset_space() -> None:
    # copyFromReals segfaults before setup(); array_to_state sets the space up first
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(0.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    state = array_to_state(space, [0.5, 0.25])
    np.testing.assert_array_equal(state_to_array(state, 2), [0.5, 0.25])


def test_check_motion_sees_obstacles_after_install_validity() -> None:
    world = world_from_dict(
        {"bounds": {"low": [0, 0], "high": [10, 10]}, "obstacles": [{"type": "box", "center": [5, 5], "size": [1, 10]}]}
    )
    space = make_real_vector_space(world.low, world.high)
    si = ob.SpaceInformation(space)
    install_validity(si, DiscRobotChecker(world), 0.05)
    assert si.isSetup()
    a, b = array_to_state(si, [1, 5]), array_to_state(si, [9, 5])
    assert not si.checkMotion(a, b)
    c = array_to_state(si, [1, 1])
    assert si.checkMotion(a, c)
    assert ensure_setup(si) is si
