"""Simulation: validation against mechanics, placement on the samples, and the timings.

1. validation (small Blender strips, ``tests/calibration.py``) against the heavy elastica of
   ``core.drape.mechanics``: cantilever tip drop for bending lengths spanning the material classes, two-pad
   mid-span sag for several pad spacings, and free fall in process time (slack and production cloth);
2. placement and timings: the 23-ply sample (parallel plan, as ``make demo``), the dome sample and two
   generated plybooks (``plyteam generate``: a plate and a half cone, GENERATED_PLIES plies, seed
   GENERATED_SEED: few plies keep each full run to minutes), full runs at 640×360 Workbench, every one
   planned the same way (parallel approach, ENHSP, 60 s). ``--skip-full`` / ``--skip-dome`` leave runs
   out; ``--only plate,half-cone`` runs only those rows.

Writes the "simulation" section of docs/performance.md; the rows of runs it did not make, and notes written
under the tables by hand, are kept as the last run wrote them.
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
from plyteam.core.model.report import SimulationReport  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
GENERATED_PLIES = 10  # per generated plybook: a full bake of 10 plies takes minutes, not the sample's 12
GENERATED_SEED = 0
#: case id (``--only``) -> (row name, the sample's plybook or the generated tool's shape name)
CASES: dict[str, tuple[str, Path | str]] = {
    "semicylinder": ("semicylinder (23 plies)", ROOT / "samples" / "semicylinder" / "plybook.json"),
    "dome": ("dome (11 plies)", ROOT / "samples" / "dome" / "plybook.json"),
    "plate": (f"generated plate ({GENERATED_PLIES} plies, seed {GENERATED_SEED})", "plate"),
    "half-cone": (f"generated half cone ({GENERATED_PLIES} plies, seed {GENERATED_SEED})", "half-cone"),
}


def validation() -> list[str]:
    from plyteam.core.drape import mechanics

    sys.path.insert(0, str(ROOT / "tests"))  # the calibration experiments live with the tests
    import calibration
    from plyteam.core.motion import cloth

    rows = [
        "| test | case | reference (elastica / catenary / ½gt²) mm | Blender mm | error |",
        "|---|---|---|---|---|",
    ]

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
    # a team's long course held at its flat distance (the sample's P01: 3 m): taut UD T700/M21
    # (E·t ≈ 130 GPa × 0.26 mm) hangs as the elastic catenary δ = (3 w L⁴ / (64 E t))^⅓ (bending only
    # lowers it); the 20 ms cloth is far softer in tension than the fibres (docs/simulation.md, Limits)
    span, gsm = 3.0, 268.0
    catenary = (3 * gsm * 1e-3 * mechanics.G * span**4 / (64 * 130e9 * 0.26e-3)) ** (1 / 3)
    for step_ms in (20.0, 5.0):
        add(
            "taut span sag",
            f"3 m between two pads at the flat distance, c = 90 mm, 268 g/m², {step_ms:g} ms steps",
            catenary,
            calibration.held_span(
                span, span, 90.0, gsm=gsm, settle_s=12.0, frames=48, step_s=step_ms / 1000
            ).sag_m,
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
        f"Cloth constants (`core/motion/cloth.py`): {cloth.CLOTH_S_PER_FRAME} cloth s per frame at "
        f"time_scale 1, K_BEND {cloth.K_BEND:g}, STRETCH {cloth.STRETCH:g}, step {cloth.STEP_S} s, "
        "mesh 20 mm."
    )
    return rows


def plybook_of(source: Path | str, out: Path) -> Path:
    """The sample's plybook, or a generated one written into ``out`` (``plyteam generate``)."""
    if isinstance(source, Path):
        return source
    from plyteam.core.geometry.tool_shapes import ToolShape
    from plyteam.core.synthetic.books import write_synthetic_plybook

    return write_synthetic_plybook(
        GENERATED_PLIES, out / "plybook", seed=GENERATED_SEED, shape=ToolShape(source)
    )


def placement(plybook: Path, out: Path, workers: int | None = None) -> tuple[SimulationReport, float]:
    from plyteam.core.model.sim_options import SimOptions
    from plyteam.core.planning.run import plan_plybook
    from plyteam.plyteam_addon.sim import pipeline

    out.mkdir(parents=True, exist_ok=True)
    plan_plybook(plybook, None, approach="parallel", engine=None, time_limit_s=60.0, out=out / "plan.json")
    t0 = time.perf_counter()
    doc = pipeline.simulate(
        out / "plan.json",
        out_video=out / "video.avi",
        report=out / "simulation.json",
        options=SimOptions(engine="workbench", resolution=(640, 360), workers=workers),
    )
    return doc, time.perf_counter() - t0


def placement_row(name: str, doc: SimulationReport, wall: float) -> str:
    s, t = doc.summary, doc.timings_s
    rms = [p.deviation_rms_mm for p in doc.plies if p.deviation_rms_mm is not None]
    frames = doc.frames[1] - doc.frames[0] + 1
    return (
        f"| {name} | {s.plies} | {s.deviation_rms_mm_mean} | {max(rms, default=float('nan')):.1f} | "
        f"{s.plies_failed} | {s.max_sag_mm} | {s.breakaways} | {s.collisions} | {frames} | "
        f"{t['build_s']:.0f} | {t['bake_s']:.0f} | {t['render_s']:.0f} | {wall:.0f} |"
    )


def workload_row(name: str, doc: SimulationReport, wall: float) -> str:
    """Where the time went: scene evaluation (cloth solver) vs checks in the bake, the cloth's workload,
    and the render's worker processes."""
    t = doc.timings_s
    frames = doc.frames[1] - doc.frames[0] + 1
    return (
        f"| {name} | {frames} | {t['cloth_frames']:.0f} | {t['cloth_vertex_steps_M']:.0f} | "
        f"{t['bake_scene_eval_s']:.0f} | {t['bake_checks_s']:.0f} | "
        f"{t['bake_scene_eval_s'] / max(t['cloth_vertex_steps_M'], 1e-9):.1f} | "
        f"{t['render_workers']} | {t['render_s_per_frame']:.2f} | {wall:.0f} |"
    )


def hand_notes(old: str) -> list[str]:
    """Paragraphs written by hand under the timing table of the last section (measurements of runs this
    script does not repeat): kept as they are."""
    section = old.split("<!-- simulation:start -->", 1)[-1].split("<!-- simulation:end -->", 1)[0]
    if "Where the time goes" not in section:
        return []
    lines = (
        section.split("Where the time goes", 1)[1].split("\nAcceptance (cell defaults)", 1)[0].splitlines()
    )
    last_table = max((i for i, ln in enumerate(lines) if ln.startswith("|")), default=len(lines) - 1)
    body = "\n".join(lines[last_table + 1 :]).strip()
    return [body, ""] if body else []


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
        "--only",
        help=f"comma-separated placement runs to make ({', '.join(CASES)}); the other rows are kept",
    )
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
    if args.only:
        chosen = [c.strip() for c in args.only.split(",") if c.strip()]
        unknown = [c for c in chosen if c not in CASES]
        if unknown:
            ap.error(f"--only {','.join(unknown)}: choose among {', '.join(CASES)}")
    elif args.skip_full:  # keep the placement rows measured by the last full run
        chosen = []
    else:
        chosen = [c for c in CASES if not (args.skip_dome and c == "dome")]
    for key, (name, source) in CASES.items():
        if key not in chosen:  # keep this run's rows as the last run that made it wrote them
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
        doc, wall = placement(plybook_of(source, out / key), out / key, args.workers)
        runs.append(placement_row(name, doc, wall))
        work.append(workload_row(name, doc, wall))
        print(runs[-1], work[-1], sep="\n", flush=True)
    order = [name for name, _ in CASES.values()]  # the rows in the order of CASES
    runs[2:] = sorted(
        runs[2:], key=lambda ln: next((i for i, n in enumerate(order) if ln.startswith(f"| {n} |")), 99)
    )
    work[2:] = sorted(
        work[2:], key=lambda ln: next((i for i, n in enumerate(order) if ln.startswith(f"| {n} |")), 99)
    )
    notes = hand_notes(old)
    import bpy

    md = "\n".join(
        [
            f"## Simulation (`benchmarks/bench_simulation.py`, bpy {bpy.app.version_string})",
            "",
            f"{machine()}.",
            "",
            "### Validation against mechanics (heavy elastica, `core/drape/mechanics.py`)",
            "",
            *rows,
            "",
            "### Placement and timings (parallel plan, 640×360 Workbench, 24 fps, time scale 20)",
            "",
            f"Generated rows: `plyteam generate --tool plate|half-cone --plies {GENERATED_PLIES} --seed "
            f"{GENERATED_SEED}` (docs/plybook.md), planned like the samples (parallel approach, ENHSP, 60 s); "
            f"{GENERATED_PLIES} plies keep a full run to minutes.",
            "",
            *(runs if len(runs) > 2 else ["(not run: `--skip-full`)"]),
            "",
            "Where the time goes (bake = one pass over every frame: `frame_set` evaluates the scene, the cloth "
            "solver advancing only the plies whose cache range holds the frame; then the checks sample it; the "
            "render runs in worker processes on frame ranges of the baked .blend, joined by remuxing):",
            "",
            *(work if len(work) > 2 else ["(not run)"]),
            "",
            *notes,
            "Acceptance (cell defaults): 10 mm RMS per ply, 150 mm sag, 3 % breakaway stretch, 2 mm inside the tool. "
            "Targets of issue 8: "
            "every ply ≤ 10 mm RMS, mean ≤ 5 mm, full 23-ply run ≤ 90 s.",
        ]
    )
    update_section("simulation", md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
