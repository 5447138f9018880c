"""Robot models, kinematics and worlds (physics only; this layer never imports OMPL)."""
