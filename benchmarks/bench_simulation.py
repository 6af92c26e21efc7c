"""Simulation: validation against mechanics, placement on the samples, and the timings.

1. validation (small Blender strips, ``plyteam_addon.calibration``) against the heavy elastica of
   ``core.mechanics``: cantilever tip drop for bending lengths spanning the material classes, two-pad
   mid-span sag for several pad spacings, and free fall in process time (slack and production cloth);
2. placement and timings: the 23-ply sample (parallel plan, as ``make demo``) and the dome sample, full
   runs at 640×360 Workbench (``--skip-full`` / ``--skip-dome`` leave them out).

Writes the "simulation" section of docs/performance.md.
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
SAMPLES = {
    "semicylinder (23 plies)": ROOT / "samples" / "semicylinder" / "plybook.json",
    "dome (11 plies)": ROOT / "samples" / "dome" / "plybook.json",
}


def validation() -> list[str]:
    from plyteam.core import mechanics
    from plyteam.plyteam_addon import calibration, cloth

    rows = ["| test | case | reference (elastica / ½gt²) mm | Blender mm | error |", "|---|---|---|---|---|"]

    def add(test: str, case: str, want: float, got: float) -> None:
        rows.append(
            f"| {test} | {case} | {1000 * want:.1f} | {1000 * got:.1f} | {100 * (got / want - 1):+.1f} % |"
        )

    for c in (30.0, 55.0, 90.0, 140.0):
        length = 2 * c / 1000
        add(
            "cantilever tip drop",
            f"c = {c:g} mm, overhang {1000 * length:.0f} mm",
            mechanics.cantilever_tip_drop(length, c / 1000),
            calibration.cantilever_drop(length, c),
        )
    for c in (55.0, 90.0):
        for chord in (0.27, 0.25, 0.2, 0.15):
            add(
                "two-pad sag",
                f"c = {c:g} mm, 300 mm span, pads {1000 * chord:.0f} mm apart",
                mechanics.held_loop_sag(0.3, chord, c / 1000),
                calibration.held_loop_sag(0.3, chord, c),
            )
    for frames in (12, 36):
        add(
            "free fall 1.5 s",
            f"slack cloth, {frames} frames",
            0.5 * mechanics.G * 1.5**2,
            calibration.free_fall(1.5, frames=frames, slack=True),
        )
    for step_ms in (20.0, 5.0, 2.0, 0.8):  # the calibrated step, then finer (--cloth-step-ms)
        add(
            "free fall 1.5 s",
            f"production cloth (c = 50 mm), 36 frames, {step_ms:g} ms steps",
            0.5 * mechanics.G * 1.5**2,
            calibration.free_fall(1.5, frames=36, step_s=step_ms / 1000),
        )
    rows.append("")
    rows.append(
        "A two-pad sag near 0 means the strip arched up instead of sagging: the other equilibrium of a "
        "stiff strip squeezed a little from flat (the elastica reference is the sagging one)."
    )
    rows.append("")
    rows.append(
        f"Cloth constants (`plyteam_addon/cloth.py`): {cloth.CLOTH_S_PER_FRAME} cloth s per frame at "
        f"time_scale 1, K_BEND {cloth.K_BEND:g}, STRETCH {cloth.STRETCH:g}, step {cloth.STEP_S} s, "
        "mesh 20 mm."
    )
    return rows


def placement(plybook: Path, out: Path, workers: int | None = None) -> tuple[dict, float]:
    from plyteam.core.planning.run import plan_plybook
    from plyteam.plyteam_addon import pipeline

    out.mkdir(parents=True, exist_ok=True)
    plan_plybook(plybook, None, approach="parallel", engine=None, time_limit_s=60.0, out=out / "plan.json")
    t0 = time.perf_counter()
    doc = pipeline.simulate(
        out / "plan.json",
        out_video=out / "video.avi",
        report=out / "simulation.json",
        options=pipeline.SimOptions(engine="workbench", resolution=(640, 360), workers=workers),
    )
    return doc, time.perf_counter() - t0


def placement_row(name: str, doc: dict, wall: float) -> str:
    s, t = doc["summary"], doc["timings_s"]
    rms = [p["deviation_rms_mm"] for p in doc["plies"].values() if p["deviation_rms_mm"] is not None]
    frames = doc["frames"][1] - doc["frames"][0] + 1
    return (
        f"| {name} | {s['plies']} | {s['deviation_rms_mm_mean']} | {max(rms, default=float('nan')):.1f} | "
        f"{s['plies_failed']} | {s['max_sag_mm']} | {s['breakaways']} | {s['collisions']} | {frames} | "
        f"{t['build_s']:.0f} | {t['bake_s']:.0f} | {t['render_s']:.0f} | {wall:.0f} |"
    )


def workload_row(name: str, doc: dict, wall: float) -> str:
    """Where the time went: scene evaluation (cloth solver) vs checks in the bake, the cloth's workload,
    and the render's worker processes."""
    t = doc["timings_s"]
    frames = doc["frames"][1] - doc["frames"][0] + 1
    return (
        f"| {name} | {frames} | {t['cloth_frames']:.0f} | {t['cloth_vertex_steps_M']:.0f} | "
        f"{t['bake_scene_eval_s']:.0f} | {t['bake_checks_s']:.0f} | "
        f"{t['bake_scene_eval_s'] / max(t['cloth_vertex_steps_M'], 1e-9):.1f} | "
        f"{t['render_workers']} | {t['render_s_per_frame']:.2f} | {wall:.0f} |"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", default=str(ROOT / "out" / "bench_simulation"))
    ap.add_argument(
        "--skip-full",
        action="store_true",
        help="validation only (the placement rows of the last full run are kept)",
    )
    ap.add_argument("--skip-dome", action="store_true")
    ap.add_argument(
        "--skip-validation",
        action="store_true",
        help="keep the validation rows of the last run (only the placement and timing runs)",
    )
    ap.add_argument("--workers", type=int, help="render processes (default: the cores)")
    args = ap.parse_args()
    out = Path(args.out)
    from _report import PERF

    old = PERF.read_text(encoding="utf-8") if PERF.exists() else ""
    if args.skip_validation:
        block = old.split("### Validation against mechanics", 1)[-1].split("### Placement", 1)[0]
        rows = [ln for ln in block.splitlines()[1:]] or ["(not run: `--skip-validation`)"]
        while rows and not rows[0].strip():
            rows.pop(0)
        while rows and not rows[-1].strip():
            rows.pop()
    else:
        rows = validation()
    print("\n".join(rows), flush=True)
    runs = [
        "| plybook | plies | mean RMS mm | worst RMS mm | plies failing | max sag mm | breakaways | "
        "collisions | frames | build s | bake s | render s | total s |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    work = [
        "| plybook | frames | cloth frames (Σ plies) | solver vertex-steps (M) | bake: scene eval s | "
        "bake: checks s | µs per vertex-step | render workers | render s/frame | total s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    if args.skip_full:  # keep the placement rows measured by the last full run
        runs += [
            ln
            for ln in old.splitlines()
            if any(ln.startswith(f"| {name} |") for name in SAMPLES) and ln.count("|") == runs[0].count("|")
        ]
        work += [
            ln
            for ln in old.splitlines()
            if any(ln.startswith(f"| {name} |") for name in SAMPLES) and ln.count("|") == work[0].count("|")
        ]
    else:
        for name, book in SAMPLES.items():
            if args.skip_dome and "dome" in name:  # keep the dome's rows of the last run that had it
                runs += [
                    ln
                    for ln in old.splitlines()
                    if ln.startswith(f"| {name} |") and ln.count("|") == runs[0].count("|")
                ]
                work += [
                    ln
                    for ln in old.splitlines()
                    if ln.startswith(f"| {name} |") and ln.count("|") == work[0].count("|")
                ]
                continue
            doc, wall = placement(book, out / book.parent.name, args.workers)
            runs.append(placement_row(name, doc, wall))
            work.append(workload_row(name, doc, wall))
            print(runs[-1], work[-1], sep="\n", flush=True)
    import bpy

    md = "\n".join(
        [
            f"## Simulation (`benchmarks/bench_simulation.py`, bpy {bpy.app.version_string})",
            "",
            f"{machine()}.",
            "",
            "### Validation against mechanics (heavy elastica, `core/mechanics.py`)",
            "",
            *rows,
            "",
            "### Placement and timings (parallel plan, 640×360 Workbench, 24 fps, time scale 20)",
            "",
            *(runs if len(runs) > 2 else ["(not run: `--skip-full`)"]),
            "",
            "Where the time goes (bake = one pass over every frame: `frame_set` evaluates the scene, the cloth "
            "solver advancing only the plies whose cache range holds the frame; then the checks sample it; the "
            "render runs in worker processes on frame ranges of the baked .blend, joined by remuxing):",
            "",
            *(work if len(work) > 2 else ["(not run)"]),
            "",
            "Acceptance (cell defaults): 10 mm RMS per ply, 150 mm sag, 3 % breakaway stretch. Targets of issue 8: "
            "every ply ≤ 10 mm RMS, mean ≤ 5 mm, full 23-ply run ≤ 90 s.",
        ]
    )
    update_section("simulation", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
