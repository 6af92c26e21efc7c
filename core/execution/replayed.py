"""``plyteam simulate PLAN --program DIR``: the written programs, parsed back and replayed, checked for
clearance on the replay's motion instead of the plan's (docs/execution.md).

The programs carry the arm (A1..A6, E1) but not the rig's other channels (the bar's spread, each
gripper's place on the flange and each snake's bend: no output drives them, docs/execution.md). Those
are taken from the plan's trajectory at the *plan time* the program has reached: a move of the program
is one key interval of the plan (its ``TIME_BLOCK PART``), a dwell its process time, a handshake wait
none. So the replay's joints are the program's, and its grippers follow the program's progress, not the
wall clock: with one robot slowed by its override, its bar spreads when its own arm gets there.

The checks are the continuous clearance check's (``core.checks.clearance``: the rig's boxes of
``core.motion.rig``, conservative advancement) on these trajectories.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis import arm_model
from ..base.errors import InputError
from ..inputs.cell import Cell, load_cell
from ..model.plan import Plan, read_plan
from ..motion.kinematics import rig_of_kuka
from ..motion.layout import Layout
from ..motion.trajectory import Trajectory
from . import export, parse, program, replay

#: how far (deg, mm) a program's frame or machine data may be from the cell's (the .dat's 4 decimals)
FRAME_TOL = 1e-3
#: how far (s) a program's timing may be from the plan's keys (the .src's 6 decimals, summed)
TIME_TOL = 1e-3


@dataclass(frozen=True)
class Anchor:
    """The replay at ``t`` (s) has reached plan time ``plan_t`` with the axes ``axes`` (A1..A6 deg, E1 mm)."""

    t: float
    plan_t: float
    axes: np.ndarray


def match_cell(progs: dict[str, program.Program], plan: Plan, cell: Cell, folder: Path) -> None:
    """Every robot of the plan has a program, made for this cell's robot: its model, E1, I/O map and
    frames; else one line naming the program and what differs (a program of another cell)."""
    missing = [rid for rid in plan.robots if rid not in progs]
    if missing:
        raise InputError(f"{folder}: no program for robot {', '.join(missing)} of the plan")
    for rid, p in progs.items():
        where = f"{folder}/{program_file(rid)}"
        try:
            robot = cell.robot(rid)
        except KeyError:
            raise InputError(
                f"{where}: robot {rid} is not in the cell {cell.path} (another cell's program?)"
            ) from None
        if robot.model is None or robot.io is None:
            raise InputError(f"{where}: robot {rid} names no model or io map in the cell {cell.path}")
        b0 = arm_model.base_frame(robot, 0.0)
        e1_dir = b0[:3, :3].T @ np.asarray(robot.axis.direction, float)
        t = robot.track
        diffs = {
            "model": (p.model.name, robot.model.name, p.model.name == robot.model.name),
            "E1 range, speed and acceleration": (
                (p.track.min_mm, p.track.max_mm, p.track.speed_mm_s, p.track.accel_mm_s2),
                (t.min_mm, t.max_mm, t.speed_mm_s, t.accel_mm_s2),
                np.allclose(
                    (p.track.min_mm, p.track.max_mm, p.track.speed_mm_s, p.track.accel_mm_s2),
                    (t.min_mm, t.max_mm, t.speed_mm_s, t.accel_mm_s2),
                    atol=FRAME_TOL,
                ),
            ),
            "I/O map": (p.io, robot.io, _io_key(p.io) == _io_key(robot.io)),
            "BASE_CELL": (
                p.base,
                program.frame_of(np.linalg.inv(b0)),
                _same_frame(p.base, program.frame_of(np.linalg.inv(b0))),
            ),
            "E1 direction": (p.e1_dir, tuple(e1_dir), np.allclose(p.e1_dir, e1_dir, atol=1e-6)),
        }
        for what, (got, want, same) in diffs.items():
            if not same:
                raise InputError(
                    f"{where}: the program's {what} is not the cell's ({_show(got)} against {_show(want)} "
                    f"in {cell.path}): a program of another cell"
                )


def program_file(rid: str) -> str:
    from .krl import module_name

    return f"{module_name(rid)}.dat"


def _io_key(io) -> tuple:
    return (
        tuple(sorted(io.grippers.items())),
        (io.progress_out.first, io.progress_out.last),
        tuple(sorted((k, (v.first, v.last)) for k, v in io.peer_progress_in.items())),
    )


def _same_frame(a, b) -> bool:
    return bool(np.allclose(program.matrix_of(a), program.matrix_of(b), atol=FRAME_TOL))


def _show(v) -> str:
    if isinstance(v, tuple) and all(isinstance(x, float) for x in v):
        return "(" + ", ".join(f"{x:g}" for x in v) + ")"
    return str(v)


def anchors(prog: program.Program, run: replay.RobotRun) -> list[Anchor]:
    """The replay's time against the plan's: at each segment's start and end (a move advances plan time
    by its part, a dwell by its seconds, a wait not at all). Plan time 0 is the start."""
    timed = [s for s in prog.steps if isinstance(s, program.Move | program.Dwell)]
    if len(timed) != len(run.segments):
        raise AssertionError("the replay's segments are the program's moves and dwells")
    out = [Anchor(0.0, 0.0, np.asarray(prog.start, float))]
    plan_t = 0.0
    for s, seg in zip(timed, run.segments, strict=True):
        if seg.t0 > out[-1].t + 1e-12:  # a handshake wait: the clock runs, the plan does not
            out.append(Anchor(seg.t0, plan_t, seg.start))
        plan_t += s.seconds
        out.append(Anchor(seg.t1, plan_t, seg.end))
    return out


def replayed_trajectory(
    prog: program.Program, run: replay.RobotRun, plan: Trajectory, where: str
) -> tuple[Trajectory, float]:
    """The robot's motion as the replay moves it: keys at every anchor and at every plan key inside a
    dwell; the arm from the program, the grippers' channels from the plan at the plan time reached.
    Also the largest difference (deg or mm) of the program's points from the plan's at the same key."""
    a = anchors(prog, run)
    if abs(a[-1].plan_t - (plan.times[-1] - plan.times[0])) > TIME_TOL * max(1.0, len(a) / 1000):
        raise InputError(
            f"{where}: the program runs {a[-1].plan_t:.3f} s of plan time, the plan's motion of robot "
            f"{prog.robot} {plan.times[-1] - plan.times[0]:.3f} s: the programs were not exported from this plan"
        )
    ts, ss, qs = [a[0].t], [a[0].plan_t], [a[0].axes]
    rel = plan.times - plan.times[0]
    for prev, nxt in zip(a, a[1:], strict=False):
        if nxt.plan_t > prev.plan_t:  # plan keys strictly inside: the grippers' channels bend there
            inner = rel[(rel > prev.plan_t + 1e-9) & (rel < nxt.plan_t - 1e-9)]
            u = (inner - prev.plan_t) / (nxt.plan_t - prev.plan_t)
            for x, ui in zip(inner, u, strict=True):
                ts.append(prev.t + ui * (nxt.t - prev.t))
                ss.append(float(x))
                qs.append(prev.axes + ui * (nxt.axes - prev.axes))
        ts.append(nxt.t)
        ss.append(nxt.plan_t)
        qs.append(nxt.axes)
    times, plan_s, axes = np.array(ts), np.array(ss), np.array(qs)
    # the program's points against the plan's at the same plan time (the .dat's rounding: 5e-5)
    want = program.axes_of(plan)
    at = np.clip(np.searchsorted(rel, plan_s - 1e-9), 0, len(rel) - 1)
    on_key = np.abs(rel[at] - plan_s) < TIME_TOL
    if not on_key.all():
        k = int(np.argmin(on_key))
        raise InputError(
            f"{where}: the program reaches plan time {plan_s[k]:.3f} s where robot {prog.robot}'s plan "
            "has no key: the programs were not exported from this plan"
        )
    deviation = float(np.abs(axes - want[at]).max())
    g = plan.loc.shape[1]

    def chan(x: np.ndarray) -> np.ndarray:
        flat = x.reshape(len(x), -1)
        return np.column_stack([np.interp(plan_s, rel, flat[:, j]) for j in range(flat.shape[1])]).reshape(
            (len(plan_s), *x.shape[1:])
        )

    traj = Trajectory(
        plan.robot,
        plan.geom,
        times,
        axes[:, 6] / 1000.0,
        np.array([rig_of_kuka(q) for q in axes[:, :6]]),
        chan(plan.loc) if g else plan.loc[at],
        chan(plan.quat) if g else plan.quat[at],
        np.interp(plan_s, rel, plan.spread),
        chan(plan.bend) if g else plan.bend[at],
        tuple(plan.labels[int(k)] for k in at),
    )
    return traj, deviation


def clearance(layout, trajs: dict[str, Trajectory], end_s: float) -> dict:
    """The continuous clearance check (core.checks.clearance) on these trajectories: every pair of
    ``check_layout``, on the same boxes, over 0..``end_s`` (the replay's times are not the plan's, so
    the plan-timed safety windows are not applied; contacts, self contacts and limits are)."""
    from ..checks.clearance.check import check_trajectories

    found = check_trajectories(layout, trajs, end_s, plan_timed=False)
    pairs = [{k: c[k] for k in ("between", "min_mm", "time_s")} for c in found["clearance"]]
    return {k: found[k] for k in ("collisions", "self_contacts", "limits")} | {"clearance": pairs}


def parse_override(text: str | None) -> dict[str, float]:
    """``R1=50,R2=80`` (percent) -> {robot: fraction}."""
    out: dict[str, float] = {}
    for part in (text or "").split(","):
        if not part.strip():
            continue
        rid, sep, pct = part.partition("=")
        try:
            value = float(pct)
        except ValueError:
            value = float("nan")
        if not sep or not rid.strip() or not value == value:
            raise InputError(f"--override {text!r}: give ROBOT=PERCENT, e.g. R1=50")
        out[rid.strip()] = value / 100.0
    return out


@dataclass(frozen=True)
class Outcome:
    lines: list[str]
    collisions: int  # contact ranges between the robots, or of an arm with the table or the tool
    self_contacts: int  # a robot's bar, masts, pads or wrist against its own base (check_layout's)
    runs: dict[str, replay.RobotRun]
    report: dict  # the clearance check's collisions, self_contacts, clearance (per pair) and limits


@dataclass(frozen=True)
class Replayed:
    """The programs of a folder read back, matched with the plan's cell and replayed with an override:
    per robot its program, its run (``replay.run``) and the replay's motion as a rig trajectory
    (``replayed_trajectory``, replay time); shared by the core check (``simulate_program``) and the
    Blender rigs (``replay_keys``)."""

    folder: Path
    override: dict[str, float]
    programs: dict[str, program.Program]
    runs: dict[str, replay.RobotRun]
    layout: Layout  # cloth=False, as the export loads it
    trajectories: dict[str, Trajectory]
    makespan_s: float
    plan_makespan_s: float
    deviation: float  # the program's points against the plan's at the same key (deg or mm)


def read_and_run(
    plan_path: Path, folder: Path, override: dict[str, float], cell_path: Path | None = None
) -> tuple[dict[str, program.Program], dict[str, replay.RobotRun]]:
    """The programs in ``folder`` read back, checked against the plan's cell and replayed with
    ``override``: every bad folder, program of another cell or bad override is one line here."""
    if not folder.is_dir():
        raise InputError(f"{folder}: no such program folder")
    progs = parse.read_programs(folder)
    plan = read_plan(plan_path)
    cell = load_cell(cell_path or plan.resolve(plan_path, "cell"))
    export.check_cell(plan, cell, str(plan_path))
    match_cell(progs, plan, cell, folder)
    extra = sorted(set(progs) - set(plan.robots))
    if extra:
        raise InputError(f"{folder}: a program for robot {', '.join(extra)}, which the plan does not use")
    return progs, replay.run(progs, override)


def load_replay(
    plan_path: Path, folder: Path, override: dict[str, float], cell_path: Path | None = None
) -> Replayed:
    """:func:`read_and_run`, then each robot's replayed trajectory against the plan's motion keyed at
    the programs' ``KEY_S`` (the channels no output drives come from there)."""
    from ..model.sim_options import SimOptions
    from ..motion.layout import load_layout
    from ..motion.timeline import robot_waypoints

    progs, runs = read_and_run(plan_path, folder, override, cell_path)
    end = replay.makespan(runs)
    layout = load_layout(plan_path, cloth=False, cell_path=cell_path)
    wps = robot_waypoints(layout, SimOptions().settle_s, program.KEY_S)
    trajs, dev = {}, 0.0
    for r in layout.robots:
        plan_traj = Trajectory.of(r, wps[r.id], 1.0 / program.KEY_S, 1.0)
        trajs[r.id], d = replayed_trajectory(
            progs[r.id], runs[r.id], plan_traj, f"{folder}/{program_file(r.id)}"
        )
        dev = max(dev, d)
    plan_end = float(layout.document.makespan_s)
    return Replayed(folder, dict(override), progs, runs, layout, trajs, end, plan_end, dev)


def summary_lines(rp: Replayed) -> list[str]:
    """What the replay is: its folder and overrides, the points against the plan's, its makespan."""
    ov = ", ".join(f"{rid} {100 * rp.override.get(rid, 1.0):g} %" for rid in rp.programs)
    end, plan_end = rp.makespan_s, rp.plan_makespan_s
    return [
        f"replayed {', '.join(rp.programs)} from {rp.folder} (override {ov}); the points are the plan's "
        f"within {rp.deviation:.4f} deg",
        f"makespan {end:.2f} s (plan {plan_end:.2f} s, {100 * (end / plan_end - 1):+.2f} %)",
    ]


def simulate_program(
    plan_path: Path, folder: Path, override: dict[str, float], cell_path: Path | None = None
) -> Outcome:
    """Read the programs in ``folder`` back, check them against the plan's cell and the plan's motion,
    replay them with ``override`` and check the replay's clearance."""
    rp = load_replay(plan_path, folder, override, cell_path)
    runs, end = rp.runs, rp.makespan_s
    report = clearance(rp.layout, rp.trajectories, end)
    lines = summary_lines(rp)
    for rid, r in runs.items():
        waited = sum(t1 - t0 for t0, t1, _, _ in r.waits)
        lines.append(f"waits   {rid}: {len(r.waits)} handshakes, {waited:.2f} s blocked")
    for c in report["clearance"]:
        lines.append(f"clear   {' - '.join(c['between'])}: min {c['min_mm']:.1f} mm at {c['time_s']:.2f} s")
    for lim in report["limits"]:
        lines.append(
            f"limit   {lim['robot']} {lim['joint']} {lim['kind']} {lim['value']:g} {lim['unit']} "
            f"(limit {lim['limit']:g}) at {lim['time_s']:.2f} s"
        )
    hits, selfs = report["collisions"], report["self_contacts"]
    for c in hits + selfs:
        who = c["between"] if "between" in c else [c["robot"], "self"]
        lines.append(
            f"contact {' - '.join(who)} at {c['time_s'][0]:.2f}..{c['time_s'][1]:.2f} s "
            f"({', '.join(c['parts_seen'][:3])})"
        )
    if hits or selfs:
        lines.append(
            f"verdict COLLISION: {len(hits)} collision ranges (between robots, with the table or the tool), "
            f"{len(selfs)} self contacts on the replayed motion"
        )
    else:
        lines.append("verdict clean: 0 collisions, 0 self contacts on the replayed motion")
    return Outcome(lines, len(hits), len(selfs), runs, report)
