"""``plyteam.simulate``: build and bake the scene of the plan and run the physical checks."""

from __future__ import annotations

import bpy

from . import jobs
from .base import PlyteamOperator, flagged_message


def summary(outcome: jobs.SimOutcome) -> str:
    """One line for the status bar; the per-ply table goes to the console, as ``plyteam simulate`` prints it."""
    from ...plyteam_addon.sim.batch import ply_table

    s = outcome.result.summary
    if outcome.result.plies or outcome.result.failed_plies:
        print("\n".join(ply_table(outcome.result)))
    quick = "" if outcome.result.cloth_calibrated else "QUICK (cloth NOT calibrated: a smoke test): "
    return (
        f"{quick}simulated {s.plies} plies: {s.plies_failed} off tolerance, mean "
        f"{s.deviation_rms_mm_mean} mm RMS, {s.collisions} collisions, "
        f"{s.breakaways} breakaways; report {outcome.report}"
    )


class PLYTEAM_OT_simulate(PlyteamOperator, bpy.types.Operator):
    """Build the robot cell from the plan, bake the cloth plies and check collisions, sag and breakaway"""

    bl_idname = "plyteam.simulate"
    bl_label = "Simulate"
    title = "Simulate"

    child_renders = False  # from the UI: in the batch child, the open file untouched

    def run(self, settings, progress):
        return self.after_child(jobs.run_simulation(settings, progress, render=False))

    def after_child(self, outcome):
        return summary(outcome), flagged_message(outcome.result)


class PLYTEAM_OT_load_simulated(PlyteamOperator, bpy.types.Operator):
    """Append the scene the last Simulate baked (saved beside its report) to this file and show it"""

    bl_idname = "plyteam.load_simulated"
    bl_label = "Load simulated scene"
    title = "Load simulated scene"

    @classmethod
    def poll(cls, context) -> bool:
        return super().poll(context) and bool(context.scene.plyteam.last_blend_path)

    def run(self, settings, progress):
        name = jobs.load_simulated(settings)
        return f"scene {name!r} appended from {settings.last_blend_path}", None
