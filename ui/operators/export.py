"""``plyteam.export``: the robot programs of the panel's plan (``plyteam export``: KRL, rosbag2, CSV) into
a folder beside it, with the export's verdict in the status bar (docs/execution.md)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty

from . import jobs
from .base import PlyteamOperator


class PLYTEAM_OT_export(PlyteamOperator, bpy.types.Operator):
    """Export the plan's robot programs (KUKA KRL, rosbag2, CSV) into a folder beside the plan"""

    bl_idname = "plyteam.export"
    bl_label = "Export robot programs"
    title = "Export"

    force: BoolProperty(
        name="Force",
        description="write even when the plan's motion check is not clean or its motion is beyond the "
        "arms' limits (every file then says NOT FOR A REAL CELL)",
        default=False,
    )

    def run(self, settings, progress):
        return jobs.run_export(settings, progress, force=self.force)
