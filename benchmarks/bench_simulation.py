"""Bake and render time of the simulation: quick run and the full 23-ply sample at 640×360 Workbench.

Plans the sample with the optimal approach (CP-SAT, 30 s) unless ``--plan`` is given, then runs the
pipeline in-process and writes its section of docs/performance.md. Targets: quick < 60 s, full < 10 min.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from _report import machine, update_section  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "samples" / "semicylinder" / "plybook.json"


def run(plan: Path, out: Path, options) -> dict:
    from plyteam.plyteam_addon import pipeline

    t0 = time.perf_counter()
    doc = pipeline.simulate(plan, out_video=out / "video.avi", report=out / "simulation.json", options=options)
    doc["wall_s"] = time.perf_counter() - t0
    return doc


def row(name: str, doc: dict) -> str:
    t = doc["timings_s"]
    frames = doc["frames"][1] - doc["frames"][0] + 1
    s = doc["summary"]
    return (f"| {name} | {s['plies']} | {frames} | {t['build_s']:.1f} | {t['bake_s']:.1f} "
            f"({1000 * t['bake_s_per_frame']:.0f} ms) | {t['render_s']:.1f} ({1000 * t['render_s_per_frame']:.0f} ms)"
            f" | {doc['wall_s']:.1f} | {s['deviation_rms_mm_mean']} / {s['deviation_max_mm']} | "
            f"{s['collisions']} / {s['breakaways']} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--plan", help="plan JSON (default: plan the sample with the optimal approach)")
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_simulation"))
    ap.add_argument("--skip-full", action="store_true")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plan = Path(args.plan) if args.plan else out / "plan.json"
    if not args.plan:
        from plyteam.core.planning.run import plan_plybook

        plan_plybook(SAMPLE, None, approach="optimal", engine=None, time_limit_s=30.0, out=plan)
    from plyteam.plyteam_addon.pipeline import SimOptions

    rows = []
    quick = run(plan, out / "quick", SimOptions(quick=True))
    rows.append(row("quick (2 plies, 320×180)", quick))
    print(rows[-1], flush=True)
    if not args.skip_full:
        full = run(plan, out / "full", SimOptions(engine="workbench", resolution=(640, 360)))
        rows.append(row("full 23 plies, 640×360", full))
        print(rows[-1], flush=True)
    md = "\n".join([
        "## Simulation (bpy 5.0.1, Workbench on llvmpipe)",
        "",
        f"{machine()}; plan: the 23-ply sample, approach optimal (CP-SAT); 24 fps, time scale 20.",
        "",
        "| run | plies | frames | build s | bake s (per frame) | render s (per frame) | total s | "
        "deviation RMS mean / max mm | collisions / breakaways |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "Targets: quick run < 60 s, full 23-ply video < 10 min.",
    ])
    update_section("simulation", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
