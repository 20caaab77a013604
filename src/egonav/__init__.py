"""egonav: image-goal navigation on a topological map with geometry-informed waypoint refinement."""

__version__ = "0.1.0"
