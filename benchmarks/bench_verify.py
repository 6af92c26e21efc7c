"""Benchmark of ``plyteam plan --verify`` (the closed loop with the motion check); writes the ``verify``
section of docs/performance.md.

For the sample, the dome and (where ``plyteam generate`` exists) generated 40-ply plybooks on a flat
plate, a half cone and a quarter cylinder, the parallel and the optimal approach: plans made, collision
ranges the motion check found, phase pairs added, collisions left, makespan before/after, × traditional,
the gap to the certified bound, and the wall time of the whole command (planning + motion checks).
Each run is the real command in a child process. Results accumulate in ``build/bench_verify.json``, so
runs can be split (``--only dome``, ``--plies 120``) and the table always shows the latest of each
(instance, plies, approach); ``--from-table`` rebuilds that file from the section in docs/performance.md
(a fresh clone has no build/).

    .venv/bin/python benchmarks/bench_verify.py [--only sample,dome,plate,half-cone,quarter-cylinder]
        [--approaches parallel,optimal] [--plies 40] [--time-limit 60]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402

PLYTEAM = [sys.executable, "-m", "plyteam.core"]
RESULTS = REPO / "build" / "bench_verify.json"
SAMPLES = {"sample": REPO / "samples/semicylinder/plybook.json", "dome": REPO / "samples/dome/plybook.json"}
TOOLS = ("plate", "half-cone", "quarter-cylinder")


def generated(tool: str, plies: int, where: Path) -> Path | None:
    """A generated plybook (``plyteam generate --tool``), None where the command does not exist."""
    out = where / f"{tool}-{plies}"
    if (out / "plybook.json").exists():
        return out / "plybook.json"
    r = subprocess.run(
        [*PLYTEAM, "generate", "--tool", tool, "--plies", str(plies), str(out)],
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        print(f"skip {tool}: {r.stderr.strip().splitlines()[-1] if r.stderr.strip() else r.returncode}")
        return None
    book = out / "plybook.json"
    return book if book.exists() else next(out.rglob("plybook.json"), None)


def run(name: str, book: Path, approach: str, limit: float, where: Path) -> dict:
    out = where / f"{name}.{book.parent.name}.{approach}.plan.json"  # one file per book: no stale plan
    out.unlink(missing_ok=True)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    r = subprocess.run(
        [
            *PLYTEAM,
            "plan",
            str(book),
            "--approach",
            approach,
            "--time-limit",
            str(limit),
            "--verify",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    wall = time.perf_counter() - t0
    row = {
        "instance": name,
        "approach": approach,
        "time_limit_s": limit,
        "exit": r.returncode,
        "wall_s": round(wall, 1),
        "load": load,
    }
    if r.returncode not in (0, 1) or not out.exists():  # 1: collisions left, the plan is still written
        row["error"] = (r.stderr.strip().splitlines() or [f"exit {r.returncode}, no plan"])[-1]
        return row
    doc = json.loads(out.read_text())
    v = doc["planner"]["verify"]
    its = v["iterations"]
    row.update(
        plies=len(doc["plies"]),
        outcome=v["outcome"]
        + (
            f", one ply at a time from plan {v['sequential_from_plan']}"
            if v.get("sequential_from_plan")
            else ""
        ),
        workspace_from=v.get("workspace_rule_from_plan"),
        plans=len(its),
        repairs=sum(1 for it in its if it.get("repaired")),
        self_contacts=its[-1].get("self_contacts"),
        found=sum(len(it["collisions"]) for it in its),
        pairs=len(v["phase_conflicts"]),
        left=v["collisions"],
        static_left=sum(1 for c in its[-1]["collisions"] if {"table", "tool"} & set(c["between"])),
        before_s=v["makespan_before_s"],
        after_s=v["makespan_s"],
        ratio=doc["baseline"]["ratio"],
        gap=doc["planner"]["gap"],
        check_s=round(sum(it["check_wall_s"] for it in its), 1),
        plan_s=round(sum(it["plan_wall_s"] for it in its), 1),
    )
    return row


def table(rows: list[dict]) -> str:
    head = (
        "| instance | plies | approach | limit s | outcome | plans | collision ranges found | phase pairs | "
        "left (arm–tool) | self contacts | makespan before s | after s | × trad. | gap % | planning s | "
        "motion checks s | wall s | load |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        if "error" in r:
            lines.append(
                f"| {r['instance']} | - | {r['approach']} | {r['time_limit_s']:g} | error: {r['error']} |"
                + " |" * 13
            )
            continue
        gap = "-" if r["gap"] is None else f"{100 * r['gap']:.1f}"
        lines.append(
            f"| {r['instance']} | {r['plies']} | {r['approach']} | {r['time_limit_s']:g} | {r['outcome']} | "
            f"{_plans(r)} | {r['found']} | {r['pairs']} | {r['left']} ({r['static_left']}) | "
            f"{'-' if r.get('self_contacts') is None else r['self_contacts']} | "
            f"{r['before_s']:.1f} | {r['after_s']:.1f} | {r['ratio']:.3f} | {gap} | "
            f"{r['plan_s']:.0f} | {r['check_s']:.0f} | {r['wall_s']:.0f} | {r['load']:.1f} |"
        )
    return "\n".join(lines)


def _plans(r: dict) -> str:
    """Plans made, with how many of them were repairs of the previous one (rows from before: plain)."""
    return f"{r['plans']}" if r.get("repairs") is None else f"{r['plans']} ({r['repairs']} repaired)"


def rows_in_doc() -> dict[str, dict]:
    """The rows of the verify section now in docs/performance.md, as stored results (the inverse of
    :func:`table` for the rows without an error)."""
    text = (REPO / "docs" / "performance.md").read_text()
    body = text.split("<!-- verify:start -->", 1)[1].split("<!-- verify:end -->", 1)[0]
    out: dict[str, dict] = {}
    for line in body.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) == 17:  # a row from before the self contacts were counted
            cells.insert(9, "-")
        if len(cells) != 18 or not cells[1].isdigit():
            continue
        left, static = cells[8].rstrip(")").split(" (")
        plans, _, repaired = cells[5].partition(" (")
        row = {
            "instance": cells[0],
            "plies": int(cells[1]),
            "approach": cells[2],
            "time_limit_s": float(cells[3]),
            "outcome": cells[4],
            "plans": int(plans),
            "repairs": int(repaired.split()[0]) if repaired else None,
            "self_contacts": None if cells[9] == "-" else int(cells[9]),
            "found": int(cells[6]),
            "pairs": int(cells[7]),
            "left": int(left),
            "static_left": int(static),
            "before_s": float(cells[10]),
            "after_s": float(cells[11]),
            "ratio": float(cells[12]),
            "gap": None if cells[13] == "-" else float(cells[13]) / 100,
            "plan_s": float(cells[14]),
            "check_s": float(cells[15]),
            "wall_s": float(cells[16]),
            "load": float(cells[17]),
        }
        out[f"{row['instance']}/{row['plies']}/{row['approach']}"] = row
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--only", default=",".join([*SAMPLES, *TOOLS]))
    p.add_argument("--approaches", default="parallel,optimal")
    p.add_argument("--plies", type=int, default=40)
    p.add_argument("--time-limit", type=float, default=60.0)
    p.add_argument("--table-only", action="store_true", help="rewrite the section from the stored results")
    p.add_argument("--from-table", action="store_true", help="start from the rows now in docs/performance.md")
    a = p.parse_args()
    os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="plyteam-bur-"))
    results = json.loads(RESULTS.read_text()) if RESULTS.exists() else {}
    if a.from_table:
        results = {**rows_in_doc(), **results}
    where = REPO / "build" / "bench_verify"
    where.mkdir(parents=True, exist_ok=True)
    for name in [] if a.table_only else a.only.split(","):
        book = SAMPLES.get(name) or (generated(name, a.plies, where) if name in TOOLS else None)
        if book is None:
            continue
        for approach in a.approaches.split(","):
            row = run(name, book, approach, a.time_limit, where)
            print(json.dumps(row), flush=True)
            results[f"{name}/{row.get('plies', a.plies)}/{approach}"] = row
            RESULTS.write_text(json.dumps(results, indent=1))
    order = [*SAMPLES, *TOOLS]
    rows = sorted(
        results.values(), key=lambda r: (order.index(r["instance"]), r.get("plies", 0), r["approach"])
    )
    update_section(
        "verify",
        "## Verify: the closed loop with the motion check (`benchmarks/bench_verify.py`)\n\n"
        f"{machine()}. `plyteam plan BOOK --approach A --time-limit S --verify` (at most 6 re-plans; "
        "generated books: `plyteam generate --tool T --plies N`, seed 0): each plan's robot motion is checked in the simulation without cloth "
        "(`python -m plyteam.plyteam_addon.sim.batch PLAN --robots-only`: the full simulation's rigs, timeline "
        "and collision test, sampled every 0.21 s of process time, 8× finer than the full simulation's "
        "collision test), every colliding pair of phases is kept apart: the plan that collided is repaired "
        "(core.planning.repair: same options and order, what met delayed; `N repaired` of the plans) or, "
        "where delays cannot order it, the plybook re-planned; two plies that met in two plans are kept apart whole, the last re-plan but one takes the workspace rule and the last one plans the plies one at a time (the traditional plan, `one ply at a time from plan N`; its motion checked like every other). "
        "`plans` = plans made (1 + re-plans and repairs), `collision ranges found` = over all plans, `phase pairs` = "
        "kept apart in the last plan (learnt + generalised), `left` = collision ranges in the last plan's "
        "motion check (in brackets those of an arm against the tool or table, which no timing can "
        "separate), `self contacts` = ranges in the last plan's motion check where a robot reaches into its "
        "own turret, base or carriage (reported, not in the verdict: docs/simulation.md; `-`: not counted "
        "then), `gap` = last makespan / certified lower bound of the instance without the pairs − 1 "
        "(still a valid bound: the pairs only remove schedules). Wall time = the whole command on a "
        "shared 2-core machine (`load` = 1-min load average at the start).\n\n" + table(rows),
    )


if __name__ == "__main__":
    main()
