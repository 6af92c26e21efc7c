"""``plyteam compare``: every approach on one plybook, side by side (table, plans, Gantt charts)."""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

from ...base import atomic
from ...base.errors import PlyteamError
from ...planning import APPROACHES, ENGINES
from . import COMMANDS
from .plan import add_model_options

HELP = COMMANDS["compare"]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("plybook", help="plybook manifest (JSON)")
    p.add_argument("--cell", help="cell file (default: the plybook's own)")
    p.add_argument(
        "--approaches",
        default=",".join(APPROACHES),
        help=f"comma-separated (default: {','.join(APPROACHES)})",
    )
    p.add_argument(
        "--all-engines", action="store_true", help="run every engine of each approach, not only the default"
    )
    p.add_argument("--time-limit", type=float, default=60.0, metavar="S", help="per run (default 60)")
    add_model_options(p)
    p.add_argument(
        "--bound-time",
        type=float,
        default=5.0,
        metavar="S",
        help="CP-SAT time for the one lower bound every row is measured against (default 5; 0: "
        "the cheap relaxations only)",
    )
    p.add_argument(
        "--out-dir", default="compare", help="plans, Gantt charts and compare.md/json (default: compare/)"
    )
    p.add_argument("--no-gantt", action="store_true", help="skip the Gantt charts")


def runs(approaches: list[str], all_engines: bool) -> list[tuple[str, str]]:
    return [(a, e) for a in approaches for e in (ENGINES[a] if all_engines else ENGINES[a][:1])]


def table(rows: list[dict[str, Any]]) -> str:
    head = (
        "| approach | engine | status | makespan s | × traditional | lower bound s | gap % | planner s "
        "| spatial | safety |"
    )
    out = [head, "|" + "---|" * 10]
    for r in rows:
        if "error" in r:
            out.append(f"| {r['approach']} | {r['engine']} | failed: {r['error']} | | | | | | | |")
            continue
        gap = "" if r["gap"] is None else f"{r['gap'] * 100:.1f}"
        lb = "" if r["lower_bound_s"] is None else f"{r['lower_bound_s']:.1f}"
        out.append(
            f"| {r['approach']} | {r['engine']} | {r['status']} | {r['makespan_s']:.1f} | {r['ratio']:.3f} "
            f"| {lb} | {gap} | {r['wall_s']:.2f} | {r['spatial']} | {r['safety']} |"
        )
    return "\n".join(out)


def run(args: argparse.Namespace) -> int:
    from ...planning import solve
    from ...planning.cpsat.certify import lower_bound
    from ...planning.run import load_instance, plan
    from .plan import request_of, safety_notes

    approaches = [a.strip() for a in args.approaches.split(",") if a.strip()]
    unknown = [a for a in approaches if a not in APPROACHES]
    if unknown:
        raise PlyteamError(f"unknown approach(es) {', '.join(unknown)}; choose from {', '.join(APPROACHES)}")
    safety_notes(args, "plyteam compare")
    instance, plybook, cell = load_instance(args.plybook, args.cell)
    instance = replace(instance, two_per_trip=args.two_per_trip, workspace_model=args.workspace_model)
    request = request_of(args)
    baseline = solve("traditional", instance)  # one baseline and one lower bound for every run of the table
    bound = lower_bound(instance, time_limit_s=max(0.0, args.bound_time))
    out = Path(args.out_dir)
    rows: list[dict[str, Any]] = []
    for approach, engine in runs(approaches, args.all_engines):
        stem = approach if not args.all_engines else f"{approach}_{engine}"
        try:
            doc = plan(
                instance,
                replace(
                    request,
                    approach=approach,
                    engine=engine,
                    out=out / f"plan_{stem}.json",
                    plybook_path=plybook,
                    cell_path=cell,
                    gantt=None if args.no_gantt else out / f"gantt_{stem}.png",
                ),
                baseline=baseline,
                lower_bound_s=bound,
            )
        except PlyteamError as exc:
            print(f"plyteam compare: {approach} ({engine}) failed: {exc}", file=sys.stderr)
            rows.append({"approach": approach, "engine": engine, "error": str(exc)})
            continue
        pl, checks = doc.planner, doc.checks
        sc = checks.spatial_conflicts or {}
        rows.append(
            {
                "approach": doc.approach,
                "engine": pl.engine,
                "status": pl.status,
                "makespan_s": doc.makespan_s,
                "ratio": doc.baseline.ratio,
                "lower_bound_s": pl.lower_bound_s,
                "gap": pl.gap,
                "wall_s": pl.wall_s,
                "spatial": "ok" if sc.get("ok", True) else f"{len(sc['violations'])} conflicts",
                "safety": "verified" if checks.safety.verified else "NOT VERIFIED",
                "plan": f"plan_{stem}.json",
            }
        )
    md = (
        f"# {instance.name}: {len(instance.plies)} plies, {len(instance.robots)} robots\n\n"
        f"Every row is measured against one certified lower bound: {bound:.1f} s.\n\n{table(rows)}\n"
    )
    atomic.write_text(out / "compare.md", md)
    atomic.write_json(
        out / "compare.json", {"name": instance.name, "lower_bound_s": round(bound, 6), "runs": rows}
    )
    print(table(rows))
    print(
        f"wrote {out}/compare.md, compare.json and one plan{'' if args.no_gantt else ' + Gantt chart'} per run"
    )
    return 2 if any("error" in r for r in rows) else 0
