"""seaskin host tools: the lab (datasets, training, kinematics) and the top-side (monitor)."""

__version__ = "0.1.0"
