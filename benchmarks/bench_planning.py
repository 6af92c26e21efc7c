"""Planning benchmark: the 23-ply sample and synthetic plybooks × every approach and engine.

Wall time, makespan, ratio to the traditional baseline, proven lower bound and gap of each run, through
the same pipeline as ``plyteam plan`` (model, ENHSP/CP-SAT, UP validation, independent schedule check).
Writes the ``planning`` section of docs/performance.md; the generated books on the other tool shapes
(quarter cylinder, plate, half cone at 40/80/120 plies; traditional, parallel/enhsp and optimal/cp-sat
only, to keep the run bounded) go to the ``planning-tools`` section.

    .venv/bin/python benchmarks/bench_planning.py [--sizes 40,80,120] [--quick]
    .venv/bin/python benchmarks/bench_planning.py --tools-only [--tools plate] [--tool-sizes 40]
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import resource
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))

from _report import machine, update_section  # noqa: E402
from plyteam.core.base.errors import PlyteamError  # noqa: E402
from plyteam.core.geometry.tool_shapes import ToolShape  # noqa: E402
from plyteam.core.planning import ENGINES, lpg_runner  # noqa: E402
from plyteam.core.planning.run import load_instance, plan_instance  # noqa: E402
from plyteam.core.synthetic.books import write_synthetic_plybook  # noqa: E402

SAMPLE = REPO / "samples" / "semicylinder" / "plybook.json"
DOME = REPO / "samples" / "dome" / "plybook.json"

#: time limit (s) per engine: the fast satisficing run gets room, the slow modes a fixed budget
LIMITS = {"none": 1.0, "enhsp": 60.0, "enhsp-opt": 20.0, "enhsp-any": 20.0, "lpg": 20.0, "cp-sat": 30.0}
QUICK = {"none": 1.0, "enhsp": 30.0, "enhsp-opt": 5.0, "enhsp-any": 10.0, "lpg": 10.0, "cp-sat": 10.0}
#: the runs made on the other tool shapes
TOOL_RUNS = {"traditional/none", "parallel/enhsp", "optimal/cp-sat"}
OTHER_TOOLS = ",".join(s.value for s in ToolShape if s is not ToolShape.HALF_CYLINDER)


def _tree_rss_kb(pid: int) -> int:
    """Resident size (kB) of a process and all its descendants now (Linux /proc; 0 if gone)."""
    total = 0
    try:
        with open(f"/proc/{pid}/status") as f:
            total += next((int(ln.split()[1]) for ln in f if ln.startswith("VmRSS:")), 0)
        for task in os.listdir(f"/proc/{pid}/task"):
            with open(f"/proc/{pid}/task/{task}/children") as f:
                total += sum(_tree_rss_kb(int(c)) for c in f.read().split())
    except (OSError, ValueError):
        pass
    return total


def _plan_isolated(
    plybook: str, approach: str, engine: str, limit_s: float
) -> tuple[dict | str, float, float, float | None]:
    """One planning run in a fresh process: (plan or error, its own peak MB, its children's peak MB,
    the peak of the two together MB).

    getrusage's children figure is a running maximum over every child ever waited for, so only a
    process of its own gives the JVM peak of one run (and the Python side's peak of that run). The two
    do not peak at once (the Python side's peak is the model before and the validation after the JVM),
    so the run's real need is the process tree's resident size summed at one instant: sampled every
    50 ms by a thread (None where /proc is not there).
    """
    peak = [0]
    done = threading.Event()

    def sample() -> None:
        while not done.wait(0.05):
            peak[0] = max(peak[0], _tree_rss_kb(os.getpid()))

    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    instance, _, _ = load_instance(Path(plybook))
    try:
        doc: dict | str = plan_instance(instance, approach=approach, engine=engine, time_limit_s=limit_s)
    except PlyteamError as exc:
        doc = str(exc)
    done.set()
    watcher.join()
    mb = [
        resource.getrusage(who).ru_maxrss / 1024 for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)
    ]
    return doc, mb[0], mb[1], (peak[0] / 1024 if peak[0] else None)


def bench(label: str, plybook: Path, limits: dict[str, float], only: set[str] | None = None) -> list[dict]:
    t0 = time.perf_counter()
    instance, book, cell = load_instance(plybook)
    print(f"{label}: {len(instance.plies)} plies, analysis {time.perf_counter() - t0:.1f}s", flush=True)
    base = plan_instance(instance, approach="traditional")
    rows = []
    spawn = multiprocessing.get_context("spawn")
    for approach, engines in ENGINES.items():
        for engine in engines:
            if only and f"{approach}/{engine}" not in only:
                continue
            if engine == "lpg" and not lpg_runner.available():  # up-lpg: Linux, Python <= 3.12 only
                continue
            row = {
                "instance": label,
                "plies": len(instance.plies),
                "approach": approach,
                "engine": engine,
                "load": os.getloadavg()[0],
            }
            t = time.perf_counter()
            if approach == "traditional":
                doc, py_mb, java_mb, tree_mb = base, None, None, None
            else:
                with ProcessPoolExecutor(max_workers=1, mp_context=spawn) as pool:
                    doc, py_mb, java_mb, tree_mb = pool.submit(
                        _plan_isolated, str(plybook), approach, engine, limits[engine]
                    ).result()
            if isinstance(doc, str):
                row.update(status=f"failed: {doc[:80]}", wall_s=time.perf_counter() - t)
                rows.append(row)
                print(f"  {approach:11s} {engine:9s} FAILED {doc}", flush=True)
                continue
            pl = doc["planner"]
            row.update(
                status=pl["status"],
                wall_s=pl["wall_s"],
                makespan_s=doc["makespan_s"],
                ratio=doc["baseline"]["ratio"],
                lower_bound_s=pl.get("lower_bound_s"),
                gap=pl.get("gap"),
                actions=pl.get("model_actions"),
                spatial_ok=doc["checks"]["spatial_conflicts"]["ok"],
                windows=len(pl.get("windows", [])) or None,
                py_mb=py_mb,
                java_mb=java_mb,
                tree_mb=tree_mb,
            )
            rows.append(row)
            print(
                f"  {approach:11s} {engine:9s} {pl['status']:28s} {pl['wall_s']:7.2f}s "
                f"makespan {doc['makespan_s']:8.1f}  ×{doc['baseline']['ratio']:.3f}"
                + (f"  peak {py_mb:.0f} + {java_mb:.0f} MB" if py_mb is not None else "")
                + (f", together {tree_mb:.0f} MB" if tree_mb is not None else ""),
                flush=True,
            )
    return rows


def fmt(v, spec: str) -> str:
    return "" if v is None else format(v, spec)


def markdown(rows: list[dict], limits: dict[str, float]) -> str:
    lines = [
        "## Planning (`benchmarks/bench_planning.py`)",
        "",
        f"{machine()}. Time limits per run: "
        + ", ".join(f"{e} {s:g} s" for e, s in limits.items() if e != "none")
        + ". Every plan went through UP's validator (ENHSP runs) and the independent schedule check; "
        "`× trad.` is makespan / traditional makespan, `gap` = makespan / lower bound − 1 (bound from "
        "`core/planning/bounds.py`). `timeout-fallback-traditional` = no plan within the limit, the baseline was "
        "returned; `timeout` (enhsp-any) = best plan at the limit. Wall time includes model building, "
        "the JVM start and validation. `load` = 1-min load average when the run started (the machine is "
        "shared: on 2 cores a load above 2 stretches every wall time). `windows` = how many windows of plies the "
        "parallel approach planned in turn (docs/plan.md). Each run is planned in a fresh process: `Python MB` = "
        "its peak resident size (analysis, model, validation), `Java MB` = the peak of its largest child (ENHSP's "
        "JVM, heap capped at 768 MB; a run of several windows starts one JVM a window, one at a time); their sum "
        "bounds the run's memory, `together MB` is what it needs: the process tree's resident size summed at "
        "one instant, sampled every 50 ms (the two do not peak at once: the Python side's peak is the model "
        "before and the validation after the JVM).",
        "",
        "| instance | plies | approach | engine | status | wall s | makespan s | × trad. | lower bound s | gap % "
        "| model actions | windows | Python MB | Java MB | together MB | spatial ok | load |",
        "|---|---:|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for r in rows:
        gap = None if r.get("gap") is None else r["gap"] * 100
        lines.append(
            f"| {r['instance']} | {r['plies']} | {r['approach']} | {r['engine']} | {r['status']} "
            f"| {r['wall_s']:.2f} | {fmt(r.get('makespan_s'), '.1f')} | {fmt(r.get('ratio'), '.3f')} "
            f"| {fmt(r.get('lower_bound_s'), '.1f')} | {fmt(gap, '.1f')} | {fmt(r.get('actions'), 'd')} "
            f"| {fmt(r.get('windows'), 'd')} | {fmt(r.get('py_mb'), '.0f')} | {fmt(r.get('java_mb'), '.0f')} "
            f"| {fmt(r.get('tree_mb'), '.0f')} | {r.get('spatial_ok', '')} | {r.get('load', 0):.1f} |"
        )
    table_end = len(lines)  # the target lines below go after one blank line
    sample = [
        r
        for r in rows
        if r["instance"] == "sample" and r["approach"] == "parallel" and r["engine"] == "enhsp"
    ]
    if sample and "ratio" in sample[0]:
        s = sample[0]
        ok = s["wall_s"] < 10 and s["ratio"] <= 0.85
        lines += [
            f"Target (23-ply sample, parallel, enhsp: < 10 s and ≤ 0.85 × traditional): "
            f"{s['wall_s']:.1f} s, {s['ratio']:.3f} × — {'met' if ok else 'NOT met'}.",
        ]
    big = [r for r in rows if r["plies"] == 120 and r["approach"] == "parallel" and r["engine"] == "enhsp"]
    for b in (b for b in big if "ratio" in b):
        mb = b.get("tree_mb") or b["py_mb"] + b["java_mb"]
        ok = b["wall_s"] <= 60 and b["ratio"] <= 0.85 and mb < 1024
        lines += [
            f"Target ({b['instance']}, parallel, enhsp: ≤ 0.85 × traditional in ≤ 60 s, < 1 GB): {b['wall_s']:.1f} s, "
            f"{b['ratio']:.3f} ×, {mb:.0f} MB "
            + (
                f"together ({b['py_mb']:.0f} MB Python and {b['java_mb']:.0f} MB JVM at their peaks)"
                if b.get("tree_mb")
                else f"= {b['py_mb']:.0f} MB Python + {b['java_mb']:.0f} MB JVM"
            )
            + f" — {'met' if ok else 'NOT met'}."
        ]
    if len(lines) > table_end:
        lines.insert(table_end, "")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="40,80,120")
    ap.add_argument("--quick", action="store_true", help="shorter time limits")
    ap.add_argument(
        "--only",
        help="comma-separated approach/engine runs (e.g. parallel/enhsp): one run per "
        "process, so the JVM peak is that run's; written to the section `planning-<runs>`, "
        "synthetic sizes only",
    )
    ap.add_argument(
        "--tools", default=OTHER_TOOLS, help=f"tool shapes of the planning-tools section ({OTHER_TOOLS})"
    )
    ap.add_argument("--tool-sizes", default="40,80,120", help="plies of the generated books on those tools")
    ap.add_argument("--tools-only", action="store_true", help="only the planning-tools section")
    args = ap.parse_args()
    limits = QUICK if args.quick else LIMITS
    if args.tools_only:
        bench_tools(args, limits)
        return
    if args.only:
        only = set(args.only.split(","))
        rows = []
        with tempfile.TemporaryDirectory() as tmp:
            for n in (int(x) for x in args.sizes.split(",") if x):
                book = write_synthetic_plybook(n, Path(tmp) / f"syn{n}", seed=n)
                rows += bench(f"synthetic-{n}", book, limits, only)
        update_section(
            f"planning-{args.only}",
            markdown(rows, limits).replace("## Planning (", f"## Planning, only {args.only} (", 1),
        )
        return
    rows = bench("sample", SAMPLE, limits)
    update_section("planning", markdown(rows, limits))
    rows += bench("dome", DOME, limits)
    update_section("planning", markdown(rows, limits))
    with tempfile.TemporaryDirectory() as tmp:
        for n in (int(x) for x in args.sizes.split(",") if x):
            book = write_synthetic_plybook(n, Path(tmp) / f"syn{n}", seed=n)
            rows += bench(f"synthetic-{n}", book, limits)
            update_section("planning", markdown(rows, limits))  # keep what is done if a later size dies
    print(f"wrote the planning section of {Path('docs/performance.md')}")
    bench_tools(args, limits)


def bench_tools(args: argparse.Namespace, limits: dict[str, float]) -> None:
    """Generated books on the other tool shapes (``plyteam generate``, seed = plies), TOOL_RUNS only."""
    rows: list[dict] = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in (t for t in args.tools.split(",") if t):
            shape = ToolShape(name)
            for n in (int(x) for x in args.tool_sizes.split(",") if x):
                book = write_synthetic_plybook(n, Path(tmp) / f"{name}{n}", seed=n, shape=shape)
                rows += bench(f"{name}-{n}", book, limits, TOOL_RUNS)
                update_section(
                    "planning-tools",
                    markdown(rows, limits).replace(
                        "## Planning (", "## Planning on other tool shapes (`plyteam generate`; ", 1
                    ),
                )
    print(f"wrote the planning-tools section of {Path('docs/performance.md')}")


if __name__ == "__main__":
    main()
