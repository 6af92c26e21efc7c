"""``plyteam.plan_and_simulate``: Plan, then Simulate the plan just written, in one click."""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message

#: share of the progress bar the planning step takes (the simulation takes the rest)
PLAN_SHARE = 0.25


class PLYTEAM_OT_plan_and_simulate(PlyteamOperator, bpy.types.Operator):
    """Plan the plybook, then build, bake and check the scene of the new plan"""

    bl_idname = "plyteam.plan_and_simulate"
    bl_label = "Plan and Simulate"
    title = "Plan and Simulate"

    def run(self, settings, progress):
        doc = jobs.run_plan(settings, progress.part(0.0, PLAN_SHARE))
        result = jobs.run_simulation(settings, progress.part(PLAN_SHARE, 1.0), render=False)
        return (f"plan makespan {doc['makespan_s']:.1f} s ({settings.planner_status}); "
                f"report {settings.last_report_path}"), flagged_message(result)
