"""``plyteam simulate PLAN.json``: build, simulate, check and render the plan in Blender (bpy).

The core never imports bpy: the simulation runs in a child Python (``plyteam.plyteam_addon.sim.batch``),
which also keeps a renderer abort from killing this command without a clear message. Exit 0 = every ply within the cell's
acceptance limits and nothing collided, 1 = the simulation flagged a ply or a collision (per-ply table
on stdout), 2 = bad input.
"""

from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

from ...base import children, validation
from ...base.errors import InputError, PlyteamError

#: Default ceiling of video frames (about 1 h 40 min of Workbench rendering at 0.3 s/frame); a plan
#: whose video would be longer is refused unless ``--max-frames`` raises it.
MAX_FRAMES = 20_000

HELP = "simulate a plan in Blender: cloth plies, robot rigs, checks (simulation.json) and an AVI video"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="plan JSON (plyteam.plan/2; version 1 is read too)")
    add_sim_options(p)


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """The simulation options, shared with the batch entry (``plyteam_addon.sim.batch``) that runs them."""
    p.add_argument("--out", help="video to write (.avi)")
    p.add_argument("--report", help="simulation.json (default: next to the video)")
    p.add_argument("--blend", help="save the baked scene as a .blend")
    p.add_argument(
        "--heatmap", help="PNG of the settled lay-up coloured by deviation (top and side view, per-ply bars)"
    )
    p.add_argument("--engine", choices=("workbench", "cycles"), default="workbench")
    p.add_argument("--resolution", default="640x360", help="WxH")
    p.add_argument("--fps", type=int, default=24)
    p.add_argument("--time-scale", type=float, default=20.0, help="process seconds per video second")
    p.add_argument("--samples", type=int, default=8, help="Cycles samples per pixel")
    p.add_argument("--max-plies", type=int, help="simulate only the first N plies picked")
    p.add_argument("--frame-start", type=int, help="first frame (default 1)")
    p.add_argument("--frame-end", type=int, help="last frame (default: the whole plan)")
    p.add_argument("--quick", action="store_true", help="low resolution, two plies: a smoke test")
    p.add_argument(
        "--ply-resolution-mm",
        type=float,
        default=20.0,
        help="remesh every ply's flat pattern at this edge length (the cloth is calibrated at 20)",
    )
    p.add_argument("--settle-s", type=float, default=4.0, help="process seconds a released ply settles")
    p.add_argument(
        "--cloth-step-ms",
        type=float,
        default=20.0,
        help="longest process time per cloth solver step (default 20, calibrated: statics within 1 %%; "
        "<= 5 gives fibre-stiff tension at 4x the bake time; free fall of a stiff ply needs <= 2.5; "
        "docs/simulation.md)",
    )
    p.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="render frame ranges in N parallel processes from one baked scene (default: the cores)",
    )
    p.add_argument(
        "--max-frames",
        type=int,
        default=MAX_FRAMES,
        metavar="N",
        help=f"refuse a video of more than N frames (default {MAX_FRAMES})",
    )
    p.add_argument(
        "--allow-path",
        action="append",
        default=[],
        metavar="DIR",
        help="also read plybook inputs (meshes, tool, cell) that resolve inside DIR (repeatable)",
    )


def child_command(args: argparse.Namespace) -> list[str]:
    cmd = [
        sys.executable,
        "-m",
        "plyteam.plyteam_addon.sim.batch",
        str(Path(args.plan).resolve()),
        "--json",
        "--engine",
        args.engine,
        "--resolution",
        args.resolution,
        "--fps",
        str(args.fps),
        "--time-scale",
        str(args.time_scale),
        "--samples",
        str(args.samples),
        "--ply-resolution-mm",
        str(args.ply_resolution_mm),
        "--settle-s",
        str(args.settle_s),
        "--cloth-step-ms",
        str(args.cloth_step_ms),
    ]
    for flag, value in (
        ("--out", args.out),
        ("--report", args.report),
        ("--blend", args.blend),
        ("--heatmap", args.heatmap),
        ("--max-plies", args.max_plies),
        ("--frame-start", args.frame_start),
        ("--frame-end", args.frame_end),
        ("--workers", args.workers),
    ):
        if value is not None:
            cmd += [flag, str(value)]
    for d in args.allow_path:
        cmd += ["--allow-path", str(Path(d).resolve())]
    if args.quick:
        cmd.append("--quick")
    return cmd


def check_options(args: argparse.Namespace) -> None:
    """Option values in their ranges (argparse takes 'nan' and negative numbers as given)."""

    def bad(flag: str, rng: str, v: object) -> InputError:
        return InputError(f"{flag} {v}: must be {rng}")

    w, _x, h = str(args.resolution).partition("x")
    if not (
        w.isascii()
        and w.isdigit()
        and h.isascii()
        and h.isdigit()
        and 16 <= int(w) <= 8192
        and 16 <= int(h) <= 8192
    ):
        raise bad("--resolution", "WxH with each side in 16..8192 pixels", repr(args.resolution))
    if not 1 <= args.fps <= 240:
        raise bad("--fps", "an integer in 1..240", args.fps)
    if not (math.isfinite(args.time_scale) and 0.01 <= args.time_scale <= 10_000):
        raise bad("--time-scale", "a number in 0.01..10000", args.time_scale)
    if not (math.isfinite(args.ply_resolution_mm) and 2.0 <= args.ply_resolution_mm <= 500.0):
        raise bad("--ply-resolution-mm", "a number in 2..500", args.ply_resolution_mm)
    if not (math.isfinite(args.settle_s) and 0.0 <= args.settle_s <= 600.0):
        raise bad("--settle-s", "a number in 0..600", args.settle_s)
    if not (math.isfinite(args.cloth_step_ms) and 0.5 <= args.cloth_step_ms <= 100.0):
        raise bad("--cloth-step-ms", "a number in 0.5..100", args.cloth_step_ms)
    if not 1 <= args.samples <= 4096:
        raise bad("--samples", "an integer in 1..4096", args.samples)
    if not 1 <= args.max_frames <= 10_000_000:
        raise bad("--max-frames", "an integer in 1..10000000", args.max_frames)
    if args.workers is not None and not 1 <= args.workers <= 256:
        raise bad("--workers", "an integer in 1..256", args.workers)
    for flag, v in (
        ("--max-plies", args.max_plies),
        ("--frame-start", args.frame_start),
        ("--frame-end", args.frame_end),
    ):
        if v is not None and not 1 <= v <= 10_000_000:
            raise bad(flag, "an integer in 1..10000000", v)


def frames_of(doc: dict, args: argparse.Namespace) -> int:
    """Upper estimate of the video's frames: the plan's span at ``--fps``/``--time-scale`` plus settling."""
    start = args.frame_start or 1
    if args.frame_end is not None:
        return max(0, args.frame_end - start + 1)
    return int(math.ceil(float(doc["makespan_s"]) * args.fps / args.time_scale)) + 60 - (start - 1)


def verify_plan(args: argparse.Namespace) -> dict:
    """Schema, the independent schedule check against the plan's plybook and cell, and the frame limit."""
    from ...checks.plan_check import verify
    from ...model.plan import load_plan

    doc = load_plan(args.plan)
    with validation.allowed_paths(args.allow_path):
        verify(doc, args.plan)
    frames = frames_of(doc, args)
    if frames > args.max_frames:
        raise InputError(
            f"{args.plan}: the video would have about {frames} frames (makespan "
            f"{float(doc['makespan_s']):.6g} s at {args.fps} fps, time scale {args.time_scale:g}), "
            f"over the limit of {args.max_frames}; raise --max-frames, --time-scale or set --frame-end"
        )
    return doc


def run(args: argparse.Namespace) -> int:
    validation.check_path_text(args.plan, "plan")
    if not Path(args.plan).is_file():
        raise InputError(f"{args.plan}: no such plan file")
    if args.heatmap and Path(args.heatmap).suffix.lower() != ".png":
        raise InputError(f"{args.heatmap}: the heat-map is written as PNG; use a .png file name")
    if args.out and Path(args.out).suffix.lower() != ".avi":
        raise InputError(f"{args.out}: the video is written as AVI; use a .avi file name")
    check_options(args)
    verify_plan(args)
    # The child runs in its own session: Ctrl-C reaches only this process, which then stops the child
    # (Blender's renderer does not stop on SIGINT) and clears its temporary outputs.
    proc = subprocess.Popen(
        child_command(args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=children.die_with_parent,
    )
    report = None
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            if line.startswith("{"):
                report = json.loads(line)
            elif "| Video append" not in line and "| Saved" not in line:
                print(line.rstrip(), flush=True)
        err = proc.stderr.read() if proc.stderr else ""
        code = proc.wait()
    except BaseException:
        _stop(proc, (args.out, args.report, args.blend, args.heatmap))
        raise
    if children.killed_by(code):
        _stop(proc, (args.out, args.report, args.blend, args.heatmap))
        raise PlyteamError(
            f"the Blender simulation was killed ({children.killed_by(code)}) from outside plyteam; "
            "no video written"
        )
    if code == 2:
        msg = next((ln.split("error: ", 1)[1] for ln in err.splitlines() if "error: " in ln), err.strip())
        raise PlyteamError(msg)
    if code != 0 or report is None:
        tail = " | ".join(ln for ln in err.strip().splitlines()[-3:])
        raise PlyteamError(f"the Blender simulation stopped (exit {code}): {tail or 'no output'}")
    for ln in err.splitlines():
        if "warning" in ln:
            print(ln, file=sys.stderr)
    if args.out:
        print(f"video   {Path(args.out).resolve()}")
    rep = args.report or (str(Path(args.out).with_name("simulation.json")) if args.out else None)
    if rep:
        print(f"report  {Path(rep).resolve()}")
    if args.heatmap:
        print(f"heatmap {Path(args.heatmap).resolve()}")
    return 1 if report.get("flagged") else 0


def _stop(proc: subprocess.Popen, outputs: tuple[str | None, ...]) -> None:
    """Kill the Blender child and remove the temporary files it was writing (see core.base.atomic)."""
    proc.kill()
    proc.wait()
    for out in filter(None, outputs):
        target = Path(out)
        for tmp in target.parent.glob(f".{target.name}.*"):
            if tmp.is_dir():  # the parallel render's scratch folder (plyteam_addon.render.farm)
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                tmp.unlink(missing_ok=True)
