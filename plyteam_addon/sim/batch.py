"""Headless simulation entry: ``python -m plyteam.plyteam_addon.sim.batch PLAN.json [options]``.

``plyteam simulate`` runs this in a child process so the core never imports bpy, and so a renderer
abort (no OpenGL) cannot take the command down without a clear message. Also usable directly.
"""

from __future__ import annotations

import argparse
import json
import sys

from ...core.base.errors import PlyteamError
from ...core.cli.commands.simulate import add_sim_options
from ...core.model import sim_options
from ...core.model.report import ContinuousCheck, SelfContact, SimulationReport, write_report
from ...core.model.sim_options import SimOptions


def add_sim_arguments(p: argparse.ArgumentParser) -> None:
    """``plyteam simulate``'s options (one definition, in the core) plus what only a direct run takes."""
    add_sim_options(p, batch=True)
    p.add_argument("--substeps", type=int, default=4, help="motion check evaluations per frame")
    # the jobs of a job-split simulation (core.model.sim_jobs; plyteam simulate --jobs runs them)
    p.add_argument("--cache-dir", help="folder of the plies' cloth caches (PLY.npz): replay them, bake none")
    p.add_argument("--bake-ply", metavar="PLY", help="bake this ply's cloth alone into --cache-dir")
    p.add_argument(
        "--replay", default="", metavar="P1,P2", help="with --bake-ply: the plies under it, from their caches"
    )
    p.add_argument(
        "--no-checks", action="store_true", help="with --cache-dir: render only (a frame range job)"
    )
    p.add_argument(
        "--await-plan-check",
        action="store_true",
        help="publish the outputs only after reading 'ok' on stdin, and (without --program) take the "
        "continuous check of the robots' motion from the next line (plyteam simulate computes both while "
        "this runs)",
    )
    p.add_argument(
        "--program",
        metavar="DIR",
        help="the robots move as the programs in DIR replayed (plyteam export, read back: "
        "core.execution.replay_keys), not as the plan",
    )
    p.add_argument("--override", metavar="R1=50[,R2=80]", help="with --program: speed overrides in percent")
    p.add_argument(
        "--failed-plies",
        default="",
        metavar="P1,P2",
        help="with --cache-dir: plies whose bake jobs failed (no cache), left out of the checks",
    )


def options_from(args: argparse.Namespace) -> SimOptions:
    return sim_options.from_args(args)


def default_report(args: argparse.Namespace) -> str | None:
    if args.report:
        return args.report
    if args.out:
        from pathlib import Path

        return str(Path(args.out).with_name("simulation.json"))
    return None


def ply_table(doc: SimulationReport) -> list[str]:
    """The per-ply verdicts as a console table (what the add-on's operators report too)."""
    acc = doc.acceptance
    head = (
        f"{'ply':<6} {'RMS mm':>7} {'max mm':>7} {'sag mm':>7} {'stretch':>8}  verdict  reason "
        f"(tolerance {acc.placement_tolerance_mm} mm RMS, sag limit {acc.max_sag_mm} mm)"
    )
    lines = [head]
    for p in doc.plies:
        rms, mx = p.deviation_rms_mm, p.deviation_max_mm
        note = "; ".join(p.reasons)
        if p.drape is not None and p.drape.class_defaults_used:
            note = (note + "; " if note else "") + f"class defaults: {', '.join(p.drape.class_defaults_used)}"
        lines.append(
            f"{p.ply:<6} {'-' if rms is None else f'{rms:.1f}':>7} {'-' if mx is None else f'{mx:.1f}':>7} "
            f"{p.sag_mm:>7.1f} {100 * p.gripper_stretch:>7.2f}%  {p.verdict:<7}  {note}"
        )
    for f in doc.failed_plies:
        lines.append(f"{f.ply:<6} {'-':>7} {'-':>7} {'-':>7} {'-':>8}  {f.verdict:<7}  {f.reason}")
    return lines


def self_contact_line(c: SelfContact) -> str:
    """One console line for a self contact (it fails the verdict: docs/simulation.md)."""
    t0, t1 = c.time_s
    return f"self contact: {c.robot} reaches into its own turret/base at {t0}-{t1} s ({', '.join(c.parts_seen[:3])})"


def continuous_lines(c: ContinuousCheck | None) -> list[str]:
    """The continuous check as console lines: the least clearance per pair and where, the safety
    distance, what was not checked; its findings are among the FLAGGED lines."""
    if c is None:
        return []
    lines = [
        f"continuous check ({c.evaluations} evaluations, safety distance {c.safety_distance_mm:g} mm): "
        f"{len(c.collisions)} collisions, {len(c.self_contacts)} self contacts, {len(c.limits)} joint-limit "
        f"violations, {len(c.safety)} ranges below the safety distance"
    ]
    for p in c.clearance:
        lines.append(
            f"clearance {' - '.join(p.between)}: min {p.min_mm:.1f} mm (at least {p.lower_bound_mm:.1f}) at "
            f"{p.time_s:.2f} s ({', '.join(p.parts[:2])})"
        )
    lines += [f"not checked: {u}" for u in c.unchecked]
    return lines


def uncalibrated_line(doc: SimulationReport) -> list[str]:
    """The warning a smoke test's report carries (``--quick``: a coarse cloth)."""
    if doc.cloth_calibrated:
        return []
    return [
        "quick: the cloth is NOT the calibrated one (coarse mesh and solver steps, short settling): "
        "a smoke test of the path; its deviations and verdicts say nothing about the plan"
    ]


def replay_lines(doc: SimulationReport) -> list[str]:
    """A replay's run (``--program``): the robots moved as the programs, not as the plan."""
    r = doc.replay
    if r is None:
        return []
    ov = ", ".join(f"{k} {v:g} %" for k, v in r.override_percent.items())
    waits = ", ".join(f"{k} {w.blocked_s:.2f} s in {w.handshakes}" for k, w in r.waits.items())
    return [
        f"replay of the programs in {r.program} (override {ov}): makespan {r.makespan_s:.2f} s "
        f"(plan {r.plan_makespan_s:.2f} s, {r.longer_percent:+.2f} %), blocked {waits} handshake waits"
    ]


def summary_lines(doc: SimulationReport) -> list[str]:
    s = doc.summary
    lines = (
        uncalibrated_line(doc)
        + replay_lines(doc)
        + ply_table(doc)
        + [
            f"plies simulated: {s.plies}, mean deviation RMS {s.deviation_rms_mm_mean} mm, "
            f"max {s.deviation_max_mm} mm, max sag {s.max_sag_mm} mm, "
            f"breakaways {s.breakaways}, collisions {s.collisions}, "
            f"plies failing {s.plies_failed}"
        ]
    )
    for t in doc.trips:  # two plies per trip: the carried ply while the other is picked
        over = t.carried_above_picked_mm
        lines.append(
            f"trip: {t.carried} carried while {t.picked} is picked, lowest point "
            f"{t.carried_above_table_mm} mm above the table"
            + (f", {over} mm above {t.picked}" if over is not None else f", never over {t.picked}")
            + f", footprint {t.carried_pin_offset_mm} mm off its pad; {t.riding} riding along "
            f"{t.riding_to_tool_mm} mm from the tool at its nearest"
        )
    lines += [self_contact_line(c) for c in doc.self_contacts]
    lines += continuous_lines(doc.continuous)
    lines += [f"FLAGGED: {f}" for f in doc.flagged]
    if not doc.flagged:
        lines.append("checks: ok")
    return lines + uncalibrated_line(doc)


def await_plan_check() -> None:
    """Block until the parent's plan check passed (``ok`` on stdin); anything else, or the parent gone
    (end of stdin), leaves the transaction and so writes nothing."""
    if sys.stdin.readline().strip() != "ok":
        raise PlyteamError("the plan check did not pass; no video written")


def parent_continuous(info) -> ContinuousCheck:
    """The parent's plan check (:func:`await_plan_check`), then its continuous check of the robots'
    motion: one JSON line ``{"continuous": <the check>, "cpu_s": <its CPU seconds>}`` on stdin. The parent
    keys the same plan, plies and options as this scene (``core.cli.commands.simulate.continuous_beside``);
    a missing or bad line leaves the transaction, nothing written."""
    await_plan_check()
    line = sys.stdin.readline()
    try:
        doc = json.loads(line)
        found = ContinuousCheck.from_json(doc["continuous"])
        cpu = float(doc["cpu_s"])
    except (ValueError, KeyError, TypeError):
        raise PlyteamError("the parent's continuous check did not arrive; no video written") from None
    info.timings["continuous_check_cpu_s"] = cpu
    info.timings["continuous_check_in"] = "parent"
    return found


def _refused(exc: PlyteamError, where: str = "") -> int:
    """The child's one line for bad input or a failed stage (the parent passes it on), exit 2."""
    print(f"plyteam simulate: error: {where}{exc}", file=sys.stderr)
    return 2


def _interrupted(what: str) -> int:
    print(f"plyteam simulate: interrupted; {what}", file=sys.stderr)
    return 2


def run(argv: list[str]) -> int:
    p = argparse.ArgumentParser(prog="plyteam-simulate", description=__doc__)
    p.add_argument("plan")
    add_sim_arguments(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON on the last line")
    args = p.parse_args(argv)
    if args.program is None and args.override is not None:
        print("plyteam simulate: error: --override needs --program DIR", file=sys.stderr)
        return 2
    if args.program is not None and (args.robots_only or args.bake_ply or args.no_checks or args.cache_dir):
        print(
            "plyteam simulate: error: --program replays the programs in the whole simulation only "
            "(not with --robots-only, --bake-ply, --no-checks or --cache-dir)",
            file=sys.stderr,
        )
        return 2
    if args.robots_only:
        return run_motion(args)
    if args.bake_ply:
        return run_bake_job(args)
    if args.no_checks:
        return run_render_job(args)
    try:
        from .pipeline import simulate

        opts = options_from(args)
        motion = None
        if args.program is not None:
            from pathlib import Path

            from ...core.execution import replay_keys, replayed

            motion = replay_keys.load(
                Path(args.plan), Path(args.program), replayed.parse_override(args.override)
            )
            for line in replayed.summary_lines(motion.replay):
                print(line, flush=True)

        def progress(f: float, msg: str) -> None:
            print(f"[{100 * f:5.1f}%] {msg}", flush=True)

        from ...core.base import atomic, validation

        with (
            validation.allowed_paths(args.allow_path),
            atomic.transaction(),
        ):  # video, report, .blend: all or none
            doc = simulate(
                args.plan,
                out_video=args.out,
                report=default_report(args),
                blend=args.blend,
                options=opts,
                progress=progress,
                heatmap=args.heatmap,
                cache_dir=args.cache_dir,
                failed=tuple(p for p in args.failed_plies.split(",") if p),
                replay=motion,
                continuous=parent_continuous if args.await_plan_check and motion is None else None,
            )
            if args.await_plan_check and motion is not None:
                await_plan_check()
    except PlyteamError as exc:
        return _refused(exc)
    except KeyboardInterrupt:
        return _interrupted("no video written")
    for line in summary_lines(doc):
        print(line)
    if args.json:
        print(json.dumps(doc.to_json()))
    return 0


def run_render_job(args: argparse.Namespace) -> int:
    """``--no-checks --cache-dir DIR --out VIDEO``: a render job over the plies' caches; the video as JSON."""
    try:
        if not (args.cache_dir and args.out):
            raise PlyteamError("--no-checks (a render job) needs --cache-dir and --out")
        from ...core.base import atomic, validation
        from .pipeline import render_from_caches

        with validation.allowed_paths(args.allow_path), atomic.transaction():
            video = render_from_caches(args.plan, args.out, args.cache_dir, options_from(args))
    except PlyteamError as exc:
        return _refused(exc)
    except KeyboardInterrupt:
        return _interrupted("no video written")
    print(json.dumps({"video": video}))
    return 0


def run_bake_job(args: argparse.Namespace) -> int:
    """``--bake-ply PLY --cache-dir DIR``: one ply's bake job; its timings as JSON on the last line."""
    try:
        if not args.cache_dir:
            raise PlyteamError("--bake-ply needs --cache-dir (where the caches are read and written)")
        from ...core.base import validation
        from .caches import load
        from .pipeline import bake_ply

        replayed = tuple(p for p in args.replay.split(",") if p)
        with validation.allowed_paths(args.allow_path):
            path = bake_ply(args.plan, args.bake_ply, args.cache_dir, replayed, options_from(args))
        timings = load(path)[3]
    except PlyteamError as exc:
        return _refused(exc, f"ply {args.bake_ply}: ")
    except KeyboardInterrupt:
        return _interrupted(f"ply {args.bake_ply} not baked")
    print(json.dumps({"ply": args.bake_ply, "cache": str(path), "timings_s": timings}))
    return 0


def run_motion(args: argparse.Namespace) -> int:
    """``--robots-only``: the motion check (plyteam_addon.sim.motion_check); the report as JSON on the last line."""
    try:
        if args.substeps < 1:
            raise PlyteamError(f"--substeps {args.substeps}: must be at least 1")
        from ...core.base import validation
        from .motion_check import motion_check

        with validation.allowed_paths(args.allow_path):
            doc = motion_check(args.plan, options_from(args), args.substeps)
        if args.report:
            write_report(args.report, doc)
    except PlyteamError as exc:
        return _refused(exc)
    n = len(doc.collisions)
    print(f"motion check: {doc.samples} samples every {doc.sample_s:g} s, {n} collision range(s)")
    for c in doc.collisions:
        a, b = c.time_s
        print(f"collision {' / '.join(c.between)} {a}-{b} s: {', '.join(c.parts_seen[:4])}")
    for c in doc.self_contacts:
        print(self_contact_line(c))
    for line in continuous_lines(doc.continuous) + [f"FLAGGED: {f}" for f in doc.flagged]:
        print(line)
    print(json.dumps(doc.to_json()))
    return 0


if __name__ == "__main__":
    sys.exit(run(sys.argv[1:]))
