"""Whole pipeline in one go: plybook → plan → simulation, checks and video.

    blender -b --python scripts/plan_and_simulate.py -- PLYBOOK.json [--approach parallel] [--out video.avi]
    python scripts/plan_and_simulate.py PLYBOOK.json [...]          (with the bpy module, as CI runs it)

A plan JSON can be given instead of a plybook (``--plan PLAN.json``) to simulate it as is.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _argv() -> list[str]:
    argv = sys.argv
    return argv[argv.index("--") + 1 :] if "--" in argv else argv[1:]


def _import_plyteam():
    try:
        import plyteam  # noqa: F401
    except ImportError:  # running inside a Blender without the package installed: use the checkout
        import importlib.util

        spec = importlib.util.spec_from_file_location(
            "plyteam", ROOT / "__init__.py", submodule_search_locations=[str(ROOT)]
        )
        mod = importlib.util.module_from_spec(spec)
        sys.modules["plyteam"] = mod
        spec.loader.exec_module(mod)


def main() -> int:
    _import_plyteam()
    from plyteam.core.base.errors import PlyteamError
    from plyteam.plyteam_addon.sim.batch import add_sim_arguments, default_report, options_from, summary_lines

    p = argparse.ArgumentParser(
        prog="plan_and_simulate.py", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("plybook", nargs="?", help="plybook manifest (plyteam.plybook)")
    p.add_argument("--plan", help="simulate this plan instead of planning")
    p.add_argument("--cell", help="cell file (default: the plybook's)")
    p.add_argument("--approach", default="parallel", help="traditional | simple | parallel | optimal")
    p.add_argument("--planner-engine", help="engine of the approach (default: its first)")
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--plan-out", help="where to write the plan (default: next to the video / plybook)")
    p.add_argument(
        "--no-workspace-model",
        dest="workspace_model",
        action="store_false",
        help="plan without the arms' workspaces (the plan is marked not verified)",
    )
    p.add_argument(
        "--no-verify", dest="verify", action="store_false", help="skip the motion check (marked not verified)"
    )
    add_sim_arguments(p)
    args = p.parse_args(_argv())
    try:
        if args.plan:
            plan_path = Path(args.plan)
        else:
            if not args.plybook:
                p.error("give a PLYBOOK.json or --plan PLAN.json")
            from plyteam.core.model.plan import default_plan_name
            from plyteam.core.planning.request import PlanRequest
            from plyteam.core.planning.run import plan_request

            base = Path(args.out).parent if args.out else Path(args.plybook).parent
            plan_path = Path(args.plan_out or base / default_plan_name(args.plybook, args.approach))
            plan = plan_request(
                PlanRequest(
                    approach=args.approach,
                    engine=args.planner_engine,
                    time_limit_s=args.time_limit,
                    workspace_model=args.workspace_model,
                    verify=args.verify,
                    plybook_path=args.plybook,
                    cell_path=args.cell,
                    out=plan_path,
                )
            )
            safety = plan.checks.safety
            print(
                f"plan {plan_path}: {args.approach}, makespan {plan.makespan_s:.1f} s, "
                f"status {plan.planner.status}, "
                + (
                    "safety verified"
                    if safety.verified
                    else "NOT VERIFIED: " + "; ".join(safety.not_verified)
                )
            )
        from plyteam.plyteam_addon.sim.pipeline import simulate

        def progress(f: float, msg: str) -> None:
            print(f"[{100 * f:5.1f}%] {msg}", flush=True)

        doc = simulate(
            plan_path,
            out_video=args.out,
            report=default_report(args),
            blend=args.blend,
            options=options_from(args),
            progress=progress,
            heatmap=args.heatmap,
        )
    except PlyteamError as exc:
        print(f"plan_and_simulate: error: {exc}", file=sys.stderr)
        return 2
    for line in summary_lines(doc):
        print(line)
    if args.out:
        print(f"video  {Path(args.out).resolve()}")
    return 1 if doc.flagged else 0


if __name__ == "__main__":
    code = main()
    if "bpy" in sys.modules and getattr(sys.modules["bpy"].app, "background", False) and "--" in sys.argv:
        sys.exit(code)
    sys.exit(code)
