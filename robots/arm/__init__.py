"""Robot arms: pinocchio models with coal collision, all-solutions IK, work cells, trajectories.

Modules (one concept each):

- :mod:`robots.arm.model`: :class:`~robots.arm.model.ArmModel`
- :mod:`robots.arm.loading`: :func:`~robots.arm.loading.load_arm` (built-in names, URDF files)
- :mod:`robots.arm.collision`: :class:`~robots.arm.collision.ArmCollisionChecker` (batch API)
- :mod:`robots.arm.targets`: (point, normal) task targets to tool poses
- :mod:`robots.arm.ik_ur`, :mod:`robots.arm.ik_opw`, :mod:`robots.arm.ik_numeric`: IK solvers
- :mod:`robots.arm.ik`: dispatch, collision filtering, all task points
- :mod:`robots.arm.ik_branches`: branches into joint limits, extra turns, FK verification
- :mod:`robots.arm.scenario`, :mod:`robots.arm.cells`: scenario folders and generated cells
- :mod:`robots.arm.moving_obstacle`: simulated moving obstacles
- :mod:`robots.arm.trajectory`, :mod:`robots.arm.online`, :mod:`robots.arm.executor`: execution

Nothing here imports OMPL; :mod:`ompl_ext.arm` builds the OMPL joint space.
"""
