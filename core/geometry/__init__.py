"""Surfaces and shapes: the tool, its working side, meshing, rectangles and curvature."""
