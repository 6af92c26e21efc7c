"""The PlyTeam N-panel of the 3D viewport: inputs, planning, render settings, the buttons, results.

What to show comes from :func:`~..plyteam_addon.properties.planner_facts` / ``check_facts`` (plain
functions); the panels only lay it out.
"""

from __future__ import annotations

import bpy

from ..properties import check_facts, checks_flagged, java_note, planner_facts

MAX_FLAG_LINES = 5


class _PlyteamPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "PlyTeam"

    @classmethod
    def poll(cls, context) -> bool:
        return context.scene is not None and hasattr(context.scene, "plyteam")


def _form(layout, context):
    """The scene's settings and a column laid out as a property form (labels left, fields right)."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return context.scene.plyteam, layout.column()


def _rows(layout, rows: list[tuple[str, str]]) -> None:
    col = layout.column(align=True)
    for label, value in rows:
        split = col.split(factor=0.45)
        split.label(text=label)
        split.label(text=value)


class VIEW3D_PT_plyteam(_PlyteamPanel, bpy.types.Panel):
    """Plybook, cell and plan files, the planning approach, and the four buttons."""

    bl_idname = "VIEW3D_PT_plyteam"
    bl_label = "PlyTeam"

    def draw(self, context) -> None:
        layout = self.layout
        s, col = _form(layout, context)
        col.prop(s, "plybook_path")
        col.prop(s, "cell_path")
        col.prop(s, "plan_path")
        col = layout.column()
        col.prop(s, "approach")
        note = java_note(s.approach)
        if note:
            col.label(text=note, icon="ERROR")
        col.prop(s, "engine")
        col.prop(s, "time_limit_s")
        col.prop(s, "workspace_model")
        col.prop(s, "verify")
        col = layout.column(align=True)
        row = col.row(align=True)
        row.operator("plyteam.plan", icon="SEQ_STRIP_META")
        row.operator("plyteam.simulate", icon="PHYSICS")
        col.operator("plyteam.plan_and_simulate", icon="PLAY")
        col.operator("plyteam.render", icon="RENDER_ANIMATION")
        col.operator("plyteam.load_simulated", icon="SCENE_DATA")
        col.operator("plyteam.export", icon="EXPORT")


class VIEW3D_PT_plyteam_render(_PlyteamPanel, bpy.types.Panel):
    """Simulation and video settings (engine, resolution, fps, time scale, samples, output)."""

    bl_idname = "VIEW3D_PT_plyteam_render"
    bl_label = "Render settings"
    bl_parent_id = "VIEW3D_PT_plyteam"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context) -> None:
        s, col = _form(self.layout, context)
        col.prop(s, "render_engine")
        sub = col.column(align=True)
        sub.prop(s, "resolution_x", text="Resolution X")
        sub.prop(s, "resolution_y", text="Y")
        col.prop(s, "fps")
        col.prop(s, "time_scale")
        row = col.row()
        row.active = s.render_engine == "cycles"
        row.prop(s, "samples")
        col.prop(s, "ply_resolution_mm")
        col.prop(s, "max_plies")
        col.prop(s, "quick")
        col.prop(s, "workers")
        col.prop(s, "video_path")


class VIEW3D_PT_plyteam_results(_PlyteamPanel, bpy.types.Panel):
    """The last plan's makespan and planner status, and the last simulation's checks."""

    bl_idname = "VIEW3D_PT_plyteam_results"
    bl_label = "Results"
    bl_parent_id = "VIEW3D_PT_plyteam"

    def draw(self, context) -> None:
        s = context.scene.plyteam
        layout = self.layout
        plan_rows = planner_facts(s)
        if not plan_rows:
            layout.label(text="No plan yet: press Plan", icon="INFO")
            return
        box = layout.box()
        box.label(text=f"Plan: {bpy.path.basename(s.last_plan_path)}", icon="SEQ_STRIP_META")
        _rows(box, plan_rows)
        box = layout.box()
        if not s.has_checks:
            box.label(text="Not simulated yet: press Simulate", icon="INFO")
            return
        flagged = checks_flagged(s)
        if flagged:
            box.label(
                text=f"Simulation flagged: {len(flagged)} problem{'s' if len(flagged) > 1 else ''}",
                icon="ERROR",
            )
            col = box.column(align=True)
            for line in flagged[:MAX_FLAG_LINES]:
                col.label(text=line)
            if len(flagged) > MAX_FLAG_LINES:
                col.label(text=f"… and {len(flagged) - MAX_FLAG_LINES} more in the report")
        else:
            box.label(text="Simulation: no collision, no breakaway", icon="CHECKMARK")
        _rows(box, check_facts(s))
        if s.last_report_path:
            box.label(text=f"Report: {bpy.path.basename(s.last_report_path)}", icon="TEXT")
        if s.last_video_path:
            box.label(text=f"Video: {bpy.path.basename(s.last_video_path)}", icon="FILE_MOVIE")


CLASSES: tuple = (VIEW3D_PT_plyteam, VIEW3D_PT_plyteam_render, VIEW3D_PT_plyteam_results)
