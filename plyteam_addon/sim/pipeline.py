"""The simulation pipeline the operators, the batch script and ``plyteam simulate`` call.

``build_scene`` → ``bake`` (steps every frame once: cloth caches fill and the checks are sampled in the
same pass) → ``run_checks`` (the ``simulation.json`` content) → ``render`` (atomic AVI). ``simulate``
runs all of it. ``progress`` callbacks receive ``(fraction, message)``.
"""

from __future__ import annotations

import contextlib
import sys
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import bpy
import numpy as np

from ...core.base import atomic
from ...core.base.errors import InputError, PlyteamError
from ...core.checks.clearance import verdicts
from ...core.execution.replay_keys import ReplayMotion
from ...core.geometry.surface import TriSurface
from ...core.model import sim_options
from ...core.model.report import ContinuousCheck, SimulationReport, with_continuous, write_report
from ...core.model.sim_options import SimOptions
from ...core.motion.kinematics import ArmGeometry
from ...core.motion.layout import Layout, load_layout
from ...core.motion.timeline import ply_events, robot_waypoints
from ..render import farm, video
from ..render.video import configure, render_video
from . import caches, cell_scene, checks, plies, press, rigs

Progress = Callable[[float, str], None]
ROBOT_COLOURS = [(0.95, 0.45, 0.05, 1), (0.1, 0.35, 0.85, 1), (0.2, 0.7, 0.3, 1), (0.8, 0.2, 0.6, 1)]


@dataclass
class SceneInfo:
    """What was built: names of the objects per role, frame range, timing, and the layout."""

    layout: Layout
    options: SimOptions
    scene: str
    frame_start: int
    frame_end: int
    cell: dict[str, str]
    rigs: list[rigs.Rig]
    ply_rigs: list[plies.PlyRig]
    check_every: int = 2
    baked: bool = False
    sampler: checks.Sampler | None = None
    timings: dict[str, float] = field(default_factory=dict)
    presses: dict[str, str] = field(default_factory=dict)  # ply -> its forming press object
    #: the robots' motion from replayed programs (``plyteam simulate --program``), else the plan's
    replay: ReplayMotion | None = None

    def frame_of(self, t: float) -> int:
        return 1 + int(round(t * self.options.fps / self.options.time_scale))

    def frame_of_plan(self, t: float, robots: tuple[str, ...]) -> int:
        """The frame at which ``robots`` reach the plan's time ``t``: the plan's, or the replay's clock."""
        if self.replay is None:
            return self.frame_of(t)
        return self.frame_of(max(self.replay.clocks[r].replay_time(float(t)) for r in robots))


def _note(progress: Progress | None, fraction: float, message: str) -> None:
    if progress is not None:
        progress(max(0.0, min(1.0, fraction)), message)


def build_scene(
    plan_path: str | Path,
    options: SimOptions | None = None,
    progress: Progress | None = None,
    replay: ReplayMotion | None = None,
) -> SceneInfo:
    """Clear the scene and build the cell, rigs with keyframes, and cloth plies from the plan.

    ``replay`` (``core.execution.replay_keys.load``: programs read back and replayed): the rigs are
    keyed from it at every frame and the plies grip and release at its gripper outputs; the plan's
    own motion is not keyed."""
    t0 = time.perf_counter()
    opts = (options or SimOptions()).effective()
    sim_options.check(opts)
    _note(progress, 0.0, "reading plan, plybook and cell")
    layout = load_layout(plan_path, opts.max_plies, opts.ply_resolution_mm, cloth=not opts.robots_only)
    if not layout.plies:
        raise InputError(f"{plan_path}: the plan places no plies")
    scene = cell_scene.clear_scene()
    info = SceneInfo(layout, opts, scene.name, 1, 1, {}, [], [], check_every=opts.check_every, replay=replay)
    _note(progress, 0.1, "building the cell")
    info.cell = cell_scene.build_cell(layout, opts.camera_location)
    coll = bpy.data.collections[cell_scene.COLLECTION]

    settle_s = opts.settle_s
    waypoints = robot_waypoints(layout, settle_s, opts.time_scale / opts.fps)
    for k, robot in enumerate(layout.robots):
        _note(progress, 0.2 + 0.3 * k / len(layout.robots), f"rigging robot {robot.id}")
        geom = (
            ArmGeometry.of_model(robot.model)
            if robot.model is not None
            else ArmGeometry.for_reach(robot.reach_m, rigs.STACK_M)
        )
        rig = rigs.build_rig(robot, coll, geom, ROBOT_COLOURS[k % len(ROBOT_COLOURS)])
        if replay is None:
            rigs.keyframe_rig(rig, robot, geom, waypoints[robot.id], info.frame_of)
        else:
            last = info.frame_of(replay.makespan_s) + 1
            rigs.write_keys(rig, replay.rig_keys(robot, opts.time_scale / opts.fps, last))
        info.rigs.append(rig)

    makespan = float(layout.document.makespan_s) if replay is None else replay.makespan_s
    if opts.robots_only:
        return _finish(info, scene, makespan, t0, progress)
    events = ply_events(layout, settle_s)
    if replay is not None:
        events = replay.ply_events(events, settle_s)
    grippers = {g: name for r in info.rigs for g, name in r.grippers.items()}
    sizes = {g.id: (g.length_m, g.width_m) for r in layout.robots for g in r.grippers}
    tool = TriSurface(layout.tool_vertices, layout.tool_faces)  # the pads curl to its side
    for i, ply in enumerate(layout.plies):
        _note(progress, 0.5 + 0.4 * i / len(layout.plies), f"ply {ply.id}: cloth and vacuum pins")
        info.ply_rigs.append(
            plies.build_ply(
                layout,
                ply,
                events[ply.id],
                info.frame_of,
                grippers,
                sizes,
                coll,
                i,
                opts.time_scale / opts.fps,
                opts.step_s,
                tool=tool,
                tool_object=info.cell["tool"],
            )
        )
    plies.assign_colliders(info.ply_rigs, [info.cell["table"], info.cell["tool"]], (info.cell["tool"],))
    if opts.press:
        info.presses = press.add_presses(layout, info.ply_rigs, sizes, coll)

    end_t = max(makespan, max(e.settle_until for e in events.values()))
    return _finish(info, scene, end_t, t0, progress)


def _finish(info: SceneInfo, scene, end_t: float, t0: float, progress: Progress | None) -> SceneInfo:
    """Frame range up to ``end_t`` (process seconds) and the scene's first frame."""
    opts = info.options
    info.frame_start = opts.frame_start or 1
    info.frame_end = opts.frame_end or info.frame_of(end_t) + 6
    if info.frame_end < info.frame_start:
        raise InputError(f"frame range {info.frame_start}..{info.frame_end} is empty")
    scene.frame_start, scene.frame_end = info.frame_start, info.frame_end
    scene.render.fps = opts.fps
    for r in info.ply_rigs:
        bpy.data.objects[r.object].modifiers["cloth"].point_cache.frame_end = min(
            bpy.data.objects[r.object].modifiers["cloth"].point_cache.frame_end, max(info.frame_end, 2)
        )
    scene.frame_set(info.frame_start)
    info.timings["build_s"] = time.perf_counter() - t0
    _note(
        progress,
        1.0,
        f"scene built: {len(info.rigs)} robots, {len(info.ply_rigs)} plies, "
        f"frames {info.frame_start}-{info.frame_end}",
    )
    return info


def bake(info: SceneInfo, progress: Progress | None = None) -> None:
    """Step every frame in order: the cloth caches fill, and checks are sampled on the way."""
    t0 = time.perf_counter()
    scene = bpy.data.scenes[info.scene]
    sampler = checks.Sampler()
    total = info.frame_end - info.frame_start + 1
    solve = 0.0
    for i, f in enumerate(range(info.frame_start, info.frame_end + 1)):
        ts = time.perf_counter()
        scene.frame_set(f)
        dg = bpy.context.evaluated_depsgraph_get()
        solve += time.perf_counter() - ts
        sampler.sample_plies(info, f, dg)
        if (f - info.frame_start) % info.check_every == 0:
            sampler.sample_robots(info, f, dg)
        if progress is not None and (i % 10 == 0 or f == info.frame_end):
            _note(progress, (i + 1) / total, f"simulated frame {f}/{info.frame_end}")
    info.sampler = sampler
    info.baked = True
    info.timings["bake_s"] = time.perf_counter() - t0
    info.timings["bake_s_per_frame"] = info.timings["bake_s"] / total
    info.timings["bake_scene_eval_s"] = solve  # frame changes: cloth solver, rigs, modifiers
    info.timings["bake_checks_s"] = info.timings["bake_s"] - solve  # sampling plies and robots
    info.timings.update(cloth_workload(info))


def cloth_workload(info: SceneInfo) -> dict[str, float]:
    """What the cloth solver had to do: frames a ply's cloth was simulated (its cache range within the
    scene range, summed over plies) and solver vertex-steps (× steps per frame × vertices)."""
    frames = vertex_steps = 0.0
    for r in info.ply_rigs:
        if caches.is_replayed(bpy.data.objects[r.object]):
            continue  # baked by its own job (bake_ply); its workload is in that job's timings
        md = bpy.data.objects[r.object].modifiers["cloth"]
        cache = md.point_cache
        n = max(0, min(cache.frame_end, info.frame_end) - max(cache.frame_start, info.frame_start))
        frames += n
        vertex_steps += n * md.settings.quality * len(bpy.data.objects[r.object].data.vertices)
    return {"cloth_frames": frames, "cloth_vertex_steps_M": vertex_steps / 1e6}


def run_checks(info: SceneInfo, continuous: bool = True) -> SimulationReport:
    """The checks as the typed ``simulation.json`` (bakes first if needed); ``continuous=False``: without
    the continuous check of the robots' motion, which the caller merges later (``with_continuous``)."""
    if not info.baked:
        bake(info)
    replayed = info.replay.summary() if info.replay is not None else None
    doc = checks.report(info, info.sampler)
    if continuous:
        doc = with_continuous(doc, continuous_check(info))
    return replace(doc, timings_s=_timings(info), replay=replayed)


def continuous_check(info: SceneInfo) -> ContinuousCheck:
    """The continuous clearance check and joint limits of the motion the scene's rigs are keyed with
    (core, no bpy): the plan's, or the replayed programs'."""
    t0 = time.process_time()
    if info.replay is None:
        found = verdicts.plan_motion(info.layout, info.options)
    else:
        rp = info.replay.replay
        found = verdicts.replayed_motion(rp.layout, rp.trajectories, rp.makespan_s)
    info.timings["continuous_check_cpu_s"] = time.process_time() - t0
    return found


def _timings(info: SceneInfo) -> dict[str, float | int | str]:
    return {k: (round(v, 3) if isinstance(v, float) else v) for k, v in info.timings.items()}


def render(info: SceneInfo, out_path: str | Path, progress: Progress | None = None) -> Path:
    """Render the whole frame range to an AVI (atomic). Bakes first, so cloth frames are cached."""
    if not info.baked:
        bake(info)
    t0 = time.perf_counter()
    scene = bpy.data.scenes[info.scene]
    o = info.options
    frames = info.frame_end - info.frame_start + 1
    info.timings["engine"] = configure(scene, o.engine, o.resolution, o.fps, o.samples)  # type: ignore[assignment]
    workers = render_workers(o)
    if workers > 1 and frames >= 2 * workers:

        def save(path: Path) -> Path:  # a scratch file of the farm's temporary folder: no atomic rename
            mark_baked(info)
            bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True, compress=False)
            return path

        path = farm.render_parallel(save, info.frame_start, info.frame_end, out_path, workers, progress)
    else:
        workers = 1
        path = render_video(scene, out_path, progress)
    info.timings["render_workers"] = workers  # type: ignore[assignment]
    info.timings["render_s"] = time.perf_counter() - t0
    info.timings["render_s_per_frame"] = info.timings["render_s"] / frames
    return path


def render_workers(o: SimOptions) -> int:
    """Render processes to use: the option, or the cores; 1 inside Blender's own executable, whose
    Python cannot import the bpy module the workers run on."""
    binary = bpy.app.binary_path
    if binary and Path(binary).resolve() != Path(sys.executable).resolve():
        return 1
    return o.workers if o.workers is not None else farm.default_workers()


def mark_baked(info: SceneInfo) -> None:
    """Mark every cloth cache baked from the frames the bake pass computed (nothing is re-simulated):
    a baked memory cache is saved in the .blend and replayed by whoever opens it."""
    for r in info.ply_rigs:
        if caches.is_replayed(bpy.data.objects[r.object]):
            continue  # its shapes are keyed in the file
        cache = bpy.data.objects[r.object].modifiers["cloth"].point_cache
        if not cache.is_baked:
            with bpy.context.temp_override(point_cache=cache):
                bpy.ops.ptcache.bake_from_cache()


def save_blend(info: SceneInfo, path: str | Path) -> Path:
    """Save the baked scene as a .blend (caches baked first so the file replays without simulating)."""
    path = Path(path)
    scene = bpy.data.scenes[info.scene]
    if info.baked:
        mark_baked(info)
    else:
        for r in info.ply_rigs:
            bpy.data.objects[r.object].modifiers["cloth"].point_cache.use_disk_cache = False
        with bpy.context.temp_override(scene=scene):
            bpy.ops.ptcache.bake_all(bake=True)
    with atomic.atomic_path(path, suffix=".blend") as tmp:
        tmp.unlink()  # an existing file would make Blender keep a .blend1 backup of the placeholder
        bpy.ops.wm.save_as_mainfile(filepath=str(tmp), copy=True, compress=True)
        tmp.chmod(0o644)
    return path


def bake_ply(
    plan_path: str | Path,
    ply: str,
    cache_dir: str | Path,
    replayed: tuple[str, ...] = (),
    options: SimOptions | None = None,
    progress: Progress | None = None,
) -> Path:
    """One bake job: the cloth of ``ply`` alone, over its window, with the plies ``replayed`` from their
    caches in ``cache_dir`` (the plies it can touch that were laid before it); its cache is written to
    ``cache_dir`` and returned. The scene is the monolithic one (same cell, rigs, contact schedules,
    press) with every other ply's cloth switched off and out of this ply's colliders."""
    t0 = time.perf_counter()
    info = build_scene(plan_path, options, None)
    rig = next((r for r in info.ply_rigs if r.ply == ply), None)
    if rig is None:
        raise InputError(f"{plan_path}: ply {ply} is not simulated in this plan (or cut by --max-plies)")
    colliders = bpy.data.collections[f"colliders_{ply}"]
    for r in info.ply_rigs:
        if r is rig:
            continue
        ob = bpy.data.objects[r.object]
        if r.ply in replayed:
            _, frames, co, _ = caches.load(caches.path_of(cache_dir, r.ply))
            caches.replay(ob, frames, co)
        else:
            caches.replay(ob, np.zeros(0, int), np.zeros((0, len(ob.data.vertices), 3), np.float32))
            if ob.name in colliders.objects:
                colliders.objects.unlink(ob)
    ob = bpy.data.objects[rig.object]
    caches.cloth_output(ob, False)
    cache = ob.modifiers["cloth"].point_cache
    first, last = cache.frame_start, min(cache.frame_end, info.frame_end)
    scene = bpy.data.scenes[info.scene]
    build_s = time.perf_counter() - t0
    t1 = time.perf_counter()
    co = np.empty((last - first + 1, len(ob.data.vertices), 3), np.float32)
    for k, f in enumerate(range(first, last + 1)):
        scene.frame_set(f)
        co[k] = checks.cloth_coords(ob, bpy.context.evaluated_depsgraph_get())
        if progress is not None and (k % 10 == 0 or f == last):
            _note(progress, (k + 1) / len(co), f"ply {ply}: baked frame {f}/{last}")
    bake_s = time.perf_counter() - t1
    md = ob.modifiers["cloth"]
    timings = {
        "build_s": round(build_s, 3),
        "bake_s": round(bake_s, 3),
        "cloth_frames": last - first,
        "cloth_vertex_steps_M": (last - first) * md.settings.quality * len(ob.data.vertices) / 1e6,
    }
    return caches.save(caches.path_of(cache_dir, ply), ply, np.arange(first, last + 1), co, timings)


def leave_out(info: SceneInfo, plies: tuple[str, ...]) -> None:
    """Take ``plies`` out of the scene's cloth and checks (their bake jobs failed): no cloth, no
    collider of another ply, not rendered, not in the report (the jobs runner names them)."""
    unknown = sorted(set(plies) - {r.ply for r in info.ply_rigs})
    if unknown:
        raise InputError(f"{info.layout.plan_path}: no simulated ply {', '.join(unknown)} to leave out")
    for r in [r for r in info.ply_rigs if r.ply in plies]:
        ob = bpy.data.objects[r.object]
        caches.replay(ob, np.zeros(0, int), np.zeros((0, len(ob.data.vertices), 3), np.float32))
        for coll in bpy.data.collections:
            if coll.name.startswith("colliders_") and ob.name in coll.objects:
                coll.objects.unlink(ob)
        ob.hide_render = ob.hide_viewport = True
        info.ply_rigs.remove(r)


def replay_all(info: SceneInfo, cache_dir: str | Path, failed: tuple[str, ...] = ()) -> dict[str, dict]:
    """Every ply of ``info`` replayed from its cache in ``cache_dir`` (the checks and render jobs), the
    ``failed`` plies (no cache: their bake jobs failed) left out; returns each bake job's timings."""
    leave_out(info, failed)
    out = {}
    for r in info.ply_rigs:
        ply, frames, co, timings = caches.load(caches.path_of(cache_dir, r.ply))
        if ply != r.ply:
            raise InputError(f"{caches.path_of(cache_dir, r.ply)}: holds ply {ply}, not {r.ply}")
        caches.replay(bpy.data.objects[r.object], frames, co)
        out[r.ply] = timings
    return out


def _replay_caches(info: SceneInfo, cache_dir: str | Path, failed: tuple[str, ...] = ()) -> None:
    """Key every ply's cloth from its bake job's cache; the jobs' cloth work goes into the timings."""
    jobs = replay_all(info, cache_dir, failed)
    info.timings["bake_jobs_s"] = sum(j.get("bake_s", 0.0) for j in jobs.values())
    info.timings["cloth_frames"] = sum(j.get("cloth_frames", 0) for j in jobs.values())
    info.timings["cloth_vertex_steps_M"] = sum(j.get("cloth_vertex_steps_M", 0.0) for j in jobs.values())


def _still_on_the_table(info: SceneInfo, cache_dir: str | Path) -> None:
    """The plies without a cache in a render job: their cloth starts after its frame range (the job
    graph gives a range only the bakes of the plies it shows), so they lie flat as built; switched off
    and keyed to nothing. A ply that moves within the range needs its cache (refused without one)."""
    for r in list(info.ply_rigs):
        if caches.path_of(cache_dir, r.ply).exists():
            continue
        ob = bpy.data.objects[r.object]
        start = ob.modifiers["cloth"].point_cache.frame_start
        if start <= info.frame_end:
            raise InputError(
                f"{cache_dir}: no cache of ply {r.ply}, whose cloth moves from frame {start} on, within "
                f"frames {info.frame_start}-{info.frame_end}"
            )
        caches.replay(ob, np.zeros(0, int), np.zeros((0, len(ob.data.vertices), 3), np.float32))
        info.ply_rigs.remove(r)


def render_from_caches(
    plan_path: str | Path,
    out_video: str | Path,
    cache_dir: str | Path,
    options: SimOptions | None = None,
    progress: Progress | None = None,
) -> str:
    """A render job: the scene with every ply keyed from its bake job's cache, rendered, no checks
    (the checks job judges the same caches); the video's path."""
    info = build_scene(plan_path, options, None if progress is None else lambda f, m: progress(0.1 * f, m))
    _still_on_the_table(info, cache_dir)
    _replay_caches(info, cache_dir)
    info.baked = True  # every ply's shapes are keyed: nothing to step before rendering
    render(info, out_video, None if progress is None else lambda f, m: progress(0.1 + 0.88 * f, m))
    return str(Path(out_video).resolve())


@contextlib.contextmanager
def probe_beside(options: SimOptions | None, out_video: str | Path | None) -> Iterator[Callable[[], None]]:
    """``quick``: the OpenGL probe (a Blender start of its own, :func:`video.opengl_available`) runs in
    a thread while this process builds and bakes, not before the render; yields the wait for it. The
    thread is joined on the way out in any case, so no probe process outlives the run."""
    opts = options or SimOptions()
    if out_video is None or not opts.quick or opts.engine != sim_options.RenderEngine.WORKBENCH:
        yield lambda: None
        return
    probe = threading.Thread(target=video.opengl_available, name="opengl-probe", daemon=True)
    probe.start()
    try:
        yield probe.join
    finally:
        probe.join()


def simulate(
    plan_path: str | Path,
    *,
    out_video: str | Path | None = None,
    report: str | Path | None = None,
    blend: str | Path | None = None,
    options: SimOptions | None = None,
    progress: Progress | None = None,
    info: SceneInfo | None = None,
    built: Callable[[SceneInfo | None], None] | None = None,
    heatmap: str | Path | None = None,
    cache_dir: str | Path | None = None,
    failed: tuple[str, ...] = (),
    replay: ReplayMotion | None = None,
    continuous: Callable[[SceneInfo], ContinuousCheck] | None = None,
) -> SimulationReport:
    """Build, simulate, check, optionally render/save; returns (and writes) the simulation report.

    The one implementation behind ``plyteam simulate``, the batch script and the add-on's operators.
    ``info``: a scene already built and baked from the same plan and options (the add-on's Render video
    reuses its last bake). ``built`` is called right after the build (with None if it failed): the
    build replaces the open file, so the add-on puts its panel settings back there. ``cache_dir``: the
    plies' cloth comes from their bake jobs' caches (``bake_ply``), nothing is simulated; the ``failed``
    plies (their bake jobs failed, no cache) are left out of the scene and the report. ``replay``: the
    robots move as the replayed programs do (:func:`build_scene`). ``continuous``: the continuous check
    of the robots' motion computed elsewhere (``plyteam simulate`` runs it in its own process beside this
    one: it needs no scene), asked for after the render so both run at once; None: computed here.
    """

    def stage(lo: float, hi: float) -> Progress | None:
        if progress is None:
            return None
        return lambda f, m: progress(lo + (hi - lo) * f, m)

    split = 0.45 if out_video else 0.95
    with probe_beside(options, out_video) as probed:
        if info is None or not info.baked:
            try:
                info = build_scene(plan_path, options, stage(0.0, 0.1), replay)
            except BaseException:
                if built is not None:
                    built(None)
                raise
            if built is not None:
                built(info)
            if cache_dir is not None:
                _replay_caches(info, cache_dir, failed)
            bake(info, stage(0.1, split))
        doc = run_checks(info, continuous=continuous is None)
        if out_video is not None:
            probed()  # its answer is cached: render's configure does not probe again
            render(info, out_video, stage(split, 0.98))
            doc = replace(doc, video=str(Path(out_video).resolve()))
        if continuous is not None:
            doc = with_continuous(doc, continuous(info))
        doc = replace(doc, timings_s=_timings(info))
        if heatmap is not None:
            from ..render.heatmap import write_heatmap

            doc = replace(doc, heatmap=str(write_heatmap(info, doc, heatmap).resolve()))
        if blend is not None:
            save_blend(info, blend)
            doc = replace(doc, blend=str(Path(blend).resolve()))
        if report is not None:
            write_report(report, doc)
    _note(progress, 1.0, "simulation done" + (" — FLAGGED" if doc.flagged else ""))
    return doc


__all__ = [
    "SceneInfo",
    "build_scene",
    "bake",
    "run_checks",
    "render",
    "save_blend",
    "mark_baked",
    "simulate",
    "bake_ply",
    "replay_all",
    "render_from_caches",
    "PlyteamError",
]
