"""The export as one function: plan -> programs -> files, every KRL file checked, the written programs
read back and replayed before the command succeeds (docs/execution.md)."""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..base import atomic
from ..base.errors import InputError
from ..inputs.cell import load_cell
from ..model.kinds import MotionOutcome
from ..model.plan import Plan, read_plan
from ..robot.catalogue import MODELS
from . import krl, outputs, parse, program, replay


def check_cell(plan: Plan, cell, where: str) -> None:
    """The plan must be of this cell: every robot, and every gripper on the robot the plan gives it; and
    every robot must name its real arm and I/O map, checked before any motion is computed."""
    for rid in plan.robots:
        try:
            robot = cell.robot(rid)
        except KeyError:
            raise InputError(
                f"{where}: robot {rid} of the plan is not in the cell {cell.path} (a plan from another cell?)"
            ) from None
        if robot.model is None:
            names = [json.dumps(k) for k in MODELS]
            raise InputError(
                f"{where}: robot {rid} names no model in the cell {cell.path}: a robot program needs the real "
                f'arm; add "model": {" or ".join(names)} (or a URDF, docs/robots.md) to its entry, and re-plan'
            )
        if robot.io is None:
            raise InputError(
                f"{where}: robot {rid} has no io map in the cell {cell.path} (docs/cell.md, I/O map)"
            )
    for a in plan.actions:
        for g in a.grippers:
            try:
                owner = cell.robot_of_gripper(g)
            except KeyError:
                raise InputError(
                    f"{where}: gripper {g} ({a.kind} of ply {a.ply}) is not in the cell {cell.path} (a plan from another cell?)"
                ) from None
            if owner.id not in a.robots:
                raise InputError(
                    f"{where}: gripper {g} is on robot {owner.id} in the cell {cell.path}, not on {', '.join(a.robots)} as in the plan"
                )


def motion_warning(plan: Plan, where: str, force: bool) -> str | None:
    m = plan.checks.motion if plan.checks is not None else None
    if m is not None and m.verified is True and m.outcome is MotionOutcome.CLEAN:
        return None
    outcome = "missing" if m is None else str(m.outcome)
    why = f"the plan's motion check is not clean (checks.motion: outcome {outcome!r})"
    if not force:
        raise InputError(f"{where}: {why}; plan with --verify, or export with --force")
    return f"NOT FOR A REAL CELL: {why}; exported with --force"


def checked_by_its_loop(plan: Plan) -> bool:
    """Whether the plan's own verify loop ran this same continuous check on its motion, acting on every
    finding the export refuses, and ended clean: its record names the continuous check's method and
    counts joint-limit findings (the loop does since it acts on them), and ``checks.motion`` is clean."""
    from ..checks.clearance.check import METHOD

    record = plan.planner.verify or {}
    m = plan.checks.motion if plan.checks is not None else None
    clean = m is not None and m.verified is True and m.outcome is MotionOutcome.CLEAN
    return clean and record.get("check") == METHOD and record.get("limits") == 0


def continuous_finding(plan: Plan, layout, forced_unclean: bool, phases: dict | None = None) -> str | None:
    """Why the plan's motion, as the simulation keys it, fails the continuous check (``core.checks.
    clearance.verdicts``: a collision, a self contact, a joint range or speed of the rig's keys beyond the
    arm model, or a clearance below the cell's safety distance), naming the first finding; None: it
    passes. The verify loop acts on the same findings (core.planning.verify), but a plan made with
    --no-verify, by the Blender check (no joint limits) or by an older plyteam may still fail here.

    Not run again where it cannot add anything (its CPU and memory grow with the plan's length: minutes
    and gigabytes at 120 plies): for a plan its own loop checked clean the same way
    (:func:`checked_by_its_loop`), and ``forced_unclean``: under ``--force`` for a plan whose motion check
    is not clean (its files already carry the warning)."""
    if checked_by_its_loop(plan) or forced_unclean:
        return None
    from ..checks.clearance import verdicts

    found = verdicts.plan_motion(layout, phases=phases)
    if found.ok:
        return None
    return f"the plan's motion fails the continuous check ({len(found.flags)} findings): {found.flags[0]}"


def copy_folder(src: Path, dst: Path) -> None:
    """Every file of ``src`` into ``dst`` through the output transaction, each moved where ``src`` is on
    the same file system (a rename, not a copy of the 120-ply bag's 100 MB; ``src`` is a scratch folder
    it empties), else copied; either way the file then reads 0644, as every output does."""
    for f in sorted(src.rglob("*")):
        if f.is_file():
            with atomic.atomic_path(dst / f.relative_to(src)) as tmp:
                try:
                    os.replace(f, tmp)
                except OSError:  # another file system (EXDEV): copied
                    shutil.copyfile(f, tmp)
                os.chmod(tmp, 0o644)


#: how a robot's program is laid out in files: ``auto`` one .src/.dat pair while it is within the KRL
#: line budget, else one module a trip; ``trip`` always one module a trip; ``none`` never split
SPLITS = ("auto", "trip", "none")


def laid_out(prog: program.Program, plan: Plan, name: str, split: str) -> program.Program:
    """The program split into one module a trip where ``split`` asks for it (docs/execution.md)."""
    if split == "none" or split == "auto" and krl.src_line_count(prog, name) <= krl.LINE_BUDGET:
        return prog
    return program.split(prog, program.trip_starts(plan, prog.robot), krl.module_name(prog.robot))


@contextlib.contextmanager
def young_collections_only() -> Iterator[None]:
    """The cyclic garbage collector's young generations only, while the block runs: a full collection
    walks every object alive, and an export holds millions (the keys' arrays, the steps, the points),
    seven full collections a 120-ply export, 2.5 s of its CPU. Its cycles die young (the young
    collections take them; the peak memory grows by some 50 MB); the thresholds are restored after."""
    thresholds = gc.get_threshold()
    gc.set_threshold(thresholds[0], thresholds[1], 1_000_000)
    try:
        yield
    finally:
        gc.set_threshold(*thresholds)


def export(
    plan_path: Path,
    out: Path,
    fmts: tuple[str, ...],
    force: bool,
    cell_path: Path | None = None,
    split: str = "auto",
) -> list[str]:
    """Every file of the plan's programs in ``out``, checked, read back and replayed (the module's
    docstring), and the lines the command prints."""
    with young_collections_only():
        return _export(plan_path, out, fmts, force, cell_path, split)


def _export(
    plan_path: Path, out: Path, fmts: tuple[str, ...], force: bool, cell_path: Path | None, split: str
) -> list[str]:
    from ..model.sim_options import SimOptions
    from ..motion.layout import load_layout
    from ..motion.timeline import action_phases, robot_waypoints
    from ..motion.trajectory import Trajectory

    where = str(plan_path)
    if split not in SPLITS:
        raise InputError(f"--split {split!r}: one of {', '.join(SPLITS)}")
    plan = read_plan(plan_path)
    cell = load_cell(cell_path or plan.resolve(plan_path, "cell"))
    check_cell(plan, cell, where)
    warning = motion_warning(plan, where, force)
    layout = load_layout(plan_path, cloth=False, cell_path=cell_path, plan=plan)
    phases = action_phases(layout)  # the check and the programs key the same plan's phases
    key_s = program.KEY_S
    wps = robot_waypoints(layout, SimOptions().settle_s, key_s, phases)
    trajs = {r.id: Trajectory.of(r, wps[r.id], 1.0 / key_s, 1.0) for r in layout.robots}
    progs = program.build(
        {r.id: r for r in cell.robots}, trajs, wps, where, warning, key_s, program.team_spans(plan)
    )
    verdicts = [v for p in progs.values() for v in program.limit_verdicts(p)]
    whys = []
    if verdicts:
        first = min(verdicts, key=lambda v: v.t)
        whys.append(
            f"the plan's motion is beyond the arm's limits ({len(verdicts)} segments or points): {first}"
        )
    found = continuous_finding(plan, layout, force and warning is not None, phases)
    if found:
        whys.append(found)
    if whys:  # one line naming the programs' first limit verdict and the continuous check's first finding
        why = "; ".join(whys)
        if not force:
            raise InputError(f"{where}: {why}; re-plan it, or export with --force")
        warning = f"{warning}; {why}" if warning else f"NOT FOR A REAL CELL: {why}; exported with --force"
    if any(p.warning != warning for p in progs.values()):
        progs = {rid: dataclasses.replace(p, warning=warning) for rid, p in progs.items()}
    name = str(plan.name or plan_path.stem)
    lines = []
    before = {rid: len(p.points) for rid, p in progs.items()}
    progs = {rid: laid_out(program.merged(p), plan, name, split) for rid, p in progs.items()}
    texts, owner = {}, {}
    for rid, p in progs.items():
        texts[rid] = krl.files(p, name)
        krl.checked_files(texts[rid], p)
        for fname in texts[rid]:
            if owner.setdefault(fname.upper(), rid) != rid:  # KSS names are case-insensitive
                raise InputError(f"{where}: robots {owner[fname.upper()]} and {rid} would both write {fname}")
    # the files are read back and replayed: what is run is what was written
    with tempfile.TemporaryDirectory(prefix="plyteam-export-") as tmp:
        for files in texts.values():
            for fname, text in files.items():
                (Path(tmp) / fname).write_text(text, encoding="utf-8")
        read = parse.read_programs(Path(tmp))
        runs = replay.run(read)
        end = replay.makespan(runs)
        samples = {rid: replay.trajectory(read[rid], runs[rid], end) for rid in read}
        if "krl" in fmts:
            for files in texts.values():
                for fname, text in files.items():
                    atomic.write_text(out / fname, text)
        if "csv" in fmts:
            for rid, (times, axes) in samples.items():
                vac = outputs.vacuum_states(times, runs[rid].outputs, sorted(read[rid].io.grippers))
                atomic.write_text(
                    out / f"{krl.module_name(rid)}.csv", outputs.csv_text(times, axes, vac, warning)
                )
        if "rosbag" in fmts:
            bag = Path(tmp) / "bag"
            outputs.write_bag(bag, {rid: (*samples[rid], runs[rid].outputs) for rid in read}, warning)
            copy_folder(bag, out / "rosbag")
    plan_end = float(plan.makespan_s)
    dev = deviation(trajs, samples)
    lines.append(f"exported {', '.join(fmts)} for {', '.join(progs)} to {out}")
    lines.append(
        f"replay at 100 %: makespan {end:.2f} s (plan {plan_end:.2f} s, {100 * (end / plan_end - 1):+.2f} %), "
        f"{sum(len(r.waits) for r in runs.values())} handshake waits, joints within {dev:.4f} deg of the "
        f"plan's motion, cycle {program.CYCLE_S * 1000:g} ms, {sum(len(t[0]) for t in samples.values())} samples"
    )
    for rid, p in progs.items():
        longest = max(len(t.splitlines()) for t in texts[rid].values())
        layout_of = (
            f"{len(p.parts)} module{'s' * (len(p.parts) != 1)} (one a trip)" if p.parts else "one module"
        )
        lines.append(
            f"KRL {rid}: {len(p.points)} points ({before[rid]} keys moved, merged within "
            f"{program.MERGE_TOL:g} deg/mm), {layout_of}, the longest file {longest} lines "
            f"(budget {krl.LINE_BUDGET})"
        )
    corner = max(program.corner_deviation(p) for p in progs.values())
    lines.append(
        f"joint limits: {len(verdicts)} segments or points beyond them; a controller rounding the "
        f"points at full acceleration leaves them by up to {corner:.3f} deg (or mm on E1)"
    )
    if warning:
        lines.append(f"warning: {warning}")
    return lines


def deviation(trajs: dict, samples: dict[str, tuple[np.ndarray, np.ndarray]]) -> float:
    """The largest difference (deg, A1..A6) between the replay's samples and the plan's motion (the
    trajectory the programs were made from) at the same instants."""
    worst = 0.0
    for rid, (times, axes) in samples.items():
        tr = trajs[rid]
        keys = program.axes_of(tr)
        plan = np.column_stack([np.interp(times, tr.times, keys[:, j]) for j in range(6)])
        worst = max(worst, float(np.abs(plan - axes[:, :6]).max()))
    return worst
