"""The PlyTeam N-panel in the 3D viewport (parent panel first: subpanels need it registered)."""

from .plyteam_panel import CLASSES

__all__ = ["CLASSES"]
