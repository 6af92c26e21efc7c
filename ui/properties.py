"""The add-on's settings and last results, stored on the scene as ``scene.plyteam``.

Settings live in the .blend so a saved file remembers its inputs; results (makespan, planner status,
simulation checks) are stored too, so the panel can show them after a reload without re-running anything.
Rich results are kept as JSON strings: the panel reads them back with :func:`planner_facts` and
:func:`check_facts`, which are plain functions and testable without a UI.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import fields
from functools import lru_cache
from pathlib import Path
from typing import Any

import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from ..core.base.errors import InputError
from ..core.model import sim_options
from ..core.model.report import SimulationReport, simulation_from_json
from ..core.model.sim_options import RenderEngine
from ..core.planning import APPROACHES, ENGINES

_APPROACH_HELP = {
    "traditional": "One robot after the other, one ply at a time (the baseline)",
    "simple": "ENHSP: one team action at a time",
    "parallel": "ENHSP: both robots work in parallel where the geometry allows",
    "optimal": "CP-SAT: certified optimal (or best found with a gap) within the time limit",
}

APPROACH_ITEMS = [(a, a.capitalize(), _APPROACH_HELP.get(a, a)) for a in APPROACHES]

#: "DEFAULT" means the approach's first engine; the others are checked against the approach when run.
ENGINE_ITEMS = [("DEFAULT", "Default", "The approach's default engine")] + [
    (e, e, f"Used by: {', '.join(a for a, es in ENGINES.items() if e in es)}")
    for e in dict.fromkeys(e for es in ENGINES.values() for e in es)
]

#: the 23-ply sample shipped with the add-on: the panel starts on it, so Plan and Simulate works at once
SAMPLE_PLYBOOK = Path(__file__).resolve().parents[1] / "samples" / "semicylinder" / "plybook.json"

RENDER_ENGINE_ITEMS = [
    (RenderEngine.WORKBENCH.value, "Workbench", "Fast OpenGL preview render (software GL works headless)"),
    (RenderEngine.CYCLES.value, "Cycles", "Path-traced render on the CPU (slow, nicer)"),
]
SIM = sim_options.default
RES = tuple(int(v) for v in sim_options.bounds("resolution"))


def _int_bounds(name: str) -> dict[str, int]:
    lo, hi = sim_options.bounds(name)
    return {"min": int(lo), "max": int(hi)}


class PlyteamSettings(bpy.types.PropertyGroup):
    """Inputs of the Plan/Simulate/Render operators and the results they leave behind."""

    # inputs
    plybook_path: StringProperty(
        name="Plybook",
        description="Plybook JSON (plies, tool, meshes); starts on the bundled 23-ply sample",
        subtype="FILE_PATH",
        default=str(SAMPLE_PLYBOOK) if SAMPLE_PLYBOOK.is_file() else "",
    )
    cell_path: StringProperty(
        name="Cell",
        description="Cell JSON (robots, grippers, table); empty: the plybook's own or the default cell",
        subtype="FILE_PATH",
    )
    plan_path: StringProperty(
        name="Plan",
        description="Plan JSON written by Plan and read by Simulate; "
        "empty: <plybook>.<approach>.plan.json next to the plybook",
        subtype="FILE_PATH",
    )
    # planning
    approach: EnumProperty(name="Approach", items=APPROACH_ITEMS, default="parallel")
    engine: EnumProperty(name="Engine", items=ENGINE_ITEMS, default="DEFAULT")
    time_limit_s: FloatProperty(
        name="Time limit",
        description="Planner time limit",
        default=60.0,
        min=1.0,
        soft_max=3600.0,
        unit="TIME_ABSOLUTE",
    )
    workspace_model: BoolProperty(
        name="Workspace model",
        description="Plan around the arms' workspaces (transport, drape, return, the shared table); "
        "off: shorter plans whose arms may meet, marked not verified (plyteam plan --no-workspace-model)",
        default=True,
    )
    verify: BoolProperty(
        name="Verify motion",
        description="Check the plan's robot motion (robots only, no cloth) and re-plan with each "
        "colliding pair of actions kept apart until nothing collides; off: the plan is marked not "
        "verified (plyteam plan --no-verify)",
        default=True,
    )
    # simulation and rendering: defaults and bounds from the one definition (core.model.sim_options)
    render_engine: EnumProperty(name="Render engine", items=RENDER_ENGINE_ITEMS, default=str(SIM("engine")))
    resolution_x: IntProperty(
        name="Width", default=SIM("resolution")[0], min=RES[0], max=RES[1], soft_max=3840, subtype="PIXEL"
    )
    resolution_y: IntProperty(
        name="Height", default=SIM("resolution")[1], min=RES[0], max=RES[1], soft_max=2160, subtype="PIXEL"
    )
    fps: IntProperty(
        name="FPS", description="Frames per second of the video", default=SIM("fps"), **_int_bounds("fps")
    )
    time_scale: FloatProperty(
        name="Time scale",
        description="Process seconds per video second (20: the video runs twenty times faster than the cell)",
        default=SIM("time_scale"),
        min=sim_options.bounds("time_scale")[0],
        max=sim_options.bounds("time_scale")[1],
        soft_max=200.0,
    )
    samples: IntProperty(
        name="Samples",
        description="Cycles samples per pixel",
        default=SIM("samples"),
        soft_max=1024,
        **_int_bounds("samples"),
    )
    quick: BoolProperty(
        name="Quick", description="Low resolution, few plies, short run (smoke test)", default=SIM("quick")
    )
    workers: IntProperty(
        name="Workers",
        description="More than 1: one bake job per ply on that many Dask worker processes, as plyteam "
        "simulate --jobs (docs/simulation.md); 1: one Blender process bakes every ply",
        default=1,
        min=1,
        max=_int_bounds("workers")["max"],
    )
    max_plies: IntProperty(
        name="Max plies", description="Simulate only the first N plies of the plan (0: all)", default=0, min=0
    )
    ply_resolution_mm: FloatProperty(
        name="Cloth resolution",
        description="Edge length of the cloth mesh of each ply (mm; the cloth is calibrated at 20)",
        default=SIM("ply_resolution_mm"),
        min=0.0,
        max=sim_options.bounds("ply_resolution_mm")[1],
        soft_max=200.0,
    )
    video_path: StringProperty(
        name="Video",
        description="AVI written by Render video (simulation.json "
        "goes beside it); empty: <plan>.avi next to the plan",
        subtype="FILE_PATH",
    )
    # results
    has_plan: BoolProperty(name="Has plan", default=False)
    makespan_s: FloatProperty(name="Makespan", default=0.0, unit="TIME_ABSOLUTE")
    planner_status: StringProperty(name="Planner status")
    planner_json: StringProperty(name="Planner facts (JSON)")
    last_plan_path: StringProperty(name="Last plan", subtype="FILE_PATH")
    has_checks: BoolProperty(name="Has checks", default=False)
    checks_json: StringProperty(name="Simulation checks (JSON)")
    last_report_path: StringProperty(name="Last report", subtype="FILE_PATH")
    last_video_path: StringProperty(name="Last video", subtype="FILE_PATH")
    last_blend_path: StringProperty(name="Last simulated scene", subtype="FILE_PATH")


def java_note(approach: str, which=shutil.which) -> str | None:
    """Why ``approach`` cannot plan here (its engine ENHSP is a Java program and no ``java`` is on PATH)."""
    if not any(e.startswith("enhsp") for e in ENGINES.get(approach, ())) or which("java"):
        return None
    return "ENHSP needs Java 17+ (none on PATH): install a JRE, or plan with optimal or traditional"


def _loads(text: str) -> Any:
    try:
        return json.loads(text) if text else {}
    except json.JSONDecodeError:
        return {}


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        return ", ".join(_fmt(v) for v in value) if value else "none"
    return str(value)


def planner_facts(settings: PlyteamSettings) -> list[tuple[str, str]]:
    """(label, value) rows the panel shows for the last plan: makespan, status, gap/bound when present."""
    if not settings.has_plan:
        return []
    planner = _loads(settings.planner_json)
    rows = [("Makespan", f"{settings.makespan_s:.1f} s"), ("Status", settings.planner_status or "?")]
    for key, label, unit in (
        ("engine", "Engine", ""),
        ("lower_bound_s", "Lower bound", " s"),
        ("gap", "Gap", ""),
        ("wall_s", "Planning time", " s"),
    ):
        value = planner.get(key)
        if value is None:
            continue
        if key == "gap":
            rows.append((label, f"{100.0 * float(value):.1f} %"))
        elif isinstance(value, int | float):
            rows.append((label, f"{value:.1f}{unit}"))
        else:
            rows.append((label, str(value)))
    baseline = planner.get("baseline_ratio")
    if baseline is not None:
        rows.append(("vs traditional", f"{100.0 * float(baseline):.0f} %"))
    return rows


@lru_cache(maxsize=4)
def stored_report(text: str) -> SimulationReport | str:
    """The typed report of the JSON kept on the scene (``store_checks``: a whole ``simulation.json``), or
    the one line why it is not one: a .blend saved by an older add-on, or a hand edit. The panel redraws
    often; the text is parsed and schema-checked once (cached by its text)."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        return f"the stored simulation checks are not JSON ({exc}): run Simulate again"
    try:
        return simulation_from_json(doc, "the stored simulation checks")
    except InputError as exc:
        return f"{exc}: run Simulate again"


def check_facts(settings: PlyteamSettings, limit: int = 12) -> list[tuple[str, str]]:
    """(label, value) rows of the simulation's summary; per-ply detail stays in the report file."""
    if not settings.has_checks:
        return []
    rep = stored_report(settings.checks_json)
    if isinstance(rep, str):
        return []  # checks_flagged says why
    s = rep.summary
    return [(f.name.replace("_", " "), _fmt(getattr(s, f.name))) for f in fields(s)][:limit]


def checks_flagged(settings: PlyteamSettings) -> list[str]:
    """Why the last simulation stored on the scene should not be trusted as is (the report's
    ``flagged``: the panel shows them as an alert); the one line why the stored checks cannot be read
    if they are not a report; empty when all is well."""
    if not settings.has_checks:
        return []
    rep = stored_report(settings.checks_json)
    return [rep] if isinstance(rep, str) else list(rep.flagged)


CLASSES: tuple = (PlyteamSettings,)


def attach() -> None:
    bpy.types.Scene.plyteam = bpy.props.PointerProperty(type=PlyteamSettings)


def detach() -> None:
    del bpy.types.Scene.plyteam
