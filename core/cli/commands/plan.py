"""``plyteam plan``: schedule a plybook with one approach and write the plan JSON."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from typing import Any

from ...base.errors import InputError
from ...model.plan import Checks, Plan, typed
from ...planning import APPROACHES, ENGINES
from ...planning.request import DEFAULT_VERIFY_ITERATIONS, PlanRequest
from ...planning.verify import NOT_RUN
from . import COMMANDS

HELP = COMMANDS["plan"]


def add_model_options(p: argparse.ArgumentParser) -> None:
    """What the planners model (workspaces, trips), when the search may stop and the motion check:
    ``plan`` and ``compare``. Safety is the default; ``--no-workspace-model`` and ``--no-verify`` opt out."""
    p.add_argument(
        "--no-workspace-model",
        dest="workspace_model",
        action="store_false",
        help="do not plan around the arms' workspaces (transport, drape, return, the shared table): "
        "shorter plans whose arms may meet; the plan says where, and that it is not verified",
    )
    p.add_argument(
        "--workspace-model",
        dest="old_workspace_model",
        action="store_true",
        help="(the default now; accepted for old scripts, changes nothing)",
    )
    p.add_argument(
        "--workspace-envelopes",
        choices=("links", "rig"),
        default="links",
        help="the workspace model's arm: links (straight thickened links from the shoulder to the "
        "gripper points; default) or rig (the rig's own links, bar, masts and pads over each phase: "
        "what the motion check measures, so fewer re-plans, but minutes of CPU on a 23-ply book)",
    )
    p.add_argument(
        "--two-per-trip",
        action="store_true",
        help="optimal: a robot may pick a second single-gripper ply with its free gripper before "
        "placing the first, where the cell allows it (shorter plans; `plyteam simulate` does "
        "not animate such trips yet; default: one ply per trip)",
    )
    p.add_argument(
        "--target-gap",
        type=float,
        default=2.0,
        metavar="PCT",
        help="optimal: stop once the certified gap is at most PCT %% (default 2; 0: run to the "
        "time limit unless optimality is proven)",
    )
    p.add_argument(
        "--no-verify",
        dest="verify",
        action="store_false",
        help="do not check the plan's robot motion in the simulation (robots only, no cloth); by "
        "default it is checked and re-planned with each colliding pair of actions kept apart until "
        "nothing collides (needs bpy; without it the plan says the check did not run)",
    )
    p.add_argument(
        "--verify",
        dest="old_verify",
        action="store_true",
        help="(the default now; accepted for old scripts, changes nothing)",
    )
    p.add_argument(
        "--motion-check",
        choices=("blender", "continuous"),
        default="continuous",
        help="the motion check the loop runs: continuous (core.checks.clearance in this process: no bpy, "
        "clearance proved between evaluations; default; docs/safety.md) or blender (the rigs in a "
        "Blender child, sampled every 0.21 s)",
    )
    p.add_argument(
        "--verify-iterations",
        type=int,
        default=DEFAULT_VERIFY_ITERATIONS,
        metavar="N",
        help=f"at most N re-plans of the motion check's loop (default {DEFAULT_VERIFY_ITERATIONS}); "
        "exit 1 if collisions remain",
    )


def safety_notes(args: argparse.Namespace, prog: str) -> None:
    """The old opt-in flags: refused against their opt-out, else a note that they are the default
    (after every refusal: bad input gets its one line and nothing else)."""
    import sys

    given = []
    for old, new, on in (
        ("--workspace-model", "--no-workspace-model", args.workspace_model),
        ("--verify", "--no-verify", args.verify),
    ):
        if getattr(args, "old_" + old[2:].replace("-", "_")):
            if not on:
                raise InputError(f"{old} and {new} contradict each other: give one")
            given.append((old, new))
    if args.verify_iterations < 0:
        raise InputError(f"--verify-iterations {args.verify_iterations}: must be 0 or more")
    for old, new in given:
        print(f"{prog}: note: {old} is the default now ({new} opts out)", file=sys.stderr)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plybook", help="plybook manifest (JSON)")
    p.add_argument("--cell", help="cell file (default: the cell the plybook names, or cell.json beside it)")
    p.add_argument("--approach", choices=list(APPROACHES), default="parallel", help="default: parallel")
    engines = sorted({e for es in ENGINES.values() for e in es})
    p.add_argument(
        "--engine",
        choices=engines,
        help="planner engine (default per approach: "
        + ", ".join(f"{a}: {e[0]}" for a, e in ENGINES.items())
        + ")",
    )
    p.add_argument(
        "--time-limit", type=float, default=60.0, metavar="S", help="planner time limit, s (default 60)"
    )
    add_model_options(p)
    p.add_argument("--out", help="plan file to write (default: PLYBOOK.APPROACH.plan.json here)")
    p.add_argument("--pddl", metavar="DIR", help="also write the ENHSP model as PDDL domain/problem files")
    p.add_argument("--gantt", metavar="PNG", help="also draw a Gantt chart (robots and table)")


def summary_lines(doc: Plan | Mapping[str, Any]) -> list[str]:
    """The console summary of a plan (typed, or its JSON)."""
    plan = typed(doc)
    pl, checks = plan.planner, plan.checks or Checks()
    facts = pl.facts
    # a planner's fallback or the verify loop may end on the traditional plan: say what was asked too
    asked = (
        f" ({plan.requested_approach} asked)" if plan.requested_approach not in (None, plan.approach) else ""
    )
    lines = [
        f"{plan.name}: {plan.approach} plan ({pl.engine}, {pl.status}){asked}, "
        f"{len(plan.plies)} plies, {len(plan.robots)} robots",
        f"makespan     {plan.makespan_s:9.2f} s",
    ]
    base = plan.baseline
    if base:
        lines.append(
            f"traditional  {base.makespan_s:9.2f} s   ratio {base.ratio:.3f} "
            f"({(1 - base.ratio) * 100:.1f} % shorter)"
            if base.ratio <= 1
            else f"traditional  {base.makespan_s:9.2f} s   ratio {base.ratio:.3f}"
        )
    if pl.lower_bound_s is not None:
        g = pl.gap
        lines.append(
            f"lower bound  {pl.lower_bound_s:9.2f} s   gap {g * 100:.1f} %"
            if g is not None
            else f"lower bound  {pl.lower_bound_s:9.2f} s"
        )
    lines.append(
        f"planner time {pl.wall_s:9.2f} s"
        + (
            f"   ({facts['model_actions']} model actions, plan length {facts.get('plan_length', '-')})"
            if "model_actions" in facts
            else ""
        )
    )
    sc = checks.spatial_conflicts
    if sc is not None:
        lines.append(
            "spatial      no conflicts"
            if sc["ok"]
            else f"spatial      {len(sc['violations'])} conflict(s): {sc['violations'][0]}"
        )
        adv = sc.get("workspace_advisory")
        if adv and adv["violations"]:
            lines.append(
                f"workspace    {adv['violations']} place(s) where the arms would meet (not planned around: "
                f"--no-workspace-model): {adv['first'][0]}"
            )
    v = pl.verify
    if v:
        its = v["iterations"]
        found = sum(len(it["collisions"]) for it in its)
        lines.append(
            f"verify       {v['outcome']}: {len(its)} plan(s), {found} collision range(s) found, "
            f"{len(v['phase_conflicts'])} phase pair(s) added, {v['collisions']} left; makespan "
            f"{v['makespan_before_s']:.2f} -> {v['makespan_s']:.2f} s ({v['wall_s']:.1f} s)"
        )
    motion = checks.motion
    if motion is not None and not motion.verified:
        lines.append(
            "motion       NOT VERIFIED: the robots' motion was not checked for collisions"
            + (f" ({motion.reason})" if motion.reason else "")
            if motion.outcome is NOT_RUN
            else f"motion       NOT VERIFIED: the motion check ended {motion.outcome}, "
            f"{motion.collisions} collision range(s)"
            + (
                f", {motion.self_contacts or 0} self contact(s), {motion.limits or 0} joint-limit finding(s)"
                if motion.self_contacts or motion.limits
                else ""
            )
            + " left"
            + (f": {motion.reason}" if motion.reason else "")
        )
    safety = checks.safety
    if safety is not None:
        lines.append(
            "safety       verified: workspace model respected, motion check clean"
            if safety.verified
            else "safety       NOT VERIFIED: " + "; ".join(safety.not_verified)
        )
    lines.append(f"validated by {', '.join(pl.validated_by)}")
    return lines


def request_of(args: argparse.Namespace, **outputs: Any) -> PlanRequest:
    """The plan request of ``plan``'s (or ``compare``'s) arguments."""
    return PlanRequest(
        approach=getattr(args, "approach", "parallel"),
        engine=getattr(args, "engine", None),
        time_limit_s=args.time_limit,
        target_gap=target_gap(args.target_gap),
        workspace_model=args.workspace_model,
        workspace_envelopes=getattr(args, "workspace_envelopes", "links"),
        verify=args.verify,
        verify_iterations=args.verify_iterations,
        motion_check=getattr(args, "motion_check", "continuous"),
        two_per_trip=args.two_per_trip,
        plybook_path=args.plybook,
        cell_path=args.cell,
        **outputs,
    )


def target_gap(percent: float) -> float | None:
    """The ``--target-gap`` percentage as a fraction (None: no early stop)."""
    if not 0 <= percent < 100 or percent != percent:
        raise InputError(f"--target-gap {percent:g}: give a percentage in [0, 100)")
    return percent / 100 or None


def run(args: argparse.Namespace) -> int:
    import sys

    from ...planning.run import plan_request
    from ...planning.verify import outcome_line

    safety_notes(args, "plyteam plan")
    if args.out is None:
        from ...model.plan import default_plan_name

        args.out = default_plan_name(args.plybook, args.approach)

    doc = plan_request(request_of(args, out=args.out, pddl_dir=args.pddl, gantt=args.gantt))
    for line in summary_lines(doc):
        print(line)
    print(
        f"wrote {args.out}"
        + (f", {args.gantt}" if args.gantt else "")
        + (f", PDDL in {args.pddl}" if args.pddl else "")
    )
    problem = outcome_line(doc)
    if problem:
        print(f"plyteam plan: {problem}", file=sys.stderr)
        return 1
    return 0
