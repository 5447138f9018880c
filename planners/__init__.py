"""Planning algorithms as OMPL planners (Multi-T-RRT*, tree repair, dynamic roadmaps)."""
