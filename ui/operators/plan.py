"""``plyteam.plan``: plan the plybook with the chosen approach and write the plan JSON."""

from __future__ import annotations

import bpy

from .base import PlyteamOperator


class PLYTEAM_OT_plan(PlyteamOperator, bpy.types.Operator):
    """Plan the lay-up of the plybook with the chosen approach and engine, and write the plan JSON"""

    bl_idname = "plyteam.plan"
    bl_label = "Plan"
    title = "Plan"
    plans_first = True

    def after_plan(self, settings, plan, progress):
        progress(1.0, f"plan written, makespan {plan.makespan_s:.1f} s")
        return (
            f"plan {settings.last_plan_path}: makespan {plan.makespan_s:.1f} s, "
            f"status {settings.planner_status}"
        ), None
