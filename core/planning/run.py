"""The plan pipeline shared by ``plyteam plan``, ``plyteam compare``, the add-on and the benchmarks.

plybook → cell → analysis → instance → planner → independent check → plan document → atomic write.
Every plan carries its baseline (the traditional makespan), a proven lower bound and the gap, and the
spatial-conflict summary, so a cell engineer can judge it without re-running anything.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from ..base.errors import InputError, PlanningError
from ..checks.conflicts import summary as spatial_summary
from ..model.instance import Instance
from ..model.plan import plan_document, schedule_of, write_plan
from ..model.schedule import Schedule
from . import ENGINES, solve
from .bounds import gap
from .cpsat.certify import lower_bound
from .cpsat.search import DEFAULT_TARGET_GAP
from .kinds import ENHSP_APPROACHES, Approach, Status
from .repair import repair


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
    approach: str = "parallel",
    engine: str | None = None,
    time_limit_s: float = 60.0,
    out: str | os.PathLike[str] | None = None,
    plybook_path: str | os.PathLike[str] | None = None,
    cell_path: str | os.PathLike[str] | None = None,
    pddl_dir: str | os.PathLike[str] | None = None,
    gantt: str | os.PathLike[str] | None = None,
    bound_time_s: float = 0.0,
    baseline: Schedule | None = None,
    lower_bound_s: float | None = None,
    target_gap: float | None = DEFAULT_TARGET_GAP,
    workspace_model: bool = False,
    two_per_trip: bool = False,
    verify: bool = False,
    verify_iterations: int | None = None,
    verify_check: Any = None,
    plan_path: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Plan ``instance``; returns the checked plan document (written to ``out`` if given).

    ``lower_bound_s``: the instance's certified bound, when the caller has it already (``compare``
    computes it once for every row); else the relaxations (CP-SAT's too for ``bound_time_s > 0``).
    Every approach's gap is measured against this one figure. ``target_gap``: the optimal approach
    stops once its certified gap is that small. ``workspace_model``: planners keep the arms'
    workspaces apart (core.checks.workspace), the check enforces it. ``two_per_trip``: a robot may carry two
    single-gripper plies where the cell allows it (core.analysis.trips); the optimal approach plans such
    trips, the bound and the check allow them (off: one ply per trip, as before). ``verify``: the closed loop
    with the motion check (core.planning.verify) for at most ``verify_iterations`` re-plans;
    ``verify_check`` replaces the Blender child (a function of the document and its path). ``plan_path``:
    where relative paths point from when ``out`` is not given (default: ./plan.json).
    """
    if workspace_model:
        instance = replace(instance, workspace_model=True)
    if instance.two_per_trip != two_per_trip:
        instance = replace(instance, two_per_trip=two_per_trip)
    if approach not in ENGINES:
        raise InputError(f"unknown approach {approach!r}; choose one of {', '.join(ENGINES)}")
    if engine is not None and engine not in ENGINES[approach]:
        raise InputError(f"approach {approach} runs with {', '.join(ENGINES[approach])}, not {engine!r}")
    approach = Approach(approach)
    base = baseline or solve(Approach.TRADITIONAL, instance)
    bound = lower_bound(instance, time_limit_s=bound_time_s) if lower_bound_s is None else lower_bound_s
    if verify:
        from .verify import DEFAULT_ITERATIONS, motion_child, verify_loop

        where = Path(out if out is not None else plan_path or Path.cwd() / "plan.json")

        def plan_once(inst: Instance) -> dict[str, Any]:
            # the bound of the instance without the verified pairs stays valid: they only remove schedules
            return plan_instance(
                inst,
                approach=approach,
                engine=engine,
                time_limit_s=time_limit_s,
                plybook_path=plybook_path,
                cell_path=cell_path,
                baseline=base,
                lower_bound_s=bound,
                target_gap=target_gap,
                two_per_trip=inst.two_per_trip,
                plan_path=where,
            )

        def one_at_a_time(inst: Instance) -> dict[str, Any]:
            # the fallback: the traditional plan of what is left (banned options dropped), robots never
            # working at once; motion-checked like any other plan
            return plan_instance(
                inst,
                approach=Approach.TRADITIONAL,
                time_limit_s=time_limit_s,
                plybook_path=plybook_path,
                cell_path=cell_path,
                baseline=base,
                lower_bound_s=bound,
                plan_path=where,
            )

        def repaired(inst: Instance, doc: dict[str, Any]) -> dict[str, Any]:
            # the collided plan with what met delayed (core.planning.repair; Unrepairable: re-plan)
            t0 = time.perf_counter()
            fixed = repair(inst, schedule_of(doc))
            planner = {**fixed.planner, "repaired_from_makespan_s": doc["makespan_s"]}
            fixed = Schedule(fixed.approach, fixed.actions, planner=planner)
            wall = time.perf_counter() - t0
            return _document(
                inst, fixed, approach, wall, _Facts(engine, base, bound, plybook_path, cell_path, where)
            )

        doc, final = verify_loop(
            instance,
            plan_once,
            where,
            max_iterations=DEFAULT_ITERATIONS if verify_iterations is None else verify_iterations,
            check=verify_check or motion_child,
            sequential=one_at_a_time,
            repair=repaired,
        )
        _outputs(doc, final, approach, out, pddl_dir, gantt)
        return doc
    t0 = time.perf_counter()
    if approach is Approach.TRADITIONAL:
        # a given baseline is the caller's instance's (e.g. verify's before it dropped options): plan
        # this instance's own
        schedule = base if baseline is None else solve(approach, instance)
    elif approach is Approach.OPTIMAL:
        schedule = solve(
            approach,
            instance,
            engine=engine,
            time_limit_s=time_limit_s,
            seed=base,
            target_gap=target_gap,
            lower_bound_s=bound,
        )
    else:
        schedule = solve(approach, instance, engine=engine, time_limit_s=time_limit_s)
    wall = time.perf_counter() - t0
    where = Path(out) if out is not None else Path(plan_path or Path.cwd() / "plan.json")
    facts = _Facts(engine, base, bound, plybook_path, cell_path, where)
    doc = _document(instance, schedule, approach, wall, facts)
    _outputs(doc, instance, approach, out, pddl_dir, gantt)
    return doc


@dataclass(frozen=True)
class _Facts:
    """What every plan document of one request shares: engine, baseline, bound and file paths."""

    engine: str | None
    base: Schedule
    bound: float
    plybook_path: str | os.PathLike[str] | None
    cell_path: str | os.PathLike[str] | None
    plan_path: Path


def _document(
    instance: Instance, schedule: Schedule, approach: str, wall: float, facts: _Facts
) -> dict[str, Any]:
    """The checked plan document of a finished schedule: planner facts, one bound and gap, the
    independent schedule and spatial checks."""
    planner = dict(schedule.planner)
    planner.setdefault("engine", facts.engine or ENGINES[approach][0])
    planner.setdefault("status", Status.SOLVED)
    planner["wall_s"] = round(max(planner.get("wall_s", 0.0), wall), 6)
    # one approach-independent figure: a solver's own model bound (CP-SAT's, with its spatial rules)
    # stays in planner.bounds, it is not valid for every approach's schedule
    planner["lower_bound_s"] = round(facts.bound, 6)
    g = gap(schedule.makespan_s, facts.bound)
    planner["gap"] = None if g is None else round(g, 6)
    planner["validated_by"] = list(
        dict.fromkeys([*planner.get("validated_by", []), "plyteam-schedule-check"])
    )
    from .verify import NOT_RUN, motion_verdict

    checks: dict[str, Any] = {"schedule": "ok"}
    checks["spatial_conflicts"] = spatial_summary(instance, schedule)
    checks["motion"] = motion_verdict(False, NOT_RUN, None)  # the verify loop replaces it
    schedule = Schedule(schedule.approach, schedule.actions, planner=planner)
    doc = plan_document(
        instance,
        schedule,
        plan_path=facts.plan_path,
        plybook_path=facts.plybook_path,
        cell_path=facts.cell_path,
        baseline_makespan_s=facts.base.makespan_s,
        extra={"checks": checks},
    )
    if schedule.approach != approach:
        doc["requested_approach"] = approach
    return doc


def _outputs(
    doc: dict[str, Any],
    instance: Instance,
    approach: str,
    out: str | os.PathLike[str] | None,
    pddl_dir: str | os.PathLike[str] | None,
    gantt: str | os.PathLike[str] | None,
) -> None:
    """The plan file, the PDDL files and the Gantt chart of a finished plan, as asked."""
    if out is not None:
        write_plan(out, doc)
    if pddl_dir is not None:
        write_pddl(instance, approach, pddl_dir)
    if gantt is not None:
        from ..report.gantt import write_gantt

        write_gantt(doc, gantt)


def plan_plybook(
    plybook_path: str | os.PathLike[str],
    cell_path: str | os.PathLike[str] | None = None,
    *,
    approach: str = "parallel",
    engine: str | None = None,
    time_limit_s: float = 60,
    out: str | os.PathLike[str] | None = None,
    pddl_dir: str | os.PathLike[str] | None = None,
    gantt: str | os.PathLike[str] | None = None,
    target_gap: float | None = DEFAULT_TARGET_GAP,
    workspace_model: bool = False,
    two_per_trip: bool = False,
    verify: bool = False,
    verify_iterations: int | None = None,
) -> dict[str, Any]:
    """Plan a plybook (the entry point of the CLI and the Blender add-on); returns the plan document."""
    instance, plybook, cell = load_instance(plybook_path, cell_path)
    return plan_instance(
        instance,
        approach=approach,
        engine=engine,
        time_limit_s=time_limit_s,
        out=out,
        plybook_path=plybook,
        cell_path=cell,
        pddl_dir=pddl_dir,
        gantt=gantt,
        target_gap=target_gap,
        workspace_model=workspace_model,
        two_per_trip=two_per_trip,
        verify=verify,
        verify_iterations=verify_iterations,
    )
