"""The PlyTeam N-panel in the 3D viewport (filled by the Blender-layer issue)."""

CLASSES: tuple = ()
