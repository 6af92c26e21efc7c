"""Two plies per trip in the simulation: every trip of the sample's ``--two-per-trip`` plan, measured.

1. the sample planned as ``plyteam plan --approach optimal --two-per-trip`` (default limits);
2. each of its two-ply trips simulated on its own (the trip's actions moved to 0 s, cloth at the
   calibrated 20 mm / 20 ms, no video): the carried ply's lowest point above the table and above the ply
   being picked, its footprint's offset from its pad, the nearest approach to the tool of the ply that
   rides along while the other is draped (the report's ``trips``), each ply's deviation
   from its own target, sag and verdict, collisions, IK error;
3. the whole plan's robot motion, every frame, without cloth (robot–robot, arm–table, arm–tool).

Writes the "simulation-trips" section of docs/performance.md.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(ROOT / "tests"))  # sim_plans.trip_plan: one trip of a plan as a plan of its own

from _report import machine, update_section  # noqa: E402

SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"


def robots_only(plan: Path) -> tuple[int, list[str]]:
    """Frames checked and collision ranges of the plan's robot motion (the cloth plies removed)."""
    import bpy
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.plyteam_addon.sim import checks, pipeline

    info = pipeline.build_scene(plan, SimOptions(check_every=1))
    for r in info.ply_rigs:
        ob = bpy.data.objects[r.object]
        for m in list(ob.modifiers):
            ob.modifiers.remove(m)
    scene = bpy.data.scenes[info.scene]
    sampler = checks.Sampler()
    for f in range(info.frame_start, info.frame_end + 1):
        scene.frame_set(f)
        sampler.sample_robots(info, f, bpy.context.evaluated_depsgraph_get())
    to_s = lambda f: (f - info.frame_start) * info.options.time_scale / info.options.fps  # noqa: E731
    out = []
    for pair, frames in sorted(sampler.collisions.items()):
        for a, b in checks.frame_ranges(frames, 1):
            parts = sorted(set().union(*(sampler.parts.get((pair, f), set()) for f in range(a, b + 1))))
            out.append(f"{pair} {to_s(a):.1f}-{to_s(b):.1f} s ({', '.join(parts[:3])})")
    return sampler.frames_checked, out


def main() -> None:
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.planning.run import plan_plybook
    from plyteam.plyteam_addon.sim import pipeline
    from sim_plans import trip_plan

    tmp = Path(tempfile.mkdtemp(prefix="plyteam-trips-"))
    t0 = time.perf_counter()
    doc = plan_plybook(SAMPLE, approach="optimal", out=tmp / "plan.json", two_per_trip=True)
    plan_s = time.perf_counter() - t0
    n = sum(1 for a in doc["actions"] if a.get("from_ply"))
    rows = [
        "| trip (placed first → second) | robot, grippers | carried / picked | carried above table mm | "
        "above picked mm | footprint off pad mm | riding ply to tool mm | ply: RMS / max deviation mm, "
        "sag mm, verdict | collisions | IK error mm | bake s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in range(n):
        first, second = trip_plan(doc, tmp / f"trip{k}.json", k)
        t1 = time.perf_counter()
        info = pipeline.build_scene(tmp / f"trip{k}.json", SimOptions(check_every=1))
        pipeline.bake(info)
        rep = pipeline.run_checks(info)
        bake_s = time.perf_counter() - t1
        [t] = rep.trips
        place = next(a for a in info.layout.document.to_json()["actions"] if a.get("from_ply"))
        grippers = sorted(
            {a["grippers"][0] for a in info.layout.document.to_json()["actions"] if a["kind"] == "pick"}
        )
        plies = "; ".join(
            f"{p}: {e.deviation_rms_mm} / {e.deviation_max_mm}, {e.sag_mm}, {e.verdict.value}"
            for p, e in ((p, rep.ply(p)) for p in (first, second))
        )
        rows.append(
            f"| {first} → {second} | {place['robots'][0]}, {' '.join(grippers)} | {t.carried} / "
            f"{t.picked} | {t.carried_above_table_mm} | {t.carried_above_picked_mm or 'never over it'}"
            f" | {t.carried_pin_offset_mm} | {t.riding}: {t.riding_to_tool_mm} | {plies} | "
            f"{len(rep.collisions)} | "
            f"{max(rep.max_ik_error_mm.values())} | {bake_s:.0f} |"
        )
        print(rows[-1], flush=True)
    t2 = time.perf_counter()
    frames, hits = robots_only(tmp / "plan.json")
    sweep_s = time.perf_counter() - t2
    md = [
        "## Simulation: two plies per trip (`benchmarks/bench_sim_trips.py`)",
        "",
        f"{machine()}. The sample planned with `--approach optimal --two-per-trip` (default limits): "
        f"makespan {doc['makespan_s']:.1f} s, {n} two-ply trips, planned in {plan_s:.1f} s. Each trip "
        "simulated on its own (its actions moved to 0 s; 20 mm cloth, 20 ms steps; collisions every frame):",
        "",
        *rows,
        "",
        f"Whole plan, robots only (cloth removed), every frame: {frames} frames in {sweep_s:.0f} s, "
        + (f"{len(hits)} collision range(s): " + "; ".join(hits) if hits else "no collision")
        + ".",
    ]
    update_section("simulation-trips", "\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
