"""``plyteam.plan_and_simulate``: Plan, then Simulate the plan just written, in one click."""

from __future__ import annotations

import contextlib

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

    def after_plan(self, settings, doc, progress):
        status = settings.planner_status
        outcome = jobs.run_simulation(settings, progress.part(self.plan_share, 1.0), render=False)
        return (
            f"plan makespan {doc['makespan_s']:.1f} s ({status}{verified(doc)}); {summary(outcome)}",
            flagged_message(outcome.result),
        )

    def after_background_plan(self, settings, doc, progress):
        # The simulation loads a fresh file; doing that from inside a modal handler would free the
        # handler under our feet, so it runs as a plain Simulate once this operator has finished.
        bpy.app.timers.register(_simulate_now, first_interval=0.1)
        return (
            f"plan makespan {doc['makespan_s']:.1f} s ({settings.planner_status}{verified(doc)}); simulating…",
            None,
        )


def verified(doc) -> str:
    """The Verify loop's outcome for the report line (empty when the plan was not verified)."""
    v = doc.get("planner", {}).get("verify")
    if not v:
        return ""
    return (
        f"; verify {v['outcome']} after {len(v['iterations'])} plan(s), {v['collisions']} collision(s) left"
    )


def _simulate_now() -> None:
    with contextlib.suppress(RuntimeError):  # already shown as the Simulate operator's ERROR report
        bpy.ops.plyteam.simulate()
    return None  # run once
