"""OMPL glue: state spaces, validity, cost objectives, a Python planner base and benchmarks.

Everything that touches OMPL states lives here, so that planners and task layers work on
float64 numpy arrays.  See ``ompl_ext.spaces`` for the binding hazards of OMPL 2.0.1 this
layer hides.
"""
