"""``plyteam.render``: simulate the plan and render the lay-up video (AVI) with the checks report."""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message


class PLYTEAM_OT_render(PlyteamOperator, bpy.types.Operator):
    """Simulate the plan and render the lay-up video (AVI) with its simulation report"""

    bl_idname = "plyteam.render"
    bl_label = "Render video"
    title = "Render video"

    def run(self, settings, progress):
        result = jobs.run_simulation(settings, progress, render=True)
        return f"video {settings.last_video_path}, report {settings.last_report_path}", flagged_message(result)
