"""One call from a 2-D world to a ready OMPL problem: space, validity, cost objective.

``setup_for_world(world)`` gives a ``SimpleSetup`` whose space information has the coal-backed
validity of the disc robot installed and whose objective is Eq. 4.1 over the world's natural
cost map: elevation where the world has a height map, inverse clearance otherwise.
"""

from __future__ import annotations

from dataclasses import dataclass

from ompl import base as ob
from ompl import geometric as og

from ompl_ext.costmaps import ClearanceCostMap, ElevationCostMap, StateCostMap, UniformCostMap
from ompl_ext.objectives import PathCostObjective
from ompl_ext.spaces import array_to_state, make_real_vector_space
from ompl_ext.validity import install_validity
from robots.disc_robot import DiscRobotChecker
from robots.errors import InvalidInputError, UnknownNameError
from robots.world import World

__all__ = ["COST_KINDS", "WorldSetup", "setup_for_world"]

COST_KINDS = ("auto", "clearance", "elevation", "length")


@dataclass
class WorldSetup:
    """Everything built for one world; keep it alive while OMPL uses its parts."""

    world: World
    space: ob.RealVectorStateSpace
    setup: og.SimpleSetup
    si: ob.SpaceInformation
    checker: DiscRobotChecker
    cost_map: StateCostMap
    objective: PathCostObjective
    edge_resolution: float

    def set_pair(self, start: int, goal: int) -> None:
        """Use landmarks ``start`` and ``goal`` as the problem's start and goal states."""
        count = len(self.world.landmarks)
        for index in (start, goal):
            if not 0 <= index < count:
                raise InvalidInputError(f"landmark index: expected 0..{count - 1}, got {index}")
        self.setup.clear()
        self.setup.setStartAndGoalStates(
            array_to_state(self.si, self.world.landmarks[start]), array_to_state(self.si, self.world.landmarks[goal])
        )


def setup_for_world(
    world: World,
    cost: str = "auto",
    cost_weight: float = 0.99,
    length_weight: float = 0.01,
    edge_resolution: float | None = None,
    cost_resolution: float | None = None,
    include_hidden: bool = False,
) -> WorldSetup:
    """Build the OMPL problem of ``world`` for its disc robot.

    ``edge_resolution`` (world units) defaults to a quarter of the robot radius, at least
    1/1000 of the world's extent; ``cost_resolution`` (Eq. 4.1 sample spacing) defaults to
    1/200 of the extent.
    """
    if world.dimension != 2:
        raise InvalidInputError(f"setup_for_world: expected a 2-D world, '{world.name}' is {world.dimension}-D")
    if cost not in COST_KINDS:
        raise UnknownNameError("cost", cost, COST_KINDS)
    extent = float(max(world.extent))
    checker = DiscRobotChecker(world, include_hidden=include_hidden)
    if edge_resolution is None:
        edge_resolution = max(world.robot_radius / 4.0, extent / 1000.0)
    if cost_resolution is None:
        cost_resolution = extent / 200.0
    kind = cost
    if kind == "auto":
        kind = "elevation" if world.height_map is not None else "clearance"
    cost_map: StateCostMap
    if kind == "elevation":
        if world.height_map is None:
            raise InvalidInputError(f"cost 'elevation': world '{world.name}' has no height map")
        cost_map = ElevationCostMap(world.height_map)
    elif kind == "clearance":
        cost_map = ClearanceCostMap(checker, min_clearance=max(1e-3, extent * 1e-4))
    else:
        cost_map = UniformCostMap(1.0)
    space = make_real_vector_space(world.low, world.high)
    setup = og.SimpleSetup(space)
    si = setup.getSpaceInformation()
    install_validity(si, checker, edge_resolution)
    objective = PathCostObjective(si, cost_map, cost_weight, length_weight, cost_resolution)
    setup.setOptimizationObjective(objective)
    return WorldSetup(world, space, setup, si, checker, cost_map, objective, float(edge_resolution))
