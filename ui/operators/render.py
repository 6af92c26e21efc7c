"""``plyteam.render``: render the lay-up video (AVI) of the plan, with its simulation report.

Run in line (scripts, background mode), right after Simulate (same plan, same settings) the baked scene
is reused, camera edits included; otherwise, and from the UI (in the batch child), the plan is
simulated first.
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

    child_renders = True  # from the UI: simulated and rendered in the batch child

    def run(self, settings, progress):
        return self.after_child(jobs.run_simulation(settings, progress, render=True))

    def after_child(self, outcome):
        return f"video {outcome.video}; {summary(outcome)}", flagged_message(outcome.result)
