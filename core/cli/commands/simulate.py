"""``plyteam simulate PLAN.json``: build, simulate, check and render the plan in Blender (bpy).

The core never imports bpy: the simulation runs in a child Python (``plyteam.plyteam_addon.sim.batch``),
which also keeps a renderer abort from killing this command without a clear message. Exit 0 = every ply within the cell's
acceptance limits and nothing collided, 1 = the simulation flagged a ply or a collision (per-ply table
on stdout), 2 = bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import contextvars
import json
import math
import shutil
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from ...base import children, validation
from ...base.errors import InputError, PlyteamError
from ...model import sim_options
from ...model.report import SimulationReport, simulation_from_json
from . import COMMANDS

if TYPE_CHECKING:
    from ...model.plan import Plan

#: Default ceiling of video frames (about 1 h 40 min of Workbench rendering at 0.3 s/frame); a plan
#: whose video would be longer is refused unless ``--max-frames`` raises it.
MAX_FRAMES = 20_000

HELP = COMMANDS["simulate"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plan", help="plan JSON (plyteam.plan/2; version 1 is read too)")
    add_sim_options(p)
    p.add_argument(
        "--jobs",
        action="store_true",
        help="one bake job per ply, the checks and render ranges as jobs on Dask distributed: a LocalCluster "
        "of --workers processes (default: the cores) unless --scheduler is given (docs/simulation.md)",
    )
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run the jobs on this Dask scheduler (tcp://HOST:8786); implies --jobs",
    )
    p.add_argument(
        "--program",
        metavar="DIR",
        help="the robots move as the programs in DIR replayed (plyteam export: the KRL read back, not "
        "the plan): the Blender simulation with its checks, or with --no-blender (or without bpy) the "
        "core clearance check of the replay alone (docs/execution.md)",
    )
    p.add_argument(
        "--override",
        metavar="R1=50[,R2=80]",
        help="with --program: a robot's speed override in percent (1..100, default 100)",
    )
    p.add_argument(
        "--no-blender",
        action="store_true",
        help="with --program: the fast check, no scene: the replay's continuous clearance check in this process",
    )


def add_sim_options(p: argparse.ArgumentParser, batch: bool = False) -> None:
    """The simulation options (one definition: :mod:`core.model.sim_options`) and the outputs, shared
    with the batch entry (``plyteam_addon.sim.batch``, ``batch=True``) that runs them."""
    p.add_argument("--out", help="video to write (.avi)")
    p.add_argument("--report", help="simulation.json (default: next to the video)")
    p.add_argument("--blend", help="save the baked scene as a .blend")
    p.add_argument(
        "--heatmap", help="PNG of the settled lay-up coloured by deviation (top and side view, per-ply bars)"
    )
    sim_options.add_arguments(p, batch=batch)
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
    """The batch child's command line: the plan, the outputs and every simulation option as given."""
    cmd = [sys.executable, "-m", "plyteam.plyteam_addon.sim.batch", str(Path(args.plan).resolve()), "--json"]
    for flag, value in (("--out", args.out), ("--report", args.report), ("--blend", args.blend)):
        if value is not None:
            cmd += [flag, str(value)]
    if args.heatmap is not None:
        cmd += ["--heatmap", str(args.heatmap)]
    for d in args.allow_path:
        cmd += ["--allow-path", str(Path(d).resolve())]
    if getattr(args, "program", None) is not None:
        cmd += ["--program", str(Path(args.program).resolve())]
        if args.override is not None:
            cmd += ["--override", args.override]
    return cmd + sim_options.child_argv(args)


def check_options(args: argparse.Namespace) -> None:
    """Option values in their ranges (argparse takes 'nan' and negative numbers as given)."""
    sim_options.check_args(args)
    if not 1 <= args.max_frames <= 10_000_000:
        raise InputError(f"--max-frames {args.max_frames}: must be an integer in 1..10000000")


def frames_of(plan: Plan, args: argparse.Namespace) -> int:
    """Upper estimate of the video's frames: the plan's span at ``--fps``/``--time-scale`` plus settling."""
    start = args.frame_start or 1
    if args.frame_end is not None:
        return max(0, args.frame_end - start + 1)
    return int(math.ceil(float(plan.makespan_s) * args.fps / args.time_scale)) + 60 - (start - 1)


def verify_plan(args: argparse.Namespace) -> Plan:
    """Schema, the independent schedule check against the plan's plybook and cell, and the frame limit;
    the typed plan."""
    from ...checks.plan_check import verify
    from ...model.plan import read_plan

    plan = read_plan(args.plan)
    with validation.allowed_paths(args.allow_path):
        verify(plan, args.plan, cloth=True)
    frames = frames_of(plan, args)
    if frames > args.max_frames:
        raise InputError(
            f"{args.plan}: the video would have about {frames} frames (makespan "
            f"{float(plan.makespan_s):.6g} s at {args.fps} fps, time scale {args.time_scale:g}), "
            f"over the limit of {args.max_frames}; raise --max-frames, --time-scale or set --frame-end"
        )
    return plan


def run(args: argparse.Namespace) -> int:
    validation.check_path_text(args.plan, "plan")
    if not Path(args.plan).is_file():
        raise InputError(f"{args.plan}: no such plan file")
    if getattr(args, "program", None) is not None:
        blender = _replay_in_blender(args)
        if blender is not None:
            print(f"--program: {blender}; the replay's clearance check alone, no scene", flush=True)
            return run_program(args)
    elif getattr(args, "override", None) is not None:
        raise InputError("--override needs --program DIR (it is a speed override of the robot programs)")
    elif getattr(args, "no_blender", False):
        raise InputError("--no-blender needs --program DIR (the plan's simulation is the Blender one)")
    if args.heatmap and Path(args.heatmap).suffix.lower() != ".png":
        raise InputError(f"{args.heatmap}: the heat-map is written as PNG; use a .png file name")
    if args.out and Path(args.out).suffix.lower() != ".avi":
        raise InputError(f"{args.out}: the video is written as AVI; use a .avi file name")
    check_options(args)
    jobs = getattr(args, "jobs", False) or getattr(args, "scheduler", None)
    # the smoke test checks the plan while its child starts Blender (check_beside)
    beside = getattr(args, "quick", False) and not jobs
    if not beside:
        verify_plan(args)
    if jobs:
        from .simulate_jobs import run as run_jobs

        return run_jobs(args, lambda line: print(line, flush=True))
    # The child runs in its own session: Ctrl-C reaches only this process, which then stops the child
    # (Blender's renderer does not stop on SIGINT) and clears its temporary outputs.
    proc = subprocess.Popen(
        child_command(args) + ["--await-plan-check"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
        preexec_fn=children.die_with_parent,
    )
    # the checks run in a thread of this process while this one relays the child's lines (so a child
    # that prints while a long check runs never blocks on a full pipe); a check's failure stops the child
    beside_thread, failed = in_thread(
        lambda: check_beside(proc, args, plan_check=beside, continuous=getattr(args, "program", None) is None)
    )
    report = None
    assert proc.stdout is not None
    try:
        for line in proc.stdout:
            if line.startswith("{"):
                report = simulation_from_json(json.loads(line), "the simulation child's report")
            elif "| Video append" not in line and "| Saved" not in line:
                print(line.rstrip(), flush=True)
        err = proc.stderr.read() if proc.stderr else ""
        code = proc.wait()
        beside_thread.join()
    except BaseException:
        _stop(proc, (args.out, args.report, args.blend, args.heatmap))
        raise
    if failed:
        raise failed[0]
    if children.killed_by(code):
        _stop(proc, (args.out, args.report, args.blend, args.heatmap))
        raise PlyteamError(
            f"the Blender simulation was killed ({children.killed_by(code)}) from outside plyteam; "
            "no video written"
        )
    failure = child_failure(code, err, report)
    if failure is not None:
        raise failure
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
    assert report is not None  # child_failure: a child that succeeded printed its report
    return 0 if report.ok else 1


def in_thread(fn: Callable[[], None]) -> tuple[threading.Thread, list[BaseException]]:
    """``fn`` started in a daemon thread that runs in a copy of this context (the ``--allow-path``
    folders and the output transaction are context variables, which a new thread would not see), and
    the list its exception lands in."""
    failed: list[BaseException] = []
    ctx = contextvars.copy_context()

    def run() -> None:
        try:
            ctx.run(fn)
        except BaseException as exc:
            failed.append(exc)

    thread = threading.Thread(target=run, name="plyteam-checks", daemon=True)
    thread.start()
    return thread, failed


def check_beside(
    proc: subprocess.Popen, args: argparse.Namespace, plan_check: bool, continuous: bool
) -> None:
    """The checks that need no scene run here while the child imports Blender and simulates: the plan
    check (``plan_check``: ``--quick``; otherwise it ran before the child started), then ``ok`` to the
    child, which publishes its outputs only once it reads it (a plan the check refuses: the child is
    stopped, nothing is written, the check's one line is the error, as without ``--quick``); then
    (``continuous``: not a replay of programs) the continuous check of the robots' motion, which the
    child merges into its report after its render instead of computing it after its bake."""
    assert proc.stdin is not None
    try:
        if plan_check:
            verify_plan(args)
        _tell(proc, "ok")
        if continuous:
            _tell(proc, continuous_beside(args))
    except BaseException:
        _stop(proc, (args.out, args.report, args.blend, args.heatmap))
        raise
    with contextlib.suppress(OSError):  # the child already stopped: its own failure is reported below
        proc.stdin.close()


def _tell(proc: subprocess.Popen, line: str) -> None:
    """One line to the child; a child already stopped is reported by its exit, below."""
    assert proc.stdin is not None
    with contextlib.suppress(OSError):
        proc.stdin.write(line + "\n")
        proc.stdin.flush()


def continuous_beside(args: argparse.Namespace) -> str:
    """The continuous clearance check and joint limits of the plan's robot motion as the child's scene
    keys it (the same plies, ply meshes and frames: the child's effective options; the cloth plays no
    part in it), as the one JSON line the child reads (``plyteam_addon.sim.batch.parent_continuous``)."""
    import time

    from ...checks.clearance import verdicts
    from ...motion.layout import load_layout

    opts = sim_options.from_args(args).effective()
    cpu = time.process_time()
    layout = load_layout(args.plan, opts.max_plies, opts.ply_resolution_mm, cloth=False)
    if not layout.plies:
        raise InputError(f"{args.plan}: the plan places no plies")
    found = verdicts.plan_motion(layout, opts)
    return json.dumps({"continuous": found.to_json(), "cpu_s": round(time.process_time() - cpu, 3)})


def _replay_in_blender(args: argparse.Namespace) -> str | None:
    """Why ``--program`` runs without Blender (None: it runs in the Blender child). The programs are
    read back and replayed here first, so a bad folder or override is one line before Blender starts."""
    import importlib.util

    from ...execution import replayed

    if getattr(args, "no_blender", False):
        return "--no-blender"
    if importlib.util.find_spec("bpy") is None:
        return "bpy is not installed"
    if getattr(args, "jobs", False) or getattr(args, "scheduler", None):
        raise InputError("--program replays the programs in one simulation child: --jobs is not built for it")
    validation.check_path_text(args.program, "program folder")
    replayed.read_and_run(Path(args.plan), Path(args.program), replayed.parse_override(args.override))
    return None


def run_program(args: argparse.Namespace) -> int:
    """``--program DIR --no-blender`` (or no bpy): the programs read back, replayed and checked in this
    process, no scene (the fast check). Exit 1 on a collision or self contact of the replay."""
    from ...execution import replayed

    unused = [f for f, v in (("--out", args.out), ("--blend", args.blend), ("--heatmap", args.heatmap)) if v]
    if unused or getattr(args, "jobs", False) or getattr(args, "scheduler", None):
        raise InputError(
            f"--program without Blender replays no scene: {', '.join(unused) or '--jobs'} is not built for it"
        )
    validation.check_path_text(args.program, "program folder")
    outcome = replayed.simulate_program(
        Path(args.plan), Path(args.program), replayed.parse_override(args.override)
    )
    for line in outcome.lines:
        print(line, flush=True)
    return 1 if outcome.collisions or outcome.self_contacts else 0


def child_failure(code: int, err: str, report: SimulationReport | None) -> PlyteamError | None:
    """How a finished batch child failed (None: it succeeded): its own one-line error on exit 2, else
    the exit code and the tail of its stderr (``plyteam simulate`` and the add-on read it alike)."""
    if code == 2:
        msg = next((ln.split("error: ", 1)[1] for ln in err.splitlines() if "error: " in ln), err.strip())
        return PlyteamError(msg or "bad input")
    if code != 0 or report is None:
        tail = " | ".join(ln for ln in err.strip().splitlines()[-3:])
        return PlyteamError(f"the Blender simulation stopped (exit {code}): {tail or 'no output'}")
    return None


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
