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

from ...core.base.errors import InputError
from ...core.model.plan import Plan, default_plan_name
from ...core.model.report import SimulationReport
from ...core.planning import ENGINES
from ...core.planning.request import PlanRequest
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
    return book.with_name(default_plan_name(book, settings.approach))


def video_path(settings) -> Path:
    path = _abs(settings.video_path)
    return path if path is not None else plan_path(settings).with_suffix("").with_suffix(".avi")


def report_path(video: Path) -> Path:
    """``simulation.json`` next to the video, as ``plyteam simulate`` writes it."""
    return video.with_name("simulation.json")


def engine(settings) -> str:
    chosen = ENGINES[settings.approach][0] if settings.engine == "DEFAULT" else settings.engine
    if chosen not in ENGINES[settings.approach]:
        raise InputError(
            f"approach {settings.approach} runs with {', '.join(ENGINES[settings.approach])}, "
            f"not {chosen}: pick another engine"
        )
    return chosen


def plan_request(settings) -> PlanRequest:
    """The panel's plan request (core.planning.request: the one the CLI and the batch script build),
    read on the main thread so :func:`execute_plan` touches no bpy data and can run in a worker thread."""
    from ...plyteam_addon.sim.motion_check import child_prefix

    return PlanRequest(
        approach=settings.approach,
        engine=engine(settings),
        time_limit_s=float(settings.time_limit_s),
        workspace_model=bool(settings.workspace_model),
        verify=bool(settings.verify),
        # the check's child is this Blender (or this Python with bpy), named on the main thread
        motion_prefix=tuple(child_prefix()) if settings.verify else (),
        plybook_path=plybook_path(settings),
        cell_path=cell_path(settings),
        out=plan_path(settings),
    )


def execute_plan(req: PlanRequest) -> Plan:
    from ...core.planning.run import plan_request as plan

    return plan(req)


def run_plan(settings, progress: ProgressFn) -> Plan:
    """Plan the plybook with the panel's approach; writes the plan and stores its facts on the scene."""
    req = plan_request(settings)
    progress(0.05, f"planning {Path(req.plybook_path).name} ({req.approach}, {req.engine})")
    plan = execute_plan(req)
    store_plan(settings, plan, req.out)
    progress(1.0, f"plan written, makespan {plan.makespan_s:.1f} s")
    return plan


def store_plan(settings, plan: Plan, path: Path) -> None:
    """The plan's facts on the scene for the panel (a scene keeps strings and numbers: the planner's
    facts as JSON, with the ratio to the traditional plan)."""
    planner = plan.planner.to_json()
    if plan.baseline is not None:
        planner["baseline_ratio"] = plan.baseline.ratio
    settings.has_plan = True
    settings.makespan_s = float(plan.makespan_s)
    settings.planner_status = str(plan.planner.status or "")
    settings.planner_json = json.dumps(planner, default=str)
    settings.last_plan_path = str(path)
    settings.has_checks = False
    settings.checks_json = ""


def sim_options(settings):
    """The pipeline's options from the panel (quick applies the pipeline's own smoke-test limits)."""
    from ...core.model.sim_options import RenderEngine, SimOptions, default

    return SimOptions(
        engine=RenderEngine(settings.render_engine),
        resolution=(int(settings.resolution_x), int(settings.resolution_y)),
        fps=int(settings.fps),
        time_scale=float(settings.time_scale),
        samples=int(settings.samples),
        quick=bool(settings.quick),
        max_plies=int(settings.max_plies) or None,
        ply_resolution_mm=float(settings.ply_resolution_mm) or default("ply_resolution_mm"),
        workers=int(settings.workers) if int(settings.workers) > 1 else None,
    )


#: settings copied into the fresh scene the simulation is built in (results are written afterwards)
def snapshot(settings) -> dict[str, Any]:
    return {
        p.identifier: getattr(settings, p.identifier)
        for p in settings.bl_rna.properties
        if p.identifier not in ("rna_type", "name") and not p.is_readonly
    }


def restore(settings, values: dict[str, Any]) -> None:
    for key, value in values.items():
        setattr(settings, key, value)


def current_settings():
    """The settings of the scene shown now: the simulation replaces the file, so never keep an old one."""
    return bpy.context.scene.plyteam


@dataclass
class _Built:
    """The last scene the add-on simulated, so Render video can reuse its bake (and the user's camera)."""

    info: Any
    scene_pointer: int
    plan: Path
    plan_mtime_ns: int
    options: Any


_last: _Built | None = None


def last_simulation() -> Any:
    """The SceneInfo of the last simulation the add-on built in this session (None before any)."""
    return _last.info if _last is not None else None


def _reusable(plan: Path, options) -> Any:
    b = _last
    if b is None or b.plan != plan or b.options != options or plan.stat().st_mtime_ns != b.plan_mtime_ns:
        return None
    scene = bpy.data.scenes.get(b.info.scene)
    if scene is None or scene.as_pointer() != b.scene_pointer or not b.info.baked:
        return None
    if any(name not in bpy.data.objects for name in b.info.cell.values()):
        return None
    return b.info


@dataclass(frozen=True)
class SimOutcome:
    result: SimulationReport
    report: Path
    video: Path | None
    reused_bake: bool


def _checked_plan_and_video(settings, render: bool) -> tuple[Path, Path]:
    """The panel's plan (there, its schema and structure sound) and video path (an AVI when rendering)."""
    from ...core.model.plan import load_plan

    plan = plan_path(settings)
    if not plan.is_file():
        raise InputError(f"{plan}: no such plan file: run Plan first or choose a plan")
    load_plan(plan)
    video = video_path(settings)
    if render and video.suffix.lower() != ".avi":
        raise InputError(f"{video}: the video is written as AVI; use a .avi file name")
    return plan, video


def run_simulation(settings, progress: ProgressFn, *, render: bool) -> SimOutcome:
    """Build and bake the plan's scene (or reuse the last bake), check it, render when asked.

    Writes ``simulation.json`` next to the video path and stores the checks on the (new) scene.
    """
    global _last
    plan, video = _checked_plan_and_video(settings, render)  # before any scene work
    report = report_path(video)
    options = sim_options(settings)
    values = snapshot(settings)
    from ...plyteam_addon.sim import pipeline

    info = _reusable(plan, options)
    reused = info is not None
    if not reused:
        _last = None

    fresh: list = []

    def built(new) -> None:  # the build starts from a fresh file (preferences and add-ons stay)
        restore(current_settings(), values)
        fresh.append(new)

    doc = pipeline.simulate(
        plan,
        out_video=video if render else None,
        report=report,
        options=options,
        progress=progress,
        info=info,
        built=built,
    )
    if fresh and fresh[0] is not None:
        info = fresh[0]
        _last = _Built(info, bpy.data.scenes[info.scene].as_pointer(), plan, plan.stat().st_mtime_ns, options)
    store_checks(current_settings(), doc.to_json(), report, video if render else None)
    return SimOutcome(doc, report, video if render else None, reused)


@dataclass(frozen=True)
class SimRequest:
    """One simulation run in the batch child, read from the panel on the main thread."""

    plan: Path
    report: Path
    blend: Path  # the baked scene, for Load simulated scene
    video: Path | None
    options: Any
    prefix: tuple[str, ...]
    #: ``plyteam simulate --jobs`` (Workers > 1 in the panel, outside Blender's own executable)
    jobs_prefix: tuple[str, ...] = ()


def sim_request(settings, *, render: bool) -> SimRequest:
    """The child's inputs and outputs from the panel (checked here, before any process starts)."""
    from ...core.model import sim_options as so
    from ...plyteam_addon.sim.motion_check import child_prefix

    plan, video = _checked_plan_and_video(settings, render)
    options = sim_options(settings)
    so.check(options)
    report = report_path(video)
    blend = report.with_name(f"{plan.stem}.simulated.blend")
    from .child import jobs_prefix

    split = jobs_prefix() if options.workers and options.workers > 1 else None
    return SimRequest(
        plan, report, blend, video if render else None, options, tuple(child_prefix()), tuple(split or ())
    )


def start_simulation(req: SimRequest):
    """The batch child of ``req``, running (``plyteam simulate`` runs the same entry)."""
    from ...core.model.sim_options import argv_of
    from .child import SimChild, command, jobs_command

    argv = argv_of(req.options)
    if req.jobs_prefix:
        workers = int(req.options.workers)
        cmd = jobs_command(list(req.jobs_prefix), req.plan, req.report, req.blend, req.video, argv, workers)
        return SimChild(cmd, req.report)
    return SimChild(command(list(req.prefix), req.plan, req.report, req.blend, req.video, argv))


def finish_simulation(settings, req: SimRequest, doc: SimulationReport) -> SimOutcome:
    """Store what the child found on the user's scene (its file and scenes are left as they are)."""
    store_checks(settings, doc.to_json(), req.report, req.video)
    settings.last_blend_path = str(req.blend) if req.blend.is_file() else ""
    return SimOutcome(doc, req.report, req.video, False)


def load_simulated(settings) -> str:
    """Append the last child's baked scene to the open file and show it; returns the scene's name."""
    path = _abs(settings.last_blend_path)
    if path is None or not path.is_file():
        raise InputError("no simulated scene to load: run Simulate first")
    with bpy.data.libraries.load(str(path), link=False) as (src, dst):
        if not src.scenes:
            raise InputError(f"{path}: holds no scene")
        dst.scenes = [src.scenes[0]]
    scene = dst.scenes[0]
    scene.name = f"PlyTeam {path.stem}"
    if bpy.context.window is not None:
        bpy.context.window.scene = scene
    return scene.name


def store_checks(settings, result: dict[str, Any], report: Path, video: Path | None) -> None:
    """Keep the report's JSON document (``SimulationReport.to_json``) on the scene for the panel."""
    settings.has_checks = True
    settings.checks_json = json.dumps(result, default=str)
    settings.last_report_path = str(report)
    if video is not None:
        settings.last_video_path = str(video)


def programs_path(plan: Path) -> Path:
    """Where Export writes a plan's programs: ``<plan>.programs/`` beside it (``x.plan.json`` -> ``x.programs``)."""
    return plan.with_name(plan.name.removesuffix(".json").removesuffix(".plan") + ".programs")


def run_export(settings, progress: ProgressFn, *, force: bool) -> tuple[str, str | None]:
    """``plyteam export`` of the panel's plan into :func:`programs_path` (every format), in one output
    transaction: the INFO line (folder and the replay's facts) and the export's warning, if any."""
    from ...core.base import atomic
    from ...core.cli.commands.export import FORMATS
    from ...core.execution.export import export

    plan = plan_path(settings)
    if not plan.is_file():
        raise InputError(f"{plan}: no such plan file: run Plan first or choose a plan")
    out = programs_path(plan)
    progress(0.1, f"exporting the robot programs of {plan.name}")
    with atomic.transaction():
        lines = export(plan, out, FORMATS, force, cell_path(settings))
    progress(1.0, f"programs written to {out.name}")
    replay = next((ln for ln in lines if ln.startswith("replay at")), "")
    warning = next((ln.removeprefix("warning: ") for ln in lines if ln.startswith("warning: ")), None)
    return f"programs {out}: {replay}", warning
