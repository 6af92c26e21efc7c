"""The motion check: the plan's robot motion without cloth, sampled finer than the full simulation.

Same scene builder (:func:`pipeline.build_scene` with ``robots_only``), so the same rigs, keyframes and
timeline; the same collision test (:meth:`checks.Sampler.sample_robots`: robot–robot, every part, and
arm–table/tool BVH overlaps). The cloth plies are left out: the full simulation's collision test does not
look at them either (it tests robot parts only), so leaving them out changes no collision.

The full simulation tests every ``check_every``-th frame; this check tests every frame and ``substeps``
- 1 evaluations between frames (``scene.frame_set(frame, subframe=...)`` evaluates the same F-curves).
Its sample times are a superset of the full simulation's, on the same motion: a collision the full
simulation reports is found here too. Nothing is rendered. The report also carries the continuous check of
the same motion (``core.checks.clearance.verdicts``: clearance per pair, joint limits, safety distance),
and its ``flagged`` / ``ok`` include them and the self contacts.
"""

from __future__ import annotations

import time
from pathlib import Path

import bpy

from ...core.checks.clearance import verdicts
from ...core.model.report import MOTION, Collision, MotionReport
from ...core.model.sim_options import SimOptions
from . import checks
from .pipeline import build_scene

SCHEMA = MOTION
DEFAULT_SUBSTEPS = 4


def motion_check(
    plan_path: str | Path, options: SimOptions | None = None, substeps: int = DEFAULT_SUBSTEPS
) -> MotionReport:
    """Collisions of the plan's robot motion: frame ranges, process times and the parts that met."""
    from dataclasses import replace

    if substeps < 1:
        raise ValueError("substeps must be at least 1")
    t0 = time.perf_counter()
    opts = replace(options or SimOptions(), robots_only=True, quick=False, max_plies=None)
    info = build_scene(plan_path, opts)
    build_s = time.perf_counter() - t0
    scene = bpy.data.scenes[info.scene]
    sampler = checks.Sampler()
    times: list[float] = []
    spf = opts.time_scale / opts.fps  # process seconds per frame
    for f in range(info.frame_start, info.frame_end + 1):
        for k in range(substeps):
            u = k / substeps
            scene.frame_set(f, subframe=u)
            times.append((f - 1 + u) * spf)
            sampler.sample_robots(info, len(times) - 1, bpy.context.evaluated_depsgraph_get())
    collisions = tuple(
        Collision(
            pair, (round(times[a], 3), round(times[b], 3)), tuple(checks.parts_seen(sampler, pair, a, b))
        )
        for pair, samples in sorted(sampler.collisions.items())
        for a, b in checks.frame_ranges(samples, 1)
    )
    t_check = time.process_time()
    continuous = verdicts.plan_motion(info.layout, opts)
    check_cpu_s = time.process_time() - t_check
    return MotionReport(
        plan=str(Path(plan_path).resolve()),
        fps=opts.fps,
        time_scale=opts.time_scale,
        substeps=substeps,
        sample_s=round(spf / substeps, 6),
        samples=len(times),
        collisions=collisions,
        self_contacts=tuple(checks.self_contact_ranges(sampler, lambda k: round(times[k], 3), 1)),
        timings_s={
            "build_s": round(build_s, 3),
            "continuous_check_cpu_s": round(check_cpu_s, 3),
            "total_s": round(time.perf_counter() - t0, 3),
        },
        continuous=continuous,
    )


def child_prefix() -> list[str]:
    """The command that runs the batch entry (``plyteam_addon.sim.batch``) from here: this Python where bpy
    is a module; inside Blender's own executable (whose Python has no bpy module) Blender itself in the
    background, with the add-on's package put on its path."""
    import sys

    package = Path(__file__).resolve().parents[2]
    binary = bpy.app.binary_path
    # installed as an extension the package is bl_ext.<repository>.plyteam, which a child Python cannot
    # import by that name: it imports the package's folder by its own name, from the repository folder
    code = (
        f"import sys; sys.path.insert(0, {str(package.parent)!r}); "
        f"from {package.name}.plyteam_addon.sim.batch import run; "
        "argv = sys.argv[sys.argv.index('--') + 1:]; sys.exit(run(argv))"
    )
    if not binary or Path(binary).resolve() == Path(sys.executable).resolve():
        if not __package__.startswith("bl_ext."):
            return [sys.executable, "-m", f"{__package__}.batch"]
        return [sys.executable, "-c", code, "--"]
    return [binary, "--background", "--factory-startup", "--python-expr", code, "--"]
