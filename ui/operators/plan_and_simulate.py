"""``plyteam.plan_and_simulate``: Plan, then Simulate the plan just written, in one click."""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message
from .simulate import summary


class PLYTEAM_OT_plan_and_simulate(PlyteamOperator, bpy.types.Operator):
    """Plan the plybook, then build, bake and check the scene of the new plan"""

    bl_idname = "plyteam.plan_and_simulate"
    bl_label = "Plan and Simulate"
    title = "Plan and Simulate"
    plans_first = True
    plan_share = 0.25

    def after_plan(self, settings, plan, progress):
        status = settings.planner_status
        outcome = jobs.run_simulation(settings, progress.part(self.plan_share, 1.0), render=False)
        return (
            f"plan makespan {plan.makespan_s:.1f} s ({status}{verified(plan)}); {summary(outcome)}",
            flagged_message(outcome.result),
        )

    child_renders = False  # from the UI the simulation runs in the batch child

    def after_child(self, outcome):
        plan = self._plan_doc
        return (
            f"plan makespan {plan.makespan_s:.1f} s ({plan.planner.status}{verified(plan)}); "
            f"{summary(outcome)}",
            flagged_message(outcome.result),
        )


def verified(plan) -> str:
    """The Verify loop's outcome for the report line (empty when the plan was not verified)."""
    v = plan.planner.verify
    if not v:
        return ""
    return (
        f"; verify {v['outcome']} after {len(v['iterations'])} plan(s), {v['collisions']} collision(s) left"
    )
