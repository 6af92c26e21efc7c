"""What the operators do, apart from Blender's operator protocol: resolve paths, run, store results.

Kept as plain functions of the scene settings so Plan, Simulate, Plan and Simulate and Render share
one implementation and one set of default file names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import bpy

from ..core.errors import InputError
from ..core.planning import ENGINES
from .progress import ProgressFn


def _abs(path: str) -> Path | None:
    """A panel path (``//`` means next to the .blend) as an absolute path, or None when empty."""
    path = path.strip()
    return Path(bpy.path.abspath(path)).resolve() if path else None


def plybook_path(settings) -> Path:
    path = _abs(settings.plybook_path)
    if path is None:
        raise InputError("no plybook chosen: set Plybook in the PlyTeam panel")
    if not path.is_file():
        raise InputError(f"{path}: no such plybook file")
    return path


def cell_path(settings) -> Path | None:
    path = _abs(settings.cell_path)
    if path is not None and not path.is_file():
        raise InputError(f"{path}: no such cell file")
    return path


def plan_path(settings) -> Path:
    """The plan file Plan writes and Simulate reads: the panel's, else ``<plybook>.<approach>.plan.json``."""
    path = _abs(settings.plan_path)
    if path is not None:
        return path
    book = _abs(settings.plybook_path)
    if book is None:
        raise InputError("no plan chosen: set Plan (or Plybook, to plan first) in the PlyTeam panel")
    return book.with_name(f"{book.stem}.{settings.approach}.plan.json")


def video_path(settings) -> Path:
    path = _abs(settings.video_path)
    return path if path is not None else plan_path(settings).with_suffix("").with_suffix(".avi")


def report_path(settings, video: Path | None = None) -> Path:
    """``simulation.json`` beside the video (named after it, so two videos keep two reports)."""
    video = video or video_path(settings)
    return video.with_name(f"{video.stem}.simulation.json")


def engine(settings) -> str:
    chosen = ENGINES[settings.approach][0] if settings.engine == "DEFAULT" else settings.engine
    if chosen not in ENGINES[settings.approach]:
        raise InputError(f"approach {settings.approach} runs with {', '.join(ENGINES[settings.approach])}, "
                         f"not {chosen}: pick another engine")
    return chosen


@dataclass(frozen=True)
class PlanRequest:
    """Everything one planning run needs, read from the panel on the main thread.

    :func:`execute_plan` touches no bpy data, so the UI can run it in a worker thread while Blender
    stays responsive.
    """

    plybook: Path
    cell: Path | None
    approach: str
    engine: str
    time_limit_s: float
    out: Path


def plan_request(settings) -> PlanRequest:
    return PlanRequest(plybook_path(settings), cell_path(settings), settings.approach, engine(settings),
                       float(settings.time_limit_s), plan_path(settings))


def execute_plan(req: PlanRequest) -> dict[str, Any]:
    from ..core.planning.run import plan_plybook

    return plan_plybook(req.plybook, req.cell, approach=req.approach, engine=req.engine,
                        time_limit_s=req.time_limit_s, out=req.out)


def run_plan(settings, progress: ProgressFn) -> dict[str, Any]:
    """Plan the plybook with the panel's approach; writes the plan and stores its facts on the scene."""
    req = plan_request(settings)
    progress(0.05, f"planning {req.plybook.name} ({req.approach}, {req.engine})")
    doc = execute_plan(req)
    store_plan(settings, doc, req.out)
    progress(1.0, f"plan written, makespan {doc['makespan_s']:.1f} s")
    return doc


def store_plan(settings, doc: dict[str, Any], path: Path) -> None:
    planner = dict(doc.get("planner", {}))
    if doc.get("baseline"):
        planner["baseline_ratio"] = doc["baseline"].get("ratio")
    settings.has_plan = True
    settings.makespan_s = float(doc["makespan_s"])
    settings.planner_status = str(planner.get("status", ""))
    settings.planner_json = json.dumps(planner, default=str)
    settings.last_plan_path = str(path)
    settings.has_checks = False
    settings.checks_json = ""


def sim_options(settings):
    """The pipeline's options from the panel (quick keeps the pipeline's own smoke-test defaults)."""
    from ..plyteam_addon.pipeline import SimOptions

    return SimOptions(
        engine=settings.render_engine,
        resolution=(int(settings.resolution_x), int(settings.resolution_y)),
        fps=int(settings.fps),
        time_scale=float(settings.time_scale),
        samples=int(settings.samples),
        quick=bool(settings.quick),
        max_plies=int(settings.max_plies) or None,
        ply_resolution_mm=float(settings.ply_resolution_mm),
    )


def run_simulation(settings, progress: ProgressFn, *, render: bool) -> dict[str, Any]:
    """Build and bake the scene of the plan (and render the video when ``render``); stores the checks."""
    from ..core.plan import load_plan

    plan = plan_path(settings)
    if not plan.is_file():
        raise InputError(f"{plan}: no such plan file: run Plan first or choose a plan")
    load_plan(plan)  # schema and structure errors before any scene work
    from ..plyteam_addon import pipeline

    video = video_path(settings) if render else None
    report = report_path(settings, video_path(settings))
    result = pipeline.simulate(plan, out_video=video, report=report, options=sim_options(settings),
                               progress=progress)
    store_checks(settings, result, report, video)
    return result


def store_checks(settings, result: dict[str, Any], report: Path, video: Path | None) -> None:
    settings.has_checks = True
    settings.checks_json = json.dumps(result, default=str)
    settings.last_report_path = str(report)
    if video is not None:
        settings.last_video_path = str(video)
