"""Blender operators ``plyteam.*`` (filled by the Blender-layer issue)."""

CLASSES: tuple = ()
