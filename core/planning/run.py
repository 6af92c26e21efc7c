"""The plan pipeline shared by ``plyteam plan``, ``plyteam compare``, the add-on and the benchmarks.

plybook → cell → analysis → instance → planner → independent check → plan document → atomic write.
Every plan carries its baseline (the traditional makespan), a proven lower bound and the gap, and the
spatial-conflict summary, so a cell engineer can judge it without re-running anything.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..base.errors import InputError, PlanningError
from ..checks.conflicts import summary as spatial_summary
from ..checks.rig_envelopes import ENVELOPES_KEY, RIG
from ..model.instance import Instance
from ..model.plan import Checks, MotionCheck, Plan, SafetyCheck, build_plan, write_plan
from ..model.schedule import Schedule
from . import ENGINES, solve
from .bounds import gap
from .cpsat.certify import certified_bounds
from .kinds import ENHSP_APPROACHES, Approach, Status
from .repair import repair
from .request import UNCHECKED, PlanRequest

if TYPE_CHECKING:
    from .verify import Check


def load_instance(
    plybook_path: str | os.PathLike[str], cell_path: str | os.PathLike[str] | None = None
) -> tuple[Instance, Path, Path | None]:
    """The scheduling instance of a plybook in a cell (default: the cell the plybook names)."""
    instance, _book, cell = load_inputs(plybook_path, cell_path)
    return instance, Path(plybook_path), cell.path


def load_inputs(
    plybook_path: str | os.PathLike[str], cell_path: str | os.PathLike[str] | None = None
) -> tuple[Instance, Any, Any]:
    """The instance with the loaded ``Plybook`` and ``Cell`` it came from (for checks that need both)."""
    from ..analysis.analyze import analyze
    from ..analysis.durations import build_instance
    from ..inputs.cell import load_cell
    from ..inputs.plybook import load_plybook

    plybook = load_plybook(plybook_path)
    cell_file = Path(cell_path) if cell_path is not None else plybook.default_cell
    if cell_file is None:
        raise InputError(
            f"{plybook_path}: names no cell and has no cell.json beside it; pass --cell CELL.json"
        )
    cell = load_cell(cell_file)
    try:
        instance = build_instance(analyze(plybook, cell))
    except ValueError as exc:  # an Instance that cannot exist, e.g. a team ply in a one-robot cell
        raise PlanningError(f"{plybook_path} in {cell_file}: no schedule is possible: {exc}") from None
    return instance, plybook, cell


def write_pddl(instance: Instance, approach: str, pddl_dir: str | os.PathLike[str]) -> list[str]:
    """Domain/problem files of the ENHSP model(s) via UP's PDDL writer (both models for other approaches)."""
    from .enhsp_models import build_model
    from .enhsp_models import write_pddl as write

    approaches = [approach] if approach in ENHSP_APPROACHES else list(ENHSP_APPROACHES)
    return [f for a in approaches for f in write(build_model(instance, a), pddl_dir)]


def plan_instance(
    instance: Instance,
    *,
    baseline: Schedule | None = None,
    lower_bound_s: float | None = None,
    verify_check: Any = None,
    **fields: Any,
) -> dict[str, Any]:
    """The keyword form of :func:`plan` for library callers, planner tests and benchmarks: ``fields``
    are :class:`~core.planning.request.PlanRequest`'s, with both safety measures off unless asked for
    (``workspace_model=True``, ``verify=True``); the commands and the add-on build a request, whose
    defaults are safe. Returns the plan's JSON, the document as written (:func:`plan` returns it typed)."""
    return plan(
        instance,
        PlanRequest(**{**UNCHECKED, **fields}),
        baseline=baseline,
        lower_bound_s=lower_bound_s,
        verify_check=verify_check,
    ).to_json()


def plan(
    instance: Instance,
    request: PlanRequest,
    *,
    baseline: Schedule | None = None,
    lower_bound_s: float | None = None,
    verify_check: Any = None,
) -> Plan:
    """Plan ``instance`` as ``request`` asks; returns the checked, typed plan (written to
    ``request.out`` if given).

    ``baseline``, ``lower_bound_s``: the traditional schedule and the certified bound, when the caller
    has them already (``compare`` computes them once for every row); else computed here (the
    relaxations, the workspace model's bound when it applies, CP-SAT's too for ``bound_time_s > 0``).
    Every approach's gap is measured against this one figure. ``verify_check`` replaces the motion
    check's Blender child (a function of the document and its path; core.planning.verify).
    """
    req = request
    if req.workspace_model and not instance.workspace_model:
        instance = replace(instance, workspace_model=True)
    if req.workspace_envelopes == RIG:
        instance = replace(instance, meta={**instance.meta, ENVELOPES_KEY: RIG})
    if instance.two_per_trip != req.two_per_trip:
        instance = replace(instance, two_per_trip=req.two_per_trip)
    facts = _facts_of(instance, req, baseline, lower_bound_s)
    check, why_not = _motion_check(req, verify_check)
    if check is not None:
        doc, final = _verified(instance, req, facts, check, given_baseline=baseline is not None)
    else:
        from .verify import NOT_RUN, with_motion

        doc, final = _planned(instance, req, facts, given_baseline=baseline is not None), instance
        doc = with_motion(doc, MotionCheck(False, NOT_RUN, None, reason=why_not))
    doc = _with_checks(doc, safety=safety_verdict(doc, req))
    _outputs(doc, final, Approach(req.approach), req)
    return doc


def _with_checks(doc: Plan, **changes: Any) -> Plan:
    """``doc`` with some of its checks replaced (``motion``, ``safety``)."""
    return replace(doc, checks=replace(doc.checks or Checks(), **changes))


def _facts_of(
    instance: Instance, req: PlanRequest, baseline: Schedule | None, lower_bound_s: float | None
) -> _Facts:
    """What every plan of the request shares: the traditional baseline and the certified bound (the
    caller's, else computed here once: the loop's extra pairs only remove schedules, so one bound holds
    for every plan), and where the plan's relative paths point from."""
    base = baseline or solve(Approach.TRADITIONAL, instance)
    bounds = certified_bounds(instance, req.bound_time_s) if lower_bound_s is None else None
    bound = bounds.best_s if bounds is not None else lower_bound_s
    where = Path(req.out if req.out is not None else req.plan_path or Path.cwd() / "plan.json")
    workspace_s = None if bounds is None else bounds.workspace_s
    return _Facts(req.engine, base, bound, req.plybook_path, req.cell_path, where, workspace_s)


def _motion_check(req: PlanRequest, given: Check | None) -> tuple[Check | None, str]:
    """The motion check the closed loop runs (``given``: the caller's, else the request's: the
    continuous check in this process, or the Blender child), or None and why none runs: not asked for,
    or the Blender child cannot start here (no bpy), found out before the plan is solved."""
    from .verify import NOT_ASKED, clearance_check, motion_child

    if not req.verify:
        return None, NOT_ASKED
    continuous = req.motion_check == "continuous"
    if given is None and not continuous:
        unavailable = motion_unavailable(req)
        if unavailable is not None:
            return None, unavailable
    if given is not None:
        return given, ""
    if continuous:
        return clearance_check, ""
    return partial(motion_child, prefix=list(req.motion_prefix) or None), ""


def safety_verdict(doc: Plan, req: PlanRequest) -> SafetyCheck:
    """Whether the plan is one a cell owner may run: the arms' workspaces planned around *and* the
    robots' motion checked clean; else ``not_verified`` says what is missing, one line each."""
    checks = doc.checks or Checks()
    workspace = bool((checks.spatial_conflicts or {}).get("workspace_model"))
    motion = checks.motion
    if motion is None:
        raise PlanningError(f"{doc.name}: the plan has no motion verdict to judge its safety by")
    missing = []
    if not workspace:
        missing.append(
            "workspace model off (--no-workspace-model)"
            if not req.workspace_model
            else "workspace model not applied: the cell or plybook lacks the rails, poses or transport "
            "times it needs"
        )
    if not motion.verified:
        missing.append(
            f"motion check {motion.outcome}: {motion.reason}"
            if motion.reason
            else f"motion check ended {motion.outcome}, {motion.collisions} collision range(s) left"
        )
    return SafetyCheck(not missing, workspace, motion.verified, tuple(missing))


def motion_unavailable(req: PlanRequest) -> str | None:
    """Why the motion check cannot start here (None: it can): its child needs bpy, unless the caller
    names another program to run it (the add-on: Blender itself)."""
    import importlib.util

    if req.motion_prefix:
        return None
    try:
        if importlib.util.find_spec("bpy") is not None:
            return None
    except (ImportError, ValueError):  # a broken or blocked install: the child could not import it either
        pass
    return "the motion check needs bpy (the Blender module), which this Python cannot import"


def _planned(instance: Instance, req: PlanRequest, facts: _Facts, *, given_baseline: bool) -> Plan:
    """One plan of ``instance`` by the request's approach: solved, checked, typed."""
    approach = Approach(req.approach)
    t0 = time.perf_counter()
    if approach is Approach.TRADITIONAL:
        # a given baseline is the caller's instance's (e.g. verify's before it dropped options): plan
        # this instance's own
        schedule = solve(approach, instance) if given_baseline else facts.base
    elif approach is Approach.OPTIMAL:
        schedule = solve(
            approach,
            instance,
            engine=req.engine,
            time_limit_s=req.time_limit_s,
            seed=facts.base,
            target_gap=req.target_gap,
            lower_bound_s=facts.bound,
        )
    else:
        schedule = solve(approach, instance, engine=req.engine, time_limit_s=req.time_limit_s)
    return _document(instance, schedule, approach, time.perf_counter() - t0, facts)


def _verified(
    instance: Instance, req: PlanRequest, facts: _Facts, check: Any, *, given_baseline: bool
) -> tuple[Plan, Instance]:
    """The closed loop with the motion check (core.planning.verify): the last plan and its instance.
    Every plan of the loop shares the first one's baseline and bound: the pairs the loop adds only
    remove schedules, so the bound stays valid."""
    from .verify import verify_loop

    def plan_once(inst: Instance) -> Plan:
        return _planned(inst, replace(req, two_per_trip=inst.two_per_trip), facts, given_baseline=True)

    def one_at_a_time(inst: Instance) -> Plan:
        # the fallback: the traditional plan of what is left (banned options dropped), robots never
        # working at once; motion-checked like any other plan (no engine: the asked one is not its own)
        return _planned(
            inst, replace(req, approach=Approach.TRADITIONAL, engine=None), facts, given_baseline=True
        )

    def repaired(inst: Instance, doc: Plan) -> Plan:
        # the collided plan with what met delayed (core.planning.repair; Unrepairable: re-plan)
        t0 = time.perf_counter()
        fixed = repair(inst, doc.schedule())
        planner = {**fixed.planner, "repaired_from_makespan_s": doc.makespan_s}
        fixed = Schedule(fixed.approach, fixed.actions, planner=planner)
        return _document(inst, fixed, Approach(req.approach), time.perf_counter() - t0, facts)

    return verify_loop(
        instance,
        plan_once,
        facts.plan_path,
        max_iterations=req.verify_iterations,
        check=check,
        sequential=one_at_a_time,
        repair=repaired,
    )


@dataclass(frozen=True)
class _Facts:
    """What every plan document of one request shares: engine, baseline, bound and file paths."""

    engine: str | None
    base: Schedule
    bound: float
    plybook_path: str | os.PathLike[str] | None
    cell_path: str | os.PathLike[str] | None
    plan_path: Path
    #: the bound under the workspace model, when it was computed (core.planning.cpsat.workspace_bound)
    workspace_bound_s: float | None = None


def _document(instance: Instance, schedule: Schedule, approach: str, wall: float, facts: _Facts) -> Plan:
    """The checked plan of a finished schedule: planner facts, one bound and gap, the independent
    schedule and spatial checks (the motion verdict: not run, until the verify loop gives its own)."""
    planner = dict(schedule.planner)
    planner.setdefault("engine", facts.engine or ENGINES[approach][0])
    planner.setdefault("status", Status.SOLVED)
    planner["wall_s"] = round(max(planner.get("wall_s", 0.0), wall), 6)
    # one approach-independent figure: a solver's own model bound (CP-SAT's, with its spatial rules)
    # stays in planner.bounds, it is not valid for every approach's schedule
    planner["lower_bound_s"] = round(facts.bound, 6)
    g = gap(schedule.makespan_s, facts.bound)
    planner["gap"] = None if g is None else round(g, 6)
    if facts.workspace_bound_s is not None:  # part of lower_bound_s (its maximum), shown on its own too
        planner["workspace_bound_s"] = round(facts.workspace_bound_s, 6)
    planner["validated_by"] = list(
        dict.fromkeys([*planner.get("validated_by", []), "plyteam-schedule-check"])
    )
    from .verify import NOT_RUN

    checks = Checks(
        schedule="ok",
        spatial_conflicts=spatial_summary(instance, schedule),
        motion=MotionCheck(False, NOT_RUN, None),  # the verify loop replaces it
    )
    schedule = Schedule(schedule.approach, schedule.actions, planner=planner)
    doc = build_plan(
        instance,
        schedule,
        plan_path=facts.plan_path,
        plybook_path=facts.plybook_path,
        cell_path=facts.cell_path,
        baseline_makespan_s=facts.base.makespan_s,
    )
    requested = approach if schedule.approach != approach else None
    return replace(doc, checks=checks, requested_approach=requested)


def _outputs(doc: Plan, instance: Instance, approach: str, req: PlanRequest) -> None:
    """The plan file, the PDDL files and the Gantt chart of a finished plan, as asked."""
    if req.out is not None:
        write_plan(req.out, doc)
    if req.pddl_dir is not None:
        write_pddl(instance, approach, req.pddl_dir)
    if req.gantt is not None:
        from ..report.gantt import write_gantt

        write_gantt(doc, req.gantt)


def plan_plybook(
    plybook_path: str | os.PathLike[str], cell_path: str | os.PathLike[str] | None = None, **fields: Any
) -> dict[str, Any]:
    """Plan a plybook, keyword form (safety off unless asked for; the plan's JSON, as :func:`plan_instance`)."""
    return plan_request(
        replace(PlanRequest(**UNCHECKED, **fields), plybook_path=plybook_path, cell_path=cell_path)
    ).to_json()


def plan_request(request: PlanRequest) -> Plan:
    """Plan the request's plybook (the entry point of the CLI, the add-on and the batch script)."""
    if request.plybook_path is None:
        raise InputError("no plybook to plan: give PLYBOOK.json")
    instance, plybook, cell = load_instance(request.plybook_path, request.cell_path)
    return plan(instance, replace(request, plybook_path=plybook, cell_path=cell))
