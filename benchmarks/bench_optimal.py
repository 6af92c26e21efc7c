"""Benchmark of approach ``optimal`` (CP-SAT) against the issue's targets; writes the ``optimal`` section
of docs/performance.md.

* 23-ply sample, plain ``plyteam plan`` settings (60 s limit, 2 % target gap): within 2 % of its proven
  lower bound in under 5 s wall, strictly shorter than the best ENHSP plan (parallel model, satisficing
  and anytime runs); the dome likewise; both again with the workspace model (arm meetings: 0);
* synthetic plybooks of 40, 80 and 120 plies (30 s limit, 3 % target gap): certified gap <= 3 % at 120
  plies, peak memory < 2 GB;
* for each: ratio to the traditional baseline and to ENHSP's best plan.

Every optimal run goes through the whole pipeline (``plan_instance``: CP-SAT, the independent schedule
check, the spatial check, the plan document) in a fresh child process, whose peak RSS is the memory
figure. ENHSP runs in the parent (its JVM is a child process of its own).

* generated books on the other tool shapes (quarter cylinder, plate, half cone; 40/80/120 plies, as the
  synthetic ones, compared with the parallel/enhsp plan only): the ``optimal-tools`` section.

    .venv/bin/python benchmarks/bench_optimal.py [--sizes 40,80,120] [--sample-limit 60] [--limit 30]
    .venv/bin/python benchmarks/bench_optimal.py --tools-only [--tools plate] [--tool-sizes 40]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import resource
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402
from plyteam.core.base.errors import PlyteamError  # noqa: E402
from plyteam.core.geometry.tool_shapes import ToolShape  # noqa: E402
from plyteam.core.planning import Status  # noqa: E402
from plyteam.core.planning.run import load_instance, plan_instance  # noqa: E402
from plyteam.core.synthetic.books import write_synthetic_plybook  # noqa: E402

SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"
DOME = REPO / "samples" / "dome" / "plybook.json"
ENHSP_RUNS = (("parallel", "enhsp"), ("parallel", "enhsp-any"))
TOOL_ENHSP_RUNS = (("parallel", "enhsp"),)  # on the other tool shapes, to keep the run bounded
OTHER_TOOLS = ",".join(s.value for s in ToolShape if s is not ToolShape.HALF_CYLINDER)


def _optimal_child(
    instance, limit: float, target: float, workspace: bool, queue, two_per_trip: bool = True
) -> None:
    t0 = time.perf_counter()
    doc = plan_instance(
        instance,
        approach="optimal",
        time_limit_s=limit,
        target_gap=target,
        workspace_model=workspace,
        two_per_trip=two_per_trip,
    )
    wall = time.perf_counter() - t0
    pl = doc["planner"]
    sc = doc["checks"]["spatial_conflicts"]
    advisory = sc.get("workspace_advisory")
    arms = (
        advisory["violations"]
        if advisory
        else sum(1 for v in sc["violations"] if v.startswith("workspace"))
        if sc.get("workspace_model")
        else None
    )
    queue.put(
        {
            "makespan_s": doc["makespan_s"],
            "status": pl["status"],
            "wall_s": wall,
            "lower_bound_s": pl["lower_bound_s"],
            "gap": pl["gap"],
            "cpsat_bound_s": pl.get("bounds", {}).get("cpsat_s"),
            "ratio": doc["baseline"]["ratio"],
            "traditional_s": doc["baseline"]["makespan_s"],
            "warm_start": pl.get("warm_start"),
            "spatial_ok": sc["ok"],
            "workspace_meetings": arms,
            "trips": sum(1 for a in doc["actions"] if a.get("from_ply")),
            "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        }
    )


def run_optimal(instance, limit: float, target: float, workspace: bool, two_per_trip: bool = True) -> dict:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_optimal_child, args=(instance, limit, target, workspace, queue, two_per_trip))
    proc.start()
    try:
        result = queue.get(timeout=limit + 300)
    finally:
        proc.join(timeout=30)
    return result


def best_enhsp(instance, limit: float, runs=ENHSP_RUNS) -> tuple[float | None, str]:
    best, label = None, "no plan"
    for approach, engine in runs:
        try:
            doc = plan_instance(instance, approach=approach, engine=engine, time_limit_s=limit)
        except PlyteamError as exc:
            print(f"    {approach}/{engine}: failed: {exc}", flush=True)
            continue
        status = doc["planner"]["status"]
        print(f"    {approach}/{engine}: {status} {doc['makespan_s']:.1f} s", flush=True)
        if (
            status == Status.TIMEOUT_FALLBACK_TRADITIONAL
        ):  # the traditional plan handed back, not an ENHSP plan
            continue
        if best is None or doc["makespan_s"] < best:
            best, label = doc["makespan_s"], f"{approach}/{engine} ({status})"
    return best, label


def bench(
    label: str,
    plybook: Path,
    limit: float,
    enhsp_limit: float | None,
    target: float = 0.02,
    workspace: bool = False,
    two_per_trip: bool = True,
    enhsp_runs=ENHSP_RUNS,
) -> dict:
    instance, _, _ = load_instance(plybook)
    print(
        f"{label}: {len(instance.plies)} plies, optimal with {limit:g} s, target gap {100 * target:g} %"
        f"{', workspace model' if workspace else ''}{'' if two_per_trip else ', one ply per trip'}",
        flush=True,
    )
    row = {
        "instance": label,
        "plies": len(instance.plies),
        "limit_s": limit,
        "target": target,
        "workspace": workspace,
        "two_per_trip": two_per_trip,
    }
    row.update(run_optimal(instance, limit, target, workspace, two_per_trip))
    print(
        f"    optimal: {row['status']} {row['makespan_s']:.1f} s, bound {row['lower_bound_s']:.1f}, "
        f"gap {100 * row['gap']:.2f} %, wall {row['wall_s']:.1f} s, {row['peak_mb']:.0f} MB",
        flush=True,
    )
    row["enhsp_s"], row["enhsp_run"] = (
        (None, "not run")
        if workspace or enhsp_limit is None
        else best_enhsp(instance, enhsp_limit, enhsp_runs)
    )
    return row


def fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def markdown(rows: list[dict], measured: list[str] | None = None, load: float = 0.0) -> str:
    lines = [
        "## Optimal approach (`benchmarks/bench_optimal.py`)",
        "",
        f"{machine()}, load average {load:.1f} when written (other runs sharing the cores slow CP-SAT "
        "down: its limits are wall-clock). `optimal` = CP-SAT interval model (docs/optimal.md), 2 workers, run through the full "
        "pipeline in a fresh process (peak RSS of that process; the analysis ran in the parent). Wall time "
        "= the whole `plan_instance` call (warm start, CP-SAT, checks, plan document). `bound` = the "
        "instance's certified lower bound (the relaxations, the same for every approach), `gap` = makespan / "
        "bound − 1. ENHSP ran as one model of the whole instance (before the windows of `parallel`). ENHSP best = the shorter of the parallel model's satisficing and anytime plans (a fallback to "
        "the traditional plan does not count).",
        "",
        "`target` = `--target-gap` (the search stops there; a proven optimum stops it at once). `workspace` = "
        "`--workspace-model` (the arms' workspaces kept apart, docs/optimal.md); `arm meetings` = phase pairs "
        "of the two robots closer than the safety distance by the independent workspace check (advisory "
        "without the model).",
        "",
        "`2/trip` = two plies per trip allowed (`--two-per-trip`; the CLI default is one ply per trip), `trips` = two-ply trips "
        "in the plan. The bound is the one of the model in force: with two plies per trip it is the "
        "extended model's (docs/optimal.md), lower than the one-ply bound.",
        "",
        *(
            [
                f"Re-measured in this run (`--only`): {', '.join(measured) or 'none'}; the other rows are "
                "kept as an earlier run wrote them (their ENHSP figures too).",
                "",
            ]
            if measured is not None
            else []
        ),
        "| instance | plies | limit s | target % | workspace | 2/trip | trips | status | wall s | makespan s | bound s "
        "| gap % | × trad. | × ENHSP best | ENHSP best s | peak MB | spatial ok | arm meetings |",
        "|---|---:|---:|---:|---|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for r in rows:
        vs_enhsp = None if r["enhsp_s"] is None else r["makespan_s"] / r["enhsp_s"]
        lines.append(
            f"| {r['instance']} | {r['plies']} | {r['limit_s']:g} | {100 * r['target']:g} "
            f"| {'yes' if r['workspace'] else 'no'} | {'yes' if r['two_per_trip'] else 'no'} | {r['trips']} "
            f"| {r['status']} | {r['wall_s']:.2f} "
            f"| {r['makespan_s']:.1f} | {r['lower_bound_s']:.1f} | {100 * r['gap']:.2f} | {r['ratio']:.3f} "
            f"| {fmt(vs_enhsp, '.3f')} | {fmt(r['enhsp_s'], '.1f')} | {r['peak_mb']:.0f} | {r['spatial_ok']} "
            f"| {fmt(r['workspace_meetings'], 'd')} |"
        )
    lines += ["", "Targets:"]
    for r in rows:
        if r["workspace"]:
            ok = r["workspace_meetings"] == 0 and r["spatial_ok"]
            lines.append(
                f"- {r['instance']} with the workspace model: {fmt(r['workspace_meetings'], 'd')} arm "
                f"meetings (0), gap {100 * r['gap']:.2f} % — {'met' if ok else 'NOT met'} (0 meetings)."
            )
        elif not r["two_per_trip"]:
            lines.append(
                f"- {r['instance']}, one ply per trip: {r['makespan_s']:.1f} s, gap {100 * r['gap']:.2f} % "
                "(for comparison)."
            )
        elif r["instance"] in ("sample", "dome") and r["target"] == 0:
            goal = 450.0 if r["instance"] == "sample" else 165.0
            ok = r["makespan_s"] <= goal and r["gap"] <= 0.02
            lines.append(
                f"- {r['instance']}, two plies per trip, full search: {r['makespan_s']:.1f} s (<= {goal:g} s), "
                f"gap {100 * r['gap']:.2f} % (<= 2 %), {r['trips']} two-ply trips — "
                f"{'met' if ok else 'NOT met'}"
                + (
                    f"; out of reach: no schedule of this cell beats the certified bound "
                    f"{r['lower_bound_s']:.1f} s > {goal:g} s."
                    if r["lower_bound_s"] > goal
                    else "."
                )
            )
        elif r["instance"] in ("sample", "dome"):
            shorter = r["enhsp_s"] is not None and r["makespan_s"] < r["enhsp_s"]
            ok = r["wall_s"] < 5 and r["gap"] <= 0.02 and shorter
            lines.append(
                f"- {r['instance']}: gap {100 * r['gap']:.2f} % (<= 2 %), wall {r['wall_s']:.2f} s (< 5 s), "
                f"{r['makespan_s']:.1f} s vs ENHSP best {fmt(r['enhsp_s'], '.1f')} s "
                f"({r['enhsp_run']}) — {'met' if ok else 'NOT met'}."
            )
        elif r["plies"] == 120:
            ok = r["wall_s"] <= 30 + 5 and r["gap"] <= 0.03 and r["peak_mb"] < 2048
            lines.append(
                f"- {r['instance']}: gap {100 * r['gap']:.2f} % (<= 3 %), wall {r['wall_s']:.1f} s "
                f"(<= 30 s of search), {r['peak_mb']:.0f} MB (< 2 GB) — {'met' if ok else 'NOT met'}."
            )
        else:
            ok = r["wall_s"] < 60 and r["gap"] < 0.05 and r["peak_mb"] < 2048
            lines.append(
                f"- {r['instance']}: gap {100 * r['gap']:.2f} % (< 5 %), wall {r['wall_s']:.1f} s "
                f"(< 60 s), {r['peak_mb']:.0f} MB (< 2 GB) — {'met' if ok else 'NOT met'}."
            )
    return "\n".join(lines)


def _row_id(label: str, limit: float, target: float, workspace: bool, two_per_trip: bool) -> str:
    """``sample:2/trip:target2`` (``ws`` for the workspace model): what ``--only`` matches against."""
    return f"{label}:{'ws,' if workspace else ''}{2 if two_per_trip else 1}/trip:target{100 * target:g}"


def _kept_rows() -> dict[tuple, dict]:
    """The rows of the current optimal section of docs/performance.md (for ``--only``), by their key."""
    from _report import PERF

    text = PERF.read_text(encoding="utf-8") if PERF.exists() else ""
    start, end = text.find("<!-- optimal:start -->"), text.find("<!-- optimal:end -->")
    rows = {}
    for line in text[start:end].splitlines() if start >= 0 else ():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 18 or not cells[1].isdigit():
            continue

        def num(c: str) -> float | None:
            return None if c == "—" else float(c)

        row = {
            "instance": cells[0],
            "plies": int(cells[1]),
            "limit_s": float(cells[2]),
            "target": float(cells[3]) / 100,
            "workspace": cells[4] == "yes",
            "two_per_trip": cells[5] == "yes",
            "trips": int(cells[6]),
            "status": cells[7],
            "wall_s": float(cells[8]),
            "makespan_s": float(cells[9]),
            "lower_bound_s": float(cells[10]),
            "gap": float(cells[11]) / 100,
            "ratio": float(cells[12]),
            "enhsp_s": num(cells[14]),
            "enhsp_run": "an earlier run",
            "peak_mb": float(cells[15]),
            "spatial_ok": cells[16] == "True",
            "workspace_meetings": None if cells[17] == "—" else int(cells[17]),
            "kept": True,
        }
        rows[_row_key(row)] = row
    return rows


def _row_key(row: dict) -> tuple:
    return (row["instance"], row["limit_s"], round(row["target"], 4), row["workspace"], row["two_per_trip"])


def main() -> None:
    import os

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="40,80,120")
    ap.add_argument(
        "--sample-limit",
        type=float,
        default=60.0,
        help="CP-SAT limit on the samples (s; the default of plyteam plan: the target gap stops it)",
    )
    ap.add_argument("--limit", type=float, default=30.0, help="CP-SAT limit on the synthetic plybooks (s)")
    ap.add_argument(
        "--workspace-limit", type=float, default=30.0, help="CP-SAT limit with the workspace model"
    )
    ap.add_argument("--enhsp-limit", type=float, default=30.0)
    ap.add_argument(
        "--tools", default=OTHER_TOOLS, help=f"tool shapes of the optimal-tools section ({OTHER_TOOLS})"
    )
    ap.add_argument("--tool-sizes", default="40,80,120", help="plies of the generated books on those tools")
    ap.add_argument("--tools-only", action="store_true", help="only the optimal-tools section")
    ap.add_argument(
        "--only",
        metavar="IDS",
        help="measure only the rows whose id (e.g. sample:2/trip:target2, synthetic-120:1/trip:target3, "
        "dome:ws,2/trip:target2) contains one of these comma-separated strings; keep the others as written",
    )
    args = ap.parse_args()
    if args.tools_only:
        bench_tools(args)
        return
    only = [x for x in (args.only or "").split(",") if x]
    kept = _kept_rows() if only else {}
    measured: list[str] = []
    rows: list[dict] = []

    def add(label, book, limit, enhsp_limit, target=0.02, workspace=False, two_per_trip=True) -> None:
        rid = _row_id(label, limit, target, workspace, two_per_trip)
        key = (label, limit, round(target, 4), workspace, two_per_trip)
        if only and not any(x in rid for x in only) and key in kept:
            rows.append(kept[key])
            return
        book = book() if callable(book) else book
        if only and enhsp_limit is not None and key in kept:  # ENHSP is not what is re-measured
            enhsp_limit = None
        row = bench(label, book, limit, enhsp_limit, target, workspace, two_per_trip)
        if row["enhsp_s"] is None and key in kept:
            row["enhsp_s"], row["enhsp_run"] = kept[key]["enhsp_s"], "an earlier run"
        rows.append(row)
        measured.append(rid)
        update_section("optimal", markdown(rows, measured if only else None, os.getloadavg()[0]))

    for label, book in (("sample", SAMPLE), ("dome", DOME)):
        add(label, book, args.sample_limit, 20.0)
        # issue 9's two-per-trip targets (sample <= 450 s, dome <= 165 s, gap <= 2 %): no early stop
        add(label, book, args.sample_limit, None, target=0.0)
        add(label, book, args.sample_limit, None, two_per_trip=False)
        add(label, book, args.workspace_limit, 20.0, workspace=True)
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.sizes.split(",") if x):
            made: dict[int, Path] = {}

            def book(n=n, made=made) -> Path:
                if n not in made:
                    made[n] = write_synthetic_plybook(n, Path(tmp) / f"syn{n}", seed=n)
                return made[n]

            add(f"synthetic-{n}", book, args.limit, args.enhsp_limit, target=0.03)
            add(f"synthetic-{n}", book, args.limit, None, target=0.03, two_per_trip=False)
    update_section("optimal", markdown(rows, measured if only else None, os.getloadavg()[0]))
    print("wrote the optimal section of docs/performance.md")
    if not only:  # --only re-measures rows of the optimal section; the tools section stays as written
        bench_tools(args)


def bench_tools(args: argparse.Namespace) -> None:
    """Generated books on the other tool shapes (``plyteam generate``, seed = plies), as the synthetic ones."""
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in (t for t in args.tools.split(",") if t):
            for n in (int(x) for x in args.tool_sizes.split(",") if x):
                book = write_synthetic_plybook(n, Path(tmp) / f"{name}{n}", seed=n, shape=ToolShape(name))
                rows.append(
                    bench(
                        f"{name}-{n}",
                        book,
                        args.limit,
                        args.enhsp_limit,
                        target=0.03,
                        enhsp_runs=TOOL_ENHSP_RUNS,
                    )
                )
                text = markdown(rows).replace(
                    "## Optimal approach (",
                    "## Optimal approach on other tool shapes (`plyteam generate`; ",
                    1,
                )
                update_section(
                    "optimal-tools",
                    text.replace(
                        "ENHSP best = the shorter of",
                        "ENHSP best = (here only the satisficing plan; elsewhere) the shorter of",
                        1,
                    ),
                )
    print("wrote the optimal-tools section of docs/performance.md")


if __name__ == "__main__":
    main()
