"""A plan checked against its plybook and cell before a scene is built from it.

Apart from :mod:`core.model.plan` (the document: schema, write, load) because it needs the planning
layer's :func:`~core.planning.run.load_instance`, which itself writes plans: keeping the check here
keeps the imports one-way (``plan_check`` -> ``planning.run`` -> ``plan``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

from ..base.errors import InputError, PlanningError
from ..model.instance import Instance
from ..model.plan import Plan, intrinsic_problems, typed
from ..planning.run import load_inputs
from .plan_poses import pose_problems
from .schedule_check import check_schedule


def verify(
    doc: Plan | Mapping[str, Any], plan_path: str | os.PathLike[str], *, cloth: bool = False
) -> Instance:
    """Check a schema-valid plan on its own and against the instance of its plybook and cell.

    A plan is a file like any other: before a scene is built from it, it must keep the rules of
    :func:`intrinsic_problems`, use only plies, robots and gripper options of its plybook in its cell,
    and, when it covers the whole plybook (every plan ``plyteam plan`` writes), pass the project's
    independent schedule check. Every pose and axis position the simulation reads must lie in its
    physical range (:func:`~core.checks.plan_poses.pose_problems`); with ``cloth`` (a simulation of the
    plies, not the robots-only motion check) every planned ply's material must give its cloth
    (its ``class``). Raises :class:`InputError` naming the plan and the first broken rule.

    ``doc`` (typed, or its JSON, typed here once) is read through the typed plan only.
    """
    where = f"plan {plan_path}"
    plan = typed(doc)
    problems = intrinsic_problems(plan)
    if problems:
        raise InputError(
            f"{where}: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
        )
    book, cell = plan.resolve(plan_path, "plybook"), plan.resolve(plan_path, "cell")
    if book is None:
        raise InputError(f"{where}: names no plybook, so it cannot be checked or simulated")
    try:
        instance, plybook, the_cell = load_inputs(book, cell)
    except PlanningError as exc:
        raise InputError(f"{where}: {exc}") from None
    # a plan may carry two plies per trip wherever the cell allows it (its planner decided to)
    instance = replace(instance, two_per_trip=True)
    extra_r = [r for r in plan.robots if r not in instance.robots]
    extra_p = [p for p in plan.plies if p not in instance.plies]
    if extra_r or extra_p:
        what = f"robot {extra_r[0]}" if extra_r else f"ply {extra_p[0]}"
        raise InputError(f"{where}: {what} is not in {book.name} and its cell")
    problems = pose_problems(plan, plybook, the_cell)
    if problems:
        raise InputError(
            f"{where}: {problems[0]}" + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
        )
    if cloth:
        from ..inputs.materials import drape_of

        for pid in plan.plies:
            drape_of(plybook.ply(pid).material, f"{book}: ply {pid}")
    for k, a in enumerate(plan.actions):
        n = len(instance.options_of(a.ply))
        if a.option is not None and a.option >= n:
            raise InputError(
                f"{where}: actions[{k}] uses option {a.option} of ply {a.ply}, which has "
                f"{n} gripper option(s)"
            )
    if set(plan.plies) == set(instance.plies) and list(plan.robots) == list(instance.robots):
        if set(plan.precedence) != {tuple(p) for p in instance.precedence}:
            raise InputError(f"{where}: its precedence differs from the analysis of {book.name}")
        schedule = plan.schedule()
        problems = check_schedule(instance, schedule)
        chosen = schedule.chosen_options()
        wrong = [p for p, k in (plan.assignment or {}).items() if chosen.get(p) != k]
        if wrong and not problems:
            problems.append(f"assignment of {wrong[0]} is not the option its pick uses")
        if problems:
            raise InputError(
                f"{where}: fails the schedule check: {problems[0]}"
                + (f" (and {len(problems) - 1} more)" if len(problems) > 1 else "")
            )
    return instance
