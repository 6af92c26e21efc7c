"""The closed loop with the simulation: plan, check the motion, forbid what collided, plan again.

``plyteam plan --verify`` (and the add-on's Plan and Simulate with Verify) runs the motion check of the
Blender layer (``python -m plyteam.plyteam_addon.sim.batch PLAN --robots-only``: the simulation's rigs,
timeline and collision test, without cloth, sampled finer than the full simulation) in a child Python,
so the core never imports bpy. Each robot–robot collision range is mapped to the phases (hold,
transport, drape, return; core.checks.workspace) each robot is in around that time, and every pair of phases
of two different plies becomes an :class:`~core.model.instance.PhaseConflict`: never at the same time, by
whichever robots and options (a re-plan cannot dodge it by swapping robots). A phase that collided with
the same kind of phase of different plies in two plans is kept apart from that kind of phase of every
ply (:func:`generalize`). An option whose motion collides whatever the timing (a team whose two robots
meet each other, an arm touching the tool or the table) is dropped where the ply has another option;
so is an option whose motion folds the arm onto its own base or turret (a self contact) or drives a
joint beyond its range or speed (:func:`map_finding`), and where the ply has no other option the loop
stops ``unresolved`` with the finding named.
Every planner respects these
pairs (CP-SAT: NoOverlap; ENHSP: no combined step, the holding/at-tool preconditions and the left shift)
and the spatial check verifies them. While it still collides the re-plans escalate (:func:`verify_loop`):
two plies that met in two plans are kept apart whole, the last re-plan but one takes the workspace rule,
the last plans the plies one at a time (the traditional plan: the robots never work at once). The loop
stops when the motion check finds no collision, self contact nor joint finding, or after ``max_iterations`` re-plans; the plan's
``planner.verify`` records every iteration.

Extra constraints only remove schedules, so the certified lower bound of the instance without them stays
a valid bound of every verified plan.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..base import children
from ..base.errors import InputError, PlyteamError
from ..checks.phases import Phase
from ..checks.workspace import timed_phases
from ..model.instance import Instance, PhaseConflict
from ..model.kinds import LimitKind, MotionOutcome
from ..model.plan import Checks, MotionCheck, Plan, resolve, schedule_of, typed, validate
from ..motion.layout import reused_sources
from .repair import MARGIN_S, Unrepairable

DEFAULT_ITERATIONS = 6
#: the motion check's evaluations per frame (at the full simulation's 24 fps and time scale 20: 0.21 s)
SUBSTEPS = 4
#: process seconds per frame of the full simulation's defaults: keyframes sit on whole frames, so a
#: motion may show up to half a frame early or late against the plan's times (the repair's margin)
FRAME_S = MARGIN_S
#: the fixed objects the motion check names in a collision's ``between`` (no robot may be called so:
#: core.inputs.cell.RESERVED_ROBOT_IDS)
STATIC = ("table", "tool")
#: a (ply, phase) that collided with this many different plies' phases of one kind is kept apart from
#: that kind of phase of every ply (see :func:`generalize`)
GENERALIZE_AFTER = 2
#: two plies whose robots collided in this many plans are kept apart whole: every phase of one from
#: every phase of the other (see :func:`ply_pairs`)
PLY_PAIR_AFTER = 2

Check = Callable[[dict[str, Any], Path], dict[str, Any]]


@dataclass(frozen=True)
class Mapped:
    """One collision range of the motion check and the phase pairs it was mapped to."""

    collision: dict[str, Any]
    phases: tuple[tuple[str, str, str], ...]  # (robot, ply, phase) near the collision
    pairs: tuple[PhaseConflict, ...]
    reason: str = ""  # why no pair could be formed (empty: pairs found)
    #: an option whose motion collides whatever the timing (a team's robots meeting each other, an arm
    #: touching the tool or table): (ply, option), to be dropped where the ply has others
    ban: tuple[str, int] | None = None


def map_collision(
    instance: Instance, doc: Plan | Mapping[str, Any], collision: dict[str, Any], slack_s: float
) -> Mapped:
    """The phase pairs of the two robots active within ``slack_s`` of the collision's time range."""
    a, b = collision["between"]
    schedule = schedule_of(doc)
    t0, t1 = (float(x) for x in collision["time_s"])
    if a in STATIC or b in STATIC:
        robot, what = (a, b) if b in STATIC else (b, a)
        return _static(instance, schedule, collision, (t0, t1), robot, what, slack_s)
    near = {
        r: [
            p
            for p in timed_phases(instance, schedule, r)
            if p.start <= t1 + slack_s and p.end >= t0 - slack_s
        ]
        for r in (a, b)
    }
    phases = tuple((p.robot, p.ply, str(p.phase)) for r in (a, b) for p in near[r])
    idle = [r for r in (a, b) if not near[r]]
    if idle:
        return Mapped(
            collision, phases, (), f"{idle[0]} is idle at the table then: no action pair to separate"
        )
    pairs = {
        PhaseConflict(x.ply, str(x.phase), y.ply, str(y.phase)).key(): PhaseConflict(
            x.ply, str(x.phase), y.ply, str(y.phase)
        )
        for x in near[a]
        for y in near[b]
        if x.ply != y.ply
    }
    if not pairs:
        plies_near = {x.ply for r in (a, b) for x in near[r]}
        team = {
            (x.ply, x.option)
            for x in schedule.actions
            if x.ply in plies_near and set(x.robots) >= {a, b} and x.option is not None
        }
        ply, option = min(team) if team else (near[a][0].ply, None)
        if option is not None and len(instance.options_of(ply)) > 1:
            return Mapped(
                collision, phases, (), f"{a} and {b} meet each other handling {ply} together", (ply, option)
            )
        return Mapped(
            collision, phases, (), f"{a} and {b} meet each other handling {ply} together, its only option"
        )
    return Mapped(collision, phases, tuple(pairs[k] for k in sorted(pairs)))


def _static(
    instance: Instance,
    schedule,
    collision: dict[str, Any],
    window: tuple[float, float],
    robot: str,
    what: str,
    slack_s: float,
) -> Mapped:
    """A robot's arm against the tool or the table: no timing separates it, but the option is the
    robot's motion for that ply, so the option is dropped where the ply has another (the other robot,
    or other grippers), as an infeasible one; with none, it is reported as unresolved. ``window``: the
    collision's time range (s)."""
    t0, t1 = window
    busy = sorted(
        (x.start_s, x.ply, x.option)
        for x in schedule.actions
        if robot in x.robots
        and x.ply is not None
        and x.option is not None
        and x.start_s <= t1 + slack_s
        and x.end_s >= t0 - slack_s
    )
    why = f"{robot} touches the {what}: not a timing matter"
    if not busy:
        return Mapped(collision, (), (), f"{why}, and it handles no ply then")
    _start, ply, option = busy[-1]  # the latest action that began: the motion under way
    if len(instance.options_of(ply)) > 1:
        return Mapped(collision, (), (), f"{why}: {robot}'s option {option} for {ply} dropped", (ply, option))
    return Mapped(collision, (), (), f"{why}, handling {ply} with its only option")


#: what the motion check reports of one robot's own motion, beside the collisions: ``self_contacts``
#: (its forearm, wrist or pads in its own turret, base or carriage) and ``limits`` (a joint or E1 outside
#: its range, or faster than its top speed, at the rig's keys; the continuous check only)
SELF_CONTACT = "self contact"


@dataclass(frozen=True)
class Finding:
    """A self contact or a joint range/speed finding of the motion check, mapped to the option whose
    motion it is in. No timing separates it (the robot's own arm, its own keys): the option is dropped
    where the ply has another (``ban``), else it is unresolved (``reason``)."""

    kind: str  # SELF_CONTACT, "joint range", "joint speed", "joint reach"
    line: str  # one line naming the robot, the parts or joint and the time
    robot: str
    time_s: tuple[float, float]
    ply: str | None = None
    option: int | None = None
    ban: tuple[str, int] | None = None
    reason: str = ""

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": self.kind,
            "finding": self.line,
            "robot": self.robot,
            "time_s": list(self.time_s),
            "ply": self.ply,
            "option": self.option,
        }
        if self.reason:
            out["unresolved"] = self.reason
        return out


def _finding_line(kind: str, f: Mapping[str, Any]) -> tuple[str, tuple[float, float]]:
    """The finding's line (as the simulation's verdict words it, core.model.report) and time range."""
    if kind == SELF_CONTACT:
        t0, t1 = (float(x) for x in f["time_s"])
        parts = ", ".join(list(f.get("parts_seen", []))[:3])
        return f"self contact {f['robot']} at {t0:.3f}-{t1:.3f} s ({parts})", (t0, t1)
    t = float(f["time_s"])
    what = LimitKind(f["kind"]).what
    return (
        f"joint {f['kind']} {f['robot']} {f['joint']} at {t:.3f} s: {f['value']:g} {f['unit']}, {what} "
        f"{f['limit']:g} {f['unit']}",
        (t, t),
    )


def _under_way(schedule, robot: str, window: tuple[float, float], slack_s: float) -> tuple[str, int] | None:
    """The (ply, option) of ``robot``'s latest action begun within ``window``: first among the actions
    that hold it (a finding at an action's end belongs to the next one), else within ``slack_s`` of it
    (keys sit on whole frames: half a frame off the plan's times)."""
    t0, t1 = window
    acts = [x for x in schedule.actions if robot in x.robots and x.ply is not None and x.option is not None]
    for slack in (0.0, slack_s):
        busy = sorted(
            (x.start_s, x.ply, x.option) for x in acts if x.start_s <= t1 + slack and x.end_s > t0 - slack
        )
        if busy:
            return busy[-1][1], busy[-1][2]
    return None


def map_finding(
    instance: Instance, doc: Plan | Mapping[str, Any], kind: str, found: Mapping[str, Any], slack_s: float
) -> Finding:
    """A self contact (``kind`` :data:`SELF_CONTACT`, a ``self_contacts`` entry) or a joint finding
    (``"joint range"`` / ``"joint speed"``, a ``limits`` entry) mapped to the option under way: a
    property of that option's motion, not of the timing, so the option is dropped where the ply has
    another; with none, or no ply under way, it is unresolved."""
    line, window = _finding_line(kind, found)
    robot = str(found["robot"])
    held = _under_way(schedule_of(doc), robot, window, slack_s)
    if held is None:
        return Finding(kind, line, robot, window, reason=f"{robot} handles no ply then")
    ply, option = held
    if len(instance.options_of(ply)) > 1:
        return Finding(kind, line, robot, window, ply, option, ban=(ply, option))
    return Finding(
        kind, line, robot, window, ply, option, reason=f"in {ply}'s option {option}, its only option left"
    )


def generalize(instance: Instance, learnt: list[list[PhaseConflict]]) -> list[PhaseConflict]:
    """Pairs implied by recurring offenders. ``learnt``: the pairs each plan's collisions gave, in order.
    Where one ply's phase (say, R1 holding a wide ply at the shared table) collided with the same kind
    of phase of a different ply in :data:`GENERALIZE_AFTER` different plans, the planner is moving the
    other robot's next such phase into the same place each time: the phase is then kept apart from that
    kind of phase of every other ply, instead of one ply pair per re-plan."""
    seen: dict[tuple[str, str], dict[str, dict[int, set[str]]]] = {}
    for k, pairs in enumerate(learnt):
        for p in pairs:
            ends = ((p.a, str(p.phase_a)), (p.b, str(p.phase_b)))
            for (x, px), (y, py) in (ends, ends[::-1]):
                seen.setdefault((x, px), {}).setdefault(py, {}).setdefault(k, set()).add(y)
    out = []
    for (ply, phase), kinds in sorted(seen.items()):
        for kind, by_plan in sorted(kinds.items()):
            others = set().union(*by_plan.values())
            if len(by_plan) >= GENERALIZE_AFTER and len(others) >= GENERALIZE_AFTER:
                out += [PhaseConflict(ply, phase, q, kind) for q in instance.plies if q != ply]
    return out


def ply_pairs(learnt: list[list[PhaseConflict]]) -> list[PhaseConflict]:
    """Whole ply pairs implied by repeat collisions. Where the robots handling plies ``a`` and ``b``
    collided in :data:`PLY_PAIR_AFTER` different plans, keeping the phases that met apart only moved
    the meeting to their next phases: every phase of ``a`` is then kept from every phase of ``b``
    (the two plies are never handled at once by different robots)."""
    plans: dict[tuple[str, str], set[int]] = {}
    for k, pairs in enumerate(learnt):
        for p in pairs:
            plans.setdefault((min(p.a, p.b), max(p.a, p.b)), set()).add(k)
    return [
        PhaseConflict(a, x, b, y)
        for (a, b), seen in sorted(plans.items())
        if len(seen) >= PLY_PAIR_AFTER
        for x in Phase
        for y in Phase
    ]


def batch_prefix() -> list[str]:
    """How to start the Blender layer's batch entry: this Python with bpy as a module (a Blender
    executable gives its own prefix, plyteam_addon.sim.motion_check.child_prefix)."""
    return [sys.executable, "-m", f"{__package__.split('.')[0]}.plyteam_addon.sim.batch"]


def motion_child(doc: dict[str, Any], plan_path: Path, prefix: list[str] | None = None) -> dict[str, Any]:
    """Run the Blender layer's motion check on ``doc`` in a child process; its report."""
    body = dict(doc)
    for key in ("plybook", "cell"):  # the copy lives in a temporary folder: absolute paths
        p = resolve(doc, plan_path, key)
        body[key] = None if p is None else str(p)
    validate(body, str(plan_path))
    with tempfile.TemporaryDirectory(prefix="plyteam-verify-") as tmp:
        path = Path(tmp) / "plan.json"
        path.write_text(json.dumps(body), encoding="utf-8")
        env = dict(os.environ)
        env.setdefault("BLENDER_USER_RESOURCES", tmp)
        proc = subprocess.run(
            [*(prefix or batch_prefix()), str(path), "--robots-only", "--substeps", str(SUBSTEPS)],
            capture_output=True,
            text=True,
            env=env,
            preexec_fn=children.die_with_parent,
        )
    report = next((json.loads(ln) for ln in reversed(proc.stdout.splitlines()) if ln.startswith("{")), None)
    if proc.returncode != 0 or report is None:
        msg = next((ln.split("error: ", 1)[1] for ln in proc.stderr.splitlines() if "error: " in ln), None)
        tail = msg or " | ".join(proc.stderr.strip().splitlines()[-2:]) or "no output"
        raise PlyteamError(f"the motion check of {plan_path} stopped (exit {proc.returncode}): {tail}")
    return report


def clearance_check(doc: dict[str, Any], plan_path: Path) -> dict[str, Any]:
    """The continuous clearance check in this process, no Blender child (core.checks.clearance;
    docs/safety.md): the same report keys (``collisions``, ``self_contacts``, ``sample_s``). A clearance
    between the robots below the cell's safety distance, where the workspace model applies it
    (``safety``), is a collision to the loop: it is re-planned on the same way."""
    from ..checks.clearance.check import clearance_check as check

    report = check(doc, plan_path)
    report["collisions"] = report["collisions"] + [
        {
            "between": s["between"],
            "time_s": s["time_s"],
            "parts_seen": s["parts_seen"],
            "safety_mm": s["safety_mm"],
        }
        for s in report.get("safety", [])
    ]
    return report


#: the checks verify_loop can run, by name (``plyteam plan --motion-check``); ``continuous`` is the
#: default: proven between evaluations, fast enough for the loop, and no bpy needed
CHECKS: dict[str, Check] = {"blender": motion_child, "continuous": clearance_check}
DEFAULT_CHECK = "continuous"


def _collision_json(m: Mapped) -> dict[str, Any]:
    c = m.collision
    out: dict[str, Any] = {
        "between": list(c["between"]),
        "time_s": list(c["time_s"]),
        "parts_seen": list(c.get("parts_seen", []))[:4],
        "phases": [list(p) for p in m.phases],
        "pairs": [[p.a, str(p.phase_a), p.b, str(p.phase_b)] for p in m.pairs],
    }
    if m.reason:
        out["unresolved"] = m.reason
    return out


#: a plan of an instance (typed); a repair of a plan that collided under the instance's new pairs
Planner = Callable[[Instance], Plan]
Repairer = Callable[[Instance, Plan], Plan]


def verify_loop(
    instance: Instance,
    plan: Planner,
    plan_path: Path,
    *,
    max_iterations: int = DEFAULT_ITERATIONS,
    check: Check = motion_child,
    escalate: bool = True,
    sequential: Planner | None = None,
    repair: Repairer | None = None,
) -> tuple[Plan, Instance]:
    """Plan, check, add the colliding phase pairs, re-plan; the last plan (with ``planner.verify``) and
    the instance with every pair added. ``plan``: the planner for an instance; ``check``: the motion
    check of a plan's JSON (its relative paths resolve from ``plan_path``).

    While it still collides the re-plans escalate (:func:`_decide`, :func:`_climb`), so the loop ends
    clean within ``max_iterations`` whenever the cell can run the plies one at a time without a
    collision: learnt phase pairs (and whole ply pairs that collided twice, :func:`ply_pairs`); with
    ``escalate``, from the last re-plan but one (the last if it is the only one) the workspace rule too
    (core.checks.workspace); and, given ``sequential`` (a planner of plies one after another, the
    traditional plan: the two robots never work at once) and at least two re-plans, the last re-plan is
    that plan, checked like any other. Given ``repair``, a plan that collided is first repaired rather
    than re-planned (:func:`_try_repair`). A first plan with two plies per trip is checked like any other
    (:func:`_next_instance`).
    """
    if max_iterations < 0:
        raise InputError(f"--verify-iterations {max_iterations}: must be 0 or more")
    rules = _Rules(
        max_iterations,
        escalate,
        sequential is not None,
        max(1, max_iterations - 1) if sequential is not None else max_iterations,
    )
    iterations: list[dict[str, Any]] = []
    memory = _Memory()
    rungs = _Rungs()
    inst = instance
    pending: _Attempt | None = None  # the next plan, when it is the last one repaired
    # every plan of the loop is checked on the same plybook and cell: read once (core.motion.layout)
    with reused_sources():
        while True:
            k = len(iterations)
            planned, pending = _plan_once(inst, rungs.sequential_at(k), pending, plan, sequential), None
            report, check_s = _timed_check(check, planned.doc, plan_path)
            lesson = _learn(inst, planned.doc, report, memory)
            iterations.append(_record(k, planned, lesson, check_s))
            step = _decide(k + 1, inst, lesson, planned.one_at_a_time, rungs, rules)
            if step.stop:
                break
            if repair is not None and _may_repair(k + 1, lesson, planned.one_at_a_time, rules):
                fixed = _try_repair(inst, planned.doc, lesson, repair)
                if fixed.failed is not None:
                    iterations[-1]["repair_failed"] = fixed.failed
                if fixed.plan is not None:  # the same plan, what met delayed: no re-plan, no escalation
                    iterations[-1]["generalized"] = []
                    inst, pending = fixed.kept, fixed.plan
                    continue
            memory.banned += lesson.bans
            rungs = _climb(k + 1, lesson, step, rungs, rules)
            inst = _next_instance(inst, lesson, workspace=step.last)
        planned, report = _serial_if_shorter(inst, planned, report, iterations, plan_path, check, sequential)
    steps = (rungs.escalated, rungs.serial)
    return _finish(planned.doc, inst, iterations, report, memory, max_iterations, steps), inst


@dataclass(frozen=True)
class _Rules:
    """What the caller fixed for the whole loop: the re-plans allowed, whether to escalate, whether a
    one-at-a-time planner was given and the re-plan from which on the workspace rule joins (the last but
    one when the one-at-a-time plan takes the last, else the last)."""

    max_iterations: int
    escalate: bool
    sequential: bool
    workspace_from: int


@dataclass(frozen=True)
class _Rungs:
    """How far the loop has escalated: the plan from which on the workspace rule was on too, and the
    plan from which on the plies were planned one at a time (None: not yet)."""

    escalated: int | None = None
    serial: int | None = None

    def sequential_at(self, k: int) -> bool:
        """Whether plan ``k`` runs the plies one at a time."""
        return self.serial is not None and k >= self.serial


@dataclass(frozen=True)
class _Attempt:
    """A plan of the loop and how it came about: its document, the seconds it took, and whether it was
    the one-at-a-time plan or a repaired one."""

    doc: Plan
    wall_s: float
    one_at_a_time: bool = False
    by_repair: bool = False


def _serial_if_shorter(
    inst: Instance,
    planned: _Attempt,
    report: dict[str, Any],
    iterations: list[dict[str, Any]],
    plan_path: Path,
    check: Check,
    sequential: Planner | None,
) -> tuple[_Attempt, dict[str, Any]]:
    """The loop's clean plan, or the one-at-a-time plan of the same instance where that one is shorter
    and clean too: the pairs a loop adds can make a parallel plan longer than laying the plies one by
    one (measured: the dome on the KR 210 cell, 349.51 s verified against 347.97 s one at a time), and a
    plan that saves nothing over the traditional one is no plan to run. Motion-checked like any other
    and recorded as one more iteration where it is taken; a shorter one that is not clean is only noted
    (``iterations[-1]['one_at_a_time_checked']``)."""
    last = iterations[-1]
    if sequential is None or planned.one_at_a_time or last["collisions"] or last["findings"]:
        return planned, report
    serial = _plan_once(inst, True, None, sequential, sequential)
    if serial.doc.makespan_s >= planned.doc.makespan_s - 1e-6:
        return planned, report
    serial_report, check_s = _timed_check(check, serial.doc, plan_path)
    lesson = _learn(inst, serial.doc, serial_report, _Memory())
    if lesson.mapped or lesson.findings:
        last["one_at_a_time_checked"] = {"makespan_s": serial.doc.makespan_s, "clean": False}
        return planned, report
    iterations.append(_record(len(iterations), serial, lesson, check_s))
    return serial, serial_report


def _plan_once(
    inst: Instance, one_at_a_time: bool, pending: _Attempt | None, plan: Planner, sequential: Planner | None
) -> _Attempt:
    """This iteration's plan: the repaired one waiting, else a plan of ``inst`` by the one-at-a-time
    planner once the ladder has reached it, else by ``plan``."""
    if pending is not None:
        return replace(pending, one_at_a_time=one_at_a_time, by_repair=True)
    t0 = time.perf_counter()
    doc = (sequential if one_at_a_time and sequential is not None else plan)(inst)
    return _Attempt(doc, time.perf_counter() - t0, one_at_a_time=one_at_a_time)


def _timed_check(check: Check, doc: Plan, plan_path: Path) -> tuple[dict[str, Any], float]:
    """The motion check's report of ``doc`` (given its JSON, as a child process reads it) and the
    seconds it took."""
    t0 = time.perf_counter()
    report = check(doc.to_json(), plan_path)
    return report, time.perf_counter() - t0


@dataclass(frozen=True)
class _Step:
    """What the loop does after one plan's check: stop, or re-plan with the workspace rule (``last``) and
    with the one-at-a-time plan still to come (``fallback``)."""

    stop: bool
    last: bool
    fallback: bool


def _decide(
    nxt: int, inst: Instance, lesson: _Lesson, one_at_a_time: bool, rungs: _Rungs, rules: _Rules
) -> _Step:
    """Whether to re-plan after a checked plan; ``nxt``: the next plan's index (= the re-plans made with
    it). The loop stops when the plan is clean, at the cap, or when nothing is left to try: the learnt
    pairs have not caught up with where the planner moves the next phases, but while the workspace rule
    (it also keeps the arms' swept envelopes apart, core.checks.workspace) or the one-at-a-time plan is
    still to come, the escalation can separate it; one ply at a time, only a new ban helps."""
    last = rules.escalate and not inst.workspace_model and nxt >= rules.workspace_from
    fallback = rungs.serial is None and rules.sequential and rules.max_iterations >= 2
    ladder = nxt <= rules.max_iterations and (last or fallback)
    news = lesson.added or lesson.implied
    stop = (
        not (lesson.mapped or lesson.findings)
        or nxt > rules.max_iterations
        or lesson.stuck  # a finding of the robot's own motion that no option is left to drop for
        or not (lesson.bans or (not one_at_a_time and (news or ladder)))
    )
    return _Step(bool(stop), last, fallback)


def _may_repair(nxt: int, lesson: _Lesson, one_at_a_time: bool, rules: _Rules) -> bool:
    """Whether the collided plan is worth repairing: new pairs to order by, no option to drop (a repair
    keeps the options), not the one-at-a-time plan, and not the re-plan kept for the one-at-a-time plan."""
    last_slot = rules.sequential and nxt >= rules.max_iterations
    return bool(lesson.added) and not lesson.bans and not one_at_a_time and not last_slot


@dataclass(frozen=True)
class _Repair:
    """A repair of a collided plan: the instance with the new pairs, and the plan repaired under them or,
    where the pairs cannot be ordered so, None and why."""

    kept: Instance
    plan: _Attempt | None
    failed: str | None = None


def _try_repair(inst: Instance, doc: Plan, lesson: _Lesson, repair: Repairer) -> _Repair:
    """The collided plan repaired under the new pairs rather than re-planned (``repair``: the instance and
    a plan document -> the same plan with just what collided delayed, raising
    :class:`~core.planning.repair.Unrepairable` where it cannot; core.planning.repair). Its options and
    order stay, so the next check meets the same motions and the gain of the first plan is kept; the
    ladder takes over where the repair cannot order the pairs, where an option has to go, and for the
    last re-plan."""
    t0 = time.perf_counter()
    kept = replace(inst, phase_conflicts=inst.phase_conflicts + tuple(lesson.added.values()))
    try:
        fixed = repair(kept, doc)
    except Unrepairable as e:
        return _Repair(kept, None, str(e))
    return _Repair(kept, _Attempt(fixed, time.perf_counter() - t0))


def _climb(nxt: int, lesson: _Lesson, step: _Step, rungs: _Rungs, rules: _Rules) -> _Rungs:
    """The escalation after a plan that collided: the workspace rule from the next plan on when it joins
    now, and the one-at-a-time plan at the last re-plan or when there is nothing left to learn."""
    escalated = nxt if step.last else rungs.escalated
    serial = rungs.serial
    if step.fallback and (
        nxt == rules.max_iterations or not (lesson.added or lesson.bans or lesson.implied or step.last)
    ):
        serial = nxt
    return _Rungs(escalated, serial)


@dataclass
class _Memory:
    """What the loop remembers across plans."""

    learnt: list[list[PhaseConflict]] = field(default_factory=list)  # the new pairs each plan gave
    met: list[list[PhaseConflict]] = field(default_factory=list)  # every pair each plan's collisions hit
    banned: list[tuple[str, int]] = field(default_factory=list)  # options colliding whatever the timing


@dataclass(frozen=True)
class _Lesson:
    """What one plan's motion check taught: its collisions mapped to phases, the new pairs, the pairs
    they imply (generalised, whole plies), the options to drop, and the self contacts and joint-limit
    findings mapped to the options whose motion they are in."""

    mapped: list[Mapped]
    added: dict[tuple, PhaseConflict]
    implied: dict[tuple, PhaseConflict]
    bans: list[tuple[str, int]]
    findings: list[Finding] = field(default_factory=list)

    @property
    def stuck(self) -> bool:
        """Whether a finding cannot be re-planned away: its ply has no other option (or none is under way)."""
        return any(f.ban is None for f in self.findings)


def _learn(inst: Instance, doc: Plan, report: dict[str, Any], memory: _Memory) -> _Lesson:
    """Map the report's collisions to phase pairs, and its self contacts and joint-limit findings to the
    options to drop (:func:`map_finding`); remember the pairs in ``memory`` (learnt, met)."""
    slack = FRAME_S + float(report.get("sample_s", FRAME_S / SUBSTEPS))
    mapped = [map_collision(inst, doc, c, slack) for c in report["collisions"]]
    findings = [map_finding(inst, doc, SELF_CONTACT, c, slack) for c in report.get("self_contacts", [])]
    findings += [map_finding(inst, doc, f"joint {v['kind']}", v, slack) for v in report.get("limits", [])]
    known = {c.key() for c in inst.phase_conflicts}
    added: dict[tuple, PhaseConflict] = {}
    for m in mapped:
        for p in m.pairs:
            if p.key() not in known:
                added.setdefault(p.key(), p)
    if mapped and not added:  # the pairs already hold and it still collides: look wider once
        for m in mapped:
            for p in map_collision(inst, doc, m.collision, 4 * slack).pairs:
                if p.key() not in known:
                    added.setdefault(p.key(), p)
    memory.met.append([p for m in mapped for p in m.pairs])
    bans = sorted(
        {m.ban for m in mapped if m.ban is not None} | {f.ban for f in findings if f.ban is not None}
    )
    implied: dict[tuple, PhaseConflict] = {}
    if added:
        memory.learnt.append(list(added.values()))
        for p in generalize(inst, memory.learnt):
            if p.key() not in known and p.key() not in added:
                implied.setdefault(p.key(), p)
    for p in ply_pairs(memory.met):
        if p.key() not in known and p.key() not in added:
            implied.setdefault(p.key(), p)
    return _Lesson(mapped, added, implied, bans, findings)


def _pairs_json(pairs) -> list[list[str]]:
    return [[p.a, str(p.phase_a), p.b, str(p.phase_b)] for p in pairs]


def _record(k: int, planned: _Attempt, lesson: _Lesson, check_s: float) -> dict[str, Any]:
    """The ``planner.verify.iterations`` entry of one plan (``check_s``: its motion check's seconds)."""
    doc = planned.doc
    return {
        "iteration": k,
        "makespan_s": doc.makespan_s,
        "approach": doc.approach,
        **({"sequential": True} if planned.one_at_a_time else {}),
        **({"repaired": True} if planned.by_repair else {}),
        "trips": sum(1 for a in doc.actions if a.from_ply),
        "plan_wall_s": round(planned.wall_s, 3),
        "check_wall_s": round(check_s, 3),
        "collisions": [_collision_json(m) for m in lesson.mapped],
        # a robot reaching into its own turret, base or carriage, and joints beyond their range or speed:
        # the option dropped where the ply has another (``findings``, ``banned_options``)
        "self_contacts": sum(1 for f in lesson.findings if f.kind == SELF_CONTACT),
        "limits": sum(1 for f in lesson.findings if f.kind != SELF_CONTACT),
        "findings": [f.to_json() for f in lesson.findings],
        "added": _pairs_json(lesson.added.values()),
        "generalized": _pairs_json(lesson.implied.values()),
        "banned_options": [list(b) for b in lesson.bans],
    }


def _next_instance(inst: Instance, lesson: _Lesson, *, workspace: bool) -> Instance:
    """The instance of the next re-plan: banned options dropped (where the ply keeps another), every
    new and implied pair added, the workspace rule on when escalating, one ply per trip. With two plies
    per trip (``instance.two_per_trip``) the first plan may carry two plies a trip and is kept when clean;
    the phase pairs are not modelled together with trips, so once it collides every re-plan carries one
    ply per trip (``iterations[].trips`` counts them)."""
    bans = set(lesson.bans)
    return replace(
        inst,
        options=tuple(
            tuple(o for o in opts if (ply, o.index) not in bans) or opts
            for ply, opts in zip(inst.plies, inst.options, strict=True)
        ),
        phase_conflicts=inst.phase_conflicts + tuple(lesson.added.values()) + tuple(lesson.implied.values()),
        workspace_model=inst.workspace_model or workspace,
        # the phase pairs are not modelled together with two-ply trips: re-plans carry one ply a trip
        two_per_trip=False,
    )


def _finish(
    doc: Plan,
    inst: Instance,
    iterations: list[dict[str, Any]],
    report: dict[str, Any],
    memory: _Memory,
    max_iterations: int,
    steps: tuple[int | None, int | None],
) -> Plan:
    """The last plan with its ``planner.verify`` record and its ``checks.motion`` verdict."""
    final = iterations[-1]
    collisions = len(final["collisions"])
    findings = final["findings"]
    stuck = [f for f in findings if "unresolved" in f]
    if not collisions and not findings:
        outcome = MotionOutcome.CLEAN
    elif stuck:
        outcome = MotionOutcome.UNRESOLVED  # the robot's own motion, and its ply has no other option
    elif final["banned_options"] or (
        not final.get("sequential") and (final["added"] or final["generalized"])
    ):
        outcome = MotionOutcome.ITERATION_CAP  # what this plan's check taught was not tried
    else:
        outcome = MotionOutcome.UNRESOLVED  # no timing separates it: one ply at a time collides too
    if final.get("sequential") and doc.approach != iterations[0]["approach"]:
        doc = replace(doc, requested_approach=iterations[0]["approach"])
    record = {
        "check": report.get("method")
        or "motion check (robots only, no cloth; plyteam_addon.sim.motion_check)",
        "sample_s": report.get("sample_s"),
        "max_iterations": max_iterations,
        "outcome": outcome,
        "collisions": collisions,
        "self_contacts": final["self_contacts"],
        "limits": final["limits"],
        "makespan_before_s": iterations[0]["makespan_s"],
        "makespan_s": doc.makespan_s,
        "wall_s": round(sum(it["plan_wall_s"] + it["check_wall_s"] for it in iterations), 3),
        "phase_conflicts": _pairs_json(inst.phase_conflicts),
        "banned_options": [list(b) for b in memory.banned],
        "workspace_rule_from_plan": steps[0],
        "sequential_from_plan": steps[1],
        "iterations": iterations,
    }
    doc = replace(doc, planner=replace(doc.planner, facts={**doc.planner.facts, "verify": record}))
    first = (stuck or findings or [None])[0]
    why = (
        None
        if first is None
        else first["finding"] + (f" ({first['unresolved']})" if "unresolved" in first else "")
    )
    motion = MotionCheck(
        outcome is MotionOutcome.CLEAN,
        outcome,
        collisions,
        reason=why,
        self_contacts=final["self_contacts"] or None,  # written only when some are left
        limits=final["limits"] or None,
    )
    return with_motion(doc, motion)


def with_motion(doc: Plan, motion: MotionCheck) -> Plan:
    """``doc`` with its robots' motion verdict (``checks.motion``) replaced: ``verified`` only when the
    motion check ran and ended clean; its ``reason``: why it did not run."""
    return replace(doc, checks=replace(doc.checks or Checks(), motion=motion))


#: a plan whose motion was not checked: it says so and why, in its JSON and on the console
NOT_RUN = MotionOutcome.NOT_RUN
#: the reason of a plan made with --no-verify
NOT_ASKED = "not asked for (--no-verify)"


def outcome_line(doc: Plan | Mapping[str, Any]) -> str | None:
    """One line when the loop did not end clean (None: clean or not verified)."""
    v = typed(doc).planner.verify
    if not v or v["outcome"] == MotionOutcome.CLEAN:
        return None
    final = v["iterations"][-1]
    last = final["collisions"]
    findings = final.get("findings", [])
    stuck = [f for f in findings if "unresolved" in f]
    if stuck or not last:  # the robot's own motion: self contacts, joints beyond their range or speed
        first = (stuck or findings)[0]
        what = first["finding"] + (f" ({first['unresolved']})" if "unresolved" in first else "")
        if v["outcome"] == MotionOutcome.UNRESOLVED:
            return (
                f"--verify: {len(findings)} self contact(s) / joint-limit finding(s) no other option removes "
                f"remain, first {what}"
            )
        return (
            f"--verify: {len(findings)} self contact(s) / joint-limit finding(s) remain after "
            f"{v['max_iterations']} re-plan(s), first {what}; raise --verify-iterations"
        )
    first = last[0]
    what = f"{' / '.join(first['between'])} at {first['time_s'][0]:.1f}-{first['time_s'][1]:.1f} s" + (
        f" ({first['unresolved']})" if first.get("unresolved") else ""
    )
    if v["outcome"] == MotionOutcome.UNRESOLVED:
        return f"--verify: {v['collisions']} collision(s) re-planning cannot separate remain, first {what}"
    return (
        f"--verify: {v['collisions']} collision(s) remain after {v['max_iterations']} re-plan(s), first {what}; "
        "raise --verify-iterations"
    )
