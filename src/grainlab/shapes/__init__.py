"""Grain shapes: convex core polyhedra with rounding, their mass properties, descriptors and narrow phases."""
