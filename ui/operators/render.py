"""``plyteam.render``: render the lay-up video (AVI) of the plan, with its simulation report.

Right after Simulate (same plan, same settings) the baked scene is reused, camera edits included;
otherwise the plan is simulated first.
"""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message
from .simulate import summary


class PLYTEAM_OT_render(PlyteamOperator, bpy.types.Operator):
    """Render the lay-up video (AVI) of the plan, simulating it first unless it was just simulated"""

    bl_idname = "plyteam.render"
    bl_label = "Render video"
    title = "Render video"

    def run(self, settings, progress):
        outcome = jobs.run_simulation(settings, progress, render=True)
        return f"video {outcome.video}; {summary(outcome)}", flagged_message(outcome.result)
