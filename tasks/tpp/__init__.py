"""DA-TPP: integrated task and path planning for a mobile robot (thesis ch. 5).

* :mod:`tasks.tpp.problem` - the task-planning problem and plan;
* :mod:`tasks.tpp.pddl`, :mod:`tasks.tpp.engines` - appendix A's PDDL and the engines by name
  (unified-planning: Fast Downward, LAMA, LPG-td; ours: Held-Karp, LKH-3);
* :mod:`tasks.tpp.base_planner` - Multi-T-RRT* result -> task plan with paths (5.3.1);
* :mod:`tasks.tpp.motion`, :mod:`tasks.tpp.repairing` - the motion layer (re-planning from
  scratch, or repairing the trees);
* :mod:`tasks.tpp.anytime` - anytime task re-planning (5.3.2, Eq. 5.1);
* :mod:`tasks.tpp.sensing`, :mod:`tasks.tpp.tour` - the simulated drive with a range sensor and
  dynamic re-planning (5.3.3, Eq. 5.2, Algorithms 2-3).
"""
