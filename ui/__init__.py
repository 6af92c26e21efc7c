"""Blender's user interface: registration, the scene settings, operators and panels."""
