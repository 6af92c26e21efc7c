"""``plyteam.simulate``: build and bake the scene of the plan and run the physical checks."""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message


def summary(settings, result: dict) -> str:
    return f"simulated {jobs.plan_path(settings).name}: report {settings.last_report_path}"


class PLYTEAM_OT_simulate(PlyteamOperator, bpy.types.Operator):
    """Build the robot cell from the plan, bake the cloth plies and check collisions, sag and breakaway"""

    bl_idname = "plyteam.simulate"
    bl_label = "Simulate"
    title = "Simulate"

    def run(self, settings, progress):
        result = jobs.run_simulation(settings, progress, render=False)
        return summary(settings, result), flagged_message(result)
